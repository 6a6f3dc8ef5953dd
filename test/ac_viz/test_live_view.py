"""The live view: a WebSocket client subscribed during a run gets what the bag holds.

The per-step topics are streamed from the loop's view stream, at the markers' stamps:
every round(1/(30·dt)) steps of simulated time and the last state.
"""

from __future__ import annotations

import json
import re
import struct
import threading
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from ac_analysis.bag_reader import BagReader
from ac_bag.msgdef import message_class
from ac_common.interface import JOINT_STATES_TOPIC, STACK_TOPICS, STEP_TOPICS
from ac_common.stamps import stamp_to_ns
from ac_experiment.graph import GraphSpec, run_graph
from ac_ros.qos import LOOP_QOS
from ac_viz.foxglove_node import parse_args
from ac_viz.topics import CRANE_MARKERS_TOPIC, VIEW_TOPICS

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
SUBPROTOCOL = 'foxglove.sdk.v1'  # what foxglove-sdk's server speaks (v1 protocol)
MESSAGE_DATA = 0x01  # binary opcode of a message (protocol v1)
WANTED = (JOINT_STATES_TOPIC, CRANE_MARKERS_TOPIC)
DURATION = 0.5  # [s] of simulated time: 501 states at dt = 1 ms
DT_NS = 1_000_000


class Client:
    """Subscribes to WANTED as they are advertised; keeps every message received."""

    def __init__(self, port: int):
        from websockets.sync.client import connect

        self.ws = connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL], open_timeout=30)
        self.channels = {}  # topic -> advertised channel
        self.by_subscription = {}
        self.received = {t: [] for t in WANTED}
        self.subscribed = threading.Event()
        self.error = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        try:
            for frame in self.ws:
                if isinstance(frame, str):
                    self._on_text(json.loads(frame))
                elif frame[0] == MESSAGE_DATA:
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self.received[self.by_subscription[sub]].append(bytes(frame[13:]))
        except Exception as exc:  # the server stopped with the run: the connection closes
            self.error = exc

    def _on_text(self, msg):
        if msg.get('op') != 'advertise':
            return
        for channel in msg['channels']:
            if channel['topic'] in WANTED and channel['topic'] not in self.channels:
                self.channels[channel['topic']] = channel
        if set(self.channels) == set(WANTED) and not self.subscribed.is_set():
            self.subscribe(WANTED)
            self.subscribed.set()

    def subscribe(self, topics):
        """Subscribe to `topics`' advertised channels, each under a subscription id of its own."""
        first = len(self.by_subscription)
        subs = [
            {'id': first + n, 'channelId': self.channels[t]['id']} for n, t in enumerate(topics)
        ]
        self.by_subscription.update({first + n: t for n, t in enumerate(topics)})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def close(self):
        self.ws.close()
        self.thread.join(timeout=10)


def wait_for(condition, timeout_sec) -> bool:
    """Poll `condition` (another process moves it) until it holds or the deadline passes."""
    deadline = time.monotonic() + timeout_sec
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.05)
    return True


def listening_port(log: Path):
    text = log.read_text() if log.exists() else ''
    match = re.search(r'ws://127\.0\.0\.1:(\d+)', text)
    return int(match.group(1)) if match else None


UNKNOWN_CHANNEL = 'attempted to subscribe to unknown channel'  # foxglove-sdk's log line


def subscribed_topics(log: Path) -> set:
    return set(re.findall(r'viewer \d+ subscribed to (\S+)', log.read_text()))


# The client's connection is closed in a `finally`, not by a with-block around the run.
@pytest.mark.filterwarnings('ignore:connect.. must be used as a context manager')
def test_a_websocket_client_gets_the_run_as_the_bag_holds_it(ros_context, tmp_path):
    # The plant holds the start for two observers on every per-step topic: the recorder and
    # this test's node, which joins once the client has subscribed.  The live view takes the
    # view stream, whose history a late subscriber gets from the start.
    spec = GraphSpec(
        params_file=REPO / 'config' / 'sec52.yaml',
        overrides={
            'ac_sim': {
                'duration': DURATION,
                'wait_for_observers': 2,
                'observer_wait_timeout': 120.0,
            }
        },
        bag_dir=tmp_path / 'bag',
        log_dir=tmp_path / 'log',
        timeout_sec=240,
        observers=('ac_markers', 'ac_foxglove'),
        observer_args={'ac_foxglove': ['--port', '0']},
    )
    result = {}
    runner = threading.Thread(target=lambda: result.update(graph=run_graph(spec)))
    runner.start()
    client = node = None
    try:
        log = tmp_path / 'log' / 'ac_foxglove.log'
        listening = wait_for(lambda: listening_port(log) is not None, 60)
        assert listening, 'the live view never said where it listens'
        client = Client(listening_port(log))
        wait_for(lambda: client.subscribed.is_set() or client.error, 60)
        assert client.subscribed.is_set(), (client.error, sorted(client.channels))
        # Messages logged before the server has taken the subscription go to no one.
        taken_or_refused = lambda: (  # noqa: E731
            subscribed_topics(log) >= set(WANTED) or UNKNOWN_CHANNEL in log.read_text()
        )
        assert wait_for(taken_or_refused, 60), log.read_text()
        if not subscribed_topics(log) >= set(WANTED):
            # foxglove-sdk can advertise a channel a moment before it takes subscriptions to
            # it, and refuses a client that subscribes at once; a client asks again.
            client.subscribe(sorted(set(WANTED) - subscribed_topics(log)))
            assert wait_for(lambda: subscribed_topics(log) >= set(WANTED), 60), log.read_text()
        node = rclpy.create_node('live_view_gate', context=ros_context)
        for topic in STEP_TOPICS:
            msg_type = message_class(STACK_TOPICS[topic])
            node.create_subscription(msg_type, topic, lambda _m: None, LOOP_QOS, raw=True)
        assert wait_for(lambda: not runner.is_alive(), 240), 'the run did not end'
    finally:
        runner.join()
        if client is not None:
            client.close()
        if node is not None:
            node.destroy_node()
    graph = result['graph']
    assert graph.ok, graph.describe_failure()
    assert client.channels[JOINT_STATES_TOPIC]['encoding'] == 'cdr'
    assert client.channels[JOINT_STATES_TOPIC]['schemaEncoding'] == 'ros2msg'
    assert client.channels[CRANE_MARKERS_TOPIC]['schemaName'] == VIEW_TOPICS[CRANE_MARKERS_TOPIC]
    bag = {}
    for m in BagReader(tmp_path / 'bag').messages([JOINT_STATES_TOPIC]):
        bag.setdefault(stamp_to_ns(m.message.header.stamp), m.message)
    live = {}
    for data in client.received[JOINT_STATES_TOPIC]:
        msg = deserialize_message(data, JointState)
        live.setdefault(stamp_to_ns(msg.header.stamp), msg)
    assert len(bag) == 501
    period = round(1 / (30 * DT_NS * 1e-9))  # 33 steps: the markers' frames
    last = round(DURATION * 1e9 / DT_NS)
    assert sorted(s // DT_NS for s in live) == sorted(set(range(0, last + 1, period)) | {last})
    for stamp, msg in live.items():
        assert list(msg.position) == list(bag[stamp].position)
        assert list(msg.name) == list(bag[stamp].name)
    assert client.received[CRANE_MARKERS_TOPIC]


@pytest.mark.parametrize(
    'argv, rate', [([], 30.0), (['--max-rate-hz', '0'], 0.0), (['--max-rate-hz', '5'], 5.0)]
)
def test_the_live_rate_is_an_option_and_0_streams_every_message(argv, rate):
    assert parse_args(argv).max_rate_hz == rate


@pytest.mark.parametrize('value', ['-1', 'nan'])
def test_a_negative_or_nan_live_rate_is_refused(value, capsys):
    with pytest.raises(SystemExit) as exc:
        parse_args(['--max-rate-hz', value])
    assert exc.value.code == 2
    assert '--max-rate-hz must be >= 0' in capsys.readouterr().err
