"""Read rosbag2-style MCAP files (this recorder's or rosbag2's) with the mcap library.

The file is read front to back with mcap's StreamReader, so a file without summary and footer
(a recorder killed with SIGKILL) still yields every message of its complete chunks; the result
then says it is truncated and how much was recovered. No rclpy: CDR is decoded by mcap_ros2
from the definitions embedded in the file.
"""

import dataclasses
import os

from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

MAGIC = b'\x89MCAP0\r\n'


class BagError(Exception):
    """The bag cannot be used: missing, not MCAP, undecodable or without needed topics."""


@dataclasses.dataclass
class Bag:
    """Decoded messages of one bag, per topic in log-time order."""

    path: str
    messages: dict
    """Topic -> list of (log_time_ns, decoded message)."""
    types: dict
    """Topic -> message type name ('pkg/msg/Type') of every channel in the file."""
    profile: str = ''
    truncated: bool = False
    recovered: int = 0
    """Messages read (all topics) when truncated; equal to the count otherwise."""
    last_log_time_ns: int = None
    problem: str = ''
    """Why reading stopped early (truncated files only)."""

    def truncation_note(self):
        """Return 'truncated: recovered N messages up to t=...' or '' for a complete file."""
        if not self.truncated:
            return ''
        until = 'the start' if self.last_log_time_ns is None else \
            f't={self.last_log_time_ns * 1e-9:.3f} s'
        return f'truncated: recovered {self.recovered} messages up to {until}'


def _check_file(path):
    if not os.path.exists(path):
        raise BagError(f'{path}: no such file')
    if os.path.isdir(path):
        raise BagError(f'{path}: is a directory, expected an .mcap file')
    try:
        with open(path, 'rb') as stream:
            magic = stream.read(len(MAGIC))
    except OSError as error:
        raise BagError(f'{path}: cannot read: {error.strerror}') from None
    if magic != MAGIC:
        raise BagError(f'{path}: not an MCAP file')


def read_bag(path, topics=None):
    """Read and decode the messages of a bag (all topics, or only those in topics)."""
    path = os.fspath(path)
    _check_file(path)
    wanted = None if topics is None else set(topics)
    schemas, channels, decoders = {}, {}, {}
    factory = DecoderFactory()
    bag = Bag(path=path, messages={}, types={})
    complete = False
    with open(path, 'rb') as stream:
        records = StreamReader(stream, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                complete = True
                break
            except Exception as error:  # noqa: B902 - any damage ends the readable part
                bag.problem = f'{type(error).__name__}: {error}'.strip(': ')
                break
            if isinstance(record, Header):
                bag.profile = record.profile
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
                schema = schemas.get(record.schema_id)
                bag.types[record.topic] = schema.name if schema else ''
            elif isinstance(record, Message):
                bag.recovered += 1
                bag.last_log_time_ns = max(bag.last_log_time_ns or 0, record.log_time)
                channel = channels.get(record.channel_id)
                if channel is None or (wanted is not None and channel.topic not in wanted):
                    continue
                decoded = _decode(record, channel, schemas, decoders, factory, path)
                bag.messages.setdefault(channel.topic, []).append((record.log_time, decoded))
            elif isinstance(record, Footer):
                complete = True
                break
    bag.truncated = not complete
    for entries in bag.messages.values():
        entries.sort(key=lambda entry: entry[0])
    return bag


def _decode(record, channel, schemas, decoders, factory, path):
    decoder = decoders.get(channel.id)
    if decoder is None:
        schema = schemas.get(channel.schema_id)
        try:
            decoder = factory.decoder_for(channel.message_encoding, schema)
        except Exception as error:  # noqa: B902 - report any schema problem in one line
            raise BagError(f'{path}: cannot decode {channel.topic}: {error}') from None
        if decoder is None:
            raise BagError(
                f'{path}: cannot decode {channel.topic}: encoding '
                f'{channel.message_encoding!r} is not ROS 2 CDR')
        decoders[channel.id] = decoder
    try:
        return decoder(record.data)
    except Exception as error:  # noqa: B902
        raise BagError(f'{path}: cannot decode a message on {channel.topic}: {error}') from None
