"""ac_record on a read-only output folder, and on a disk that turns read-only mid-run.

From the start: an ERROR line, a non-zero exit, no traceback.  Mid-run: an ERROR, exit 1,
and what was written before stays a bag readers open.

The folder is a tmpfs the test mounts read-only (root only; elsewhere skipped with
`fault_environment.SKIP_PREFIX`): for root, a chmod would not stop the writes.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from bag_helpers import reporting_source, stop_and_check_log, subprocess_env

pytestmark = pytest.mark.ros


def test_a_read_only_folder_is_an_error_and_a_non_zero_exit(tmpfs):
    disk = tmpfs('1m', 'ro')
    disk.read_only()
    bag = disk.path / 'bag'
    done = subprocess.run([sys.executable, '-m', 'ac_bag.record_node', '-o', str(bag)],
                          capture_output=True, text=True, timeout=120,
                          env=subprocess_env())  # fmt: skip
    assert done.returncode != 0
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in done.stderr, done.stderr
    assert 'ERROR' in lines[0] and str(bag) in lines[0], lines[0]
    assert 'Read-only file system' in lines[0], lines[0]
    assert not bag.exists()


def test_a_disk_that_turns_read_only_mid_run_keeps_a_readable_bag_and_a_non_zero_exit(
    tmp_path, ros_context, executor, spin
):
    """ext4 remounts itself read-only on an error: the recorder says so and exits 1.

    What it wrote before stays a bag that readers open as it is (the file's checkpoint
    summary and footer, metadata.yaml naming the topic), in order, with nothing after.
    """
    from fault_environment import Ext4Image
    from rclpy.duration import Duration
    from rosbags.highlevel import AnyReader
    from test_record_faults import joint_state, read_positions

    from ac_common.interface import JOINT_STATES_TOPIC

    disk = Ext4Image(tmp_path / 'disk')
    bag = disk.path / 'bag'
    log = tmp_path / 'ac_record.log'
    proc = None
    try:
        with open(log, 'w') as out:
            proc = subprocess.Popen(
                [sys.executable, '-m', 'ac_bag.record_node', '-o', str(bag), '--compression',
                 'none', JOINT_STATES_TOPIC],
                env=subprocess_env(), stdout=out, stderr=subprocess.STDOUT,
            )  # fmt: skip
        node, publisher, reports = reporting_source(ros_context, 'read_only_source')
        executor.add_node(node)
        assert spin(executor, lambda: publisher.get_subscription_count() > 0, 30.0)
        before = 200
        for i in range(before):
            publisher.publish(joint_state(i))
        assert publisher.wait_for_all_acked(Duration(seconds=10))

        def on_disk() -> int:
            try:
                return len(read_positions(bag)[0])
            except Exception:  # no chunk or no metadata.yaml yet
                return 0

        assert spin(executor, lambda: on_disk() == before, 30.0), log.read_text()
        disk.fail()
        published = [before]

        def publish_until_reported():
            for _ in range(20):
                publisher.publish(joint_state(published[0]))
                published[0] += 1
            return bool(reports)

        assert spin(executor, publish_until_reported, 60.0), log.read_text()
        assert reports[0].level == reports[0].ERROR
        assert str(bag) in reports[0].message, reports[0].message
        assert 'Read-only file system' in reports[0].message, reports[0].message
        stop_and_check_log(proc, log, bag, 'Read-only file system', 1)
        got, info = read_positions(bag)  # the file as the read-only disk holds it
        assert before <= len(got) < published[0]
        assert got == list(range(len(got)))
        assert [t['topic_metadata']['name'] for t in info['topics_with_message_count']] == [
            JOINT_STATES_TOPIC
        ]
        with AnyReader([bag]) as reader:
            assert sum(1 for _ in reader.messages()) == len(got)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        disk.unmount()
