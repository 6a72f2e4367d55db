"""Study specification: a YAML file of conditions x methods x seeds, validated up front.

Format (every key is optional unless marked required; unknown keys are refused)::

    name: robustness              # default: the file's stem
    description: one line
    duration: 5.0                 # seconds of sim time per run (default 5.0)
    seeds: [1, 2, 3, 4, 5]        # the 'seed' factor: network weights and sensor noise
    base: compensated             # preset of nnref.core.scenarios (default compensated)
    targets: {force_rms: 0.5}     # thresholds of the verdict (nnref.study.verdict.Targets)
    methods:                      # required: what is compared, each a set of overrides
      none: {compensator.mode: 'off'}
      network: {}                 # the condition as it is
      frozen: {compensator.network.learning_rates: [0.0, 0.0]}
    conditions:                   # required, a list
      - name: stiffness           # required, unique
        sweep: {wall_stiffness: {logspace: [1000, 50000, 5]}}   # one factor at a time
      - name: hard
        set: {latency: 2}         # fixed factors of this condition
        product: {noise_std: [0.0, 1.0], desired_force: [5, 50]}  # every combination
      - name: chosen
        points: [{wall_offset: 0.01, y_frequency: 1.0}, {wall_slope: 0.2}]
      - name: random
        sample: {n: 20, seed: 3, factors: {wall_stiffness: {log_uniform: [1000, 50000]},
                                           latency: {integers: [0, 2]}}}
        seeds: [1]                # per-condition seeds, duration, base and targets
        duration: 180.0

A factor is a name of ``nnref.core.scenarios.FACTORS`` or a dotted path into the scenario
(``compensator.network.learning_rates``). Values: a list, ``{linspace: [lo, hi, n]}`` or
``{logspace: [lo, hi, n]}``; samples draw ``uniform``, ``log_uniform``, ``integers`` (both ends
included) or ``choice`` from a seeded generator. A method's overrides are applied last, on top
of the condition and the seed (``compensator: null`` removes the compensator); a method whose
overrides do not apply to a condition gives error rows there, not a spec error (methods may name
fields that only a newer compensator has).

The run count (points x seeds x methods and reference runs) is computed from the spec's shape
first, before any point or scenario is built: a spec of more runs than ``max_runs`` is refused at
once (a product of 10,008,000 runs was still being built after 30 s at 1.4 GB). Then every
condition point is built: a wrong key or value is a ``SpecError`` naming it, e.g.
``conditions[3].sweep.wall_stifness: no such factor or parameter``.
"""

from dataclasses import dataclass, replace
import math
import os
import random
import re
from typing import Callable

import yaml

from nnref.core.scenarios import scenario, SCENARIO_NAMES, with_factors
from nnref.core.schema import replace_path
from nnref.study.verdict import Targets

TOP_KEYS = ('name', 'description', 'duration', 'seeds', 'base', 'targets', 'methods',
            'conditions')
CONDITION_KEYS = ('name', 'description', 'base', 'set', 'sweep', 'product', 'points', 'sample',
                  'seeds', 'duration', 'targets')
DESIGNS = ('sweep', 'product', 'points', 'sample')
SAMPLE_KEYS = ('n', 'seed', 'factors')
DISTRIBUTIONS = ('uniform', 'log_uniform', 'integers', 'choice')
RESERVED_METHODS = ('uncompensated', 'nominal')
NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_-]*$')
DEFAULT_DURATION = 5.0
MIN_DURATION = 1.0
MAX_DURATION = 3600.0
MAX_RUNS = 100_000
"""Runs a study may have unless asked for more (``--max-runs``): the standard suite has 3030."""


class SpecError(ValueError):
    """A bad study specification: one line that names the key."""


@dataclass(frozen=True)
class Method:
    """A compared method: name and its overrides ((factor or dotted path, value), ...)."""

    name: str
    overrides: tuple


@dataclass(frozen=True)
class Condition:
    """One condition of the study: a base, fixed factors and the points that vary it.

    fixed: ((factor, value), ...) of ``set``; varied: the factor names its points vary, in
    spec order; points: per point ((factor, value), ...); scenarios: the scenario of each
    point (base + fixed + point, before seed and method); design: single, sweep, product,
    points or sample.
    """

    name: str
    description: str
    base: str
    fixed: tuple
    varied: tuple
    points: tuple
    scenarios: tuple
    seeds: tuple
    duration: float
    targets: Targets
    design: str


@dataclass(frozen=True)
class StudySpec:
    """A validated study: its methods and conditions."""

    name: str
    description: str
    methods: tuple
    conditions: tuple

    def only(self, names):
        """Return the study restricted to the conditions ``names`` (SpecError if unknown)."""
        _check_only(names, [c.name for c in self.conditions])
        return replace(self, conditions=tuple(c for c in self.conditions if c.name in names))


def _check_only(names, known):
    for name in names:
        if name not in known:
            raise SpecError(f"--only: no condition {name!r} (conditions: {', '.join(known)})")


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads 1e-3 as a float (YAML 1.2) and refuses duplicate keys."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?[0-9][0-9_]*(\.[0-9_]*)?[eE][-+]?[0-9]+$'), list('-+0123456789'))


def _mapping(loader, node, deep=False):
    keys = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in keys:
            raise SpecError(f'line {key_node.start_mark.line + 1}: duplicate key {key!r}')
        keys.add(key)
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def load_spec(path, *, only=None, max_runs=None):
    """Read and validate the study file ``path``; return a StudySpec (SpecError if bad).

    only, max_runs: see ``parse_spec``.
    """
    try:
        with open(path, encoding='utf-8') as f:
            text = f.read()
    except OSError as exc:
        raise SpecError(f'cannot read {path}: {exc.strerror}') from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f'line {mark.line + 1}: ' if mark is not None else ''
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise SpecError(f'{path}: {where}{problem}') from None
    except SpecError as exc:
        raise SpecError(f'{path}: {exc}') from None
    stem = os.path.splitext(os.path.basename(path))[0]
    return parse_spec(data, default_name=stem, only=only, max_runs=max_runs)


def parse_spec(data, default_name='study', *, only=None, max_runs=None):
    """Validate a study given as plain data (the parsed YAML); return a StudySpec.

    only: the names of the conditions to keep (the others are checked but not built);
    max_runs: refuse a study of more runs (counted before anything is built).
    """
    _keys(data, TOP_KEYS, '', required=('methods', 'conditions'))
    name = _name(data.get('name', default_name), 'name')
    description = _text(data.get('description', ''), 'description')
    duration = _duration(data.get('duration', DEFAULT_DURATION), 'duration')
    seeds = _seeds(data.get('seeds', [1]), 'seeds')
    base = _base(data.get('base', 'compensated'), 'base')
    targets = _targets(Targets(), data.get('targets', {}), 'targets')
    methods = _methods(data['methods'])
    conditions = data['conditions']
    if not isinstance(conditions, list) or not conditions:
        raise SpecError('conditions: needs a non-empty list of conditions')
    drafts = []
    for index, item in enumerate(conditions):
        d = _draft(item, f'conditions[{index}]', duration, seeds, base, targets)
        if d.name in [other.name for other in drafts]:
            raise SpecError(f'conditions[{index}].name: {d.name!r} is used twice')
        drafts.append(d)
    if only is not None:
        _check_only(only, [d.name for d in drafts])
        drafts = [d for d in drafts if d.name in only]
    _check_run_count(drafts, len(methods) + len(RESERVED_METHODS), max_runs)
    return StudySpec(name, description, methods, tuple(d.build() for d in drafts))


def _check_run_count(drafts, roles, max_runs):
    """Refuse more than ``max_runs`` runs, naming the largest condition (nothing built yet)."""
    counts = [d.count * len(d.seeds) * roles for d in drafts]
    if max_runs is None or sum(counts) <= max_runs:
        return
    largest = max(range(len(drafts)), key=counts.__getitem__)
    d = drafts[largest]
    raise SpecError(f'the study has {sum(counts)} runs, more than {max_runs} (--max-runs); '
                    f'the largest condition is {d.where} {d.name!r}: {d.count} points x '
                    f'{len(d.seeds)} seeds x {roles} runs')


def _keys(data, allowed, where, required=()):
    if not isinstance(data, dict):
        raise SpecError(f"{where or 'spec'}: needs a mapping, got {_show(data)}")
    for key in data:
        if key not in allowed:
            raise SpecError(f"{_at(where, key)}: unknown key (known: {', '.join(allowed)})")
    for key in required:
        if key not in data:
            raise SpecError(f'{_at(where, key)}: missing (required)')


def _at(where, key):
    return f'{where}.{key}' if where else str(key)


def _show(value):
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + '...'


def _name(value, where):
    if not isinstance(value, str) or not NAME.match(value):
        raise SpecError(f'{where}: needs a name of letters, digits, _ and - (starting with a '
                        f'letter), got {_show(value)}')
    return value


def _text(value, where):
    if not isinstance(value, str):
        raise SpecError(f'{where}: needs a string, got {_show(value)}')
    return value


def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or \
            not math.isfinite(value):
        raise SpecError(f'{where}: needs a finite number, got {_show(value)}')
    return value


def _duration(value, where):
    value = float(_number(value, where))
    if not MIN_DURATION <= value <= MAX_DURATION:
        raise SpecError(f'{where}: {value!r} s is outside [{MIN_DURATION}, {MAX_DURATION}] s')
    return value


def _seeds(value, where):
    if not isinstance(value, list) or not value:
        raise SpecError(f'{where}: needs a non-empty list of integers, got {_show(value)}')
    for index, seed in enumerate(value):
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2 ** 31:
            raise SpecError(f'{where}[{index}]: needs an integer in [0, 2^31), got '
                            f'{_show(seed)}')
    if len(set(value)) != len(value):
        raise SpecError(f'{where}: a seed appears twice')
    return tuple(value)


def _base(value, where):
    if value not in SCENARIO_NAMES:
        raise SpecError(f"{where}: {_show(value)} is not a preset (one of "
                        f"{', '.join(SCENARIO_NAMES)})")
    return value


def _targets(targets, data, where):
    _keys(data, [f for f in Targets.__dataclass_fields__], where)
    for key, value in data.items():
        try:
            targets = replace_path(targets, key, value)
        except ValueError as exc:
            raise SpecError(f'{where}.{key}: {exc}') from None
    return targets


def _methods(data):
    if not isinstance(data, dict) or not data:
        raise SpecError('methods: needs a mapping of method names to overrides')
    methods = []
    for name, overrides in data.items():
        where = f'methods.{name}'
        _name(name, where)
        if name in RESERVED_METHODS:
            raise SpecError(f'{where}: {name!r} is the name of a reference run')
        overrides = {} if overrides is None else overrides
        if not isinstance(overrides, dict):
            raise SpecError(f'{where}: needs a mapping of factors or dotted paths to values, '
                            f'got {_show(overrides)}')
        for key in overrides:
            if not isinstance(key, str) or not key:
                raise SpecError(f'{where}: {_show(key)} is not a factor or dotted path')
        methods.append(Method(name, tuple(overrides.items())))
    return tuple(methods)


def apply_factor(s, key, value, where):
    """Return scenario ``s`` with one factor applied; SpecError naming ``where`` if bad."""
    if key == 'seed':
        raise SpecError(f"{where}: the seed is set by 'seeds', not as a factor")
    try:
        return with_factors(s, {key: value})
    except ValueError as exc:
        message = str(exc)
        rest = message[len(key):] if message.startswith(key) else f': {message}'
        if rest.startswith(': no such factor'):
            rest = ': no such factor or parameter'
        raise SpecError(f'{where}{rest}') from None


def _values(data, where):
    if isinstance(data, list):
        if not data:
            raise SpecError(f'{where}: needs at least one value')
        return list(data)
    if isinstance(data, dict) and len(data) == 1 and next(iter(data)) in ('linspace',
                                                                         'logspace'):
        kind, args = next(iter(data.items()))
        where = f'{where}.{kind}'
        if not isinstance(args, list) or len(args) != 3:
            raise SpecError(f'{where}: needs [low, high, count]')
        low, high = _number(args[0], where), _number(args[1], where)
        count = args[2]
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 1000:
            raise SpecError(f'{where}: the count needs an integer in [1, 1000], got '
                            f'{_show(count)}')
        if kind == 'logspace':
            if low <= 0 or high <= 0:
                raise SpecError(f'{where}: needs positive ends')
            return _spaced(math.log(low), math.log(high), count, math.exp, low, high)
        return _spaced(low, high, count, float, low, high)
    raise SpecError(f'{where}: needs a list of values, {{linspace: [lo, hi, n]}} or '
                    f'{{logspace: [lo, hi, n]}}, got {_show(data)}')


def _spaced(low, high, count, transform, first, last):
    if count == 1:
        return [float(first)]
    inner = [transform(low + (high - low) * i / (count - 1)) for i in range(1, count - 1)]
    return [float(first)] + inner + [float(last)]


def _draw(rng, spec, where):
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise SpecError(f"{where}: needs one of {', '.join(DISTRIBUTIONS)}, e.g. "
                        f'{{uniform: [0.0, 1.0]}}, got {_show(spec)}')
    kind, args = next(iter(spec.items()))
    where = f'{where}.{kind}'
    if kind == 'choice':
        if not isinstance(args, list) or not args:
            raise SpecError(f'{where}: needs a non-empty list')
        return lambda: args[rng.randrange(len(args))]
    if not isinstance(args, list) or len(args) != 2:
        raise SpecError(f'{where}: needs [low, high]')
    low, high = _number(args[0], where), _number(args[1], where)
    if low > high:
        raise SpecError(f'{where}: low {low!r} is above high {high!r}')
    if kind == 'integers':
        if not all(isinstance(a, int) and not isinstance(a, bool) for a in args):
            raise SpecError(f'{where}: needs integer ends')
        return lambda: rng.randint(low, high)
    if kind == 'log_uniform':
        if low <= 0:
            raise SpecError(f'{where}: needs positive ends')
        return lambda: math.exp(rng.uniform(math.log(low), math.log(high)))
    return lambda: rng.uniform(low, high)


def _design(data, where):
    """Return (design, varied factors, point count, a function that builds the points)."""
    designs = [d for d in DESIGNS if d in data]
    if len(designs) > 1:
        raise SpecError(f"{where}: give one of {', '.join(DESIGNS)}, not {' and '.join(designs)}")
    if not designs:
        return 'single', (), 1, lambda: [()]
    design = designs[0]
    where = f'{where}.{design}'
    body = data[design]
    if design == 'points':
        if not isinstance(body, list) or not body:
            raise SpecError(f'{where}: needs a non-empty list of {{factor: value}} mappings')
        varied = []
        for index, point in enumerate(body):
            if not isinstance(point, dict) or not point:
                raise SpecError(f'{where}[{index}]: needs a {{factor: value}} mapping')
            varied += [k for k in point if k not in varied]
        return design, tuple(varied), len(body), lambda: [
            [((k, v), f'{where}[{i}].{k}') for k, v in p.items()] for i, p in enumerate(body)]
    if design == 'sample':
        _keys(body, SAMPLE_KEYS, where, required=SAMPLE_KEYS)
        n, seed, factors = body['n'], body['seed'], body['factors']
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100000:
            raise SpecError(f'{where}.n: needs an integer in [1, 100000], got {_show(n)}')
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise SpecError(f'{where}.seed: needs an integer, got {_show(seed)}')
        if not isinstance(factors, dict) or not factors:
            raise SpecError(f'{where}.factors: needs a mapping of factors to distributions')
        rng = random.Random(seed)
        draws = {k: _draw(rng, v, f'{where}.factors.{k}') for k, v in factors.items()}
        return design, tuple(factors), n, lambda: [
            [((k, draw()), f'{where}.factors.{k}') for k, draw in draws.items()]
            for _ in range(n)]
    if not isinstance(body, dict) or not body:
        raise SpecError(f'{where}: needs a mapping of factors to values')
    values = {k: _values(v, f'{where}.{k}') for k, v in body.items()}
    if design == 'sweep':
        return design, tuple(body), sum(map(len, values.values())), lambda: [
            [((k, v), f'{where}.{k}')] for k, vs in values.items() for v in vs]

    def product():
        points = [[]]
        for k, vs in values.items():
            points = [p + [((k, v), f'{where}.{k}')] for p in points for v in vs]
        return points
    return design, tuple(body), math.prod(map(len, values.values())), product


@dataclass(frozen=True)
class _Draft:
    """A condition checked but not built: its settings, point count and point builder."""

    where: str
    name: str
    description: str
    base: str
    fixed: dict
    design: str
    varied: tuple
    count: int
    points: Callable
    seeds: tuple
    duration: float
    targets: Targets

    def build(self):
        """Return the Condition: every point and its scenario built (SpecError naming one)."""
        s = scenario(self.base)
        for key, value in self.fixed.items():
            s = apply_factor(s, key, value, f'{self.where}.set.{key}')
        points = self.points()
        scenarios = []
        for point in points:
            p = s
            for (key, value), at in point:
                p = apply_factor(p, key, value, at)
            scenarios.append(p)
        return Condition(self.name, self.description, self.base, tuple(self.fixed.items()),
                         self.varied, tuple(tuple(kv for kv, _ in point) for point in points),
                         tuple(scenarios), self.seeds, self.duration, self.targets,
                         self.design)


def _draft(data, where, duration, seeds, base, targets):
    _keys(data, CONDITION_KEYS, where, required=('name',))
    name = _name(data['name'], f'{where}.name')
    description = _text(data.get('description', ''), f'{where}.description')
    base = _base(data.get('base', base), f'{where}.base')
    duration = _duration(data.get('duration', duration), f'{where}.duration')
    seeds = _seeds(data['seeds'], f'{where}.seeds') if 'seeds' in data else seeds
    targets = _targets(targets, data.get('targets', {}), f'{where}.targets')
    fixed = data.get('set', {})
    if not isinstance(fixed, dict):
        raise SpecError(f'{where}.set: needs a mapping of factors to values')
    design, varied, count, points = _design(data, where)
    return _Draft(where, name, description, base, fixed, design, varied, count, points, seeds,
                  duration, targets)
