"""The compensator-law interface: what a law sees, what it returns, what it must provide.

A law is what ``ReferenceCompensator`` asks, once per control step, for the correction
phi = (phi_p, phi_f) of the sealed controller's reference (eq. 10). Everything around it is
the compensator's, the same for every law: the forward kinematics of the measured joints, the
contact decision, the correction envelope, the divergence guard and its fallback, the reference
rewrite, saving and loading.

A law is a subclass of ``Law``:

- ``__init__(config, scale=1.0)``: ``config`` is the whole ``CompensatorConfig`` (its
  ``period``, the controller's published ``gains`` and ``contact_threshold``, the envelope,
  and the law's own sections, declared in ``SECTIONS``); ``scale`` multiplies the law's
  learning gains (the guard's 'relearn' fallback restarts a law with a smaller scale);
- ``step(sample, learn) -> (phi_p, phi_f)``: this step's correction; ``learn`` is False while
  the compensator is frozen, tripped or paused (a law then adapts nothing);
- ``velocity_channel``: the meaning of phi_f (below);
- ``health()``: a non-negative number the divergence guard bounds
  (``EnvelopeConfig.max_health``): not finite or above the bound is divergence;
- ``state()`` / ``load_state(state)``: what the law learned, as a JSON object with a
  ``'format'`` key (saved at exit, loaded for a warm start; ``load_state`` validates and raises
  ValueError with one line, keeping the current state);
- ``reset(scale)``: start again from the initial state.

The channels. phi_p [m] always shifts the desired y position (``V_p`` of eq. 10:
K_p (eps + phi_p)). phi_f shifts the x reference: with ``velocity_channel`` True its velocity
[m/s] in free space and contact alike (B (E_dot + phi_f), the same meaning on both sides of a
contact switch); with False as eq. (10) prints it: the position [m] in free space
(K (E + phi_f)) and the velocity [m/s] in contact (B (E_dot + phi_f)).

A new law of nnref is one module in this package plus one line in ``registry.BUILTIN``; a law
of another package registers through the entry-point group ``nnref.laws`` (README, "Write your
own law").

The fast path. A law that is a ``KernelLaw`` (below: ``KERNEL``, a ``LawKernel`` of three
``@kernel`` functions, ``nnref.core.kernel``; its constants ``params``; its state
``kernel_state()``) runs inside the compiled closed loop of ``simulate``
(``nnref.core.fused``); its object methods call the same kernels as plain Python, so the law
is written once. The kernels take ``p`` (a tuple of floats: the law's
constants), ``st`` (the law's state: a namedtuple of float containers, changed in place) and
the sample as ``sample_tuple`` gives it (15 floats, indices ``T`` ... ``CONTACT`` below):
``step(p, st, s, learn) -> (phi_p, phi_f)``, ``health(p, st) -> float``,
``reset(p, st, scale)`` (back to the initial state with the gain scale). A law without
``KERNEL`` runs on the object path (docs/benchmarks.md, "The fast path").
"""

import abc
import math
from typing import Callable, NamedTuple

import numpy as np

from nnref.core.kernel import kernel


class Sample(NamedTuple):
    """What the compensator knows at one control step (SI units, base frame).

    t: time of the step [s]; k: its index (t = k * period); raw: the raw desired
    ``ReferencePoint``; x, y, vx, vy: measured tool position and velocity; fx: measured
    contact force along x; f_d: desired force; contact: the controller's contact decision from
    the same reading (fx > its published contact threshold).
    """

    t: float
    k: int
    raw: object
    x: float
    y: float
    vx: float
    vy: float
    fx: float
    f_d: float
    contact: bool


T, K, RX, RY, RVX, RVY, RAX, RAY, X, Y, VX, VY, FX, FD, CONTACT = range(15)
"""Indices of a sample tuple (``sample_tuple``): t, k, the raw reference (x, y, vx, vy, ax,
ay), the measured x, y, vx, vy, fx, the desired force and contact (1.0 or 0.0)."""


def sample_tuple(sample):
    """Return a ``Sample`` as the tuple of 15 floats the law kernels take."""
    r = sample.raw
    return (sample.t, float(sample.k), r.x, r.y, r.vx, r.vy, r.ax, r.ay, sample.x, sample.y,
            sample.vx, sample.vy, sample.fx, sample.f_d, 1.0 if sample.contact else 0.0)


class LawKernel(NamedTuple):
    """The kernels of a law on the fast path (module docstring)."""

    step: Callable
    health: Callable
    reset: Callable


@kernel
def clear(misc, scale_index, scale):
    """Zero a law's misc state, then put the gain scale at ``scale_index`` (a reset)."""
    for i in range(len(misc)):
        misc[i] = 0.0
    misc[scale_index] = scale


def arrays(state):
    """Return a law state (a namedtuple of lists, nested ones too) with float64 arrays."""
    return type(state)(*(arrays(v) if isinstance(v, tuple) else np.array(v, dtype=np.float64)
                         for v in state))


def gains_tuple(gains):
    """Return the controller's published ``ImpedanceGains`` as the tuple ``residuals`` takes.

    (position_mass, position_damping, position_stiffness, force_mass, force_damping,
    free_space_stiffness).
    """
    g = gains
    return (float(g.position_mass), float(g.position_damping), float(g.position_stiffness),
            float(g.force_mass), float(g.force_damping), float(g.free_space_stiffness))


STATELESS_FORMAT = 'nnref-stateless-1'


class Law(abc.ABC):
    """Base class of the compensator laws (the interface of the module docstring)."""

    SECTIONS = {}
    """{section name: configuration class} of ``CompensatorConfig`` this law reads."""
    KERNEL = None
    """The law's ``LawKernel`` (the fast path), or None: the law runs on the object path."""
    velocity_channel = True
    """phi_f is a velocity offset of the x reference everywhere (False: eq. 10's switch)."""

    def __init__(self, config, scale=1.0):
        """Keep the compensator configuration and the gain scale."""
        self.config = config
        self.scale = scale
        self.training_signal = (0.0, 0.0)  # what the law learned from this step (analysis)

    @abc.abstractmethod
    def step(self, sample, learn):
        """Return (phi_p, phi_f) of this step; adapt only if ``learn``."""

    def health(self):
        """Return the number the divergence guard bounds (0.0: nothing that can diverge)."""
        return 0.0

    def state(self):
        """Return what the law learned as a JSON object (dict) with a 'format' key."""
        return {'format': STATELESS_FORMAT}

    def load_state(self, state):
        """Take a state returned by ``state``; ValueError (one line) and no change if bad."""
        check_format(state, STATELESS_FORMAT, ('format',))

    def reset(self, scale=1.0):
        """Start again from the initial state with the gain scale ``scale``."""
        self.__init__(self.config, scale)

    def kernel_data(self):
        """Return (p, st) for ``KERNEL``: the constants and a copy of the state as arrays."""
        raise NotImplementedError(f'{type(self).__name__} has no kernel')


class KernelLaw(Law):
    """A law whose object methods run its kernels (``KERNEL``): written once for both paths.

    A subclass sets ``KERNEL``, ``SIGNALS`` (the indices of its training signal (p, f) in its
    state's ``misc``) and, in ``__init__``, ``self.params`` (the constants); it defines
    ``kernel_state()``: its state as the kernels take it (a namedtuple of float lists, with a
    ``misc`` list), the law's own lists, so the kernels change them in place. ``step``,
    ``health`` and ``kernel_data`` follow.
    """

    SIGNALS = (0, 1)

    def kernel_state(self):
        """Return the law's state for its kernels (the lists themselves, not a copy)."""
        raise NotImplementedError

    def step(self, sample, learn):
        """Run the step kernel on this law's state; return phi of this step."""
        st = self.kernel_state()
        phi = self.KERNEL.step(self.params, st, sample_tuple(sample), learn)
        self.training_signal = (st.misc[self.SIGNALS[0]], st.misc[self.SIGNALS[1]])
        return phi

    def health(self):
        """Return what the health kernel says of this law's state."""
        return self.KERNEL.health(self.params, self.kernel_state())

    def kernel_data(self):
        """Return (params, a copy of the state as float64 arrays) for the fused path."""
        return self.params, arrays(self.kernel_state())


def check_format(state, expected, keys):
    """Raise ValueError unless ``state`` is a dict of exactly ``keys`` of format ``expected``."""
    if not isinstance(state, dict):
        raise ValueError(f'expected a JSON object with the keys {", ".join(keys)}')
    missing = [key for key in keys if key not in state]
    unknown = sorted(str(key)[:40] for key in set(state) - set(keys))
    if missing or unknown:
        problem = (f'lacks {", ".join(missing)}' if missing else
                   f'has unknown keys {", ".join(unknown)}')
        raise ValueError(f'{problem} (format {expected}: {", ".join(keys)})')
    if state['format'] != expected:
        raise ValueError(f'format {state["format"]!r:.40}, expected {expected!r}')


def numbers(value, shape, where):
    """Return ``value`` as nested lists of floats of ``shape`` (a tuple of lengths).

    Raises ValueError (one line naming ``where`` and the element) for anything else: a wrong
    length, a non-number (JSON booleans and strings are not numbers), a non-finite number.
    """
    if not shape:
        # type(), not isinstance(): a JSON boolean is a bool, which is an int subclass.
        if type(value) not in (int, float):
            raise ValueError(f'{where} = {value!r:.40} is not a number')
        if not math.isfinite(value):
            raise ValueError(f'{where} is not finite')
        return float(value)
    length, rest = shape[0], shape[1:]
    if not isinstance(value, list) or len(value) != length:
        what = 'rows' if rest else 'numbers'
        raise ValueError(f"'{where}' must be a list of {length} {what}" if '[' not in where
                         else f'{where} must be a list of {length} {what}')
    return [numbers(v, rest, f'{where}[{i}]') for i, v in enumerate(value)]


def impedance_command(sample, gains):
    """Return (V_p, V_f) [m/s^2]: what eq. (10)'s law commands for the raw reference (phi = 0).

    sample: ``Sample``; gains: ``ImpedanceGains``; ``command`` is the kernel.
    """
    return command(sample_tuple(sample), gains_tuple(gains))


@kernel
def command(s, g):
    """Return (V_p, V_f) [m/s^2]: what eq. (10)'s law commands for the raw reference (phi = 0).

    V_p = ydd_d + (B eps_dot + K eps) / M                  (y)
    V_f = xdd'_e + (F_d - F_e + B E_dot) / m               (x, contact)
    V_f = xdd'_e + (F_d + B E_dot + K E) / m               (x, free space)
    with the sealed controller's published gains and contact decision: the compensator can
    compute the command of the controller it cannot open. s: a sample tuple; g: ``gains_tuple``.
    """
    v_p = s[RAY] + (g[1] * (s[RVY] - s[VY]) + g[2] * (s[RY] - s[Y])) / g[0]
    if s[CONTACT] != 0.0:
        v_f = s[RAX] + (s[FD] - s[FX] + g[4] * (s[RVX] - s[VX])) / g[3]
    else:
        v_f = s[RAX] + (s[FD] + g[4] * (s[RVX] - s[VX]) + g[5] * (s[RX] - s[X])) / g[3]
    return v_p, v_f


def impedance_residuals(prev, now, gains, period):
    """Return (r_p, r_f) [m/s^2]: the residuals of eq. (10)'s law over the step prev -> now.

    r = V(prev) - (now - prev) / period: the command of ``impedance_command`` at ``prev``
    minus the measured acceleration. prev, now: ``Sample``; gains: ``ImpedanceGains``;
    ``residuals`` is the kernel.
    """
    return residuals(sample_tuple(prev), sample_tuple(now), gains_tuple(gains), period)


@kernel
def residuals(prev, now, g, period):
    """Return (r_p, r_f) [m/s^2]: the residuals of eq. (10)'s law over the step prev -> now.

    r_p = eps_dd + (B eps_dot + K eps) / M                 (eq. 18, y)
    r_f = E_dd + (F_d - F_e + B E_dot) / m                 (eq. 15, x, contact)
    r_f = E_dd + (F_d + B E_dot + K E) / m                 (eq. 21, x, free space)
    with the raw reference and the branch the controller used at ``prev``. With the
    correction phi applied at ``prev``, r = M D-hat*^-1 Delta F / M - (gain) phi: the part of
    the controller's acceleration command that the robot did not realize (eqs. 14-18), an
    estimate of the uncertainty one step late. prev, now: sample tuples; g: ``gains_tuple``.
    """
    position_mass, position_damping, position_stiffness = g[0], g[1], g[2]
    force_mass, force_damping, free_space_stiffness = g[3], g[4], g[5]
    ax, ay = (now[VX] - prev[VX]) / period, (now[VY] - prev[VY]) / period
    r_p = (prev[RAY] - ay) + (position_damping * (prev[RVY] - prev[VY])
                              + position_stiffness * (prev[RY] - prev[Y])) / position_mass
    if prev[CONTACT] != 0.0:
        r_f = (prev[RAX] - ax) + (prev[FD] - prev[FX] + force_damping
                                  * (prev[RVX] - prev[VX])) / force_mass
    else:
        r_f = (prev[RAX] - ax) + (prev[FD] + force_damping * (prev[RVX] - prev[VX])
                                  + free_space_stiffness * (prev[RX] - prev[X])) / force_mass
    return r_p, r_f
