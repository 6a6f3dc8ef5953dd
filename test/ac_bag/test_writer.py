"""The pure writer and recovery: files that mcap, mcap_ros2 and rosbags all read."""

from pathlib import Path

import pytest
import yaml
from bag_helpers import SAMPLES, cdr, stack_messages
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from ac_bag.bagmeta import OfferedQos, emit, qos_from_text, qos_to_channel_text
from ac_bag.mcap_writer import BagWriter
from ac_bag.msgdef import message_definition, type_hash
from ac_bag.recover import recover
from ac_common.interface import STACK_TOPICS

LOOP = OfferedQos(history='unknown', depth=0, reliability='reliable', durability='transient_local')
VOLATILE = OfferedQos(history='unknown', depth=0, reliability='reliable', durability='volatile')
N = 300


def write_stack_bag(bag_dir: Path, compression='zstd', chunk_size=1 << 20, n=N):
    """A bag with n messages on every stack topic, log time = 1 ms per step."""
    messages = stack_messages(n)
    writer = BagWriter(bag_dir, compression=compression, chunk_size=chunk_size)
    channels = {}
    for topic, type_name in STACK_TOPICS.items():
        qos = [VOLATILE] if topic == '/diagnostics' else [LOOP, LOOP]
        channels[topic] = writer.add_topic(
            topic, type_name, message_definition(type_name), type_hash(type_name), qos
        )
    t0 = 1_700_000_000_000_000_000
    for i in range(n):
        for topic, msgs in messages.items():
            writer.write(channels[topic], t0 + i * 1_000_000, t0 + i * 1_000_000, cdr(msgs[i]))
        if i % 50 == 49:
            writer.drain()
    writer.close()
    return messages, writer


def read_all_decoded(path):
    with open(path, 'rb') as f:
        return [
            (c.topic, m, d)
            for _, c, m, d in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(log_time_order=False)
        ]


@pytest.mark.ros
@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_mcap_reads_with_crcs_and_decodes(tmp_path, compression):
    if compression == 'lz4':
        pytest.importorskip('lz4')
    messages, writer = write_stack_bag(
        tmp_path / 'bag', compression=compression, chunk_size=20_000
    )
    path = tmp_path / 'bag' / 'bag_0.mcap'
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        assert header.profile == 'ros2'
        got = list(reader.iter_messages(log_time_order=False))
        summary = reader.get_summary()
    assert len(got) == N * len(STACK_TOPICS)
    assert summary.statistics.message_count == N * len(STACK_TOPICS)
    assert len(summary.chunk_indexes) > 1
    assert {c.compression for c in summary.chunk_indexes} == {
        '' if compression == 'none' else compression
    }
    with open(path, 'rb') as f:  # every record, CRCs checked, sequentially
        assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > 0
    decoded = read_all_decoded(path)
    for topic, msgs in messages.items():
        values = [d for t, _, d in decoded if t == topic]
        assert len(values) == N
        if STACK_TOPICS[topic] == 'sensor_msgs/msg/JointState':
            assert [list(v.position) for v in values] == [list(m.position) for m in msgs]
            assert [v.header.stamp.sec * 10**9 + v.header.stamp.nanosec for v in values] == [
                m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs
            ]
        elif topic == '/ac/reference':
            assert [[list(p.positions) for p in v.points] for v in values] == [
                [list(p.positions) for p in m.points] for m in msgs
            ]


@pytest.mark.ros
def test_channels_carry_rosbag2_metadata(tmp_path):
    write_stack_bag(tmp_path / 'bag', n=5)
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        records = list(reader.iter_metadata())
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert STACK_TOPICS[channel.topic] == schema.name
        assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
        assert schema.data.decode() == message_definition(schema.name)
        assert channel.metadata['topic_type_hash'] == type_hash(schema.name)
        assert (
            qos_to_channel_text(qos_from_text(channel.metadata['offered_qos_profiles']))
            == channel.metadata['offered_qos_profiles']
        )
    # one schema per type, shared by topics of the same type
    assert len(summary.schemas) == len(set(STACK_TOPICS.values()))
    # rosbag2 writes its metadata record at open (empty) and at close (complete)
    assert [r.name for r in records] == ['rosbag2', 'rosbag2']
    closing = yaml.safe_load(records[-1].metadata['serialized_metadata'])
    assert (
        yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information'
        ]
        == closing
    )
    assert yaml.safe_load(records[0].metadata['serialized_metadata'])['message_count'] == 0


@pytest.mark.ros
def test_metadata_yaml_agrees_with_file(tmp_path):
    write_stack_bag(tmp_path / 'bag', n=20)
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information'
    ]
    with open(tmp_path / 'bag' / 'bag_0.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    stats = summary.statistics
    assert (
        info['version'] == 9
        and info['storage_identifier'] == 'mcap'
        and info['ros_distro'] == 'jazzy'
    )
    assert info['relative_file_paths'] == ['bag_0.mcap']
    assert info['message_count'] == stats.message_count == 20 * len(STACK_TOPICS)
    assert info['starting_time']['nanoseconds_since_epoch'] == stats.message_start_time
    assert (
        info['duration']['nanoseconds']
        == stats.message_end_time - stats.message_start_time
        == 19_000_000
    )
    assert info['files'] == [
        {
            'path': 'bag_0.mcap',
            'starting_time': info['starting_time'],
            'duration': info['duration'],
            'message_count': info['message_count'],
        }
    ]
    by_topic = {c.topic: c for c in summary.channels.values()}
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        channel = by_topic[meta['name']]
        assert entry['message_count'] == stats.channel_message_counts[channel.id] == 20
        assert meta['type'] == STACK_TOPICS[meta['name']]
        assert meta['type_description_hash'] == channel.metadata['topic_type_hash']
        assert meta['offered_qos_profiles'] == yaml.safe_load(
            channel.metadata['offered_qos_profiles']
        )
    assert len(info['topics_with_message_count']) == len(STACK_TOPICS)


@pytest.mark.ros
def test_rosbags_reads_every_topic_and_message(tmp_path):
    from rosbags.highlevel import AnyReader

    messages, _ = write_stack_bag(tmp_path / 'bag', n=50)
    with AnyReader([tmp_path / 'bag']) as reader:
        assert {c.topic for c in reader.connections} == set(STACK_TOPICS)
        counts = {}
        last = {}
        for connection, _, raw in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            last[connection.topic] = reader.deserialize(raw, connection.msgtype)
    assert counts == {t: 50 for t in STACK_TOPICS}
    assert list(last['/joint_states'].effort) == list(messages['/joint_states'][-1].effort)
    assert last['/diagnostics'].status[0].message == 'step 49'


@pytest.mark.ros
def test_a_bag_never_closed_opens_in_readers_after_each_chunk(tmp_path):
    """Between writes the file is a whole MCAP and metadata.yaml lists its topics."""
    import shutil

    from rosbags.highlevel import AnyReader

    n, every = 150, 50
    messages = stack_messages(n)
    writer = BagWriter(tmp_path / 'bag')
    channels = {
        topic: writer.add_topic(
            topic, type_name, message_definition(type_name), type_hash(type_name), [LOOP]
        )
        for topic, type_name in STACK_TOPICS.items()
    }
    t0 = 1_700_000_000_000_000_000
    for i in range(n):
        for topic, msgs in messages.items():
            writer.write(channels[topic], t0 + i * 1_000_000, t0 + i * 1_000_000, cdr(msgs[i]))
        if i % every == every - 1:
            writer.drain(force=True)  # one chunk more, and the writer stays open
            snapshot = tmp_path / f'after_{i + 1}'
            shutil.copytree(tmp_path / 'bag', snapshot)  # what a reader finds on disk now
            with AnyReader([snapshot]) as reader:
                counts: dict = {}
                for connection, _, _ in reader.messages():
                    counts[connection.topic] = counts.get(connection.topic, 0) + 1
            assert counts == {t: i + 1 for t in STACK_TOPICS}, i
            with open(snapshot / 'bag_0.mcap', 'rb') as f:
                summary = make_reader(f).get_summary()
            assert summary is not None and summary.statistics.message_count == (i + 1) * len(
                STACK_TOPICS
            )
    writer.close()
    assert writer.complete
    assert len(read_all_decoded(tmp_path / 'bag' / 'bag_0.mcap')) == n * len(STACK_TOPICS)


def test_qos_text_in_rosbag2_format():
    """yaml-cpp's layout, checked on the sample's v8 text (integers) and v9 strings."""
    with open(SAMPLES / 'only_topics.mcap', 'rb') as f:
        reader = make_reader(f)
        channels = list(reader.get_summary().channels.values())
        records = list(reader.iter_metadata())
    for channel in channels:
        text = channel.metadata['offered_qos_profiles']
        assert emit(yaml.safe_load(text)) == text
    for rec in records:
        text = rec.metadata['serialized_metadata']
        assert emit(yaml.safe_load(text)) == text
    assert qos_to_channel_text([LOOP]).split('\n')[:4] == [
        '- history: unknown',
        '  depth: 0',
        '  reliability: reliable',
        '  durability: transient_local',
    ]
    assert qos_from_text(channels[0].metadata['offered_qos_profiles'])[0].lifespan == (10, 0)


def test_refuses_non_empty_output(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'x').write_text('x')
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / 'bag')


def complete_chunk_ends(path):
    """(end offset, messages) of every chunk of a complete file, in file order."""
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
    out = []
    for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        count = 0
        with open(path, 'rb') as f:
            f.seek(index.message_index_offsets and min(index.message_index_offsets.values()))
            for rec in StreamReader(f, skip_magic=True).records:
                if type(rec).__name__ != 'MessageIndex':
                    break
                count += len(rec.records)
        out.append((index.chunk_start_offset + index.chunk_length, count))
    return out


@pytest.mark.ros
def test_recover_keeps_every_complete_chunk(tmp_path):
    from rosbags.highlevel import AnyReader

    write_stack_bag(tmp_path / 'full', chunk_size=8_000, n=200)
    full = tmp_path / 'full' / 'full_0.mcap'
    data = full.read_bytes()
    chunks = complete_chunk_ends(full)
    assert len(chunks) > 5
    cuts = [
        100,
        chunks[0][0] - 1,
        chunks[0][0] + 5,
        chunks[len(chunks) // 2][0] + 3,
        chunks[-1][0] - 7,
        len(data) - 30,
        len(data),
    ]
    for cut in cuts:
        bag = tmp_path / f'cut{cut}'
        bag.mkdir()
        (bag / 'cut_0.mcap').write_bytes(data[:cut])
        kept = recover(bag)
        expected = sum(n for end, n in chunks if end <= cut)
        assert len(kept.messages) == expected, cut
        assert (bag / 'cut_0.mcap.truncated').read_bytes() == data[:cut]
        with open(bag / 'cut_0.mcap', 'rb') as f:
            reader = make_reader(f, validate_crcs=True)
            assert sum(1 for _ in reader.iter_messages()) == expected
        info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        assert info['message_count'] == expected
        assert info['relative_file_paths'] == ['cut_0.mcap']
        if cut > chunks[0][0]:  # schemas and channels precede the first chunk
            with AnyReader([bag]) as reader:
                assert {c.topic for c in reader.connections} == set(STACK_TOPICS)
                assert sum(1 for _ in reader.messages()) == expected


@pytest.mark.ros
def test_recovered_messages_are_the_originals(tmp_path):
    write_stack_bag(tmp_path / 'full', chunk_size=8_000, n=100)
    full = tmp_path / 'full' / 'full_0.mcap'
    data = full.read_bytes()
    end, _ = complete_chunk_ends(full)[3]
    bag = tmp_path / 'cut'
    bag.mkdir()
    (bag / 'cut_0.mcap').write_bytes(data[: end + 11])
    recover(bag)
    original = [(t, m.log_time, m.data) for t, m, _ in read_all_decoded(full)]
    recovered = [(t, m.log_time, m.data) for t, m, _ in read_all_decoded(bag / 'cut_0.mcap')]
    assert recovered and recovered == original[: len(recovered)]
