"""Declare ROS parameters once, with descriptions and ranges, and read them with checks."""

from dataclasses import dataclass
import math
import re
from typing import Any, Optional, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)


class ConfigurationError(ValueError):
    """A parameter value that the node cannot start with (the message is one line)."""


@dataclass(frozen=True)
class Param:
    """Specification of one parameter.

    The ROS type follows the default: float -> double, bool, int -> integer, str -> string,
    tuple of floats -> double array. ``low``/``high`` bound numbers (element-wise for arrays),
    ``choices`` restricts strings.
    """

    name: str
    default: Any
    description: str
    low: Optional[float] = None
    high: Optional[float] = None
    choices: Optional[Sequence[str]] = None
    length: Optional[int] = None
    read_only: bool = True  # nodes read their configuration once, at start-up

    def descriptor(self):
        """Return the ParameterDescriptor advertised for this parameter."""
        d = ParameterDescriptor(name=self.name, description=self.description,
                                read_only=self.read_only)
        constraints = []
        if isinstance(self.default, float) and (self.low is not None or self.high is not None):
            d.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if self.low is None else float(self.low),
                to_value=math.inf if self.high is None else float(self.high), step=0.0)]
        elif (isinstance(self.default, int) and not isinstance(self.default, bool)
              and (self.low is not None or self.high is not None)):
            d.integer_range = [IntegerRange(
                from_value=-2**63 if self.low is None else int(self.low),
                to_value=2**63 - 1 if self.high is None else int(self.high), step=1)]
        elif self.low is not None or self.high is not None:
            constraints.append(f'each element in [{self.low}, {self.high}]')
        if self.choices:
            constraints.append('one of: ' + ', '.join(self.choices))
        if self.length:
            constraints.append(f'{self.length} elements')
        d.additional_constraints = '; '.join(constraints)
        return d

    def check(self, value):
        """Return ``value`` converted to the Python type of the default, or raise."""
        where = f"parameter '{self.name}'"
        if isinstance(self.default, tuple):
            value = tuple(float(v) for v in value)
            if self.length is not None and len(value) != self.length:
                raise ConfigurationError(f'{where} needs {self.length} values, got {len(value)}')
            numbers = value
        else:
            numbers = (value,) if isinstance(value, (int, float)) and not isinstance(
                value, bool) else ()
        for v in numbers:
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigurationError(f'{where} = {value!r} is not finite')
            too_low = self.low is not None and v < self.low
            if too_low or (self.high is not None and v > self.high):
                raise ConfigurationError(
                    f'{where} = {value!r} is out of range [{self.low}, {self.high}] '
                    f'({self.description})')
        if self.choices is not None and value not in self.choices:
            raise ConfigurationError(
                f"{where} = {value!r} is not one of {', '.join(self.choices)}")
        return value


def declare_and_read(node, specs):
    """Declare every parameter of ``specs`` on ``node`` and return {name: checked value}.

    Raises ConfigurationError with one clear line for a wrong type or value.
    """
    values = {}
    for spec in specs:
        default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        try:
            param = node.declare_parameter(spec.name, default, spec.descriptor())
        except InvalidParameterTypeException as exc:
            raise ConfigurationError(
                f"parameter '{spec.name}' has the wrong type: expected "
                f'{_type_name(spec.default)} like {spec.default!r} ({exc.__class__.__name__}); '
                'write doubles with a decimal point, e.g. 100.0') from None
        except InvalidParameterValueException as exc:
            found = re.search(r'Invalid parameter value \((.*?)\)', str(exc))
            value = found.group(1) if found else '?'
            raise ConfigurationError(
                f"parameter '{spec.name}' = {value} is out of range [{spec.low}, {spec.high}] "
                f'({spec.description})') from None
        except ParameterException as exc:
            reason = str(exc).splitlines()[0]
            raise ConfigurationError(f"parameter '{spec.name}': {reason}") from None
        values[spec.name] = spec.check(param.value)
    return values


def _type_name(default):
    if isinstance(default, bool):
        return 'a bool'
    if isinstance(default, tuple):
        return 'a list of doubles'
    return {float: 'a double', int: 'an integer', str: 'a string'}[type(default)]
