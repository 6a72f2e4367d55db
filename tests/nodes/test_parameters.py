"""Parameter files load into the nodes; bad values stop a node with one clear message."""

import os

import pytest
from rclpy.parameter import Parameter
import yaml

from nnref.core.compensator import CompensatorConfig
from nnref.core.scenarios import scenario
from nnref.lockstep.spec import config_dir, node_class, node_param_files
from nnref.lockstep.topics import ENDPOINTS
from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.graph.config_files import files, node_leaves
from nnref.nodes.graph.in_process import run_graph
from nnref.nodes.recorder_node import RecorderNode
from nnref.nodes.runtime.parameters import ConfigurationError

NODES = {name: node_class(name) for name in ENDPOINTS}
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))


def _build(ros_context, name, files=()):
    """Build node ``name`` from parameter files, read by rclpy as in a process."""
    args = ['--ros-args'] + [a for f in files for a in ('--params-file', f)]
    node = NODES[name](context=ros_context, cli_args=args, use_global_arguments=False)
    config = node.config
    node.destroy_node()
    return config


def _flat(tree, prefix=''):
    out = {}
    for key, value in tree.items():
        out.update(_flat(value, f'{prefix}{key}.') if isinstance(value, dict)
                   else {prefix + key: value})
    return out


def _file_parameters(path):
    """Return {node: {dotted name: value}} of a parameter file (the test's own reading)."""
    with open(path, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    return {node: _flat(section['ros__parameters']) for node, section in data.items()}


def test_config_files_are_what_the_dataclasses_declare():
    """config/<node>.yaml equal what the schema writes (descriptions, units, defaults).

    A field added to a configuration dataclass without regenerating the files fails here
    (python -m nnref.nodes.graph.config_files config/).
    """
    for name, text in files().items():
        with open(os.path.join(config_dir(), name), encoding='utf-8') as f:
            assert f.read() == text, f'config/{name} is stale'


@pytest.mark.parametrize('name', sorted(NODES))
def test_node_files_load_and_equal_core_defaults(ros_context, name):
    """The node's file sets every parameter it declares, to the core's defaults."""
    path = os.path.join(config_dir(), f'{name}.yaml')
    given = _file_parameters(path)[name]
    assert set(given) == {leaf.name for leaf in node_leaves(NODES[name])}
    assert _build(ros_context, name, [path]) == _build(ros_context, name)


def test_recorder_file_declares_the_recorder_parameters():
    """config/recorder.yaml lists exactly the recorder's parameters, at their defaults."""
    given = _file_parameters(os.path.join(config_dir(), 'recorder.yaml'))['recorder']
    leaves = node_leaves(RecorderNode)
    assert set(given) == {leaf.name for leaf in leaves}
    assert all(given[leaf.name] in (leaf.default, list(leaf.default) if isinstance(
        leaf.default, tuple) else leaf.default) for leaf in leaves)


@pytest.mark.parametrize('scenario_name', ['nominal', 'uncertain', 'compensated',
                                           'unknown_model', 'unknown_model_compensated'])
def test_scenario_files_equal_core_presets(ros_context, scenario_name):
    """The scenario overlays give the nodes exactly the core preset's configuration."""
    preset = scenario(scenario_name)
    expected = {'plant': preset.plant, 'controller': preset.controller,
                'trajectory': preset.task, 'compensator': preset.compensator}
    for name, config in expected.items():
        if config is not None:
            built = _build(ros_context, name, node_param_files(name, scenario_name))
            assert built == config, name


def test_uncertain_and_compensated_share_the_controller_file():
    """The sealed controller's configuration comes from the very same files in both."""
    for cell, compensated in (('uncertain', 'compensated'),
                              ('unknown_model', 'unknown_model_compensated')):
        unc = node_param_files('controller', cell)
        comp = node_param_files('controller', compensated)
        assert comp[:len(unc)] == unc
        for path in comp[len(unc):]:
            assert set(_file_parameters(path)) == {'compensator'}


@pytest.mark.parametrize('name', sorted(NODES))
def test_unknown_parameter_is_refused(ros_context, name):
    """A misspelt parameter stops the node with one line naming it (rclpy would ignore it)."""
    with pytest.raises(ConfigurationError, match='unknown parameter wall.stifness') as info:
        NODES[name](context=ros_context,
                    parameter_overrides=[Parameter('wall.stifness', value=1.0)])
    assert '\n' not in str(info.value)


@pytest.mark.parametrize('name, param, value, expected', [
    ('plant', 'wall.stiffness', -1.0, "'wall.stiffness' = -1.0 is out of range"),
    ('plant', 'period', 0.0, "'period' = 0.0 is out of range"),
    ('plant', 'wall.stiffness', 100, "'wall.stiffness' has the wrong type"),
    ('plant', 'wall.profile', 'wavy', "'wall.profile' = 'wavy' is not one of"),
    ('plant', 'friction.viscous', [1.0], "'friction.viscous' needs 2 values"),
    ('controller', 'gains.force_mass', 0.0, "'gains.force_mass' = 0.0 is out of range"),
    ('controller', 'model.kind', 'oracle', "'model.kind' = 'oracle' is not one of"),
    ('trajectory', 'task.frequency', -2.0, "'task.frequency' = -2.0 is out of range"),
    ('controller', 'safety.reference.frame_id', '', 'frame_id must not be empty'),
    ('plant', 'wall.slope', 0.2, "needs profile 'sloped'"),
    ('controller', 'model.bias_scale', -1.0, "'model.bias_scale' = -1.0 is out of range"),
    ('compensator', 'network.momentum', 1.5, "'network.momentum' = 1.5 is out of range"),
    ('compensator', 'mode', 'maybe', "'mode' = 'maybe' is not one of"),
    ('compensator', 'network.learning_rates', 'fast', "'network.learning_rates' has the wrong"),
])
def test_bad_value_fails_with_one_clear_line(ros_context, name, param, value, expected):
    """Negative stiffness, zero period, wrong type, unknown choice: one line naming it."""
    with pytest.raises(ConfigurationError) as info:
        NODES[name](context=ros_context, parameter_overrides=[Parameter(param, value=value)])
    message = str(info.value)
    assert expected in message
    assert '\n' not in message


def test_weights_warm_start_file_errors_are_clear(ros_context, tmp_path):
    """A missing or malformed weights file stops the compensator with one line."""
    bad = tmp_path / 'weights.json'
    bad.write_text('{"w1": 3}')
    for path in (str(tmp_path / 'missing.json'), str(bad)):
        with pytest.raises(ConfigurationError) as info:
            CompensatorNode(context=ros_context, parameter_overrides=[
                Parameter('weights.load_path', value=path)])
        assert path in str(info.value) and '\n' not in str(info.value)


def test_bad_parameter_files_are_reported(tmp_path):
    """A missing file, broken YAML, a misspelt parameter: one line from the in-process graph.

    The in-process graph hands its files to rclpy as the processes do (one reader).
    """
    broken = tmp_path / 'broken.yaml'
    broken.write_text('plant: [unclosed\n')
    typo = tmp_path / 'typo.yaml'
    typo.write_text('plant:\n  ros__parameters:\n    wall:\n      stifness: 1.0\n')
    for path, expected in ((tmp_path / 'none.yaml', 'cannot read parameter file'),
                           (broken, "Couldn't parse params file"),
                           (typo, "unknown parameter 'wall.stifness' for node plant")):
        with pytest.raises(ConfigurationError, match=expected) as info:
            run_graph('nominal', 0.05, param_files=[str(path)], timeout=30.0)
        assert '\n' not in str(info.value)


def test_default_compensator_is_the_papers_network():
    """Six hidden units and momentum 0.9 (paper Sec. IV) are the defaults."""
    config = CompensatorConfig()
    assert config.network.hidden == 6 and config.network.momentum == 0.9


def test_the_readme_example_error_is_what_the_node_prints():
    """The README's example of a bad value is the line the node prints for it, to the letter."""
    import re
    import subprocess

    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as f:
        found = re.search(r"`((\w+): error: parameter '([\w.]+)' = (\S+) is out of range [^`]*)`",
                          f.read())
    assert found, 'the README has no example of an out-of-range parameter'
    line, node, name, value = found.groups()
    done = subprocess.run(['ros2', 'run', 'nnref', node, '--ros-args', '-p', f'{name}:={value}'],
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip() == line
