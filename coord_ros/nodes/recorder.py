"""Recording coord topics into a rosbag2 bag (MCAP storage) with the ``rosbags`` library.

Messages are taken serialized (``raw=True`` subscriptions) and written as they are, so the bag
holds exactly the CDR bytes that went over DDS; ``rosbags`` writes ``metadata.yaml`` (rosbag2
format version 8, what Jazzy's ``ros2 bag info/play`` read) when the writer is closed.
"""
from pathlib import Path
import threading

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

#: rosbag2 metadata version written: 8 is Jazzy's.
BAG_VERSION = 8


class BagRecorder:
    """Subscribe to ``topics`` ({name: message class}) on ``node`` and write them to ``path``.

    ``filters`` ({name: fn(message) -> message or None}) passes a shared topic's messages
    through ``fn`` first (``/diagnostics``, which every run in a domain publishes on: only
    this run's statuses go into its bag); None drops the message, one returned unchanged is
    written as the bytes that came."""

    def __init__(self, node, path, topics, qos, clock_ns, filters=None):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists; rosbag2 bags are written to new folders')
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.lock = threading.Lock()
        self.clock_ns = clock_ns
        self.counts = {}
        self.closed = False
        self.connections = {}
        self.filters = dict(filters or {})
        for topic, msg_class in topics.items():
            msgtype = _type_name(msg_class)
            self.connections[topic] = self.writer.add_connection(topic, msgtype,
                                                                 typestore=self.typestore)
            self.counts[topic] = 0
            node.create_subscription(
                msg_class, topic, lambda data, t=topic, c=msg_class: self.on_message(t, data, c),
                qos, raw=True)

    def on_message(self, topic, data, msg_class=None):
        keep = self.filters.get(topic)
        if keep is not None:
            from rclpy.serialization import deserialize_message, serialize_message
            msg = deserialize_message(data, msg_class)
            kept = keep(msg)
            if kept is None:
                return
            if kept is not msg:
                data = serialize_message(kept)
        with self.lock:
            if self.closed:
                return
            self.writer.write(self.connections[topic], self.clock_ns(), data)
            self.counts[topic] += 1

    def close(self):
        with self.lock:
            if not self.closed:
                self.closed = True
                self.writer.close()


def _type_name(msg_class):
    module = msg_class.__module__.split('.')[0]
    return f'{module}/msg/{msg_class.__name__}'
