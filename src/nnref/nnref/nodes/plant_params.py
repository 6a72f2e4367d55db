"""Parameters of the plant node and their mapping onto PlantConfig.

Defaults come from the core dataclasses, so ROS defaults and ROS-free defaults cannot drift
apart; ``config/*.yaml`` repeats them for users to edit.
"""

from nnref.core.friction import JointFriction
from nnref.core.model import TwoLinkParameters
from nnref.core.plant import PlantConfig
from nnref.core.wall import PROFILES, Wall
from nnref.nodes.common_params import arm_from, arm_params, BIG, timing_params
from nnref.nodes.parameters import Param

_arm, _fric, _wall, _plant = TwoLinkParameters(), JointFriction(), Wall(), PlantConfig()

PLANT_PARAMS = timing_params() + arm_params('arm', _arm, 'true') + [
    Param('duration', 5.0, 'sim time to run, then stop [s]; 0 = run until stopped', low=0.0,
          high=1e6),
    Param('substeps', _plant.substeps, 'RK4 sub-steps per control period', low=1, high=10000),
    Param('initial_position', tuple(_plant.initial_position), 'tool position at t = 0 [m]',
          low=-10.0, high=10.0, length=2),
    Param('elbow', _plant.elbow, 'sign of q2 in the initial configuration', low=-1.0, high=1.0),
    Param('friction.viscous', tuple(_fric.viscous), 'viscous joint friction [N m s/rad]',
          low=0.0, high=BIG, length=2),
    Param('friction.coulomb', tuple(_fric.coulomb), 'Coulomb joint friction [N m]', low=0.0,
          high=BIG, length=2),
    Param('friction.velocity_scale', _fric.velocity_scale, 'Coulomb smoothing velocity [rad/s]',
          low=1e-9, high=BIG),
    Param('wall.position', _wall.position, 'wall surface x at y = 0 [m]', low=-10.0, high=10.0),
    Param('wall.stiffness', _wall.stiffness, 'wall stiffness K_e [N/m]', low=1e-6, high=BIG),
    Param('wall.profile', _wall.profile, 'wall surface shape', choices=PROFILES),
    Param('wall.slope', _wall.slope, 'slope dx/dy of a sloped wall', low=-100.0, high=100.0),
    Param('wall.amplitude', _wall.amplitude, 'amplitude of a sinusoidal wall [m]', low=0.0,
          high=1.0),
    Param('wall.wavelength', _wall.wavelength, 'wavelength of a sinusoidal wall [m]', low=1e-6,
          high=BIG),
    Param('sensor.force_noise_std', _plant.force_noise_std, 'F/T sensor noise std [N]',
          low=0.0, high=1e3),
    Param('sensor.seed', _plant.seed, 'seed of the sensor noise', low=0, high=2**31 - 1),
    Param('lockstep.resend_timeout', 5.0, 'lockstep: wall time before a step is re-published '
          'when no command arrives (real time: the handshake step 0) [s]', low=0.01,
          high=3600.0),
]


def plant_config(v):
    """Build a PlantConfig from the values of PLANT_PARAMS."""
    return PlantConfig(
        arm=arm_from(v, 'arm'),
        friction=JointFriction(viscous=v['friction.viscous'], coulomb=v['friction.coulomb'],
                               velocity_scale=v['friction.velocity_scale']),
        wall=Wall(position=v['wall.position'], stiffness=v['wall.stiffness'],
                  profile=v['wall.profile'], slope=v['wall.slope'],
                  amplitude=v['wall.amplitude'], wavelength=v['wall.wavelength']),
        period=v['period'], substeps=v['substeps'], initial_position=v['initial_position'],
        elbow=v['elbow'], force_noise_std=v['sensor.force_noise_std'], seed=v['sensor.seed'])
