"""Parameters of the sealed controller node and their mapping onto ControllerConfig.

Defaults come from the core dataclasses, so ROS defaults and ROS-free defaults cannot drift
apart; ``config/*.yaml`` repeats them for users to edit.
"""

from nnref.core.controller import (
    ControllerConfig,
    ImpedanceGains,
    NOMINAL_MODEL_KINDS,
    NominalModel,
)
from nnref.nodes.common_params import arm_from, arm_params, BIG, timing_params
from nnref.nodes.parameters import Param

_gains, _model, _ctrl = ImpedanceGains(), NominalModel(), ControllerConfig()

CONTROLLER_PARAMS = timing_params() + arm_params('model.rigid_body', _model.rigid_body,
                                            'nominal model') + [
    Param('gains.position_mass', _gains.position_mass, 'M in y', low=1e-6, high=BIG),
    Param('gains.position_damping', _gains.position_damping, 'B in y (k_d)', low=0.0, high=BIG),
    Param('gains.position_stiffness', _gains.position_stiffness, 'K in y (k_p)', low=0.0,
          high=BIG),
    Param('gains.force_mass', _gains.force_mass, 'm in x', low=1e-6, high=BIG),
    Param('gains.force_damping', _gains.force_damping, 'b in x', low=0.0, high=BIG),
    Param('gains.free_space_stiffness', _gains.free_space_stiffness, 'k in x, free space',
          low=0.0, high=BIG),
    Param('model.kind', _model.kind, 'nominal model D-hat, h-hat', choices=NOMINAL_MODEL_KINDS),
    Param('model.inertia', tuple(_model.inertia), "constant diagonal D-hat of kind 'diagonal' "
          '[kg m^2]', low=1e-9, high=BIG, length=2),
    Param('contact_threshold', _ctrl.contact_threshold, 'contact when F_x exceeds it [N]',
          low=0.0, high=BIG),
    Param('torque_limit', tuple(_ctrl.torque_limit), 'per-joint torque saturation [N m]',
          low=1e-6, high=BIG, length=2, read_only=True),
    Param('lockstep.reference_timeout', 0.2, 'lockstep: wall time to wait for the reference '
          'of a step before holding the last valid one [s]', low=0.001, high=60.0,
          read_only=True),
]


def controller_config(v):
    """Build a ControllerConfig from the values of CONTROLLER_PARAMS."""
    return ControllerConfig(
        gains=ImpedanceGains(
            position_mass=v['gains.position_mass'], position_damping=v['gains.position_damping'],
            position_stiffness=v['gains.position_stiffness'], force_mass=v['gains.force_mass'],
            force_damping=v['gains.force_damping'],
            free_space_stiffness=v['gains.free_space_stiffness']),
        model=NominalModel(kind=v['model.kind'], rigid_body=arm_from(v, 'model.rigid_body'),
                           inertia=v['model.inertia']),
        contact_threshold=v['contact_threshold'], torque_limit=v['torque_limit'])
