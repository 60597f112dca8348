"""A rosbag2 bag written in segments, so that a killed recorder loses only the last one.

The stock rosbags writers keep what they write invisible until close (sqlite3 commits
once; MCAP holds chunks in memory). Here every segment_duration the open storage file is
closed and moved into the bag directory, and metadata.yaml is rewritten (atomically) to
list every complete file: the bag directory is a valid multi-file rosbag2 bag at every
moment. The open segment is staged in <bag>/.staging/ until it is complete.

recover(path) rebuilds metadata.yaml from the complete files that are there, for a bag
whose metadata is missing or behind (killed between moving a file and rewriting it).
"""
import shutil
from pathlib import Path

import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

STORAGE = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
EXTENSION = {'mcap': '.mcap', 'sqlite3': '.db3'}
STAGING = '.staging'
METADATA = 'metadata.yaml'
VERSION = 9
# libyaml's emitter where PyYAML has it: metadata.yaml is rewritten at every rotation
DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def describe_storage_file(path):
    """(file entry, {topic: (type, digest, count)}) of one complete storage file, read back."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([Path(path)], default_typestore=typestore) as reader:
        topics = topic_counts((c.topic, c.msgtype, c.digest, c.msgcount)
                              for c in reader.connections)
        # the reader's end is exclusive; rosbag2's duration runs first to last message
        entry = file_entry(Path(path).name, reader.start_time, reader.end_time - 1,
                           reader.message_count)
    return entry, topics


def describe_written(writer, name):
    """describe_storage_file's answer for the file a closed rosbags Writer wrote, from the
    writer's own counts: reading a segment back parsed every message definition again,
    which cost a recorder that rotates twice a second most of its CPU."""
    topics = topic_counts((c.topic, c.msgtype, c.digest, writer.counts[c.id])
                          for c in writer.connections)
    return file_entry(name, writer.min_timestamp, writer.max_timestamp,
                      sum(writer.counts.values())), topics


def topic_counts(rows):
    """{topic: (type, digest, count)} of (topic, type, digest, count) rows, a topic's
    counts summed over its rows (connections, or files)."""
    topics = {}
    for topic, msgtype, digest, count in rows:
        _, _, old = topics.get(topic, (None, None, 0))
        topics[topic] = (msgtype, digest, old + count)
    return topics


def file_entry(name, first_ns, last_ns, count):
    if not count:
        first_ns = last_ns = 0
    return {'path': name, 'starting_time': {'nanoseconds_since_epoch': first_ns},
            'duration': {'nanoseconds': max(0, last_ns - first_ns)}, 'message_count': count}


def write_metadata(bag_dir, storage, files):
    """metadata.yaml of a multi-file bag; files: [(entry, topics)], written atomically."""
    totals = topic_counts((topic, *described) for _, topics in files
                          for topic, described in topics.items())
    counted = [entry for entry, _ in files if entry['message_count']]
    start = min((e['starting_time']['nanoseconds_since_epoch'] for e in counted), default=0)
    end = max((e['starting_time']['nanoseconds_since_epoch'] + e['duration']['nanoseconds']
               for e in counted), default=0)
    info = {
        'version': VERSION, 'storage_identifier': storage,
        'relative_file_paths': [entry['path'] for entry, _ in files],
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(entry['message_count'] for entry, _ in files),
        'topics_with_message_count': [
            {'topic_metadata': {'name': topic, 'type': msgtype, 'serialization_format': 'cdr',
                                'offered_qos_profiles': [], 'type_description_hash': digest},
             'message_count': count}
            for topic, (msgtype, digest, count) in totals.items()],
        'compression_format': '', 'compression_mode': '',
        'files': [entry for entry, _ in files], 'custom_data': None, 'ros_distro': 'rosbags',
    }
    path = Path(bag_dir) / METADATA
    tmp = path.with_suffix('.yaml.tmp')
    tmp.write_text(yaml.dump({'rosbag2_bagfile_information': info}, Dumper=DUMPER,
                             sort_keys=False))
    tmp.replace(path)


class SegmentedBagWriter:
    def __init__(self, path, storage='mcap'):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already; a bag is never overwritten')
        if storage not in STORAGE:
            raise ValueError(f'storage must be one of {", ".join(STORAGE)}, not {storage!r}')
        self.storage = storage
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        (self.path / STAGING).mkdir(parents=True)
        self.topics = {}  # topic -> msgtype, in the order they were added
        self._definitions = {}  # msgtype -> (msgdef, RIHS01 hash): each segment needs them
        self.files = []
        self._writer = None
        self._connections = {}
        self._segment = 0
        self._written_in_segment = 0

    def add_topic(self, topic, msgtype):
        self.topics[topic] = msgtype
        if self._writer is not None:
            self._connect(topic)

    def write(self, topic, timestamp_ns, data):
        if self._writer is None:
            self._open_segment()
        self._writer.write(self._connections[topic], timestamp_ns, data)
        self._written_in_segment += 1

    def rotate(self):
        """Close the open segment and publish it in metadata.yaml."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        staged = writer.path
        if not self._written_in_segment:
            writer.abort()
            shutil.rmtree(staged)
            return
        writer.close()
        name = f'{self.path.name}_{self._segment:04d}{EXTENSION[self.storage]}'
        (staged / name).replace(self.path / name)
        shutil.rmtree(staged)
        self.files.append(describe_written(writer, name))
        write_metadata(self.path, self.storage, self.files)
        self._segment += 1

    def close(self):
        """Close the open segment; metadata.yaml then lists every complete file, also one
        that an interrupted rotation moved into the bag but did not list."""
        self.rotate()
        shutil.rmtree(self.path / STAGING, ignore_errors=True)
        listed = {entry['path'] for entry, _ in self.files}
        if any(f.name not in listed for f in self.path.glob(f'*{EXTENSION[self.storage]}')):
            recover(self.path)
        elif not self.files:
            write_metadata(self.path, self.storage, [])

    def _open_segment(self):
        staged = self.path / STAGING / f'{self.path.name}_{self._segment:04d}'
        self._writer = Writer(staged, version=VERSION, storage_plugin=STORAGE[self.storage])
        self._writer.open()
        self._connections = {}
        self._written_in_segment = 0
        for topic in self.topics:
            self._connect(topic)

    def _connect(self, topic):
        msgtype = self.topics[topic]
        if msgtype not in self._definitions:
            self._definitions[msgtype] = (
                self.typestore.generate_msgdef(msgtype, ros_version=2)[0],
                self.typestore.hash_rihs01(msgtype))
        msgdef, rihs01 = self._definitions[msgtype]
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01)


def recover(path):
    """Rebuild metadata.yaml from the complete storage files of a bag; returns a report."""
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f'{path} is not a bag directory')
    files, unreadable = [], []
    for file in sorted(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3')):
        try:
            files.append(describe_storage_file(file))
        except Exception as error:  # a truncated file: report it, keep the rest
            unreadable.append(f'{file.name}: {error}')
    if not files:
        raise ValueError(f'{path} holds no readable storage file')
    storage = 'mcap' if files[0][0]['path'].endswith('.mcap') else 'sqlite3'
    write_metadata(path, storage, files)
    lost = sorted(p.name for p in (path / STAGING).glob('*')) if (path / STAGING).exists() else []
    return {'files': len(files), 'messages': sum(e['message_count'] for e, _ in files),
            'unreadable': unreadable, 'unfinished_segments': lost}


def main(argv=None):
    import argparse
    import json

    from jethr2_msgs_py.cli import HelpFormatter
    parser = argparse.ArgumentParser(
        description='bag_recover: make a bag left by a killed trial_recorder readable again',
        formatter_class=HelpFormatter)
    parser.add_argument('path', help='the bag directory')
    args = parser.parse_args(argv)
    try:
        report = recover(args.path)
    except (FileNotFoundError, ValueError) as error:
        print(f'bag_recover: {error}')
        return 1
    print(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
