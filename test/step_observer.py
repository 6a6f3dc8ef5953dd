"""An observer the plant waits for (`wait_for_observers`): one subscription on every per-step
topic, so the run does not start before it has matched, nor end before it has taken it.
"""

from __future__ import annotations

from typing import Iterable

from ac_bag.msgdef import message_class
from ac_common.interface import STACK_TOPICS, STEP_TOPICS
from ac_ros.qos import LOOP_QOS


def subscribe_the_other_step_topics(node, taken: Iterable[str]) -> None:
    """Subscribe `node` (discarding the samples) to each per-step topic not in `taken`."""
    for topic in sorted(set(STEP_TOPICS) - set(taken)):
        node.create_subscription(
            message_class(STACK_TOPICS[topic]), topic, lambda _m: None, LOOP_QOS
        )
