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
from nnref.core.protective_stop import ProtectiveStopConfig
from nnref.core.reference_guard import RECOVERY_MODES, ReferenceGuardConfig
from nnref.core.supervisor import SafetyConfig
from nnref.nodes.common_params import arm_from, arm_params, BIG, timing_params
from nnref.nodes.parameters import Param

_gains, _model, _ctrl = ImpedanceGains(), NominalModel(), ControllerConfig()
_ref, _stop, _safety = ReferenceGuardConfig(), ProtectiveStopConfig(), SafetyConfig()
R = 'safety.reference.'
S = 'safety.stop.'

# Safety limits are read-only: nothing may loosen them while the robot runs.
SAFETY_PARAMS = [
    Param(R + 'frame_id', _ref.frame_id, 'frame every reference must be given in',
          read_only=True),
    Param(R + 'max_missed_steps', _ref.max_missed_steps, 'consecutive steps without a valid '
          "reference before the 'reference lost' fault latches", low=1, high=100000,
          read_only=True),
    Param(R + 'recovery', _ref.recovery, "after 'reference lost': auto (follow fresh "
          'references again) or latch (hold until restart)', choices=RECOVERY_MODES,
          read_only=True),
    Param(R + 'recovery_steps', _ref.recovery_steps, 'consecutive fresh references that end '
          "'reference lost' (recovery auto)", low=1, high=100000, read_only=True),
    Param(R + 'max_step', _ref.max_step, 'largest reference position change per elapsed '
          'control step [m]', low=1e-9, high=BIG, read_only=True),
    Param(R + 'workspace_radius', tuple(_ref.workspace_radius), 'admissible annulus '
          '[r_min, r_max] around the base [m]', low=0.0, high=BIG, length=2, read_only=True),
    Param(R + 'workspace_box', tuple(_ref.workspace_box), 'admissible box '
          '[x_min, x_max, y_min, y_max] [m]', low=-BIG, high=BIG, length=4, read_only=True),
    Param(R + 'max_velocity', _ref.max_velocity, 'largest reference speed [m/s]', low=1e-9,
          high=BIG, read_only=True),
    Param(R + 'max_acceleration', _ref.max_acceleration, 'largest reference acceleration '
          '[m/s^2]', low=1e-9, high=BIG, read_only=True),
    Param(R + 'max_lead_steps', _ref.max_lead_steps, 'references stamped more steps ahead of '
          'the sensor data are rejected', low=0, high=100000, read_only=True),
    Param(R + 'max_offset', _ref.max_offset, 'references farther than this from the measured '
          'tool position are rejected [m]', low=1e-6, high=BIG, read_only=True),
    Param(S + 'force_limit', _stop.force_limit, 'protective stop when |F_e| exceeds it [N]',
          low=1e-3, high=1000.0, read_only=True),
    Param(S + 'speed_limit', _stop.speed_limit, 'protective stop when the tool speed exceeds '
          'it [m/s]', low=1e-6, high=100.0, read_only=True),
    Param(S + 'hold_stiffness', _stop.hold_stiffness, 'Cartesian hold stiffness after a '
          'protective stop [N/m]', low=0.0, high=BIG, read_only=True),
    Param(S + 'hold_damping', _stop.hold_damping, 'Cartesian hold damping after a protective '
          'stop [N s/m]', low=0.0, high=BIG, read_only=True),
    Param(S + 'retreat', _stop.retreat, 'hold point set back against the force [m]', low=0.0,
          high=0.1, read_only=True),
    Param('safety.max_desired_force', _safety.max_desired_force, 'larger (or negative) '
          'target forces are rejected [N]', low=1e-3, high=1000.0, read_only=True),
]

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
    Param('lockstep.reference_timeout', 0.5, 'lockstep: wall time to wait for the reference '
          'of a step before holding the last valid one (a stalled process or machine does not '
          'count) [s]', low=0.001, high=60.0, read_only=True),
    Param('lockstep.lost_reference_timeout', 0.02, 'lockstep: the wait per step while the '
          'reference is lost (short, so the run goes on; long enough for a restarted '
          'compensator to answer) [s]', low=0.0, high=60.0, read_only=True),
    Param('sensor_timeout', 2.0, "wall time without /joint_states before 'sensors lost' is "
          'reported [s]', low=0.01, high=3600.0, read_only=True),
] + SAFETY_PARAMS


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
        contact_threshold=v['contact_threshold'], torque_limit=v['torque_limit'],
        safety=SafetyConfig(
            reference=ReferenceGuardConfig(
                frame_id=v[R + 'frame_id'], max_missed_steps=v[R + 'max_missed_steps'],
                recovery=v[R + 'recovery'], recovery_steps=v[R + 'recovery_steps'],
                max_step=v[R + 'max_step'], workspace_radius=v[R + 'workspace_radius'],
                workspace_box=v[R + 'workspace_box'], max_velocity=v[R + 'max_velocity'],
                max_acceleration=v[R + 'max_acceleration'],
                max_lead_steps=v[R + 'max_lead_steps'], max_offset=v[R + 'max_offset']),
            stop=ProtectiveStopConfig(
                force_limit=v[S + 'force_limit'], speed_limit=v[S + 'speed_limit'],
                hold_stiffness=v[S + 'hold_stiffness'],
                hold_damping=v[S + 'hold_damping'], retreat=v[S + 'retreat']),
            max_desired_force=v['safety.max_desired_force']))
