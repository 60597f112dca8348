"""SegmentedBagWriter on its own: segments, and a rotation cut short (an exception between
moving a segment into the bag and listing it) that close() still lists."""
import pytest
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
    describe = segmented_bag.describe_storage_file

    def interrupted(path):
        monkeypatch.setattr(segmented_bag, 'describe_storage_file', describe)
        raise KeyboardInterrupt  # as a signal inside the rotation used to
    monkeypatch.setattr(segmented_bag, 'describe_storage_file', interrupted)
    with pytest.raises(KeyboardInterrupt):
        writer.rotate()
    assert read_counts(bag) == ({TOPIC: 3}, 3)  # the moved segment is not listed yet
    writer.close()
    assert read_counts(bag) == ({TOPIC: 8}, 8)
