"""Write rosbag2-style MCAP files with the mcap library (no rclpy, no rosbag2).

Profile 'ros2', schemas 'ros2msg' with the full definition text, message encoding 'cdr',
channel metadata 'offered_qos_profiles', chunked and compressed, with statistics and summary.

Faults: a time outside MCAP's unsigned 64-bit nanoseconds (a stamp before 1970) is refused
before it reaches the mcap writer (``BagTimeError``), so it can neither crash a write nor
poison the statistics that ``finish()`` writes. A failed write (a full disk) cuts the file back
to the end of its last complete write, a record boundary, closes it and raises
``BagWriteError``: the file is then cleanly truncated, every message of its complete chunks
readable front to back (``nnref.analysis.reader``), only the open chunk lost.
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
TIME_LIMIT_NS = 1 << 64
"""MCAP times are unsigned 64-bit nanoseconds: valid log and publish times are [0, 2^64)."""


class BagExistsError(FileExistsError):
    """The output bag exists and overwriting was not asked for."""


class BagTimeError(ValueError):
    """A log or publish time outside MCAP's range (a stamp before 1970); nothing was written."""


class BagWriteError(OSError):
    """Writing the bag failed (e.g. a full disk); the file is closed, cut back to a boundary.

    The file ends after its last complete write; ``lost`` messages (the open chunk) are not in
    it.
    """

    def __init__(self, error, path, lost):
        """Keep the OS error's errno and text, the file and the number of lost messages."""
        super().__init__(error.errno, error.strerror or str(error))
        self.path = path
        self.lost = lost

    def __str__(self):
        """One line: what failed, what the file holds now."""
        return (f'cannot write {self.path}: {self.strerror}; recording stopped, the bag ends '
                f'after its last complete chunk ({self.lost} messages of the open chunk lost)')


def valid_time_ns(value):
    """Say whether an integer time [ns] can be an MCAP log or publish time."""
    return 0 <= value < TIME_LIMIT_NS


class _UnbufferedFile:
    """A file whose writes reach the OS at once, so finished chunks survive a SIGKILL.

    The mcap writer hands over whole records (a chunk with its message indexes, the summary)
    per write, so the end of the last complete write is a record boundary; a failed write is
    cut back to it (``ftruncate`` also works on a full disk) and the error raised.
    """

    def __init__(self, path, overwrite):
        self._file = open(path, 'wb' if overwrite else 'xb', buffering=0)
        self.complete = 0  # bytes up to the end of the last complete write
        self.writes = 0  # complete non-empty writes so far

    def write(self, data):
        view = memoryview(data)
        try:
            while view:
                written = self._file.write(view)
                view = view[written:]
        except OSError:
            self._file.truncate(self.complete)
            self._file.seek(self.complete)
            raise
        if data:
            self.complete += len(data)
            self.writes += 1
        return len(data)

    def tell(self):
        return self._file.tell()

    def flush(self):
        self._file.flush()

    def close(self):
        self._file.close()


def leading_time(cdr):
    """Return (sec, nanosec) of the time at the start of a CDR payload (Header or Time first).

    None for a payload too short to hold one. The graph's nodes judge a sample by it before
    they read the rest.
    """
    if len(cdr) < 12:
        return None
    return struct.unpack_from('<iI' if cdr[1] & 1 else '>iI', cdr, 4)


def stamp_ns(cdr):
    """Return the time stamp at the start of a CDR payload (Header or Time first) in ns."""
    time = leading_time(cdr)
    return None if time is None else time[0] * 1_000_000_000 + time[1]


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
        try:
            self._writer.start(profile=PROFILE, library=LIBRARY)
        except OSError:
            self._file.close()
            raise
        self._schemas = {}
        self._channels = {}
        self._encoders = {}
        self.counts = {}
        self.finished = False
        self._pending = 0  # messages added since the last complete write to the file
        self.lost = 0
        """Messages counted in ``counts`` (handed to the writer) that are not in the file."""

    def _guarded(self, operation, *args, **kwargs):
        """Run a mcap writer operation; a failed write closes the bag and raises BagWriteError.

        With chunking, the first non-empty write of an operation is the chunk holding every
        pending message; once it is in the file, those messages are safe.
        """
        writes = self._file.writes
        try:
            return operation(*args, **kwargs)
        except OSError as error:
            self.finished = True
            self.lost = 0 if self._file.writes != writes else self._pending
            self._file.close()
            raise BagWriteError(error, self.path, self.lost) from None
        finally:
            if self._file.writes != writes:
                self._pending = 0

    def add_channel(self, topic, type_name, offered_qos_profiles='', type_hash=None):
        """Register a topic with its type's schema and metadata; return the channel id."""
        if topic in self._channels:
            return self._channels[topic]
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            text = definitions.message_definition(type_name)
            schema_id = self._guarded(self._writer.register_schema, type_name, 'ros2msg',
                                      text.encode())
            self._schemas[type_name] = schema_id
        metadata = {'offered_qos_profiles': offered_qos_profiles}
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        channel_id = self._guarded(
            self._writer.register_channel, topic=topic, message_encoding='cdr',
            schema_id=schema_id, metadata=metadata)
        self._channels[topic] = channel_id
        self.counts[topic] = 0
        return channel_id

    def has_channel(self, topic):
        """Say whether the topic has a channel already."""
        return topic in self._channels

    def write(self, topic, data, log_time_ns, publish_time_ns=None, sequence=0):
        """Write one CDR message on a registered topic.

        Raises BagTimeError (nothing written) for a time outside [0, 2^64) ns and
        BagWriteError when the file cannot be written (the bag is then closed).
        """
        if self.finished:
            raise ValueError(f'{self.path}: the bag is finished; nothing more can be written')
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        for name, value in (('log', log_time), ('publish', publish_time)):
            if not valid_time_ns(value):
                raise BagTimeError(f"{topic}: {name} time {value} ns is outside MCAP's range "
                                   '[0, 2^64) ns (a stamp before 1970?)')
        self._pending += 1
        self.counts[topic] += 1
        self._guarded(self._writer.add_message, channel_id=self._channels[topic],
                      log_time=log_time, data=bytes(data), publish_time=publish_time,
                      sequence=sequence)

    def write_object(self, topic, type_name, message, log_time_ns=None):
        """Encode a message given as nested dicts/objects to CDR and write it (for tools, tests).

        The log time defaults to the message's leading stamp, else (no stamp, or one before
        1970) the wall clock.
        """
        from mcap_ros2._dynamic import serialize_dynamic  # pure-Python CDR encoder

        self.add_channel(topic, type_name)
        if type_name not in self._encoders:
            text = definitions.message_definition(type_name)
            self._encoders[type_name] = serialize_dynamic(type_name, text)[type_name]
        data = self._encoders[type_name](message)
        if log_time_ns is None:
            stamp = stamp_ns(data) if definitions.first_field_is_stamp(type_name) else None
            log_time_ns = stamp if stamp is not None and valid_time_ns(stamp) else \
                time.time_ns()
        self.write(topic, data, log_time_ns)
        return data

    def flush(self):
        """Close the open chunk and hand it to the OS (readable after a crash).

        Raises BagWriteError when the file cannot be written (the bag is then closed).
        """
        if not self.finished:
            self._guarded(self._writer.flush)

    def finish(self):
        """Write the last chunk, indexes, statistics and summary and close the file.

        Raises BagWriteError when the file cannot be written: it then ends after its last
        complete write (the last chunk, if that got written, is kept; the summary is missing).
        """
        if self.finished:
            return
        self._guarded(self._writer.finish)
        self.finished = True
        self._file.close()

    def __enter__(self):
        """Use as a context manager: finish on exit."""
        return self

    def __exit__(self, *exc_info):
        """Finish the file."""
        self.finish()
