"""Write rosbag2-style MCAP files with the mcap library (no rclpy, no rosbag2).

Profile 'ros2', schemas 'ros2msg' with the full definition text, message encoding 'cdr',
channel metadata 'offered_qos_profiles', chunked and compressed, with statistics and summary.
"""

import os
import struct
import time

from mcap.writer import CompressionType, Writer

from nnref.bag import definitions

PROFILE = 'ros2'
LIBRARY = 'nnref-recorder'
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               'none': CompressionType.NONE}


class BagExistsError(FileExistsError):
    """The output bag exists and overwriting was not asked for."""


class _UnbufferedFile:
    """A file whose writes reach the OS at once, so finished chunks survive a SIGKILL."""

    def __init__(self, path, overwrite):
        self._file = open(path, 'wb' if overwrite else 'xb', buffering=0)

    def write(self, data):
        view = memoryview(data)
        while view:
            written = self._file.write(view)
            view = view[written:]
        return len(data)

    def tell(self):
        return self._file.tell()

    def flush(self):
        self._file.flush()

    def close(self):
        self._file.close()


def stamp_ns(cdr):
    """Return the time stamp at the start of a CDR payload (Header or Time first) in ns."""
    if len(cdr) < 12:
        return None
    fmt = '<iI' if cdr[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, cdr, 4)
    return sec * 1_000_000_000 + nanosec


class BagWriter:
    """One MCAP file being written; channels are added per topic, messages as CDR bytes."""

    def __init__(self, path, *, overwrite=False, compression='zstd', chunk_size=256 * 1024):
        """Create the file (refusing an existing one unless overwrite) and write the header."""
        if compression not in COMPRESSION:
            raise ValueError(
                f'compression must be one of {", ".join(COMPRESSION)}, not {compression!r}')
        self.path = os.path.abspath(path)
        parent = os.path.dirname(self.path)
        if os.path.isdir(self.path):
            raise BagExistsError(f'output {self.path} is a directory')
        if not overwrite and os.path.exists(self.path):
            raise BagExistsError(
                f'output {self.path} exists; set overwrite:=true or choose another path')
        os.makedirs(parent, exist_ok=True)
        try:
            self._file = _UnbufferedFile(self.path, overwrite)
        except FileExistsError as error:
            raise BagExistsError(f'output {self.path} exists') from error
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=COMPRESSION[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas = {}
        self._channels = {}
        self._encoders = {}
        self.counts = {}
        self.finished = False

    def add_channel(self, topic, type_name, offered_qos_profiles='', type_hash=None):
        """Register a topic with its type's schema and metadata; return the channel id."""
        if topic in self._channels:
            return self._channels[topic]
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            text = definitions.message_definition(type_name)
            schema_id = self._writer.register_schema(type_name, 'ros2msg', text.encode())
            self._schemas[type_name] = schema_id
        metadata = {'offered_qos_profiles': offered_qos_profiles}
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=schema_id, metadata=metadata)
        self._channels[topic] = channel_id
        self.counts[topic] = 0
        return channel_id

    def has_channel(self, topic):
        """Say whether the topic has a channel already."""
        return topic in self._channels

    def write(self, topic, data, log_time_ns, publish_time_ns=None, sequence=0):
        """Write one CDR message on a registered topic."""
        self._writer.add_message(
            channel_id=self._channels[topic], log_time=int(log_time_ns), data=bytes(data),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=sequence)
        self.counts[topic] += 1

    def write_object(self, topic, type_name, message, log_time_ns=None):
        """Encode a message given as nested dicts/objects to CDR and write it (for tools, tests).

        The log time defaults to the message's leading stamp, else the wall clock.
        """
        from mcap_ros2._dynamic import serialize_dynamic  # pure-Python CDR encoder

        self.add_channel(topic, type_name)
        if type_name not in self._encoders:
            text = definitions.message_definition(type_name)
            self._encoders[type_name] = serialize_dynamic(type_name, text)[type_name]
        data = self._encoders[type_name](message)
        if log_time_ns is None:
            stamp = stamp_ns(data) if definitions.first_field_is_stamp(type_name) else None
            log_time_ns = time.time_ns() if stamp is None else stamp
        self.write(topic, data, log_time_ns)
        return data

    def flush(self):
        """Close the open chunk and hand it to the OS (readable after a crash)."""
        if not self.finished:
            self._writer.flush()

    def finish(self):
        """Write the last chunk, indexes, statistics and summary and close the file."""
        if self.finished:
            return
        self.finished = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self):
        """Use as a context manager: finish on exit."""
        return self

    def __exit__(self, *exc_info):
        """Finish the file."""
        self.finish()
