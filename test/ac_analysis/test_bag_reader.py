"""The bag reader on rosbag2's own bags and on bags written like the recorder's."""

import shutil

import pytest
from analysis_bags import SAMPLES, STEPS, msgdef
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

from ac_analysis.bag_reader import BagError, BagReader, UndecodableTopicWarning, mcap_files
from ac_analysis.run_data import load_run


def test_rosbag2_only_topics_sample_opens():
    reader = BagReader(SAMPLES / 'only_topics.mcap')
    messages = list(reader.messages())
    assert [m.topic for m in messages] == ['/parameter_events'] * 7
    assert messages[0].type_name == 'rcl_interfaces/msg/ParameterEvent'
    assert messages[0].message.node == '/introspection_client'
    assert reader.skipped == {}


def test_rosbag2_sample_with_undecodable_service_events_skips_them_and_reads_the_rest():
    reader = BagReader(SAMPLES / 'bag_with_topics_and_service_events.mcap')
    with pytest.warns(UndecodableTopicWarning):
        topics = sorted(m.topic for m in reader.messages())
    assert topics == ['/test_topic1', '/test_topic2']
    assert set(reader.skipped) == {
        '/test_service1/_service_event',
        '/test_service2/_service_event',
    }


def test_a_rosbag2_directory_and_its_bare_mcap_read_the_same(nominal_bag):
    files = mcap_files(nominal_bag)
    assert [f.name for f in files] == ['run_0.mcap']
    from_dir = load_run(nominal_bag)
    from_file = load_run(files[0])
    assert len(from_dir.joint_states) == len(from_file.joint_states) == STEPS + 1
    assert (from_dir.joint_states.stamp_ns == from_file.joint_states.stamp_ns).all()


def test_a_directory_without_metadata_uses_its_mcap_files(tmp_path, nominal_bag):
    shutil.copy(nominal_bag / 'run_0.mcap', tmp_path / 'run_0.mcap')
    assert len(load_run(tmp_path).joint_states) == STEPS + 1


def test_not_a_bag_is_a_bag_error(tmp_path):
    with pytest.raises(BagError):
        mcap_files(tmp_path / 'absent')
    with pytest.raises(BagError):
        mcap_files(tmp_path)  # empty directory
    (tmp_path / 'x.db3').write_bytes(b'')
    with pytest.raises(BagError):
        mcap_files(tmp_path / 'x.db3')


@pytest.mark.parametrize('compression', [CompressionType.NONE, CompressionType.ZSTD])
def test_a_corrupted_chunk_is_an_error(tmp_path, compression):
    path = tmp_path / 'run.mcap'
    with open(path, 'wb') as stream:
        writer = Writer(stream, compression=compression)
        schema = writer.register_msgdef('std_msgs/msg/Float64', msgdef('std_msgs/msg/Float64'))
        for k in range(100):
            writer.write_message('/x', schema, {'data': float(k)}, log_time=k)
        writer.finish()
    data = bytearray(path.read_bytes())
    with open(path, 'rb') as stream:
        (chunk,) = make_reader(stream).get_summary().chunk_indexes
    data[chunk.chunk_start_offset + chunk.chunk_length - 20] ^= (
        0xFF  # a byte of the chunk's records
    )
    path.write_bytes(bytes(data))
    # Uncompressed, only the CRC notices; zstd's own frame check may notice first.
    expected = CRCValidationError if compression == CompressionType.NONE else Exception
    with pytest.raises(expected):
        list(BagReader(path).messages())
