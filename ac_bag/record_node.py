"""`ac_record`: record topics into a rosbag2 (MCAP) bag, like `ros2 bag record`.

    ac_record [-o DIR] [--overwrite] [TOPIC ...] [--all] [--compression zstd|lz4|none]
              [--ros-args ...]
    ac_record --recover DIR

Default topics: every topic of the stack; default DIR: rosbag2_YYYY_MM_DD-HH_MM_SS.  An
existing bag is refused unless --overwrite.  How it matches rosbag2 (QoS adaptation, raw
bytes, log time, re-sent copies, signals, a full disk) is in docs/design.md.
"""

from __future__ import annotations

if __name__ == '__main__':  # `python -m`: a signal while the imports load only sets the flag
    from ac_common.stop_flag import STOP as _EARLY_STOP

    _EARLY_STOP.install()

import argparse
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from ac_common.interface import DIAGNOSTICS_TOPIC, STACK_TOPICS
from ac_common.params_file import command_line_problem, rcl_message
from ac_common.stop_flag import STOP, exit_now
from ac_ros.diagnostics import diagnostic_array
from ac_ros.qos import DIAGNOSTICS_QOS

from .arguments import build_record_parser
from .bag_dir import BagDirError, default_bag_name, prepare_bag_dir
from .bagmeta import OfferedQos
from .mcap_writer import BagWriter
from .msgdef import DefinitionNotFound, message_class, message_definition, type_hash
from .recover import RecoverError, main_recover
from .resend_filter import ResendFilter, dropped_by_topic, has_leading_stamp

RECORD_DEPTH = 20000
GRAPH_POLL_PERIOD = 0.1  # s of wall time between graph polls
DIAGNOSTICS_STATUS = 'ac_record: bag'
REPORT_PERIOD = 1.0  # s of wall time between ERROR reports while recording is stopped
DRAIN_SEC = 1.0  # after a signal: at most this long taking what DDS delivered
DRAIN_IDLE_SEC = 0.1  # ... and no longer than this without a new message


def offered_qos(profile) -> OfferedQos:
    """`rclpy` QoSProfile of a discovered publisher -> the policies rosbag2 stores."""

    def duration(d):
        ns = d.nanoseconds
        return (ns // 1_000_000_000, ns % 1_000_000_000)

    return OfferedQos(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def request_qos(offers: Sequence[OfferedQos]) -> QoSProfile:
    """rosbag2's adapt_request_to_offers, with a deep queue."""
    reliable = all(o.reliability == 'reliable' for o in offers)
    transient = all(o.durability == 'transient_local' for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def _hidden(topic: str) -> bool:
    return any(part.startswith('_') for part in topic.split('/'))


class Recorder(Node):
    """Subscribes to the wanted topics as their publishers appear and feeds a BagWriter."""

    def __init__(
        self,
        writer: BagWriter,
        topics: Optional[Sequence[str]],
        node_name: str = 'ac_record',
        **node_kwargs,
    ) -> None:
        super().__init__(node_name, **node_kwargs)
        self.writer = writer
        self.wanted = None if topics is None else set(topics)  # None: every topic
        self._recording: Dict[str, object] = {}
        self.received: Dict[str, int] = {}  # topic -> messages handed to the writer
        self.filters: Dict[str, Optional[ResendFilter]] = {}  # None: the type has no stamp
        self._skipped: set = set()
        self._clock = self.get_clock()
        self._next_poll = 0.0
        self.stopped: Optional[str] = None  # why recording stopped (the writer's error)
        self._diag_pub = None
        self._next_report = 0.0

    @property
    def duplicates(self) -> Dict[str, int]:
        """{topic: re-sent copies dropped}."""
        return dropped_by_topic(self.filters)

    @property
    def handled(self) -> int:
        """Messages taken from DDS so far, written or dropped as copies."""
        return sum(self.received.values()) + sum(self.duplicates.values())

    def poll_graph(self) -> None:
        """Subscribe to each wanted topic that has gained a publisher (call periodically)."""
        now = time.monotonic()
        if now < self._next_poll:
            return
        self._next_poll = now + GRAPH_POLL_PERIOD
        if self.stopped is not None:
            return
        for topic, _types in self.get_topic_names_and_types():
            if topic in self._recording or topic in self._skipped:
                continue
            if self.wanted is None and _hidden(topic):
                continue  # like `ros2 bag record -a` without --include-hidden-topics
            if self.wanted is not None and topic not in self.wanted:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            # The publishers' type: a subscriber of another type (an out-of-date viewer)
            # also lists its type for the topic, and would be recorded instead.
            type_name = infos[0].topic_type
            offers = [offered_qos(i.qos_profile) for i in infos if i.topic_type == type_name]
            self._subscribe(topic, type_name, offers)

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
        resend = ResendFilter() if has_leading_stamp(msg_type) else None
        self.filters[topic] = resend
        admit = resend.admit if resend is not None else None

        def on_message(data: bytes) -> None:
            if admit is not None and not admit(data):
                return
            log_time = clock.now().nanoseconds
            write(channel, log_time, log_time, data)
            received[topic] += 1

        self._recording[topic] = self.create_subscription(
            msg_type, topic, on_message, request_qos(offers), raw=True
        )
        self.get_logger().info(f'recording {topic} [{type_name}]')

    @property
    def recorded_topics(self) -> List[str]:
        return list(self._recording)

    # -- a failed write ---------------------------------------------------------------------

    def check_writer(self) -> None:
        """Call periodically: once the writer has failed, stop and report (ERROR, 1 Hz)."""
        error = self.writer.error
        if error is None:
            return
        if self.stopped is None:
            self.stopped = error
            self.get_logger().error(
                f'{error}; nothing more is recorded, and the bag keeps what '
                f'was written (finished at exit)'
            )
            for subscription in self._recording.values():
                self.destroy_subscription(subscription)
            self._diag_pub = self.create_publisher(
                DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS
            )
        now = time.monotonic()
        if now >= self._next_report:
            self._next_report = now + REPORT_PERIOD
            self._publish_error()

    def _publish_error(self) -> None:
        values = {
            'path': str(self.writer.path),
            'messages_written': str(self.writer.message_count),
            'messages_dropped': str(self.writer.dropped),
            'copies_dropped': str(sum(self.duplicates.values())),
        }
        level = DiagnosticStatus.ERROR[0]
        self._diag_pub.publish(
            diagnostic_array(
                self._clock.now().nanoseconds, level, DIAGNOSTICS_STATUS, self.stopped,
                values.items(), hardware_id=self.get_name(),
            )
        )  # fmt: skip

    def summary(self) -> str:
        """The closing log line: what was received, dropped and written, and where."""
        copies = self.duplicates
        dropped = (
            f'dropped {sum(copies.values())} re-sent copies '
            f'({", ".join(f"{t} {n}" for t, n in copies.items())}), '
            if copies
            else ''
        )
        line = (
            f'received {sum(self.received.values())}, {dropped}wrote {self.writer.message_count} '
            f'messages to {self.writer.path}'
        )
        if self.writer.dropped:
            line += (
                f'; {self.writer.dropped} messages were not written '
                f'({self.stopped or self.writer.error})'
            )
        return line


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = build_record_parser()
    args = parser.parse_args(list(argv))
    if args.recover is None and args.output is None:
        args.output = default_bag_name()  # as `ros2 bag record` names a bag
    if args.all and args.topics:
        parser.error('--all and a topic list exclude each other')
    return args


def _spin(node: Recorder, executor) -> None:
    """Record until a signal (checked between spin_once calls, never inside a callback)."""
    while not STOP.requested and rclpy.ok():
        node.poll_graph()
        node.check_writer()
        executor.spin_once(timeout_sec=GRAPH_POLL_PERIOD)


def _drain(node: Recorder, executor) -> None:
    """After the signal: take what DDS has delivered already, until idle or DRAIN_SEC."""
    deadline = time.monotonic() + DRAIN_SEC
    last, idle_since = node.handled, time.monotonic()
    while (
        rclpy.ok()
        and time.monotonic() < deadline
        and time.monotonic() - idle_since < DRAIN_IDLE_SEC
    ):
        executor.spin_once(timeout_sec=DRAIN_IDLE_SEC / 4)
        if node.handled != last:
            last, idle_since = node.handled, time.monotonic()


def _close(node: Optional[Recorder], writer: BagWriter) -> None:
    """Finish the bag, then log (while the context is valid, so it reaches /rosout)."""
    writer.close()
    logger = node.get_logger() if node is not None else rclpy.logging.get_logger('ac_record')
    if node is not None:
        logger.info(node.summary())
    if not writer.complete:
        logger.error(
            f'the bag in {writer.bag_dir} is not finished ({writer.error}); the file keeps '
            f'every whole chunk written before; rebuild it with: ac_record --recover '
            f'{writer.bag_dir}'
        )
    elif writer.error is not None:
        logger.error(f'the bag in {writer.bag_dir} is complete but ends early: {writer.error}')


def open_writer(opts) -> Tuple[Optional[BagWriter], Optional[str]]:
    """(the bag's writer, None), or (None, the one line that says why there is none)."""
    try:
        prepare_bag_dir(Path(opts.output), opts.overwrite)
        return BagWriter(opts.output, compression=opts.compression), None
    except OSError as exc:
        if exc.filename is None or isinstance(exc, FileExistsError):
            return None, str(exc)
        # A folder it cannot write (read-only, no room): nothing has been recorded.
        return None, (
            f'ERROR: cannot write {exc.filename}: {exc.strerror}; nothing was recorded '
            f'(choose another output folder)'
        )
    except (BagDirError, ValueError) as exc:
        return None, str(exc)


def record(argv: List[str], writer: BagWriter, topics: Optional[List[str]]) -> int:
    """Record into `writer` until a stop signal; the bag is finished whatever happens."""
    writer.start()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rcl's RCLError lives in a private module; any failure is fatal here
        writer.close()
        print(f'ac_record: {rcl_message(str(exc))}', file=sys.stderr)
        return 2
    node = None
    try:
        node = Recorder(writer, topics)
        executor = EventsExecutor()
        executor.add_node(node)
        _spin(node, executor)
        if STOP.requested:
            node.get_logger().info(f'{STOP.describe()} received: closing the bag')
            _drain(node, executor)
        executor.remove_node(node)
        executor.shutdown()
    except ExternalShutdownException:
        pass
    finally:
        _close(node, writer)
        if node is not None:
            node.destroy_node()
        STOP.ignore()  # the bag is finished: a late signal must not kill the exit
        rclpy.try_shutdown()
    return 0 if writer.complete else 1  # 1: the folder took no summary (read-only, full)


def main(args=None) -> int:
    argv = sys.argv if args is None else list(args)
    STOP.install()  # from here on a signal only sets the flag: the bag is always finished
    problem = command_line_problem(argv)
    if problem is None:
        try:
            own_args = remove_ros_args(argv)[1:]
        except Exception as exc:  # rcl's RCLInvalidROSArgsError lives in a private module
            problem = rcl_message(str(exc))
    if problem is not None:
        print(f'ac_record: {problem}', file=sys.stderr)
        return 2
    opts = parse_args(own_args)
    if opts.recover is not None:
        try:
            print(main_recover(opts.recover))
        except (RecoverError, OSError) as exc:
            print(f'ac_record: cannot recover {opts.recover}: {exc}', file=sys.stderr)
            return 1
        return 0
    writer, why_not = open_writer(opts)
    if writer is None:
        print(f'ac_record: {why_not}', file=sys.stderr)
        return 2
    return record(argv, writer, None if opts.all else (opts.topics or list(STACK_TOPICS)))


if __name__ == '__main__':
    exit_now(main())
