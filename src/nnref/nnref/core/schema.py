"""Configuration declared once: a dataclass field carries its description, unit and range.

Every configuration of nnref is a frozen dataclass whose fields are declared with ``param``
(a leaf: a number, a bool, a string or a tuple of them) or ``section`` (a nested configuration
dataclass). From that one declaration come

- the validation (``check``, called by each dataclass's ``__post_init__``): ranges, choices,
  lengths, finiteness, with a one-line ``ValueError`` naming the field;
- the flat, dotted parameter names and their specifications (``leaves``), from which the ROS
  layer derives its ``ParameterDescriptor``s (``nnref.nodes.runtime.parameters``);
- the configuration object built from flat values (``build``) and changed along dotted paths
  (``replace_path``), which the study runner and the scenario factors use.

Adding a parameter is adding the field (and its YAML line); nothing else lists it. This module
is ROS-free (the idea of PickNikRobotics' generate_parameter_library, in plain Python).
"""

from dataclasses import dataclass, field, fields, is_dataclass, replace
import math
from typing import Any, Optional

SPEC = 'nnref.spec'
SECTION = 'nnref.section'


@dataclass(frozen=True)
class Spec:
    """What a leaf parameter is: its meaning, unit and admissible values.

    description: one phrase; unit: SI unit ('' for dimensionless); low/high: inclusive bounds
    of numbers (element-wise for tuples), ``open_low``/``open_high`` make them exclusive;
    choices: the
    admissible strings; length: the number of elements of a tuple (None: any); item: the
    element type of a tuple (float or str); integer: an int parameter; read_only: fixed once
    a node runs (every nnref node reads its configuration once, at start-up).
    """

    description: str
    unit: str = ''
    low: Optional[float] = None
    high: Optional[float] = None
    open_low: bool = False
    open_high: bool = False
    choices: Optional[tuple] = None
    length: Optional[int] = None
    item: Any = float
    read_only: bool = True

    def text(self):
        """Return the description with its unit, e.g. 'wall stiffness K_e [N/m]'."""
        return f'{self.description} [{self.unit}]' if self.unit else self.description

    def range_text(self):
        """Return the admissible range as text, e.g. '(0.0, 1e9]'."""
        low = '-inf' if self.low is None else repr(float(self.low))
        high = 'inf' if self.high is None else repr(float(self.high))
        return f"{'(' if self.open_low else '['}{low}, {high}{')' if self.open_high else ']'}"


def param(default, description, *, unit='', low=None, high=None, open_low=False,
          open_high=False, choices=None, length=..., item=float, read_only=True):
    """Declare a leaf field: its default and its ``Spec`` (see there).

    A tuple of numbers has the length of its default unless ``length`` says otherwise (None:
    any length).
    """
    if length is ...:
        length = len(default) if isinstance(default, tuple) and item is float else None
    spec = Spec(description, unit, low, high, open_low, open_high,
                tuple(choices) if choices else None, length, item, read_only)
    return field(default=default, metadata={SPEC: spec})


def same_as(cls, name):
    """Declare a leaf field as the leaf ``name`` of dataclass ``cls`` is declared.

    Its default and its ``Spec`` are written once, there (a value two configurations hold).
    """
    f = next((f for f in fields(cls) if f.name == name and spec_of(f)), None)
    if f is None:
        raise ValueError(f'{cls.__name__} has no leaf parameter {name!r}')
    return field(default=f.default, metadata=f.metadata)


def section(cls, description='', *, flatten=False):
    """Declare a nested configuration field (a dataclass with a default constructor).

    flatten: its leaves are named without this field's name as prefix (a node whose whole
    parameter set is one configuration plus a few options).
    """
    return field(default_factory=cls, metadata={SECTION: (description, flatten)})


def spec_of(f):
    """Return the ``Spec`` of a dataclass field, or None when it is not a leaf parameter."""
    return f.metadata.get(SPEC)


def _kind(spec, default):
    if isinstance(default, bool):
        return bool
    if isinstance(default, tuple):
        return tuple
    return type(default)


def check_value(spec, value, where, default):
    """Return ``value`` converted to the type of ``default`` if it satisfies ``spec``.

    Raises ValueError naming ``where`` (one line). ints are accepted for float parameters and
    converted (YAML and JSON write 1000 for 1000.0); bools are never numbers.
    """
    kind = _kind(spec, default)
    if kind is tuple:
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise ValueError(f'{where} needs a list, got {value!r}')
        value = tuple(value)
        if spec.length is not None and len(value) != spec.length:
            raise ValueError(f'{where} needs {spec.length} values, got {len(value)}')
        if spec.item is str:
            if not all(isinstance(v, str) for v in value):
                raise ValueError(f'{where} needs a list of strings, got {value!r}')
            return value
        value = tuple(_number(v, float, where) for v in value)
        numbers = value
    elif kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f'{where} needs true or false, got {value!r}')
        return value
    elif kind is str:
        if not isinstance(value, str):
            raise ValueError(f'{where} needs a string, got {value!r}')
        numbers = ()
    else:
        value = _number(value, kind, where)
        numbers = (value,)
    for v in numbers:
        if not math.isfinite(v):
            raise ValueError(f'{where} = {value!r} is not finite')
        below = spec.low is not None and (v <= spec.low if spec.open_low else v < spec.low)
        above = spec.high is not None and (v >= spec.high if spec.open_high else v > spec.high)
        if below or above:
            raise ValueError(f'{where} = {value!r} is out of range {spec.range_text()} '
                             f'({spec.text()})')
    if spec.choices is not None and value not in spec.choices:
        raise ValueError(f"{where} = {value!r} is not one of {', '.join(spec.choices)}")
    return value


def _number(value, kind, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{where} needs a number, got {value!r}')
    if kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f'{where} needs an integer, got {value!r}')
        return int(value)
    return float(value)


def check(instance):
    """Validate (and normalize) every leaf of a configuration dataclass instance.

    Called first in each configuration's ``__post_init__``. Raises ValueError naming the
    class and field.
    """
    name = type(instance).__name__
    for f in fields(instance):
        spec = spec_of(f)
        if spec is None:
            continue
        value = getattr(instance, f.name)
        checked = check_value(spec, value, f'{name}.{f.name}', f.default)
        if checked is not value:
            object.__setattr__(instance, f.name, checked)


@dataclass(frozen=True)
class Leaf:
    """One flat parameter of a configuration tree: dotted name, spec, default."""

    name: str
    spec: Spec
    default: Any


def leaves(cls, prefix=''):
    """Return the ``Leaf`` of every parameter of configuration class ``cls``, depth first."""
    out = []
    for f in fields(cls):
        spec = spec_of(f)
        if spec is not None:
            out.append(Leaf(prefix + f.name, spec, f.default))
        elif SECTION in f.metadata:
            flatten = f.metadata[SECTION][1]
            out += leaves(f.default_factory, prefix if flatten else f'{prefix}{f.name}.')
    return out


def build(cls, values, prefix=''):
    """Return ``cls`` built from flat ``values`` {dotted name: value} (missing: defaults)."""
    kwargs = {}
    for f in fields(cls):
        if spec_of(f) is not None:
            if prefix + f.name in values:
                kwargs[f.name] = values[prefix + f.name]
        elif SECTION in f.metadata:
            flatten = f.metadata[SECTION][1]
            kwargs[f.name] = build(f.default_factory, values,
                                   prefix if flatten else f'{prefix}{f.name}.')
    return cls(**kwargs)


def flat_values(instance, prefix=''):
    """Return {dotted name: value} of every leaf of a configuration instance."""
    out = {}
    for f in fields(instance):
        value = getattr(instance, f.name)
        if spec_of(f) is not None:
            out[prefix + f.name] = value
        elif SECTION in f.metadata:
            flatten = f.metadata[SECTION][1]
            out.update(flat_values(value, prefix if flatten else f'{prefix}{f.name}.'))
    return out


def replace_path(instance, path, value):
    """Return a copy of a dataclass tree with the field at dotted ``path`` set to ``value``.

    Every level is validated again (its ``__post_init__``). Raises KeyError naming the first
    unknown part of the path. A nested dataclass field may be None (an optional part, e.g.
    a scenario without compensator): setting below it raises KeyError too.
    """
    head, _, rest = path.partition('.')
    if not is_dataclass(instance) or head not in {f.name for f in fields(instance)}:
        raise KeyError(head)
    if not rest:
        return replace(instance, **{head: value})
    child = getattr(instance, head)
    if child is None:
        raise KeyError(f'{head} (not present)')
    try:
        return replace(instance, **{head: replace_path(child, rest, value)})
    except KeyError as exc:
        raise KeyError(f'{head}.{exc.args[0]}') from None
