"""Every configuration rejects bad values with a ValueError that names the field."""

from dataclasses import replace

import pytest

from nnref.core.compensator import CompensatorConfig
from nnref.core.controller import ControllerConfig, ImpedanceGains, NominalModel
from nnref.core.friction import JointFriction
from nnref.core.laws.network import InputScaling, LearningConfig
from nnref.core.laws.paper import TrainingSignalConfig
from nnref.core.laws.pi import OuterLoopConfig
from nnref.core.model import TwoLinkParameters
from nnref.core.network import NetworkConfig
from nnref.core.plant import PlantConfig, SensorConfig
from nnref.core.trajectory import TaskConfig
from nnref.core.wall import Wall

NAN = float('nan')

# (config class, bad field values, regex the message must contain)
BAD = [
    (TwoLinkParameters, {'mass_model': 'cylinder'}, 'mass_model'),
    (TwoLinkParameters, {'link_lengths': (0.4, -0.1)}, 'link_lengths'),
    (TwoLinkParameters, {'link_lengths': (0.4,)}, 'link_lengths'),
    (TwoLinkParameters, {'link_masses': (0.0, 5.0)}, 'link_masses'),
    (TwoLinkParameters, {'gravity': -9.81}, 'gravity'),
    (JointFriction, {'viscous': (-1.0, 0.0)}, 'viscous'),
    (JointFriction, {'coulomb': (0.0, -0.5)}, 'coulomb'),
    (JointFriction, {'velocity_scale': 0.0}, 'velocity_scale'),
    (Wall, {'profile': 'wavy'}, 'profile'),
    (Wall, {'stiffness': -10000.0}, 'stiffness'),
    (Wall, {'stiffness': 0.0}, 'stiffness'),
    (Wall, {'stiffness': NAN}, 'stiffness'),
    (Wall, {'wavelength': 0.0}, 'wavelength'),
    (PlantConfig, {'period': 0.0}, 'period'),
    (PlantConfig, {'period': -0.005}, 'period'),
    (PlantConfig, {'substeps': 0}, 'substeps'),
    (PlantConfig, {'substeps': 2.5}, 'substeps'),
    (SensorConfig, {'force_noise_std': -0.1}, 'force_noise_std'),
    (SensorConfig, {'force_bias': (0.0,)}, 'force_bias'),
    (ImpedanceGains, {'position_mass': 0.0}, 'position_mass'),
    (ImpedanceGains, {'force_mass': -1.0}, 'force_mass'),
    (ImpedanceGains, {'position_damping': -20.0}, 'position_damping'),
    (ImpedanceGains, {'position_stiffness': -100.0}, 'position_stiffness'),
    (ImpedanceGains, {'force_damping': -100.0}, 'force_damping'),
    (ImpedanceGains, {'free_space_stiffness': -1.0}, 'free_space_stiffness'),
    (ImpedanceGains, {'free_space_stiffness': NAN}, 'free_space_stiffness'),
    (NominalModel, {'kind': 'neural'}, 'kind'),
    (NominalModel, {'inertia': (1.0, 0.0)}, 'inertia'),
    (ControllerConfig, {'contact_threshold': -0.5}, 'contact_threshold'),
    (ControllerConfig, {'torque_limit': (200.0, 0.0)}, 'torque_limit'),
    (NetworkConfig, {'hidden': 0}, 'hidden'),
    (NetworkConfig, {'inputs': 0}, 'inputs'),
    (NetworkConfig, {'outputs': 0, 'learning_rates': ()}, 'outputs'),
    (NetworkConfig, {'learning_rates': (1e-3,)}, 'learning.rates'),
    (NetworkConfig, {'learning_rates': (1e-3, -1e-3)}, 'learning.rates'),
    (NetworkConfig, {'momentum': 1.0}, 'momentum'),
    (NetworkConfig, {'momentum': -0.1}, 'momentum'),
    (NetworkConfig, {'init_scale': -0.1}, 'init_scale'),
    (TrainingSignalConfig, {'contact_signal': 'force_jerk'}, 'contact_signal'),
    (LearningConfig, {'tracker_gains': (0.004, -1.0)}, 'tracker_gains'),
    (LearningConfig, {'normalization': 0.0}, 'normalization'),
    (OuterLoopConfig, {'y_gains': (1.0,)}, 'y_gains'),
    (CompensatorConfig, {'method': 'oracle'}, 'method'),
    (NominalModel, {'inertia_scale': 0.0}, 'inertia_scale'),
    (NominalModel, {'bias_scale': -1.0}, 'bias_scale'),
    (InputScaling, {'force': 0.0}, 'force'),
    (InputScaling, {'error_rate': -0.05}, 'error_rate'),
    (CompensatorConfig, {'mode': 'adaptive'}, 'mode'),
    (CompensatorConfig, {'period': 0.0}, 'period'),
    (CompensatorConfig, {'network': NetworkConfig(inputs=4)}, 'network'),
    (TaskConfig, {'approach_duration': 0.0}, 'approach_duration'),
    (TaskConfig, {'frequency': -2.0}, 'frequency'),
    (TaskConfig, {'force_profile': 'wave'}, 'force_profile'),
    (TaskConfig, {'force_profile': 'steps', 'force_change': -30.0}, 'negative'),
    (Wall, {'slope': 0.2}, 'sloped'),
    (TaskConfig, {'desired_force': -20.0}, 'desired_force'),
]


@pytest.mark.parametrize('cls, kwargs, field', BAD,
                         ids=[f'{c.__name__}-{"-".join(k)}' for c, k, _ in BAD])
def test_bad_value_raises_value_error_naming_field(cls, kwargs, field):
    """Constructing the config with a bad value raises ValueError mentioning the field."""
    with pytest.raises(ValueError, match=field):
        cls(**kwargs)


@pytest.mark.parametrize('cls, kwargs, field', BAD[:6],
                         ids=[c.__name__ for c, _, _ in BAD[:6]])
def test_replace_revalidates(cls, kwargs, field):
    """dataclasses.replace() runs the same validation (configs are frozen dataclasses)."""
    with pytest.raises(ValueError, match=field):
        replace(cls(), **kwargs)


def test_defaults_are_valid_and_paper_values():
    """The default configuration constructs and carries the paper's numbers (Sec. V)."""
    arm, wall, gains = TwoLinkParameters(), Wall(), ImpedanceGains()
    assert arm.link_lengths == (0.4, 0.4) and arm.link_masses == (5.0, 5.0)
    assert wall.stiffness == 10000.0
    assert PlantConfig().period == 0.005
    assert (gains.position_stiffness, gains.position_damping) == (100.0, 20.0)
    assert (gains.force_mass, gains.force_damping) == (1.0, 100.0)
    assert TaskConfig().desired_force == 20.0
    net = NetworkConfig()
    assert (net.hidden, net.momentum) == (6, 0.9)
    CompensatorConfig()
    ControllerConfig()
