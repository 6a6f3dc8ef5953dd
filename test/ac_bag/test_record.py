"""The recorder on real DDS: every message published while matched is in the bag, intact."""

import io
import signal
import struct
import subprocess
import sys
import time

import pytest
import yaml
from bag_helpers import REPO, stack_messages, subprocess_env
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rclpy.experimental import EventsExecutor
from rclpy.serialization import deserialize_message

from ac_bag.mcap_writer import BagWriter
from ac_bag.msgdef import message_class
from ac_bag.record_node import Recorder
from ac_common.interface import DIAGNOSTICS_TOPIC, JOINT_STATES_TOPIC, STACK_TOPICS
from ac_ros.qos import DIAGNOSTICS_QOS, LOOP_QOS

pytestmark = pytest.mark.ros

N = 200
DISCOVERY_TIMEOUT = 10.0


def read_bag(bag_dir, log_time_order=True):
    """Topic -> list of deserialized messages, in log-time (or file) order, plus the metadata."""
    out = {}
    with open(next(bag_dir.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=log_time_order):
            out.setdefault(channel.topic, []).append(
                deserialize_message(message.data, message_class(schema.name))
            )
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return out, info


def in_process_recorder(context, writer, topics, **node_kwargs):
    from rclpy.node import Node

    recorder = Recorder(writer, topics, context=context, **node_kwargs)
    source = Node('ac_bag_test_source', context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(source)

    def spin():
        recorder.poll_graph()
        executor.spin_once(timeout_sec=0.02)

    def close():
        writer.close()
        executor.shutdown()
        recorder.destroy_node()
        source.destroy_node()

    return recorder, source, spin, close


def test_records_every_stack_message(ros_context, tmp_path, spin):
    writer = BagWriter(tmp_path / 'bag')
    writer.start()
    recorder, source, step, close = in_process_recorder(ros_context, writer, list(STACK_TOPICS))
    try:
        publishers = {
            topic: source.create_publisher(
                message_class(t),
                topic,
                DIAGNOSTICS_QOS if topic == DIAGNOSTICS_TOPIC else LOOP_QOS,
            )
            for topic, t in STACK_TOPICS.items()
        }
        assert spin(
            step,
            lambda: all(p.get_subscription_count() > 0 for p in publishers.values()),
            DISCOVERY_TIMEOUT,
        ), 'recorder did not subscribe to every topic'
        messages = stack_messages(N)
        for i in range(N):
            for topic, publisher in publishers.items():
                publisher.publish(messages[topic][i])
        expected = N * len(STACK_TOPICS)
        assert spin(step, lambda: sum(recorder.received.values()) >= expected, 20.0), (
            recorder.received
        )
    finally:
        close()
    recorded, info = read_bag(tmp_path / 'bag')
    assert info['message_count'] == expected
    for topic, msgs in messages.items():
        assert len(recorded[topic]) == N, topic
        assert all(a == b for a, b in zip(recorded[topic], msgs)), topic
    offered = {
        e['topic_metadata']['name']: e['topic_metadata']['offered_qos_profiles'][0]
        for e in info['topics_with_message_count']
    }
    assert offered[JOINT_STATES_TOPIC]['durability'] == 'transient_local'
    assert offered[DIAGNOSTICS_TOPIC]['durability'] == 'volatile'
    assert all(q['reliability'] == 'reliable' for q in offered.values())


def test_all_topics_and_sim_time(ros_context, tmp_path, spin):
    """--all finds a topic nobody named; under use_sim_time log time is the /clock time."""
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    writer = BagWriter(tmp_path / 'bag')
    recorder, source, step, close = in_process_recorder(
        ros_context, writer, None, parameter_overrides=[Parameter('use_sim_time', value=True)]
    )
    sim_ns = 42_000_000_123
    try:
        clock = source.create_publisher(Clock, '/clock', 10)
        clock_msg = Clock()
        clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(sim_ns, 10**9)

        def clock_arrived():
            clock.publish(clock_msg)
            return recorder.get_clock().now().nanoseconds == sim_ns

        assert spin(step, clock_arrived, DISCOVERY_TIMEOUT), 'recorder never got /clock'
        chatter = source.create_publisher(String, '/ac_bag_unlisted', LOOP_QOS)
        assert spin(step, lambda: chatter.get_subscription_count() > 0, DISCOVERY_TIMEOUT)
        for i in range(10):
            chatter.publish(String(data=f'm{i}'))
        assert spin(step, lambda: recorder.received.get('/ac_bag_unlisted', 0) >= 10, 10.0)
        assert '/clock' in recorder.recorded_topics
    finally:
        close()
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        got = [
            (c.topic, m.log_time)
            for _, c, m in make_reader(f).iter_messages(topics=['/ac_bag_unlisted'])
        ]
    assert got == [('/ac_bag_unlisted', sim_ns)] * 10


def start_recorder(bag_dir, *topics):
    log = open(bag_dir.parent / f'{bag_dir.name}.log', 'wb')
    proc = subprocess.Popen(
        [sys.executable, '-m', 'ac_bag.record_node', '-o', str(bag_dir), *topics],
        cwd=str(REPO),
        env=subprocess_env(),
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    return proc, log


@pytest.fixture
def source_node(ros_context):
    from rclpy.node import Node

    node = Node('ac_bag_signal_source', context=ros_context)
    try:
        yield node
    finally:
        node.destroy_node()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_finishes_bag(tmp_path, source_node, sig, spin):
    from sensor_msgs.msg import JointState

    bag = tmp_path / 'bag'
    proc, log = start_recorder(bag, JOINT_STATES_TOPIC)
    try:
        publisher = source_node.create_publisher(JointState, JOINT_STATES_TOPIC, LOOP_QOS)
        assert spin(None, lambda: publisher.get_subscription_count() > 0, DISCOVERY_TIMEOUT)
        messages = stack_messages(N)[JOINT_STATES_TOPIC]
        for msg in messages:
            publisher.publish(msg)
        from rclpy.duration import Duration

        assert publisher.wait_for_all_acked(Duration(seconds=5))
        proc.send_signal(sig)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    recorded, info = read_bag(bag)
    assert info['message_count'] == N
    assert all(a == b for a, b in zip(recorded[JOINT_STATES_TOPIC], messages))
    with open(bag / 'bag_0.mcap', 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == N


def flushed_indices(mcap_path):
    """position[0] of every message in the complete chunks on disk now (a live, unfinished file).

    Read with the mcap library front to back; the record being written (a chunk cut short)
    ends the reading, so only what the chunk timer has closed and written counts.
    """
    from sensor_msgs.msg import JointState

    got = []
    try:
        for record in StreamReader(io.BytesIO(mcap_path.read_bytes())).records:
            if isinstance(record, Message):
                got.append(int(deserialize_message(record.data, JointState).position[0]))
    except (McapError, struct.error):  # the record cut short at the end of the file
        pass
    return got


def publish_indices(publisher, indices):
    from sensor_msgs.msg import JointState

    msg = JointState(name=['a', 'b'], position=[0.0, 0.0])
    for i in indices:
        msg.position = [float(i), 0.0]
        publisher.publish(msg)


def test_sigkill_then_recover_keeps_every_flushed_chunk(tmp_path, source_node, spin):
    """What the chunk timer had written before a SIGKILL is intact after --recover, in order."""
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    bag = tmp_path / 'bag'
    path = bag / 'bag_0.mcap'
    proc, log = start_recorder(bag, JOINT_STATES_TOPIC)
    first, burst = 500, 100
    sent = [first]  # messages 0 .. sent[0] - 1 are published
    try:
        publisher = source_node.create_publisher(JointState, JOINT_STATES_TOPIC, LOOP_QOS)
        assert spin(None, lambda: publisher.get_subscription_count() > 0, DISCOVERY_TIMEOUT)
        publish_indices(publisher, range(first))
        assert publisher.wait_for_all_acked(Duration(seconds=10))
        # The recorder holds them; its chunk timer writes them out without any signal.
        assert spin(None, lambda: len(flushed_indices(path)) >= first, 10.0), (
            'no chunk was written while the recorder ran'
        )

        def streamed_past_a_chunk():
            publish_indices(publisher, range(sent[0], sent[0] + burst))
            sent[0] += burst
            return len(flushed_indices(path)) > first

        # Keep streaming until a later chunk is on disk too, then die with more in flight.
        assert spin(None, streamed_past_a_chunk, 10.0)
        publish_indices(publisher, range(sent[0], sent[0] + 10 * burst))
        on_disk = flushed_indices(path)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    assert on_disk[:first] == list(range(first))
    done = subprocess.run(
        [sys.executable, '-m', 'ac_bag.record_node', '--recover', str(bag)],
        cwd=str(REPO),
        env=subprocess_env(),
        capture_output=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    recorded, info = read_bag(bag)
    got = [int(m.position[0]) for m in recorded.get(JOINT_STATES_TOPIC, [])]
    assert got[: len(on_disk)] == on_disk  # every flushed chunk survives, unchanged
    assert got == list(range(len(got)))  # nothing lost, doubled or reordered before the cut
    assert info['message_count'] == len(got)


def test_nothing_lost_at_the_lockstep_rate(tmp_path, source_node, spin):
    """Published at up to 3000 steps/s x 5 stack messages = 15000 messages/s: none lost.

    Each topic in publish order.  The rate a busy loop reaches here depends on the machine's load,
    so it is a figure of benchmarks/benchmark.py, not an assertion.
    """
    from sensor_msgs.msg import JointState

    topics = [f'/ac_bag_rate_{k}' for k in range(5)]
    bag = tmp_path / 'bag'
    proc, log = start_recorder(bag, *topics)
    rate, seconds = 15000.0, 2.0
    try:
        publishers = [source_node.create_publisher(JointState, t, LOOP_QOS) for t in topics]
        assert spin(
            None,
            lambda: all(p.get_subscription_count() > 0 for p in publishers),
            DISCOVERY_TIMEOUT,
        )
        msg = JointState(
            name=['main_boom_joint', 'aux_boom_joint'],
            position=[1.0, 2.0],
            velocity=[0.1, 0.2],
            effort=[3.0, 4.0],
        )
        total = int(rate * seconds)
        start = time.monotonic()
        for i in range(total):
            while time.monotonic() < start + i / rate:
                pass  # pacing the publisher itself, not waiting for the code under test
            msg.header.stamp.sec = i
            publishers[i % 5].publish(msg)
        from rclpy.duration import Duration

        assert all(p.wait_for_all_acked(Duration(seconds=10)) for p in publishers)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    recorded, info = read_bag(bag, log_time_order=False)
    assert info['message_count'] == total
    stamps = sorted(m.header.stamp.sec for msgs in recorded.values() for m in msgs)
    assert stamps == list(range(total))
    for k, topic in enumerate(topics):  # in the file, each topic in the order it was published
        assert [m.header.stamp.sec for m in recorded[topic]] == list(range(k, total, 5)), topic
