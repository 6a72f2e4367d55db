"""Parameter specifications shared by several nodes (timing, arm data)."""

from nnref.core.model import MASS_MODELS, TwoLinkParameters
from nnref.core.plant import PlantConfig
from nnref.nodes.parameters import Param

TIMING_MODES = ('lockstep', 'realtime')
BIG = 1.0e9


def timing_params(read_only=True):
    """Return the timing parameters every node shares."""
    return [
        Param('timing', 'lockstep', 'lockstep: wait for every step; realtime: 200 Hz wall clock',
              choices=TIMING_MODES, read_only=read_only),
        Param('period', PlantConfig().period, 'control period [s]', low=1e-4, high=1.0,
              read_only=read_only),
    ]


def arm_params(prefix, arm, what):
    """Return the parameters of a TwoLinkParameters under ``prefix``."""
    return [
        Param(f'{prefix}.link_lengths', tuple(arm.link_lengths), f'{what} link lengths [m]',
              low=1e-3, high=10.0, length=2),
        Param(f'{prefix}.link_masses', tuple(arm.link_masses), f'{what} link masses [kg]',
              low=1e-6, high=1e4, length=2),
        Param(f'{prefix}.mass_model', arm.mass_model, f'{what} mass distribution',
              choices=MASS_MODELS),
        Param(f'{prefix}.gravity', arm.gravity, f'{what} gravity along -y [m/s^2]', low=0.0,
              high=100.0),
    ]


def arm_from(v, prefix):
    """Build TwoLinkParameters from the values of ``arm_params(prefix, ...)``."""
    return TwoLinkParameters(link_lengths=v[f'{prefix}.link_lengths'],
                             link_masses=v[f'{prefix}.link_masses'],
                             mass_model=v[f'{prefix}.mass_model'],
                             gravity=v[f'{prefix}.gravity'])
