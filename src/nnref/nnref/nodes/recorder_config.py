"""Configuration of the recorder node, read from its declared parameters."""

import dataclasses

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from nnref.bag.topics import DEFAULT_RECORDED_TOPICS, JOINT_STATES
from nnref.bag.writer import COMPRESSION


class RecorderConfigError(ValueError):
    """A recorder parameter has a value the recorder cannot work with."""


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """What the recorder records, where, and how the file is written."""

    output: str = ''
    overwrite: bool = False
    topics: tuple = DEFAULT_RECORDED_TOPICS
    queue_depth: int = 1000
    compression: str = 'zstd'
    chunk_size: int = 256 * 1024
    flush_period: float = 1.0
    wait_for_publishers: tuple = ()

    def __post_init__(self):
        """Check the values; raise RecorderConfigError with one line naming the problem."""
        if not self.topics:
            raise RecorderConfigError('topics is empty: nothing to record')
        for topic in self.topics:
            if not topic or ' ' in topic:
                raise RecorderConfigError(f'topics holds an invalid topic name {topic!r}')
        if self.compression not in COMPRESSION:
            raise RecorderConfigError(
                f'compression must be one of {", ".join(COMPRESSION)}, '
                f'not {self.compression!r}')
        if self.queue_depth < 1:
            raise RecorderConfigError('queue_depth must be at least 1')
        if self.chunk_size < 1024:
            raise RecorderConfigError('chunk_size must be at least 1024 bytes')
        if self.flush_period <= 0.0:
            raise RecorderConfigError('flush_period must be positive')
        for topic in self.wait_for_publishers:
            if topic not in self.topics or topic == JOINT_STATES:
                raise RecorderConfigError(
                    f'wait_for_publishers holds {topic!r}: only recorded topics other than '
                    f'{JOINT_STATES} can be waited for')


def _descriptor(description, param_type, *, integer_range=None, float_range=None):
    descriptor = ParameterDescriptor(description=description, type=param_type)
    if integer_range is not None:
        descriptor.integer_range = [IntegerRange(
            from_value=integer_range[0], to_value=integer_range[1], step=0)]
    if float_range is not None:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float_range[0], to_value=float_range[1], step=0.0)]
    return descriptor


def declare_recorder_parameters(node, defaults=None):
    """Declare the recorder's parameters on a node (defaults from a config); return the config."""
    defaults = defaults or RecorderConfig()
    values = {
        'output': node.declare_parameter('output', defaults.output, _descriptor(
            'Path of the .mcap file to write; empty: nnref_<date>_<time>.mcap in the '
            'working directory. Parent folders are created.', ParameterType.PARAMETER_STRING)),
        'overwrite': node.declare_parameter('overwrite', defaults.overwrite, _descriptor(
            'Replace an existing file at output (otherwise refuse to start).',
            ParameterType.PARAMETER_BOOL)),
        'topics': node.declare_parameter('topics', list(defaults.topics), _descriptor(
            'Topics to record. Interface topics have known types; others are subscribed '
            'once a publisher shows their type.', ParameterType.PARAMETER_STRING_ARRAY)),
        'queue_depth': node.declare_parameter('queue_depth', defaults.queue_depth, _descriptor(
            'History depth of each reliable subscription (keep_last).',
            ParameterType.PARAMETER_INTEGER, integer_range=(1, 100000))),
        'compression': node.declare_parameter('compression', defaults.compression, _descriptor(
            'Chunk compression: zstd, lz4 or none.', ParameterType.PARAMETER_STRING)),
        'chunk_size': node.declare_parameter('chunk_size', defaults.chunk_size, _descriptor(
            'Uncompressed chunk size in bytes before a chunk is written.',
            ParameterType.PARAMETER_INTEGER, integer_range=(1024, 1 << 30))),
        'flush_period': node.declare_parameter('flush_period', defaults.flush_period,
                                               _descriptor(
            'Seconds (wall clock) between forced chunk writes: at most this much is lost '
            'on SIGKILL.', ParameterType.PARAMETER_DOUBLE, float_range=(0.01, 3600.0))),
        'wait_for_publishers': node.declare_parameter(
            'wait_for_publishers',
            list(defaults.wait_for_publishers) or Parameter.Type.STRING_ARRAY, _descriptor(
                f'Recorded topics that must each have a matched publisher before {JOINT_STATES} '
                'is subscribed (a lockstep plant, which counts its subscribers, then starts '
                'only once the recorder hears every node); empty: subscribe all at once.',
                ParameterType.PARAMETER_STRING_ARRAY)),
    }
    values = {name: parameter.value for name, parameter in values.items()}
    values['topics'] = tuple(values['topics'] or ())
    values['wait_for_publishers'] = tuple(values['wait_for_publishers'] or ())  # unset: none
    return RecorderConfig(**values)
