"""The recorder when things go wrong: a full disk, and the plant's re-sent copies.

- A write that fails (ENOSPC) stops the recording cleanly: the file ends on a whole
  record, `error` names the path and the cause, and close() still finishes the bag when
  there is room for the summary, else leaves a file `--recover` rebuilds.
- On a real 2 MB filesystem the `ac_record` process reports ERROR on /diagnostics and in
  its log, keeps running, exits 0 on SIGINT, and leaves a complete, readable bag.
- One copy of each step: a byte-identical copy with the same stamp is not recorded; a
  different message with the same stamp is; a lockstep run's bag holds duration/dt + 1
  states, each once.
"""

import errno
import os
import subprocess
import sys

import pytest
import yaml
from bag_helpers import REPO, cdr, reporting_source, stop_and_check_log, subprocess_env
from mcap.reader import make_reader

from ac_bag.bagmeta import OfferedQos
from ac_bag.mcap_writer import BagWriter
from ac_bag.msgdef import message_class, message_definition, type_hash
from ac_bag.recover import recover
from ac_bag.resend_filter import ResendFilter, has_leading_stamp
from ac_common.interface import JOINT_NAMES, JOINT_STATES_TOPIC

JOINT_STATE = 'sensor_msgs/msg/JointState'
LOOP_OFFER = OfferedQos(reliability='reliable', durability='transient_local')


def joint_state(i: int, values: int = 4):
    from sensor_msgs.msg import JointState

    msg = JointState(
        name=['a', 'b'], position=[float(i)] + [float(i * 7 + k) for k in range(values - 1)]
    )
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1_000_000, 10**9)
    return msg


def read_positions(bag_dir):
    """position[0] of each message of the bag's file, in file order, and metadata.yaml."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    with open(next(bag_dir.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        assert reader.get_summary() is not None
        got = [
            int(deserialize_message(m.data, JointState).position[0])
            for _, _, m in reader.iter_messages(log_time_order=False)
        ]
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return got, info


class FullDisk:
    """A file whose device has `room` bytes left: a write takes what fits, then ENOSPC."""

    def __init__(self, real, room: int):
        self.real, self.room = real, room

    def write(self, data) -> int:
        if self.room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = self.real.write(bytes(data[: self.room]))
        self.room -= n
        return n

    def __getattr__(self, name):
        return getattr(self.real, name)


def crane_state(i: int):
    """A /joint_states message of the stack (the analysis reads it)."""
    from sensor_msgs.msg import JointState

    msg = JointState(
        name=list(JOINT_NAMES), position=[float(i), 0.5], velocity=[0.0, 0.0], effort=[0.0, 0.0]
    )
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i * 1_000_000, 10**9)
    return msg


def bag_with_a_full_disk(
    bag_dir, room_after_start: int, n: int = 400, make=lambda i: joint_state(i, values=50)
):
    """A writer whose disk fills `room_after_start` bytes after its first chunk."""
    writer = BagWriter(bag_dir, compression='none', chunk_size=4096)
    channel = writer.add_topic(
        JOINT_STATES_TOPIC,
        JOINT_STATE,
        message_definition(JOINT_STATE),
        type_hash(JOINT_STATE),
        [LOOP_OFFER],
    )
    payloads = [cdr(make(i)) for i in range(n)]
    for i in range(20):
        writer.write(channel, i, i, payloads[i])
    writer.drain(force=True)
    written = writer.message_count
    writer._file = FullDisk(writer._file, room_after_start)  # the device fills up from here
    for i in range(20, n):
        writer.write(channel, i, i, payloads[i])
        if i % 10 == 0:
            writer.drain()
    return writer, written


@pytest.mark.ros
def test_a_full_disk_stops_recording_and_the_bag_is_finished(tmp_path):
    bag = tmp_path / 'bag'
    writer, written = bag_with_a_full_disk(bag, room_after_start=10_000)
    assert writer.error is not None
    assert str(writer.path) in writer.error and 'No space left on device' in writer.error, (
        writer.error
    )
    assert writer.message_count > written  # the chunks that fitted are kept
    kept = writer.message_count
    writer._file = writer._file.real  # the summary goes where the reserve was freed
    writer.close()
    assert writer.complete
    got, info = read_positions(bag)
    assert got == list(range(kept))  # whole chunks only, in order, nothing after the failure
    assert info['message_count'] == kept
    assert writer.dropped == 400 - kept
    assert not list(bag.glob('.*reserve'))


@pytest.mark.ros
def test_no_room_even_for_the_summary_leaves_a_recoverable_file(tmp_path):
    bag = tmp_path / 'bag'
    writer, _ = bag_with_a_full_disk(bag, room_after_start=10_000)
    kept = writer.message_count
    writer.close()  # still no room: never raises
    assert not writer.complete
    assert 'No space left on device' in writer.error
    data = recover(bag)
    assert data.stop_reason == 'end of file'  # the file was cut back to a whole record
    got, info = read_positions(bag)
    assert got == list(range(kept)) and info['message_count'] == kept


@pytest.mark.ros
def test_ac_analyze_names_the_cut_short_file(tmp_path, capsys):
    from ac_analysis.analyze import main

    bag = tmp_path / 'bag'
    writer, _ = bag_with_a_full_disk(bag, room_after_start=0, make=crane_state)
    writer.close()
    assert main([str(bag)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(writer.path) in err and 'cut short' in err and 'ac_record --recover' in err, err


@pytest.mark.ros
def test_a_byte_identical_copy_with_the_same_stamp_is_dropped():
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    assert has_leading_stamp(JointState) and has_leading_stamp(Clock)
    assert not has_leading_stamp(message_class('std_msgs/msg/String'))
    keep = ResendFilter(recent=4)
    first, other = serialize_message(joint_state(5)), serialize_message(joint_state(6))
    second_plant = joint_state(5)
    second_plant.position = [9.0, 9.0, 9.0, 9.0]  # same stamp, other content
    assert keep.admit(first) and keep.admit(other)
    assert not keep.admit(first)  # the re-sent copy
    assert keep.admit(serialize_message(second_plant))
    assert not keep.admit(serialize_message(second_plant))
    assert keep.dropped == 2
    for i in range(10, 20):  # the stamp of `first` leaves the window of recent ones
        keep.admit(serialize_message(joint_state(i)))
    assert keep.admit(first)


def small_filesystem(path, size='2m'):
    path.mkdir()
    done = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f'cannot mount a {size} tmpfs for the full-disk test: {done.stderr.strip()}')


@pytest.mark.ros
def test_the_recorder_on_a_full_2mb_filesystem(ros_context, executor, tmp_path, spin):
    from rclpy.duration import Duration

    small = tmp_path / 'small'
    small_filesystem(small)
    bag = small / 'bag'
    log = tmp_path / 'ac_record.log'
    try:
        with open(log, 'w') as out:
            proc = subprocess.Popen(
                [
                    sys.executable,
                    '-m',
                    'ac_bag.record_node',
                    '-o',
                    str(bag),
                    '--compression',
                    'none',
                    JOINT_STATES_TOPIC,
                ],
                cwd=str(REPO),
                env=subprocess_env(),
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        node, publisher, reports = reporting_source(ros_context, 'full_disk_source')
        executor.add_node(node)

        def step():
            executor.spin_once(timeout_sec=0.01)

        assert spin(step, lambda: publisher.get_subscription_count() > 0, 20.0)
        # 8 kB a message, uncompressed: 2 MB hold about 250 of them.
        published = [0]

        def publish_until_reported():
            for _ in range(20):
                publisher.publish(joint_state(published[0], values=1000))
                published[0] += 1
            return bool(reports)

        assert spin(step, publish_until_reported, 60.0), log.read_text()
        report = reports[0]
        assert report.level == report.ERROR
        assert str(bag) in report.message and 'No space left on device' in report.message, (
            report.message
        )
        assert proc.poll() is None, 'the recorder keeps running'
        assert publisher.wait_for_all_acked(Duration(seconds=10))
        stop_and_check_log(proc, log, bag, 'No space left on device', 0)
        got, info = read_positions(bag)
        assert 0 < len(got) < published[0]
        assert got == list(range(len(got)))  # what was written is intact, in order
        assert info['message_count'] == len(got)
    finally:
        if 'proc' in locals() and proc.poll() is None:
            proc.kill()
            proc.wait()
        subprocess.run(['umount', str(small)], capture_output=True)
        if os.path.ismount(small):
            subprocess.run(['umount', '-l', str(small)], capture_output=True)


@pytest.mark.ros
def test_a_lockstep_bag_holds_each_step_once(tmp_path):
    from rclpy.serialization import deserialize_message

    from ac_common.interface import (
        CLOCK_TOPIC,
        EFFORT_COMMAND_TOPIC,
        PLANT_TRUTH_TOPIC,
        REFERENCE_TOPIC,
    )
    from ac_common.parameter_spec import resolve
    from ac_common.stamps import stamp_to_ns
    from ac_experiment.graph import GraphSpec, run_graph
    from ac_sim.parameters import SIM_SPECS

    def stamp_of(topic, msg):
        if topic == CLOCK_TOPIC:
            return stamp_to_ns(msg.clock)
        header = getattr(msg, 'header', None)
        return None if header is None else stamp_to_ns(header.stamp)

    duration, dt_ns = 1.0, 1_000_000
    steps = int(duration * 1e9) // dt_ns
    result = run_graph(
        GraphSpec(
            bag_dir=tmp_path / 'bag',
            log_dir=tmp_path / 'log',
            overrides={'ac_sim': {'duration': duration}},
            timeout_sec=180.0,
        )
    )
    assert result.ok, result.describe_failure()
    stamps = {}
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        for schema, channel, m in make_reader(f, validate_crcs=True).iter_messages(
            log_time_order=False
        ):
            stamp = stamp_of(
                channel.topic, deserialize_message(m.data, message_class(schema.name))
            )
            if stamp is not None:
                stamps.setdefault(channel.topic, []).append(stamp)
    every_step = [k * dt_ns for k in range(steps + 1)]
    # The plant publishes each state once, and the trajectory each reference once, ahead of
    # its state but none after the last one: duration/dt + 1 of each.
    for topic in (JOINT_STATES_TOPIC, PLANT_TRUTH_TOPIC, REFERENCE_TOPIC):
        assert sorted(stamps[topic]) == every_step, (topic, len(stamps[topic]))
    # /clock: one tick every clock_period_steps, and the last state's, each once.
    period = resolve(SIM_SPECS, {})['clock_period_steps']
    assert sorted(stamps[CLOCK_TOPIC]) == every_step[::period] + (
        [] if steps % period == 0 else [every_step[-1]]
    ), stamps[CLOCK_TOPIC]
    commands = stamps[EFFORT_COMMAND_TOPIC]
    assert len(set(commands)) == len(commands) and set(commands) >= set(every_step[:-1])
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information'
    ]
    counts = {
        e['topic_metadata']['name']: e['message_count'] for e in info['topics_with_message_count']
    }
    assert counts[JOINT_STATES_TOPIC] == steps + 1
