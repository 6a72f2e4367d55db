"""Parameters of the compensator node and their mapping onto CompensatorConfig.

Defaults come from the core dataclasses, so ROS defaults and ROS-free defaults cannot drift
apart; ``config/*.yaml`` repeats them for users to edit.
"""

from nnref.core.compensator import (
    CompensatorConfig,
    CONTACT_SIGNALS,
    InputScaling,
    MODES,
    TrainingSignalConfig,
)
from nnref.core.envelope import EnvelopeConfig, FALLBACKS
from nnref.core.model import TwoLinkParameters
from nnref.core.network import NetworkConfig
from nnref.nodes.common_params import BIG, timing_params
from nnref.nodes.parameters import Param

_net, _train, _scale, _comp = (NetworkConfig(), TrainingSignalConfig(), InputScaling(),
                               CompensatorConfig())
_env = EnvelopeConfig()

COMPENSATOR_PARAMS = timing_params() + [
    Param('kinematics.link_lengths', tuple(_comp.kinematics.link_lengths),
          'link lengths for the forward kinematics of the measured joints [m]', low=1e-3,
          high=10.0, length=2),
    Param('mode', _comp.mode, 'learn, frozen (no learning) or off (raw trajectory passes)',
          choices=MODES),
    Param('network.hidden', _net.hidden, 'hidden units', low=1, high=1000),
    Param('network.learning_rates', tuple(_net.learning_rates), 'eta per output '
          '[phi_p, phi_f] (eq. 25)', low=0.0, high=BIG, length=2),
    Param('network.momentum', _net.momentum, 'alpha (eq. 25)', low=0.0, high=0.999999),
    Param('network.init_scale', _net.init_scale, 'initial weights in [-s, s]', low=0.0,
          high=100.0),
    Param('network.seed', _net.seed, 'seed of the initial weights', low=0, high=2**31 - 1),
    Param('training.position_mass', _train.position_mass, 'M of v_p', low=1e-6, high=BIG),
    Param('training.position_damping', _train.position_damping, 'B of v_p', low=0.0, high=BIG),
    Param('training.position_stiffness', _train.position_stiffness, 'K of v_p', low=0.0,
          high=BIG),
    Param('training.force_mass', _train.force_mass, 'm of v_f', low=1e-6, high=BIG),
    Param('training.force_damping', _train.force_damping, 'b of v_f', low=0.0, high=BIG),
    Param('training.free_space_stiffness', _train.free_space_stiffness, 'k of v_f, free space',
          low=0.0, high=BIG),
    Param('training.contact_signal', _train.contact_signal, 'v_f in contact: eq. 19 or 22',
          choices=CONTACT_SIGNALS),
    Param('training.rate_gain', _train.rate_gain, "gain of the force-rate term of 'force_pd' "
          '[s]', low=0.0, high=BIG),
    Param('training.free_space_scale', _train.free_space_scale, 'scale of v_f in free space',
          low=1e-9, high=BIG),
    Param('training.acceleration_terms', _train.acceleration_terms,
          'include finite-difference acceleration errors in v'),
    Param('scaling.position', _scale.position, 'input scale of y_d [m]', low=1e-12, high=BIG),
    Param('scaling.velocity', _scale.velocity, 'input scale of yd_d [m/s]', low=1e-12, high=BIG),
    Param('scaling.acceleration', _scale.acceleration, 'input scale of ydd_d [m/s^2]',
          low=1e-12, high=BIG),
    Param('scaling.force', _scale.force, 'input scale of F_d - F_e [N]', low=1e-12, high=BIG),
    Param('scaling.error', _scale.error, 'input scale of eps [m]', low=1e-12, high=BIG),
    Param('scaling.error_rate', _scale.error_rate, 'input scale of eps_dot [m/s]', low=1e-12,
          high=BIG),
    Param('contact_threshold', _comp.contact_threshold, 'contact when F_x exceeds it [N]',
          low=0.0, high=BIG),
    Param('weights.load_path', '', 'warm start: JSON weights to load at start ("" = none)'),
    Param('weights.save_path', '', 'JSON file to save the weights to at exit ("" = none)'),
    Param('envelope.max_correction', tuple(_env.max_correction), 'bounds of |phi_p| [m] and '
          '|phi_f| [m or m/s]', low=1e-9, high=BIG, length=2, read_only=True),
    Param('envelope.max_rate', tuple(_env.max_rate), 'largest change of phi_p, phi_f per '
          'control step', low=1e-9, high=BIG, length=2, read_only=True),
    Param('envelope.max_weight_norm', _env.max_weight_norm, 'weight norm above which the '
          'network has diverged', low=1e-9, high=BIG, read_only=True),
    Param('envelope.fallback', _env.fallback, 'after divergence: last_good weights (frozen) '
          'or pass_through the raw trajectory', choices=FALLBACKS, read_only=True),
    Param('sensor_timeout', 2.0, "wall time without /joint_states before 'inputs lost' is "
          'reported [s]', low=0.01, high=3600.0, read_only=True),
]


def compensator_config(v):
    """Build a CompensatorConfig from the values of COMPENSATOR_PARAMS."""
    return CompensatorConfig(
        mode=v['mode'],
        network=NetworkConfig(hidden=v['network.hidden'],
                              learning_rates=v['network.learning_rates'],
                              momentum=v['network.momentum'],
                              init_scale=v['network.init_scale'], seed=v['network.seed']),
        training=TrainingSignalConfig(
            position_mass=v['training.position_mass'],
            position_damping=v['training.position_damping'],
            position_stiffness=v['training.position_stiffness'],
            force_mass=v['training.force_mass'], force_damping=v['training.force_damping'],
            free_space_stiffness=v['training.free_space_stiffness'],
            contact_signal=v['training.contact_signal'],
            acceleration_terms=v['training.acceleration_terms'],
            free_space_scale=v['training.free_space_scale'],
            rate_gain=v['training.rate_gain']),
        scaling=InputScaling(position=v['scaling.position'], velocity=v['scaling.velocity'],
                             acceleration=v['scaling.acceleration'], force=v['scaling.force'],
                             error=v['scaling.error'], error_rate=v['scaling.error_rate']),
        contact_threshold=v['contact_threshold'],
        kinematics=TwoLinkParameters(link_lengths=v['kinematics.link_lengths']),
        period=v['period'],
        envelope=EnvelopeConfig(max_correction=v['envelope.max_correction'],
                                max_rate=v['envelope.max_rate'],
                                max_weight_norm=v['envelope.max_weight_norm'],
                                fallback=v['envelope.fallback']))
