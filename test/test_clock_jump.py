"""/clock jumping backwards during a lockstep run, from another publisher.

Once by 1 s, and to 0 again and again (50 ticks a second until it goes): the jump comes
from a publisher that is not the plant, and the stack treats it as a stray, as it treats a
second plant.  While it exists the plant waits at its pending step and every loop node
reports ERROR naming its GID; once it is gone the run completes as the offline loop, bit
for bit: no jump reached the plant's timeline.
"""

from __future__ import annotations

import time
from typing import Optional

import pytest
from node_processes import output, start_loop, stop
from rosgraph_msgs.msg import Clock
from test_second_plant import DT, REPORTERS, Observer

from ac_common.interface import CLOCK_TOPIC
from ac_common.timeline import format_gid
from ac_controller.adcbc import AdcbcLaw
from ac_loop.closed_loop import Scenario, run_closed_loop
from ac_ros.qos import LOOP_QOS

pytestmark = pytest.mark.ros

DURATION = 20.0  # 7-14 s of wall time at least: the stray (found in ≤ 4 s) meets it running
TICK_PERIOD_SEC = 0.02  # the stray's /clock rate: a publisher's, not one a spin


def jump_back_once(newest_ns: int, sent: int) -> Optional[int]:
    """One tick 1 s behind the newest state, then nothing."""
    return max(0, newest_ns - 1_000_000_000) if sent == 0 else None


def jump_to_zero(newest_ns: int, sent: int) -> Optional[int]:
    """Back to t = 0, again and again."""
    return 0


@pytest.mark.slow
@pytest.mark.parametrize('jump', [jump_back_once, jump_to_zero])
def test_a_clock_jumping_back_is_a_stray_and_the_run_completes_intact(
    ros_context, executor, spin, tmp_path, jump
):
    steps = int(DURATION * 1e9) // DT
    observer = Observer(ros_context)
    executor.add_node(observer.node)
    procs = start_loop(tmp_path, f'duration:={DURATION}')
    try:
        assert spin(executor, lambda: len(observer.states) >= 200, timeout_sec=90.0), output(procs)
        stray = observer.node.create_publisher(Clock, CLOCK_TOPIC, LOOP_QOS)
        sent = [0]
        last_tick = [float('-inf')]

        def tick():
            if time.monotonic() - last_tick[0] < TICK_PERIOD_SEC:
                return
            last_tick[0] = time.monotonic()
            stamp = jump(observer.newest(), sent[0])
            if stamp is not None:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(stamp, 1_000_000_000)
                stray.publish(msg)
                sent[0] += 1

        def two_publishers():
            tick()
            return len(observer.node.get_publishers_info_by_topic(CLOCK_TOPIC)) == 2

        assert spin(executor, two_publishers, timeout_sec=30.0), output(procs)
        gids = [
            format_gid(i.endpoint_gid)
            for i in observer.node.get_publishers_info_by_topic(CLOCK_TOPIC)
        ]

        def names_the_stray(s, v):
            return (
                s.level == s.ERROR
                and 'a second plant' in s.message
                and f'2 publishers on {CLOCK_TOPIC}' in s.message
                and all(g in s.message for g in gids)
            )

        def all_report():
            tick()
            return all(observer.reported(n, names_the_stray) for n in REPORTERS)

        assert spin(executor, all_report, timeout_sec=30.0), (
            [s.message for s, _ in observer.reports[-6:]],
            output(procs),
        )
        pending = max(
            int(v['step'])
            for s, v in observer.reports
            if s.name == REPORTERS[0] and names_the_stray(s, v)
        )
        assert 0 < pending < steps, output(procs)

        def paused_reports() -> int:
            tick()
            return sum(
                1
                for s, v in observer.reports
                if s.name == REPORTERS[0] and names_the_stray(s, v) and int(v['step']) == pending
            )

        # A later report still at the pending step, naming the stray: the plant paused there.
        paused = paused_reports()
        assert spin(executor, lambda: paused_reports() >= paused + 1, timeout_sec=30.0), (
            'the plant paused',
            output(procs),
        )
        assert observer.newest() <= pending * DT
        assert sent[0] >= 1

        observer.node.destroy_publisher(stray)  # the stray goes
        assert spin(executor, lambda: procs['sim'].poll() is not None, timeout_sec=1200.0), output(
            procs
        )
        assert procs['sim'].returncode == 0, output(procs)
        assert spin(executor, lambda: len(observer.states) == steps + 1, timeout_sec=10.0)
    finally:
        codes = {name: stop(p) for name, p in procs.items()}
    assert codes['trajectory'] == 0 and codes['controller'] == 0, (codes, output(procs))

    offline = run_closed_loop(Scenario(duration=DURATION), AdcbcLaw())
    for k, stamp in enumerate(offline.stamp_ns):
        assert observer.states[int(stamp)] == {tuple(offline.position[k])}, k
