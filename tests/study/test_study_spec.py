"""Study specs: designs expand as documented; a bad spec is one line naming the key, exit 2."""

import math

import pytest
from study_helpers import TINY, write_spec
import yaml

from nnref.core.scenarios import scenario, with_factors
from nnref.study.cli import main
from nnref.study.plan import plan_runs, REFERENCES
from nnref.study.spec import load_spec, parse_spec, SpecError

METHODS = {'network': {}}


def _spec(conditions, **top):
    return {'methods': METHODS, 'conditions': conditions, **top}


BAD = [
    (_spec([{'name': 'a'}], duraton=5.0), 'duraton: unknown key'),
    ({'conditions': [{'name': 'a'}]}, 'methods: missing (required)'),
    (_spec([]), 'conditions: needs a non-empty list'),
    (_spec([{'name': 'a'}, {'name': 'b', 'sweep': {'wall_stifness': [1.0]}}]),
     'conditions[1].sweep.wall_stifness: no such factor or parameter'),
    (_spec([{'name': 'a', 'sweep': {'wall_stiffness': [1000.0, -1.0]}}]),
     'conditions[0].sweep.wall_stiffness = -1.0: '),
    (_spec([{'name': 'a', 'set': {'plant.wall.stifness': 1.0}}]),
     'conditions[0].set.plant.wall.stifness: no such factor or parameter'),
    (_spec([{'name': 'a', 'points': [{'latency': 1}, {'y_centre': 'x'}]}]),
     'conditions[0].points[1].y_centre = '),
    (_spec([{'name': 'a', 'sample': {'n': 3, 'seed': 1,
                                     'factors': {'desired_force': {'gauss': [1, 2]}}}}]),
     'conditions[0].sample.factors.desired_force: needs one of uniform'),
    (_spec([{'name': 'a', 'sample': {'n': 3, 'factors': {}}}]),
     'conditions[0].sample.seed: missing'),
    (_spec([{'name': 'a'}, {'name': 'a'}]), "conditions[1].name: 'a' is used twice"),
    (_spec([{'name': 'a', 'sweep': {'seed': [1, 2]}}]),
     "conditions[0].sweep.seed: the seed is set by 'seeds'"),
    (_spec([{'name': 'a', 'sweep': {'latency': [1]}, 'product': {'latency': [2]}}]),
     'conditions[0]: give one of sweep, product, points, sample, not sweep and product'),
    (_spec([{'name': 'a', 'base': 'nominall'}]), "conditions[0].base: 'nominall' is not a preset"),
    (_spec([{'name': 'a', 'colour': 1}]), 'conditions[0].colour: unknown key'),
    (_spec([{'name': 'a', 'targets': {'force_rmss': 1.0}}]),
     'conditions[0].targets.force_rmss: unknown key'),
    (_spec([{'name': 'a', 'targets': {'force_rms': -1.0}}]),
     'conditions[0].targets.force_rms: Targets.force_rms = -1.0 is out of range'),
    (_spec([{'name': 'a'}], duration=0.1), 'duration: 0.1 s is outside'),
    (_spec([{'name': 'a'}], seeds=[1, 1]), 'seeds: a seed appears twice'),
    (_spec([{'name': 'a', 'sweep': {'wall_stiffness': {'logspace': [0.0, 10.0, 3]}}}]),
     'conditions[0].sweep.wall_stiffness.logspace: needs positive ends'),
    ({'methods': {'uncompensated': {}}, 'conditions': [{'name': 'a'}]},
     "methods.uncompensated: 'uncompensated' is the name of a reference run"),
    ({'methods': {'pi': 'fast'}, 'conditions': [{'name': 'a'}]},
     'methods.pi: needs a mapping'),
]


@pytest.mark.parametrize('data, message', BAD, ids=[m.split(':')[0] for _, m in BAD])
def test_bad_spec_names_the_key(data, message):
    """Each mistake is a SpecError whose one line starts with the key's location."""
    with pytest.raises(SpecError) as info:
        parse_spec(data)
    text = str(info.value)
    assert text.startswith(message), text
    assert '\n' not in text


@pytest.mark.parametrize('text, message', [
    ('methods: {network: {}}\nconditions:\n  - name: a\n    sweep: {wall_stifness: [1.0]}\n',
     'conditions[0].sweep.wall_stifness: no such factor or parameter'),
    ('methods: {network: {}}\nconditions: [\n', 'line '),
    ('methods: {network: {}}\nmethods: {none: {}}\nconditions: [{name: a}]\n',
     "line 2: duplicate key 'methods'"),
    ('- just\n- a list\n', 'spec: needs a mapping'),
])
def test_cli_bad_spec_is_one_line_exit_2(tmp_path, capsys, text, message):
    """The command prints 'study: error: <key>: <problem>' and nothing else, exit 2."""
    path = write_spec(tmp_path, text)
    with pytest.raises(SystemExit) as info:
        main([str(path), '--serial', '--output', str(tmp_path / 'out')])
    captured = capsys.readouterr()
    assert info.value.code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in captured.err, captured.err
    assert lines[0].startswith('study: error: ') and message in lines[0], lines[0]
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('argv, message', [
    (['--workers', '0'], '--workers needs a positive number'),
    (['--serial', '--scheduler', 'tcp://127.0.0.1:1'], 'not allowed with argument'),
    (['--publish', '--only', 'base'], '--publish needs the whole study'),
    (['--only', 'nosuch', '--serial'], "--only: no condition 'nosuch'"),
    (['--bogus'], 'unrecognized arguments: --bogus'),
])
def test_cli_bad_options_are_one_line_exit_2(tmp_path, capsys, argv, message):
    """Wrong options: one line, exit 2."""
    path = write_spec(tmp_path, TINY)
    with pytest.raises(SystemExit) as info:
        main([str(path), *argv])
    lines = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(lines) == 1, lines
    assert message in lines[0], lines[0]


def test_cli_missing_spec_file(tmp_path, capsys):
    """A spec that cannot be read is named."""
    with pytest.raises(SystemExit) as info:
        main([str(tmp_path / 'none.yaml')])
    line = capsys.readouterr().err.strip()
    assert info.value.code == 2 and line == (f"study: error: cannot read {tmp_path / 'none.yaml'}"
                                             ': No such file or directory')


def test_designs_expand_as_documented():
    """sweep: one factor at a time; product: every combination; points; samples; single."""
    spec = parse_spec(_spec([
        {'name': 'single'},
        {'name': 'sweep', 'sweep': {'wall_stiffness': [1000.0, 5000.0],
                                    'latency': [0, 1, 2]}},
        {'name': 'product', 'product': {'wall_stiffness': [1000.0, 5000.0],
                                        'latency': [0, 1, 2]}},
        {'name': 'points', 'set': {'noise_std': 0.5},
         'points': [{'latency': 1}, {'wall_slope': 0.1, 'latency': 2}]},
        {'name': 'spaced', 'sweep': {'wall_stiffness': {'logspace': [1000, 50000, 3]},
                                     'desired_force': {'linspace': [5, 50, 4]}}},
    ], seeds=[3, 4]))
    single, sweep, product, points, spaced = spec.conditions
    assert single.points == ((),) and single.scenarios == (with_factors(scenario('compensated'),
                                                                         {}),)
    assert sweep.points == ((('wall_stiffness', 1000.0),), (('wall_stiffness', 5000.0),),
                            (('latency', 0),), (('latency', 1),), (('latency', 2),))
    assert sweep.scenarios[1].plant.wall.stiffness == 5000.0 and sweep.scenarios[1].latency == 0
    assert len(product.points) == 6 and product.points[5] == (('wall_stiffness', 5000.0),
                                                              ('latency', 2))
    assert product.scenarios[5].plant.wall.stiffness == 5000.0
    assert points.varied == ('latency', 'wall_slope')
    assert points.scenarios[1].plant.wall.slope == 0.1
    assert all(s.plant.sensor.force_noise_std == 0.5 for s in points.scenarios)
    stiffness = [v for (k, v), in spaced.points if k == 'wall_stiffness']
    assert stiffness[0] == 1000.0 and stiffness[2] == 50000.0
    assert stiffness[1] == pytest.approx(math.sqrt(1000.0 * 50000.0))
    assert [v for (k, v), in spaced.points if k == 'desired_force'] == [5.0, 20.0, 35.0, 50.0]
    assert all(c.seeds == (3, 4) for c in spec.conditions)
    runs = plan_runs(spec)
    points_total = sum(len(c.points) for c in spec.conditions)
    assert len(runs) == points_total * 2 * (1 + len(REFERENCES))
    assert len({r.run_id for r in runs}) == len(runs)
    assert [r.order for r in runs] == sorted(r.order for r in runs)


def test_samples_are_seeded_and_within_their_ranges():
    """The same seed draws the same samples; another seed others; every value in range."""
    def sample(seed):
        factors = {'wall_stiffness': {'log_uniform': [1000.0, 50000.0]},
                   'desired_force': {'uniform': [5.0, 50.0]},
                   'latency': {'integers': [0, 2]},
                   'model_kind': {'choice': ['rigid_body', 'identity']}}
        spec = parse_spec(_spec([{'name': 'r', 'sample': {'n': 40, 'seed': seed,
                                                          'factors': factors}}]))
        return spec.conditions[0].points

    first, again, other = sample(7), sample(7), sample(8)
    assert first == again and first != other and len(first) == 40
    values = {k: [dict(p)[k] for p in first] for k in dict(first[0])}
    assert all(1000.0 <= v <= 50000.0 for v in values['wall_stiffness'])
    assert all(5.0 <= v <= 50.0 for v in values['desired_force'])
    assert set(values['latency']) == {0, 1, 2}
    assert set(values['model_kind']) == {'rigid_body', 'identity'}


def test_yaml_numbers_and_per_condition_settings(tmp_path):
    """1e-3 is a number (YAML 1.2); a condition's base, duration, seeds, targets apply."""
    text = """
methods:
  slow: {compensator.network.learning_rates: [1e-4, 7e-5]}
conditions:
  - name: a
    base: unknown_model_compensated
    duration: 180
    seeds: [9]
    targets: {force_ratio: 0.1, y_rms: 1e-3}
"""
    spec = load_spec(write_spec(tmp_path, text, 'mine.yaml'))
    assert spec.name == 'mine'
    c = spec.conditions[0]
    assert (c.base, c.duration, c.seeds) == ('unknown_model_compensated', 180.0, (9,))
    assert (c.targets.force_ratio, c.targets.y_rms, c.targets.force_rms) == (0.1, 1e-3, 0.5)
    run = next(r for r in plan_runs(spec) if r.method == 'slow')
    assert run.scenario.compensator.network.learning_rates == (1e-4, 7e-5)
    assert run.scenario.compensator.network.seed == 9 and run.scenario.plant.sensor.seed == 9


def test_method_that_does_not_apply_gives_error_runs_not_a_spec_error():
    """Overrides of a field the compensator lacks: the spec loads, those runs carry why."""
    spec = parse_spec({'methods': {'network': {}, 'future': {'compensator.no_such': 1}},
                       'conditions': [{'name': 'a'}, {'name': 'cell', 'base': 'uncertain'}]})
    runs = plan_runs(spec)
    future = [r for r in runs if r.method == 'future']
    assert future and all(r.scenario is None for r in future)
    assert future[0].error == ('compensator.no_such: no such factor or parameter '
                               '(compensator.no_such)')
    assert all(r.scenario is not None for r in runs if r.method != 'future')


def test_the_standard_suite_loads():
    """config/studies/robustness.yaml is a valid spec covering issues 12's and 21's factors."""
    from study_helpers import ROOT

    spec = load_spec(ROOT / 'config' / 'studies' / 'robustness.yaml')
    names = {c.name for c in spec.conditions}
    assert {'base', 'wall_stiffness', 'desired_force', 'force_profile', 'model_family',
            'friction', 'payload', 'tilt', 'wall_slope', 'wall_offset', 'noise', 'y_frequency',
            'y_amplitude', 'y_centre', 'approach_speed', 'latency', 'harsh', 'harsh_crossed',
            'hard', 'random', 'convergence', 'convergence_harsh'} <= names
    assert [m.name for m in spec.methods] == ['none', 'repetitive', 'network', 'pi',
                                              'pi_force', 'paper']
    assert all(c.seeds == (1, 2, 3, 4, 5) for c in spec.conditions)
    assert {c.duration for c in spec.conditions} == {5.0, 60.0}
    data = yaml.safe_load((ROOT / 'config' / 'studies' / 'robustness.yaml').read_text())
    stiffness = next(c for c in data['conditions'] if c['name'] == 'wall_stiffness')
    values = stiffness['sweep']['wall_stiffness']
    assert min(values) == 1000.0 and max(values) == 50000.0
    amplitude = next(c for c in data['conditions'] if c['name'] == 'y_amplitude')
    assert min(amplitude['sweep']['y_amplitude']) == 0.01
    latency = next(c for c in data['conditions'] if c['name'] == 'latency')
    assert max(latency['sweep']['latency']) == 3


def test_the_readme_example_spec_is_valid(tmp_path):
    """The spec shown in the README's Robustness study section loads."""
    from study_helpers import ROOT

    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    section = readme.split('## Robustness study', 1)[1]
    example = section.split('**A spec**', 1)[1].split('```yaml\n', 1)[1].split('```', 1)[0]
    spec = load_spec(write_spec(tmp_path, example))
    assert [c.name for c in spec.conditions] == ['stiffness', 'hard', 'chosen', 'random',
                                                 'drift']
    assert len(plan_runs(spec)) > 0
