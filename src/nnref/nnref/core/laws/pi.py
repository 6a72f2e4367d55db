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

from dataclasses import dataclass

from nnref.core.laws.base import check_format, Law, numbers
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


class OuterLoop(Law):
    """The PI outer loop with anti-windup (module doc); phi_f always in the velocity."""

    SECTIONS = {'outer_loop': OuterLoopConfig}
    velocity_channel = True

    def __init__(self, config, scale=1.0):
        """Start with empty integrals; scale multiplies every gain (a 'relearn' fallback)."""
        super().__init__(config, scale)
        loop = config.outer_loop
        self._gains = tuple(tuple(scale * k for k in pair)
                            for pair in (loop.y_gains, loop.force_gains))
        self.integrals = (0.0, 0.0)

    def health(self):
        """Return the larger integral relative to its envelope bound (<= 1 with anti-windup)."""
        return max(abs(i) / bound for i, bound in zip(self.integrals,
                                                       self.config.envelope.max_correction))

    def state(self):
        """Return the integrals (format ``nnref-pi-1``)."""
        return {'format': PI_FORMAT, 'integrals': list(self.integrals)}

    def load_state(self, state):
        """Take integrals of format ``nnref-pi-1``; ValueError (one line) if bad."""
        check_format(state, PI_FORMAT, ('format', 'integrals'))
        self.integrals = tuple(numbers(state['integrals'], (2,), 'integrals'))

    def step(self, sample, learn):
        """Integrate the errors of this step if ``learn``; return phi of this step."""
        c = self.config
        (kp_y, ki_y), (kp_f, ki_f) = self._gains
        bound_p, bound_f = c.envelope.max_correction
        eps = sample.raw.y - sample.y
        force_error = sample.f_d - sample.fx if sample.contact else 0.0
        self.training_signal = (eps, force_error)
        i_p, i_f = self.integrals
        if learn:
            i_p = _integrate(i_p, ki_y * eps * c.period, kp_y * eps, bound_p)
            if sample.contact:
                i_f = _integrate(i_f, ki_f * force_error * c.period, kp_f * force_error,
                                 bound_f)
            self.integrals = (i_p, i_f)
        phi_f = kp_f * force_error + i_f if sample.contact else 0.0
        return (kp_y * eps + i_p, phi_f)


def _integrate(integral, increment, proportional, bound):
    """Return the integral advanced by ``increment`` unless that winds the output past bound."""
    candidate = integral + increment
    output = proportional + candidate
    if (output > bound and increment > 0.0) or (output < -bound and increment < 0.0):
        return integral
    return candidate
