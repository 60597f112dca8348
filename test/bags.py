"""Bags made for tests from other bags (rosbags only)."""
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore


def rewrite_bag(source, dest, keep=lambda topic: True, copies=lambda topic, k: 1):
    """A copy of the bag at source in dest: only the topics keep() takes, message k of the
    bag written copies(topic, k) times."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    writer = Writer(dest, version=9)
    writer.open()
    try:
        with AnyReader([source], default_typestore=typestore) as reader:
            connections = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=typestore)
                           for c in reader.connections if keep(c.topic)}
            for k, (c, t, raw) in enumerate(reader.messages()):
                for _ in range(copies(c.topic, k) if c.id in connections else 0):
                    writer.write(connections[c.id], t, raw)
    finally:
        writer.close()
