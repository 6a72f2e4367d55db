"""Parameter files load into the nodes; bad values stop a node with one clear message."""

import os

import pytest
from rclpy.parameter import Parameter

from nnref.core.compensator import CompensatorConfig
from nnref.core.scenarios import scenario
from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.param_files import (
    config_dir,
    load_param_files,
    overrides_for,
    scenario_param_files,
)
from nnref.nodes.parameters import ConfigurationError
from nnref.nodes.plant_node import PlantNode
from nnref.nodes.trajectory_node import TrajectoryNode

NODES = {'plant': PlantNode, 'controller': ControllerNode, 'trajectory': TrajectoryNode,
         'compensator': CompensatorNode}


def _build(ros_context, name, overrides):
    node = NODES[name](context=ros_context, parameter_overrides=overrides)
    config = node.config
    node.destroy_node()
    return config


@pytest.mark.parametrize('name', sorted(NODES))
def test_node_file_loads_and_equals_core_defaults(ros_context, name):
    """config/<node>.yaml loads and repeats exactly the core's default configuration."""
    path = os.path.join(config_dir(), f'{name}.yaml')
    merged = load_param_files([path])
    assert merged[name], f'{path} has no parameters for {name}'
    with_file = _build(ros_context, name, overrides_for(name, merged))
    without = _build(ros_context, name, [])
    assert with_file == without


@pytest.mark.parametrize('scenario_name', ['nominal', 'uncertain', 'compensated'])
def test_scenario_files_equal_core_presets(ros_context, scenario_name):
    """The scenario overlays give the nodes exactly the core preset's configuration."""
    merged = load_param_files(scenario_param_files(scenario_name))
    preset = scenario(scenario_name)
    assert _build(ros_context, 'plant', overrides_for('plant', merged)) == preset.plant
    assert _build(ros_context, 'controller',
                  overrides_for('controller', merged)) == preset.controller
    assert _build(ros_context, 'trajectory', overrides_for('trajectory', merged)) == preset.task
    if preset.compensator is not None:
        assert _build(ros_context, 'compensator',
                      overrides_for('compensator', merged)) == preset.compensator


def test_uncertain_and_compensated_share_the_controller_file():
    """The sealed controller's configuration comes from the very same file in both."""
    unc = [f for f in scenario_param_files('uncertain') if 'scenarios' in f]
    comp = [f for f in scenario_param_files('compensated') if 'scenarios' in f]
    assert unc[0] == comp[0]
    merged_comp_only = load_param_files(comp[1:])
    assert 'controller' not in merged_comp_only and 'plant' not in merged_comp_only


@pytest.mark.parametrize('name, param, value, expected', [
    ('plant', 'wall.stiffness', -1.0, "'wall.stiffness' = -1.0 is out of range"),
    ('plant', 'period', 0.0, "'period' = 0.0 is out of range"),
    ('plant', 'wall.stiffness', 100, "'wall.stiffness' has the wrong type"),
    ('plant', 'wall.profile', 'wavy', "'wall.profile' = 'wavy' is not one of"),
    ('plant', 'friction.viscous', [1.0], "'friction.viscous' needs 2 values"),
    ('controller', 'gains.force_mass', 0.0, "'gains.force_mass' = 0.0 is out of range"),
    ('controller', 'model.kind', 'oracle', "'model.kind' = 'oracle' is not one of"),
    ('trajectory', 'task.period', -2.0, "'task.period' = -2.0 is out of range"),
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
    """A missing file, broken YAML and a file without ros__parameters are one-line errors."""
    broken = tmp_path / 'broken.yaml'
    broken.write_text('plant: [unclosed\n')
    flat = tmp_path / 'flat.yaml'
    flat.write_text('plant:\n  period: 0.005\n')
    for path, expected in ((tmp_path / 'none.yaml', 'cannot read parameter file'),
                           (broken, 'is not valid YAML'), (flat, 'has no ros__parameters')):
        with pytest.raises(ConfigurationError, match=expected):
            load_param_files([str(path)])


def test_default_compensator_is_the_papers_network():
    """Six hidden units and momentum 0.9 (paper Sec. IV) are the defaults."""
    config = CompensatorConfig()
    assert config.network.hidden == 6 and config.network.momentum == 0.9
