"""ROS parameters derived from the configuration dataclasses (``nnref.core.schema``).

A node declares the leaves of its configuration classes (``declare_config``): every leaf
becomes a read-only ROS parameter with the field's description, unit and range in its
``ParameterDescriptor``, its value is checked against the same spec, and the configuration
object is built from the values. Nothing here lists a parameter: the dataclass field is the one
place it is declared.
"""

import math
import re

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.parameter import Parameter

from nnref.core import schema

CLIP = 200
"""Characters of a value or key an error line quotes at most (``clip``)."""
UNKNOWN_SHOWN = 5
"""Unknown parameters an error line names at most."""


class ConfigurationError(ValueError):
    """A parameter value that the node cannot start with (the message is one line)."""


def clip(text, limit=CLIP):
    """Return ``text`` (str of anything) cut to ``limit`` characters, saying how long it was."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f'{text[:limit]}... ({len(text)} characters)'


def _clipped(message, value):
    """Return an error message with the value's repr in it clipped (a 10 MB string value)."""
    shown = repr(value)
    return message.replace(shown, clip(shown)) if len(shown) > CLIP else message


def descriptor(leaf):
    """Return the ParameterDescriptor advertised for a schema leaf."""
    spec, default = leaf.spec, leaf.default
    d = ParameterDescriptor(name=leaf.name, description=spec.text(), read_only=spec.read_only)
    constraints = []
    bounded = spec.low is not None or spec.high is not None
    if isinstance(default, float) and bounded:
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if spec.low is None else float(spec.low),
            to_value=math.inf if spec.high is None else float(spec.high), step=0.0)]
    elif isinstance(default, int) and not isinstance(default, bool) and bounded:
        d.integer_range = [IntegerRange(
            from_value=-2**63 if spec.low is None else int(spec.low),
            to_value=2**63 - 1 if spec.high is None else int(spec.high), step=1)]
    elif bounded:
        constraints.append(f'each element in {spec.range_text()}')
    if (spec.open_low or spec.open_high) and not constraints:
        constraints.append(f'in {spec.range_text()}')
    if spec.choices:
        constraints.append('one of: ' + ', '.join(spec.choices))
    if isinstance(default, tuple) and spec.length:
        constraints.append(f'{spec.length} elements')
    d.additional_constraints = '; '.join(constraints)
    return d


def _ros_default(default):
    if default == ():
        # rclpy types an empty list as a byte array; an empty list of strings has no value.
        return Parameter.Type.STRING_ARRAY
    return list(default) if isinstance(default, tuple) else default


def declare_config(node, cls, prefix=''):
    """Declare every leaf of configuration class ``cls`` on ``node``; return the instance.

    Raises ConfigurationError with one clear line for a wrong type, a value out of range or
    an inconsistent configuration.
    """
    values = {}
    for leaf in schema.leaves(cls, prefix):
        where = f"parameter '{leaf.name}'"
        try:
            param = node.declare_parameter(leaf.name, _ros_default(leaf.default),
                                           descriptor(leaf))
        except InvalidParameterTypeException as exc:
            raise ConfigurationError(
                f'{where} has the wrong type: expected {_type_name(leaf.default)} like '
                f'{leaf.default!r} ({exc.__class__.__name__}); write doubles with a decimal '
                'point, e.g. 100.0') from None
        except InvalidParameterValueException as exc:
            found = re.search(r'Invalid parameter value \((.*?)\)', str(exc), re.DOTALL)
            value = clip(found.group(1)) if found else '?'
            raise ConfigurationError(f'{where} = {value} is out of range '
                                     f'{leaf.spec.range_text()} ({leaf.spec.text()})') from None
        except ParameterException as exc:
            raise ConfigurationError(f'{where}: {clip(str(exc).splitlines()[0])}') from None
        value = leaf.default if param.value is None else param.value  # an empty list
        try:
            values[leaf.name] = schema.check_value(leaf.spec, value, where, leaf.default)
        except ValueError as exc:
            raise ConfigurationError(_clipped(str(exc), value)) from None
    try:
        return schema.build(cls, values, prefix)
    except ValueError as exc:
        raise ConfigurationError(str(exc).splitlines()[0]) from None


def reject_unknown(node, known):
    """Raise ConfigurationError naming parameters given to ``node`` that it does not declare.

    known: extra names that are fine without a declaration (e.g. ``use_sim_time``).
    rclpy silently ignores an override of a parameter nobody declares; a misspelt name in a
    parameter file or a ``-p`` argument would then run the node with the default.
    """
    # rclpy keeps what the parameter files, -p arguments and parameter_overrides gave this
    # node in Node._parameter_overrides and has no public accessor for it (Jazzy).
    given = node._parameter_overrides
    unknown = sorted(n for n in given if n not in known and not node.has_parameter(n))
    if unknown:
        shown = ', '.join(clip(n) for n in unknown[:UNKNOWN_SHOWN])
        more = f' and {len(unknown) - UNKNOWN_SHOWN} more' if len(unknown) > UNKNOWN_SHOWN \
            else ''
        raise ConfigurationError(
            f"unknown parameter{'s' if len(unknown) > 1 else ''} {shown}{more} "
            '(a typo in a parameter file or a -p argument?)')


def _type_name(default):
    if isinstance(default, bool):
        return 'a bool'
    if isinstance(default, tuple):
        return 'a list of doubles' if all(isinstance(v, float) for v in default) else \
            'a list of strings'
    return {float: 'a double', int: 'an integer', str: 'a string'}[type(default)]
