"""A classical outer loop on the reference: the baseline a network has to beat (no learning).

What an integrator would try first on a sealed RSI/EGM cell, through the same reference-only
interface as the network (``CompensatorConfig.method = 'pi'``):

    phi_p = k_p,y eps + k_i,y int eps dt                      (eps = y_d - y, rewrites y_d)
    phi_f = k_p,F (F_d - F_e) + k_i,F int (F_d - F_e) dt      (in contact only, rewrites the
                                                               velocity of the x reference)

In contact the sealed law's x reference acts through B (E_dot + phi_f) (eq. 10), so a velocity
offset phi_f moves the force by B phi_f at steady state: the force integral has the static gain
B on any wall. Anti-windup inside the compensator's envelope: an integral stops growing once
the output it feeds is at ``envelope.max_correction``, and the force integral is held while
there is no contact. The gains are tuned once (docs/paper_map.md) and used everywhere.
"""

from collections import namedtuple
from dataclasses import dataclass

from nnref.core.kernel import kernel
from nnref.core.laws.base import (
    check_format,
    clear,
    CONTACT,
    FD,
    FX,
    KernelLaw,
    LawKernel,
    numbers,
    RY,
    Y,
)
from nnref.core.schema import check, param

PI_FORMAT = 'nnref-pi-1'


@dataclass(frozen=True)
class OuterLoopConfig:
    """Gains of the PI outer loop (method 'pi').

    y_gains: (k_p [-], k_i [1/s]) on the y error; force_gains: (k_p [m/s/N], k_i [m/s^2/N])
    on the force error in contact.
    """

    y_gains: tuple = param((16.0, 80.0), 'PI gains (k_p, k_i [1/s]) on the y error', low=0.0,
                           high=1e6)
    force_gains: tuple = param((0.0, 0.2), 'PI gains (k_p [m/s/N], k_i [m/s^2/N]) on the '
                               'force error in contact', low=0.0, high=1e6)

    def __post_init__(self):
        """Validate the gains."""
        check(self)


PiState = namedtuple('PiState', 'misc')
"""The state of the PI law for its kernels: misc = [i_p, i_f, scale, signal_p, signal_f]."""
I_P, I_F, SCALE, SIGNAL_P, SIGNAL_F = range(5)


def pi_params(config):
    """Return (k_p,y, k_i,y, k_p,F, k_i,F, bound_p, bound_f, period) of a CompensatorConfig."""
    loop = config.outer_loop
    return (*(float(k) for k in loop.y_gains + loop.force_gains),
            *(float(b) for b in config.envelope.max_correction), float(config.period))


@kernel
def pi_step(p, st, s, learn):
    """Integrate the errors of this step if ``learn``; return phi of this step."""
    misc = st.misc
    scale = misc[SCALE]
    kp_y, ki_y, kp_f, ki_f = scale * p[0], scale * p[1], scale * p[2], scale * p[3]
    bound_p, bound_f, period = p[4], p[5], p[6]
    contact = s[CONTACT] != 0.0
    eps = s[RY] - s[Y]
    force_error = s[FD] - s[FX] if contact else 0.0
    misc[SIGNAL_P], misc[SIGNAL_F] = eps, force_error
    if learn:
        misc[I_P] = integrate(misc[I_P], ki_y * eps * period, kp_y * eps, bound_p)
        if contact:
            misc[I_F] = integrate(misc[I_F], ki_f * force_error * period, kp_f * force_error,
                                  bound_f)
    phi_f = kp_f * force_error + misc[I_F] if contact else 0.0
    return kp_y * eps + misc[I_P], phi_f


@kernel
def pi_health(p, st):
    """Return the larger integral relative to its envelope bound (<= 1 with anti-windup)."""
    return max(abs(st.misc[I_P]) / p[4], abs(st.misc[I_F]) / p[5])


@kernel
def pi_reset(p, st, scale):
    """Empty the integrals; gains x scale."""
    clear(st.misc, SCALE, scale)


@kernel
def integrate(integral, increment, proportional, bound):
    """Return the integral advanced by ``increment`` unless that winds the output past bound."""
    candidate = integral + increment
    output = proportional + candidate
    if (output > bound and increment > 0.0) or (output < -bound and increment < 0.0):
        return integral
    return candidate


class OuterLoop(KernelLaw):
    """The PI outer loop with anti-windup (module doc); phi_f always in the velocity."""

    SECTIONS = {'outer_loop': OuterLoopConfig}
    velocity_channel = True
    KERNEL = LawKernel(pi_step, pi_health, pi_reset)
    SIGNALS = (SIGNAL_P, SIGNAL_F)

    def __init__(self, config, scale=1.0):
        """Start with empty integrals; scale multiplies every gain (a 'relearn' fallback)."""
        super().__init__(config, scale)
        self.params = pi_params(config)
        self._misc = [0.0] * 5
        self._misc[SCALE] = scale

    @property
    def integrals(self):
        """The integrals (of phi_p, of phi_f)."""
        return (self._misc[I_P], self._misc[I_F])

    @integrals.setter
    def integrals(self, value):
        self._misc[I_P], self._misc[I_F] = value

    def kernel_state(self):
        """Return the ``PiState`` of this law (its own list)."""
        return PiState(self._misc)

    def state(self):
        """Return the integrals (format ``nnref-pi-1``)."""
        return {'format': PI_FORMAT, 'integrals': list(self.integrals)}

    def load_state(self, state):
        """Take integrals of format ``nnref-pi-1``; ValueError (one line) if bad."""
        check_format(state, PI_FORMAT, ('format', 'integrals'))
        self.integrals = numbers(state['integrals'], (2,), 'integrals')
