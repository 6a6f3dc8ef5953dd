"""`ac_analyze` on bags it cannot read: one line naming the bag (or file) and what is wrong.

Every case starts from a good bag (or nothing) and breaks one thing, as a killed recorder,
a full disk or a wrong path would.  The expected words are the cause, not the code's text
for it: a path that does not exist has 'no such', a file cut inside a record is 'cut
short' (and `ac_record --recover` is named), a damaged chunk fails its 'crc', and so on.
"""

import shutil

import pytest

from ac_analysis.analyze import main


def copy_bag(good, tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(good, bag)
    return bag, next(bag.glob('*.mcap'))


def missing(good, tmp_path):
    return tmp_path / 'absent', tmp_path / 'absent'


def empty_directory(good, tmp_path):
    (tmp_path / 'bag').mkdir()
    return tmp_path / 'bag', tmp_path / 'bag'


def truncated(good, tmp_path):
    bag, mcap = copy_bag(good, tmp_path)
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    return bag, mcap


def truncated_without_metadata(good, tmp_path):
    bag, mcap = truncated(good, tmp_path)
    (bag / 'metadata.yaml').unlink()
    return bag, mcap


def only_the_magic(good, tmp_path):
    bag, mcap = copy_bag(good, tmp_path)
    mcap.write_bytes(mcap.read_bytes()[:8])
    return bag, mcap


def zero_bytes(good, tmp_path):
    bag, mcap = copy_bag(good, tmp_path)
    mcap.write_bytes(b'')
    return bag, mcap


def not_an_mcap_file(good, tmp_path):
    bag, mcap = copy_bag(good, tmp_path)
    mcap.write_text('a text file, not a recording\n' * 10)
    return bag, mcap


def malformed_metadata(good, tmp_path):
    bag, _ = copy_bag(good, tmp_path)
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: [\n')
    return bag, bag / 'metadata.yaml'


def metadata_not_a_mapping(good, tmp_path):
    bag, _ = copy_bag(good, tmp_path)
    (bag / 'metadata.yaml').write_text('- 1\n- 2\n')
    return bag, bag / 'metadata.yaml'


def metadata_names_a_missing_file(good, tmp_path):
    bag, mcap = copy_bag(good, tmp_path)
    mcap.rename(bag / 'elsewhere.mcap')
    return bag, bag


def damaged_chunk(good, tmp_path):
    bag, mcap = copy_bag(good, tmp_path)
    data = bytearray(mcap.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside a chunk's records: only its CRC notices
    mcap.write_bytes(bytes(data))
    return bag, bag


def not_the_stack(good, tmp_path):
    """A readable bag of another application: the topics the analysis needs are missing."""
    from analysis_bags import SAMPLES

    shutil.copy(SAMPLES / 'only_topics.mcap', tmp_path / 'other.mcap')
    return tmp_path / 'other.mcap', tmp_path / 'other.mcap'


CASES = [
    (missing, ('no such',)),
    (empty_directory, ('no MCAP file',)),
    (truncated, ('cut short', 'ac_record --recover')),
    (truncated_without_metadata, ('cut short', 'ac_record --recover')),
    (only_the_magic, ('cut short',)),
    (zero_bytes, ('empty',)),
    (not_an_mcap_file, ('not an MCAP file',)),
    (malformed_metadata, ('malformed YAML',)),
    (metadata_not_a_mapping, ('not rosbag2 metadata',)),
    (metadata_names_a_missing_file, ('missing files',)),
    (damaged_chunk, ('crc',)),
    (not_the_stack, ('/joint_states', '/ac/controller_state')),
]


@pytest.mark.parametrize('make, words', CASES, ids=[c[0].__name__ for c in CASES])
def test_a_bag_that_cannot_be_read_is_named_with_its_fault(
    nominal_bag, tmp_path, capsys, make, words
):
    path, culprit = make(nominal_bag, tmp_path)
    assert main([str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith('ac_analyze: error: ') and len(err) > len('ac_analyze: error: ') + 10, (
        err
    )
    assert str(culprit) in err, err
    for word in words:
        assert word.lower() in err.lower(), err
