"""Schema text and type hashes against what rosbag2 itself wrote (the sample bags)."""

import difflib
import re

import pytest
from bag_helpers import SAMPLES
from mcap.reader import make_reader

from ac_bag.msgdef import DELIMITER, DefinitionNotFound, message_definition, type_hash


def sample_schemas():
    out = {}
    for path in sorted(SAMPLES.glob('*.mcap')):
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            out[schema.name] = (schema.data.decode(), channel.metadata['topic_type_hash'])
    return out


SAMPLE = sample_schemas()
# Types in the samples whose .msg files are installed here.
INSTALLED = [name for name in SAMPLE if name.startswith('rcl_interfaces/')]


def without_comments(text):
    """Field, constant, delimiter and MSG: lines.

    The README documents that only comments differ between the Rolling files rosbag2 read
    and the Jazzy ones installed here.
    """
    return [line for line in text.split('\n') if not line.lstrip().startswith('#')]


def test_samples_have_installed_types():
    assert set(INSTALLED) == {'rcl_interfaces/msg/Log', 'rcl_interfaces/msg/ParameterEvent'}


@pytest.mark.parametrize('type_name', INSTALLED)
def test_schema_matches_rosbag2(type_name):
    ours = message_definition(type_name)
    theirs = SAMPLE[type_name][0]
    assert without_comments(ours) == without_comments(theirs)
    # same sections in the same order, each introduced exactly as rosbag2 does
    assert re.findall(r'\n' + DELIMITER + r'MSG: (\S+)\n', ours) == re.findall(
        r'\n' + DELIMITER + r'MSG: (\S+)\n', theirs
    )


def test_embedded_time_matches_rosbag2_but_for_the_documented_comment():
    ours = message_definition('rcl_interfaces/msg/Log').split(
        DELIMITER + 'MSG: builtin_interfaces/Time\n'
    )[1]
    theirs = SAMPLE['rcl_interfaces/msg/Log'][0].split(
        DELIMITER + 'MSG: builtin_interfaces/Time\n'
    )[1]
    changed = [
        line[2:]
        for line in difflib.ndiff(theirs.split('\n'), ours.split('\n'))
        if line[:2] in ('+ ', '- ')
    ]
    assert changed, 'the README says this Jazzy comment differs from Rolling'
    assert all(line.startswith('#') for line in changed)
    assert any(line.startswith('# The nanoseconds component') for line in changed)


def test_joint_state_layout():
    text = message_definition('sensor_msgs/msg/JointState')
    main, *deps = text.split('\n' + DELIMITER)
    assert [d.split('\n', 1)[0] for d in deps] == [
        'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time',
    ]
    fields = [l for l in without_comments(main) if l.strip()]
    assert fields == [
        'std_msgs/Header header',
        'string[] name',
        'float64[] position',
        'float64[] velocity',
        'float64[] effort',
    ]
    assert 'builtin_interfaces/Time stamp' in deps[0]
    assert main.endswith('\n')  # the file's own text, newline kept, then a blank line


def test_each_dependency_written_once_depth_first():
    text = message_definition('trajectory_msgs/msg/JointTrajectory')
    sections = re.findall(r'MSG: (\S+)\n', text)
    assert sections == [
        'std_msgs/Header',
        'builtin_interfaces/Time',
        'trajectory_msgs/JointTrajectoryPoint',
        'builtin_interfaces/Duration',
    ]
    assert len(set(sections)) == len(sections)


@pytest.mark.parametrize('type_name', INSTALLED)
def test_type_hash_matches_rosbag2(type_name):
    assert type_hash(type_name) == SAMPLE[type_name][1]


def test_type_hash_of_stack_type():
    digest = type_hash('sensor_msgs/msg/JointState')
    assert re.fullmatch(r'RIHS01_[0-9a-f]{64}', digest)
    assert digest != type_hash('trajectory_msgs/msg/JointTrajectory')


def test_unknown_type():
    with pytest.raises(DefinitionNotFound):
        message_definition('rosbag2_interfaces/msg/WriteSplitEvent')
    with pytest.raises(DefinitionNotFound):
        type_hash('not a type')
