"""`ac_record`: record topics into a rosbag2 (MCAP) bag, like `ros2 bag record`.

    ac_record -o DIR [TOPIC ...] [--all] [--compression zstd|lz4|none] [--ros-args ...]
    ac_record --recover DIR

Default topics: every topic of the stack (`ac_common.interface.STACK_TOPICS`).

What it matches in rosbag2 Jazzy (`rosbag2_transport::Recorder`):

- A topic is subscribed once a publisher appears in the graph; its type comes from the
  graph.  The request adapts to the offers (`Rosbag2QoS::adapt_request_to_offers`):
  reliable if every publisher is, transient_local if every publisher is (so the history a
  loop publisher keeps for late joiners is recorded too), else best effort / volatile.
  The queue is deep (KEEP_LAST 20000) so nothing is dropped while matched.  The offers
  stored for a topic are those of the publishers present when it was subscribed.
  `--all` skips hidden topics (a path element starting with `_`), as rosbag2 does.
- Raw subscriptions: the stored bytes are exactly the CDR that crossed DDS.
- log time = this node's clock at receipt (sim time when `use_sim_time` is true; before
  the first /clock arrives that time is 0, and messages received then are stamped 0).
  publish time = log time, as rosbag2 Jazzy writes when it has no send timestamp.  The
  MessageInfo (source timestamp) is not used: with this rclpy build the EventsExecutor
  fails (`SystemError: null argument`) on a raw callback that takes a MessageInfo, and the
  SingleThreadedExecutor is too slow for the stack's message rate.
- SIGINT/SIGTERM finish the file and metadata.yaml and exit 0.  Chunks are closed on a wall
  timer (at most ~0.2 s old), so SIGKILL loses at most that much; `--recover` rebuilds
  such a bag.

The receive callback only appends (channel, times, bytes) to a deque; chunk building and
compression run on the writer's thread (`ac_bag.mcap_writer`).  The executor is
rclpy's EventsExecutor driven by `spin_once` (its `spin()` hangs in this build), because a
SingleThreadedExecutor pass costs ~150 us, too slow for ~15000 messages/s.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from typing import Dict, List, Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from ac_common.interface import STACK_TOPICS

from .bagmeta import OfferedQos
from .mcap_writer import COMPRESSIONS, BagWriter
from .msgdef import DefinitionNotFound, message_class, message_definition, type_hash
from .recover import RecoverError, main_recover

RECORD_DEPTH = 20000
GRAPH_POLL_PERIOD = 0.1   # s of wall time between graph polls


def offered_qos(profile) -> OfferedQos:
    """rclpy QoSProfile of a discovered publisher -> the policies rosbag2 stores."""
    def duration(d):
        ns = d.nanoseconds
        return (ns // 1_000_000_000, ns % 1_000_000_000)
    return OfferedQos(
        history=profile.history.name.lower(), depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def request_qos(offers: Sequence[OfferedQos]) -> QoSProfile:
    """rosbag2's adapt_request_to_offers, with a deep queue."""
    reliable = all(o.reliability == 'reliable' for o in offers)
    transient = all(o.durability == 'transient_local' for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def _hidden(topic: str) -> bool:
    return any(part.startswith('_') for part in topic.split('/'))


class Recorder(Node):
    """Subscribes to the wanted topics as their publishers appear and feeds a BagWriter."""

    def __init__(self, writer: BagWriter, topics: Optional[Sequence[str]],
                 node_name: str = 'ac_record', **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self.writer = writer
        self.wanted = None if topics is None else set(topics)   # None: every topic
        self._recording: Dict[str, object] = {}
        self.received: Dict[str, int] = {}   # topic -> messages handed to the writer
        self._skipped: set = set()
        self._clock = self.get_clock()
        self._next_poll = 0.0

    def poll_graph(self) -> None:
        """Subscribe to each wanted topic that has gained a publisher (call periodically)."""
        now = time.monotonic()
        if now < self._next_poll:
            return
        self._next_poll = now + GRAPH_POLL_PERIOD
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recording or topic in self._skipped:
                continue
            if self.wanted is None and _hidden(topic):
                continue   # like `ros2 bag record -a` without --include-hidden-topics
            if self.wanted is not None and topic not in self.wanted:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            self._subscribe(topic, types[0], [offered_qos(i.qos_profile) for i in infos])

    def _subscribe(self, topic: str, type_name: str, offers: List[OfferedQos]) -> None:
        try:
            msg_type = message_class(type_name)
            definition = message_definition(type_name)
            digest = type_hash(type_name)
        except (ImportError, DefinitionNotFound) as exc:
            self.get_logger().warning(f'not recording {topic}: {exc}')
            self._skipped.add(topic)
            return
        channel = self.writer.add_topic(topic, type_name, definition, digest, offers)
        write, clock, received = self.writer.write, self._clock, self.received
        received[topic] = 0

        def on_message(data: bytes) -> None:
            log_time = clock.now().nanoseconds
            write(channel, log_time, log_time, data)
            received[topic] += 1

        self._recording[topic] = self.create_subscription(
            msg_type, topic, on_message, request_qos(offers), raw=True)
        self.get_logger().info(f'recording {topic} [{type_name}]')

    @property
    def recorded_topics(self) -> List[str]:
        return list(self._recording)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='ac_record', description=__doc__.split('\n\n')[0])
    parser.add_argument('topics', nargs='*', help='topics to record (default: the stack topics)')
    parser.add_argument('-o', '--output', help='bag directory to create')
    parser.add_argument('-a', '--all', action='store_true', help='record every topic discovered')
    parser.add_argument('--compression', choices=COMPRESSIONS, default='zstd',
                        help='chunk compression (default zstd)')
    parser.add_argument('--recover', metavar='DIR',
                        help='rebuild the bag in DIR from a truncated file and exit')
    args = parser.parse_args(list(argv))
    if args.recover is None and args.output is None:
        parser.error('-o/--output is required (or --recover DIR)')
    if args.all and args.topics:
        parser.error('--all and a topic list exclude each other')
    return args


def main(args=None) -> int:
    argv = sys.argv if args is None else list(args)
    opts = parse_args(remove_ros_args(argv)[1:])
    if opts.recover is not None:
        try:
            print(main_recover(opts.recover))
        except (RecoverError, OSError) as exc:
            print(f'ac_record: cannot recover {opts.recover}: {exc}', file=sys.stderr)
            return 1
        return 0
    topics = None if opts.all else (opts.topics or list(STACK_TOPICS))
    try:
        writer = BagWriter(opts.output, compression=opts.compression)
    except (FileExistsError, OSError, ValueError) as exc:
        print(f'ac_record: {exc}', file=sys.stderr)
        return 2
    writer.start()
    rclpy.init(args=argv)
    node = None
    try:
        node = Recorder(writer, topics)
        executor = EventsExecutor()
        executor.add_node(node)
        while rclpy.ok():
            node.poll_graph()
            executor.spin_once(timeout_sec=GRAPH_POLL_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        # A second Ctrl-C, or launch escalating to SIGTERM, must not cut the bag's summary.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        writer.close()
        if node is not None:
            node.get_logger().info(f'received {sum(node.received.values())}, wrote '
                                   f'{writer.message_count} messages to {writer.path}')
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
