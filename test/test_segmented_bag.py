"""SegmentedBagWriter on its own: segments, and a rotation cut short (an exception between
moving a segment into the bag and listing it) that close() still lists."""
import pytest
import yaml
from rosbags.highlevel import AnyReader

from jethr2_trials import segmented_bag
from jethr2_trials.segmented_bag import SegmentedBagWriter

TOPIC, MSGTYPE = '/emergency_stop', 'std_msgs/msg/Bool'
PAYLOAD = bytes([0, 1, 0, 0, 1])  # CDR of std_msgs/Bool true


def read_counts(bag):
    with AnyReader([bag]) as reader:
        listed = {c.topic: c.msgcount for c in reader.connections}
        read = sum(1 for _ in reader.messages())
    return listed, read


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_rotation_cut_short_is_still_listed_at_close(tmp_path, monkeypatch, storage):
    bag = tmp_path / 'bag'
    writer = SegmentedBagWriter(bag, storage)
    writer.add_topic(TOPIC, MSGTYPE)
    for k in range(3):
        writer.write(TOPIC, k, PAYLOAD)
    writer.rotate()
    for k in range(3, 8):
        writer.write(TOPIC, k, PAYLOAD)
    describe = segmented_bag.describe_written

    def interrupted(writer, name):
        monkeypatch.setattr(segmented_bag, 'describe_written', describe)
        raise KeyboardInterrupt  # as a signal inside the rotation used to
    monkeypatch.setattr(segmented_bag, 'describe_written', interrupted)
    with pytest.raises(KeyboardInterrupt):
        writer.rotate()
    assert read_counts(bag) == ({TOPIC: 3}, 3)  # the moved segment is not listed yet
    writer.close()
    assert read_counts(bag) == ({TOPIC: 8}, 8)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_the_metadata_of_rotations_is_what_the_files_hold(tmp_path, storage):
    """A rotation describes its segment from the writer's counts: recover(), which reads
    the files back, must find the same files, times and counts."""
    bag = tmp_path / 'bag'
    writer = SegmentedBagWriter(bag, storage)
    writer.add_topic(TOPIC, MSGTYPE)
    writer.add_topic('/other', MSGTYPE)
    for first in (10, 1_000):
        for k in range(4):
            writer.write(TOPIC, first + 7 * k, PAYLOAD)
        writer.write('/other', first + 3, PAYLOAD)
        writer.rotate()
    writer.rotate()  # an empty segment lists no file
    writer.close()
    written = yaml.safe_load((bag / segmented_bag.METADATA).read_text())
    segmented_bag.recover(bag)
    read_back = yaml.safe_load((bag / segmented_bag.METADATA).read_text())
    info, truth = (m['rosbag2_bagfile_information'] for m in (written, read_back))
    assert info['files'] == truth['files']
    assert [f['duration']['nanoseconds'] for f in info['files']] == [21, 21]  # first to last
    assert (info['duration'], info['starting_time'], info['message_count']) == (
        truth['duration'], truth['starting_time'], truth['message_count']) == (
        {'nanoseconds': 1_021 - 10}, {'nanoseconds_since_epoch': 10}, 10)

    def counts(metadata):
        return {t['topic_metadata']['name']: t['message_count']
                for t in metadata['topics_with_message_count']}
    assert counts(info) == counts(truth) == {TOPIC: 8, '/other': 2}
    assert all(t['topic_metadata']['type_description_hash'].startswith('RIHS01_')
               for t in info['topics_with_message_count'])
    assert read_counts(bag) == ({TOPIC: 8, '/other': 2}, 10)
