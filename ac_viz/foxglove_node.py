"""`ac_foxglove`: the stack's topics, live, to the Foxglove app over its WebSocket protocol.

    ac_foxglove [--host 127.0.0.1] [--port 8765] [TOPIC ...] [--ros-args ...]

A Foxglove WebSocket server (the `foxglove-sdk` package) advertises one channel per topic
as its publishers appear, with the ros2msg schema and CDR bytes a bag holds
(`ac_bag.msgdef`), so the layout `config/foxglove/ac_adcbc.json` works live and on a bag.
The bytes are taken raw from DDS and handed on undecoded.  It listens on 127.0.0.1 unless
`--host` says otherwise; default topics: the stack's and /ac/crane_markers.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Dict, List, Optional, Sequence

import foxglove
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from ac_bag.msgdef import DefinitionNotFound, message_class, message_definition
from ac_common.ros import StartupError, run_node
from ac_viz.topics import VIEW_TOPICS

NODE_NAME = 'ac_foxglove'
DEFAULT_HOST = '127.0.0.1'
DEFAULT_PORT = 8765
GRAPH_POLL_SEC = 0.25
LIVE_DEPTH = 10000  # a viewer that subscribes late still gets the run from its start


def live_qos(offers) -> QoSProfile:
    """Reliable and transient local when every publisher offers it, as the recorder asks."""
    reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    transient = all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=LIVE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


class FoxgloveBridge(Node):
    """DDS topics in (raw), Foxglove channels out (ros2msg schema, CDR)."""

    def __init__(self, host: str, port: int, topics: Sequence[str], **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.wanted = list(topics)
        self.channels: Dict[str, foxglove.Channel] = {}
        self.forwarded: Dict[str, int] = {}
        self._subs: List[object] = []
        try:
            self.server = foxglove.start_server(name='ac_adcbc', host=host, port=port)
        except Exception as exc:  # the SDK raises its own error types for a refused bind
            raise StartupError(f'cannot listen on {host}:{port}: {exc}') from None
        self.get_logger().info(
            f'Foxglove WebSocket server on ws://{host}:{self.server.port}; open it in the '
            f'Foxglove app (Open connection → Foxglove WebSocket)'
        )
        self._poll_graph()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # sim time stands still before a run
        self.create_timer(GRAPH_POLL_SEC, self._poll_graph, clock=steady)

    def _poll_graph(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or topic not in self.wanted:
                continue
            offers = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            if offers:
                self._bridge(topic, types[0], offers)

    def _bridge(self, topic: str, type_name: str, offers) -> None:
        try:
            msg_type = message_class(type_name)
            definition = message_definition(type_name)
        except (ImportError, DefinitionNotFound) as exc:
            self.get_logger().warning(f'not streaming {topic}: {exc}')
            self.wanted.remove(topic)
            return
        schema = foxglove.Schema(name=type_name, encoding='ros2msg', data=definition.encode())
        channel = foxglove.Channel(topic, schema=schema, message_encoding='cdr')
        self.channels[topic] = channel
        self.forwarded[topic] = 0
        log, forwarded = channel.log, self.forwarded

        def on_message(data: bytes) -> None:
            log(data, log_time=time.time_ns())
            forwarded[topic] += 1

        self._subs.append(
            self.create_subscription(msg_type, topic, on_message, live_qos(offers), raw=True)
        )
        self.get_logger().info(f'streaming {topic} [{type_name}]')

    def finish(self, timeout_sec: float = 0.0) -> None:
        self.server.stop()


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='ac_foxglove', description=__doc__.split('\n\n')[0])
    parser.add_argument('topics', nargs='*', help='topics to stream (default: the stack\'s)')
    parser.add_argument(
        '--host',
        default=DEFAULT_HOST,
        help='address to listen on (default 127.0.0.1: this machine only; 0.0.0.0 opens it)',
    )
    parser.add_argument(
        '--port', type=int, default=DEFAULT_PORT, help='TCP port (default 8765; 0: any free)'
    )
    return parser.parse_args(list(argv))


def main(args: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv if args is None else args)
    try:
        own = remove_ros_args(argv)[1:]
    except Exception as exc:  # rcl's RCLInvalidROSArgsError lives in a private module
        print(f'ac_foxglove: {exc}', file=sys.stderr)
        return 2
    opts = parse_args(own)
    topics = opts.topics or list(VIEW_TOPICS)
    return run_node(lambda: FoxgloveBridge(opts.host, opts.port, topics), argv)


if __name__ == '__main__':
    raise SystemExit(main())
