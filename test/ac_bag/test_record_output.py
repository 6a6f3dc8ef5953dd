"""Where ac_record writes: rosbag2's default name; --overwrite replaces only its own files."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import pytest
import yaml
from bag_helpers import subprocess_env

from ac_bag.bag_dir import BagDirError, default_bag_name, prepare_bag_dir, recorder_files

MCAP_MAGIC = b'\x89MCAP0\r\n'
DEFAULT_NAME = re.compile(r'rosbag2_(\d{4})_(\d\d)_(\d\d)-(\d\d)_(\d\d)_(\d\d)')


def earlier_bag(bag_dir, killed=False):
    """What a finished (or, killed, an unfinished) recording into bag_dir leaves there."""
    bag_dir.mkdir(parents=True)
    (bag_dir / f'{bag_dir.name}_0.mcap').write_bytes(MCAP_MAGIC + b'old')
    if killed:
        (bag_dir / f'.{bag_dir.name}_0.mcap.reserve').write_bytes(b'\0' * 16)
    else:
        (bag_dir / 'metadata.yaml').write_text('old: true\n')


def test_the_default_name_is_rosbag2s():
    when = time.mktime((2024, 3, 9, 7, 5, 2, 0, 0, -1))  # local time, as rosbag2 names it
    assert default_bag_name(when) == 'rosbag2_2024_03_09-07_05_02'


def test_a_missing_or_empty_directory_is_used_as_it_is(tmp_path):
    prepare_bag_dir(tmp_path / 'absent', overwrite=False)
    assert not (tmp_path / 'absent').exists()
    (tmp_path / 'empty').mkdir()
    prepare_bag_dir(tmp_path / 'empty', overwrite=False)
    assert (tmp_path / 'empty').is_dir()


@pytest.mark.parametrize('killed', [False, True])
def test_an_earlier_bag_is_refused_without_overwrite_and_removed_with_it(tmp_path, killed):
    bag = tmp_path / 'run'
    earlier_bag(bag, killed)
    before = sorted(p.name for p in bag.iterdir())
    with pytest.raises(BagDirError, match='--overwrite'):
        prepare_bag_dir(bag, overwrite=False)
    assert sorted(p.name for p in bag.iterdir()) == before
    assert set(before) <= set(recorder_files(bag))
    prepare_bag_dir(bag, overwrite=True)
    assert bag.is_dir() and not any(bag.iterdir())


@pytest.mark.parametrize('foreign', ['notes.txt', 'other_0.mcap', 'subdir'])
def test_a_directory_holding_anything_else_is_refused_and_left_alone(tmp_path, foreign):
    bag = tmp_path / 'run'
    earlier_bag(bag)
    if foreign == 'subdir':
        (bag / foreign).mkdir()
    else:
        (bag / foreign).write_text('mine')
    before = {p.name: p.stat().st_mtime_ns for p in bag.iterdir()}
    for overwrite in (False, True):
        with pytest.raises(BagDirError, match=re.escape(foreign)):
            prepare_bag_dir(bag, overwrite=overwrite)
        assert {p.name: p.stat().st_mtime_ns for p in bag.iterdir()} == before


def test_a_file_in_the_way_is_refused(tmp_path):
    (tmp_path / 'run').write_text('x')
    with pytest.raises(BagDirError, match='not a bag directory'):
        prepare_bag_dir(tmp_path / 'run', overwrite=True)


# -- the command line (needs rclpy: the recorder starts a node) -------------------------------


def ac_record(cwd, *args, **kwargs):
    return subprocess.Popen(
        [sys.executable, '-m', 'ac_bag.record_node', *map(str, args)],
        cwd=str(cwd),
        env=subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        **kwargs,
    )


def record_briefly(spin, cwd, ready, *args):
    """Start ac_record, wait for `ready()` (its bag file on disk), SIGINT it; (rc, output).

    The bag file is created after the recorder took over SIGINT, so the signal finishes the bag.
    """
    proc = ac_record(cwd, *args)
    try:
        assert spin(None, lambda: proc.poll() is not None or ready(), 30.0)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out


@pytest.mark.ros
def test_without_o_the_bag_is_named_by_the_time_it_started(tmp_path, spin):
    start = time.time()
    rc, out = record_briefly(
        spin, tmp_path, lambda: any(tmp_path.glob('rosbag2_*/*_0.mcap')), '/ac_record_output_test'
    )
    end = time.time()
    assert rc == 0, out
    (bag,) = list(tmp_path.iterdir())
    match = DEFAULT_NAME.fullmatch(bag.name)
    assert match, bag.name
    named = time.mktime(tuple(int(g) for g in match.groups()) + (0, 0, -1))
    assert int(start) - 1 <= named <= end  # the name is the local time the recorder started
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 0 and (bag / f'{bag.name}_0.mcap').read_bytes().startswith(
        MCAP_MAGIC
    )


@pytest.mark.ros
def test_an_existing_bag_is_refused_in_one_line_then_overwritten(tmp_path, spin):
    bag = tmp_path / 'run'
    earlier_bag(bag, killed=True)
    proc = ac_record(tmp_path, '-o', bag, '/ac_record_output_test')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert out.strip().count('\n') == 0 and str(bag) in out and '--overwrite' in out, out
    assert (bag / 'run_0.mcap').read_bytes() == MCAP_MAGIC + b'old'

    def replaced():
        mcap = bag / 'run_0.mcap'
        return mcap.exists() and mcap.read_bytes()[: len(MCAP_MAGIC) + 3] != MCAP_MAGIC + b'old'

    rc, out = record_briefly(
        spin, tmp_path, replaced, '-o', bag, '--overwrite', '/ac_record_output_test'
    )
    assert rc == 0, out
    assert sorted(p.name for p in bag.iterdir()) == [
        'metadata.yaml',
        'run_0.mcap',
    ]  # no stale reserve
    assert (bag / 'run_0.mcap').read_bytes() != MCAP_MAGIC + b'old'
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == 0


@pytest.mark.ros
def test_overwrite_refuses_a_directory_with_a_users_file(tmp_path):
    bag = tmp_path / 'run'
    earlier_bag(bag)
    (bag / 'notes.txt').write_text('mine')
    proc = ac_record(tmp_path, '-o', bag, '--overwrite', '/ac_record_output_test')
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and 'notes.txt' in out and 'nothing was removed' in out, out
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'notes.txt', 'run_0.mcap']
