"""nnref's repetitive law (method 'repetitive', the default): robust and precise together.

The paper compensates the uncertainty Delta F of eqs. (11)-(18) at the reference with one
network learning online. This law keeps the reference-only interface and the training signal
of nnref's network law (the residual of the controller's own impedance law) and adds what
makes it both robust across the suite and precise on the repeated task:

1. **The controller's command, computed.** The sealed controller publishes its law and gains
   (eq. 10), so the compensator computes what it commands, V (``impedance_command``), and the
   residual r = V - (measured acceleration), the part of the command the robot did not
   realize (eqs. 14-18; ``impedance_residuals``). In units of the correction,
   r~ = (r_p M / K, r_f m / B).
2. **The loop, identified.** The robot realizes a = G V + (what its model lacks), with
   G = J D^-1 D-hat J^-1 (eqs. 3, 8): 0.5 for a half model, up to 6.5 in x for the identity
   model of the suite. G_xx is fitted over the approach in free space, where the controller's
   x command is large (``approach_gain``: a_x = G_xx V_f + G_xy V_p + c). Where the first steps
   already show the controller's own x loop unstable (B G_xx dt / m above ``rescue_limit``)
   its command is rescaled from the free space on ("rescue"). In contact, after the impact's
   force peak, a short PRBS dither (``identify``) finds the reference latency L (the
   controller uses the reference L steps late): every correction is learned from the step
   it acted on and the tracker's gain is chosen for L (``KAPPA``).
3. **The x command rescaled.** With no latency (with one, the rescale would be a delayed
   feedback on the controller's own loop), the law writes the x correction so that the robot
   realizes the nominal impedance plus the learned parts, whatever G_xx:
   phi_f = (1 / G_xx - 1) V_f m / B + (learned parts) / G_xx.
4. **The learned parts** (in units of the nominal impedance), summed:
   - a tracker theta, a leaky integral of r~ (fast, for what nothing has learned yet);
   - a network map of the raw reference alone (y_d, yd_d, ydd_d, direction; feed-forward,
     no feedback input), learned by normalized LMS (the network of eqs. 23-26) from the
     correction that was needed, theta + r~: it generalizes along the task within the first
     period;
   - two memories of the needed correction indexed by the task's phase (``memory_learn``): the
     period is measured from the raw reference's velocity reversals (``clock_update``), each
     period learns ``memory_rates`` of what the last one still lacked, through a zero-phase
     kernel (a repetitive / iterative-learning controller); they take over from the tracker
     and the network and converge toward the exact-model limit;
   - the wall's own motion: on a wall x = s(y) the reference velocity that makes F_e = F_d
     once the impedance is realized is s' (yd_d + ydd_d m / B) (the xd, xdd terms of eq. 20);
     s' is fitted to the tool's motion in contact, xd = s' yd + Fd_e / K_e (``slope_fit``),
     without knowing K_e.
5. **Free space** is the controller's own in x (the approach and the impact are not
   rewritten) unless the rescue is on; y is compensated everywhere.

phi_f is always a velocity offset of the x reference (``velocity_channel``), phi_p shifts y_d.
docs/paper_map.md relates each part to eqs. (10)-(26) and measures it.

The law is a ``KernelLaw`` (``laws.base``): each part is a ``@kernel`` function over the
constants ``RepetitiveParams`` and the flat state ``RepetitiveState`` (fixed-size float
containers, sized from the configuration by ``state_sizes``), so the object path (and the ROS
node) and the fused closed loop of ``simulate`` run the same code, bit for bit.
"""

from collections import namedtuple
from dataclasses import dataclass
import math
import random

from nnref.core.kernel import dot_first, kernel
from nnref.core.laws.base import (
    check_format,
    clear,
    command,
    CONTACT,
    FX,
    gains_tuple,
    KernelLaw,
    LawKernel,
    numbers,
    RAY,
    residuals,
    RVY,
    RY,
    T,
    VX,
    VY,
)
from nnref.core.laws.network import InputScaling, scaling_tuple
from nnref.core.network import (
    forward,
    momentum_step,
    NetworkConfig,
    NeuralNetwork,
    nlms_steps,
    restart,
    weight_norm,
)
from nnref.core.schema import check, param

KAPPA = (0.6, 0.4, 0.25, 0.18)
"""The tracker's loop gain per step for a reference latency of 0, 1, 2, 3 steps.

A leaky integrator behind L + 1 steps of delay is stable below 2, 1, 0.62 and 0.45 (the
roots of z^(L+1) - z^L + kappa); these are about a third below.
"""
MAX_LAG = len(KAPPA) - 1
STATE_FORMAT = 'nnref-repetitive-1'
STATE_KEYS = ('format', 'network', 'period', 'memories', 'slope', 'lag', 'x_gain')


@dataclass(frozen=True)
class RepetitiveConfig:
    """Constants of the repetitive law (method 'repetitive'; module docstring)."""

    initial_kappa: float = param(0.3, "tracker loop gain per step before the loop's latency "
                                 'is identified', low=0.0, high=2.0)
    tracker_leak: float = param(0.01, 'tracker leak per step', low=0.0, high=1.0)
    map_rates: tuple = param((0.1, 0.1), 'normalized rates of the network map (y, x): the '
                             'fraction of the needed correction learned per step at its input',
                             low=0.0, high=1.0)
    map_share: float = param(0.2, 'factor on the network x rate once the memories learn (two '
                             'integrators of one residual add up)', low=0.0, high=1.0)
    feature_scale: float = param(0.5, 'initial W1 uniform in [-s, s] (random features; W2 '
                                 'starts at zero)', low=0.0, high=100.0)
    direction_scale: float = param(0.005, 'scale of the direction input tanh(yd_d / s)',
                                   unit='m/s', low=0.0, open_low=True, high=1e3)
    normalization: float = param(1e-3, 'eps of the normalized update', low=0.0,
                                 open_low=True, high=1e3)
    memory_rates: tuple = param((0.5, 0.5), 'fraction of the needed correction the memories '
                                'learn per period (y, x)', low=0.0, high=1.0)
    smoothing: int = param(5, "half width of the memories' zero-phase kernel without "
                           'latency [steps] (times 1 + L with L steps of latency)', low=0,
                           high=100)
    task_period: float = param(0.0, 'period of the task (0: measured from the raw reference)',
                               unit='s', low=0.0, high=100.0)
    max_period: float = param(20.0, 'longest task period learned', unit='s', low=0.01,
                              high=100.0)
    dither: tuple = param((0.0003, 0.001), 'PRBS amplitudes of the latency identification '
                          '(y [m], x [m/s])', low=0.0, high=0.01)
    identification_delay: int = param(20, 'steps after the impact before the dither starts',
                                      low=0, high=100000)
    identification_steps: tuple = param((200, 1000), 'fewest and most steps of dither',
                                        low=10, high=100000)
    identification_margin: float = param(3.0, 'standard errors by which the latency must '
                                         'stand out to end the dither', low=0.0, high=100.0)
    approach_steps: int = param(10, 'free-space steps the x gain fit needs', low=3,
                                high=100000)
    gain_range: tuple = param((0.3, 8.0), 'range of the identified x gain G_xx', low=0.01,
                              high=100.0)
    rescue_limit: float = param(1.2, "B G_xx dt / m of the controller's own x loop above "
                                'which its x command is rescaled from free space (2: '
                                'unstable)', low=0.0, high=100.0)
    rescue_ridge: float = param(100.0, 'ridge of the first-steps estimate of G_xx (towards 1)',
                                unit='m^2/s^4', low=0.0, high=1e9)
    slope_forgetting: float = param(0.001, 'forgetting per step of the wall-slope fit',
                                    low=0.0, high=1.0)
    slope_ridge: float = param(0.05, 'ridge of the wall-slope fit', unit='m^2/s^2', low=0.0,
                               high=1e3)

    def __post_init__(self):
        """Validate the constants."""
        check(self)
        low, high = self.identification_steps
        if not low <= high:
            raise ValueError(f'RepetitiveConfig.identification_steps needs fewest <= most: '
                             f'{self.identification_steps}')
        if not self.gain_range[0] < self.gain_range[1]:
            raise ValueError(f'RepetitiveConfig.gain_range needs low < high: '
                             f'{self.gain_range}')


# --- the law's data: constants, flat state -----------------------------------------------

RepetitiveParams = namedtuple('RepetitiveParams', (
    'period gains scaling direction_scale k_p k_f kappa initial_kappa tracker_leak map_rates '
    'map_share normalization memory_rates smoothing task_period max_period dither '
    'identification_delay identification_steps identification_margin approach_steps '
    'gain_range rescue_limit rescue_ridge slope_forgetting slope_ridge max_correction prbs '
    'identifying'))
"""The constants of the repetitive law for its kernels (``repetitive_params``): floats and
tuples of floats from the ``CompensatorConfig``; k_p = K / M, k_f = B / m of the published
gains; kappa: ``KAPPA``; prbs: the dither generator's initial state; identifying: 1.0 when
both dither amplitudes are positive (else there is no identification)."""

RepetitiveState = namedtuple('RepetitiveState', (
    'net u prev misc memories loaded windows weights dithers correlations approach slope '
    'acted acted_u w1 w2'))
"""Everything the repetitive law changes, for its kernels (lists in the object path, float64
arrays in the fused path; sizes fixed by the configuration, ``state_sizes``):

- net: the network map (``NetworkData``), u: its input this step, prev: the last sample tuple;
- misc: the scalars (``MISC``; flags are 1.0 / 0.0, counts are floats);
- memories: 2 rows (y, x) of ``bins`` values per row (the first ``misc[BINS]`` are in use;
  ``misc[LARGEST_Y]``, ``misc[LARGEST_X]``: their largest magnitude, ``largest``);
  loaded: 2 rows of a loaded state's memories (1 value each without one), used once the
  period matches;
- windows: 4 rows (positions y, errors y, positions x, errors x) of the memories' kernel
  windows, oldest first (``misc[WINDOW_Y]``, ``misc[WINDOW_X]`` in them); weights: the
  zero-phase kernel (its first 2 ``misc[HALF]`` + 1);
- dithers: the dither (y, x) of the last MAX_LAG + 1 steps (a ring, ``misc[DITHERS]`` made);
  correlations: per lag, the sums residual x dither (y, x); the identification;
- approach: the approach fit's sums (V_f, V_p, a, V_f^2, V_f V_p, V_p^2, V_f a, V_p a);
- slope: the wall-slope fit's sums (yd^2, yd Fd, Fd^2, xd yd, xd Fd);
- acted, acted_u: what the output of each of the last MAX_LAG + 2 steps was made of (a ring,
  ``misc[ACTED]`` made): ``ACTED_FIELDS`` and the network input;
- w1, w2: the initial weights (``repetitive_reset``).
"""

MISC = ('period_known', 'period', 'anchor_known', 'anchor', 'clock_started', 'clock_t',
        'clock_vy', 'up_known', 'up', 'down_known', 'down', 'memories_ready', 'bins', 'half',
        'window_y', 'window_x', 'loaded_ready', 'loaded_bins', 'theta_p', 'theta_f', 'lag',
        'x_gain', 'rescue', 'scale', 'kappa', 'map_rate_y', 'map_rate_x', 'memory_rate_y',
        'memory_rate_x', 'free_cross', 'free_square', 'settled', 'settled_steps',
        'has_previous', 'applied_p', 'applied_f', 'acted', 'prbs', 'dithers', 'ident_count',
        'ident_done', 'ident_clear', 'ident_lag', 'square_y', 'square_x', 'approach_n',
        'largest_y', 'largest_x', 'signal_p', 'signal_f')
"""The scalars of ``RepetitiveState.misc``, by index (the constants below)."""
(PERIOD_KNOWN, PERIOD, ANCHOR_KNOWN, ANCHOR, CLOCK_STARTED, CLOCK_T, CLOCK_VY, UP_KNOWN, UP,
 DOWN_KNOWN, DOWN, MEMORIES_READY, BINS, HALF, WINDOW_Y, WINDOW_X, LOADED_READY, LOADED_BINS,
 THETA_P, THETA_F, LAG, X_GAIN, RESCUE, SCALE, KAPPA_NOW, MAP_RATE_Y, MAP_RATE_X,
 MEMORY_RATE_Y, MEMORY_RATE_X, FREE_CROSS, FREE_SQUARE, SETTLED, SETTLED_STEPS, HAS_PREVIOUS,
 APPLIED_P, APPLIED_F, ACTED, PRBS, DITHERS, IDENT_COUNT, IDENT_DONE, IDENT_CLEAR, IDENT_LAG,
 SQUARE_Y, SQUARE_X, APPROACH_N, LARGEST_Y, LARGEST_X, SIGNAL_P, SIGNAL_F) = range(len(MISC))
ACTED_FIELDS = ('theta_p', 'theta_f', 'has_position', 'position', 'wall', 'settled')
"""What a row of ``RepetitiveState.acted`` holds: the tracker, the memory read position (if
the memories existed), the wall correction and the contact state of that step's output."""
HISTORY = MAX_LAG + 2
"""Steps of ``acted`` kept (the output that acted on a step is at most MAX_LAG + 1 back)."""


def prbs_seed(seed):
    """Return the dither generator's state for ``seed`` (an integer LCG, 31 bits)."""
    return (seed * 2654435761 + 1) & 0x7FFFFFFF


def state_sizes(config):
    """Return (bins, width): the longest memory and the widest kernel window of ``config``.

    bins: one value per step of the longest period learned (or the given one); width: the
    kernel of the largest latency, 2 smoothing (1 + MAX_LAG) + 1.
    """
    rc = config.repetitive
    longest = max(rc.max_period, rc.task_period)
    return max(1, int(round(longest / config.period))), 2 * rc.smoothing * (1 + MAX_LAG) + 1


def repetitive_params(config):
    """Return the ``RepetitiveParams`` of a ``CompensatorConfig``."""
    rc, g = config.repetitive, config.gains
    values = dict(
        period=config.period, gains=gains_tuple(g), scaling=scaling_tuple(config.scaling),
        k_p=g.position_stiffness / g.position_mass, k_f=g.force_damping / g.force_mass,
        kappa=KAPPA, max_correction=config.envelope.max_correction,
        prbs=prbs_seed(config.network.seed),
        identifying=1.0 if all(a > 0.0 for a in rc.dither) else 0.0)
    for name in RepetitiveParams._fields:
        if name not in values:
            values[name] = getattr(rc, name)
    return RepetitiveParams(**{name: tuple(float(v) for v in value)
                               if isinstance(value, tuple) else float(value)
                               for name, value in values.items()})


# --- kernels: small pieces ------------------------------------------------------------------

@kernel
def larger(a, b):
    """Return max(a, b) as Python's ``max`` does (b only if b > a: NaN as Python keeps it)."""
    return b if b > a else a


@kernel
def smaller(a, b):
    """Return min(a, b) as Python's ``min`` does (b only if b < a)."""
    return b if b < a else a


@kernel
def clipped(p, value):
    """Return ``value`` inside ``gain_range`` (as min(high, max(low, value)))."""
    return smaller(p.gain_range[1], larger(p.gain_range[0], value))


@kernel
def zero(a):
    """Set every value of a 1-D container to 0."""
    for i in range(len(a)):
        a[i] = 0.0


@kernel
def zero_rows(rows):
    """Set every value of a 2-D container to 0."""
    for row in range(len(rows)):
        zero(rows[row])


@kernel
def map_inputs(u, s, scaling, direction_scale):
    """Write the network map's input: y_d, yd_d, ydd_d (scaled) and the direction tanh."""
    u[0] = s[RY] / scaling[0]
    u[1] = s[RVY] / scaling[1]
    u[2] = s[RAY] / scaling[2]
    u[3] = math.tanh(s[RVY] / direction_scale)


# --- the period of the task (from the raw reference) ---------------------------------------

@kernel
def clock_update(p, m, t, vy):
    """Take the raw reference's y velocity at t; return True when the period changed.

    The period of the raw reference's y motion, from the sign changes of its velocity. A
    crossing time is interpolated between the two samples around it. The period is the time
    between two crossings in the same direction, or twice that between the last two opposite
    ones until there are two of a kind. The phase is anchored at an upward crossing (or half
    a period after a downward one), so a memory means the same in every run of the same
    task. A given ``task_period`` > 0 is the period instead (anchored at t = 0). m: misc.
    """
    if p.task_period > 0.0:
        return False
    started, t0, v0 = m[CLOCK_STARTED] != 0.0, m[CLOCK_T], m[CLOCK_VY]
    m[CLOCK_STARTED], m[CLOCK_T], m[CLOCK_VY] = 1.0, t, vy
    if not started:
        return False
    if (v0 < 0.0) == (vy < 0.0) or v0 == vy:
        return False
    upward = vy > v0
    tc = t0 + (t - t0) * (-v0) / (vy - v0)
    if upward:
        same_known, same, other_known, other = m[UP_KNOWN], m[UP], m[DOWN_KNOWN], m[DOWN]
        m[UP_KNOWN], m[UP] = 1.0, tc
    else:
        same_known, same, other_known, other = m[DOWN_KNOWN], m[DOWN], m[UP_KNOWN], m[UP]
        m[DOWN_KNOWN], m[DOWN] = 1.0, tc
    if same_known != 0.0:
        estimate = tc - same
    elif other_known != 0.0:
        estimate = 2.0 * (tc - other)
    else:
        return False
    if not 0.0 < estimate <= p.max_period:
        return False
    if upward:
        m[ANCHOR_KNOWN], m[ANCHOR] = 1.0, tc
    elif m[ANCHOR_KNOWN] == 0.0:
        m[ANCHOR_KNOWN], m[ANCHOR] = 1.0, tc - 0.5 * estimate
    changed = m[PERIOD_KNOWN] == 0.0 or abs(estimate - m[PERIOD]) > 0.01 * m[PERIOD]
    if changed:
        m[PERIOD_KNOWN], m[PERIOD] = 1.0, estimate
    return changed


@kernel
def clock_position(m, t, bins):
    """Return the position of time t in a table of ``bins`` per period (the period known)."""
    return ((t - m[ANCHOR]) / m[PERIOD]) % 1.0 * bins


# --- the phase memories ---------------------------------------------------------------------

@kernel
def triangle(weights, half):
    """Write the triangular zero-phase kernel of ``half`` steps a side into weights[:2 half + 1].

    Weights half + 1 - |j| for j = -half ... half, divided by their sum (half + 1)^2.
    """
    h = int(half)
    total = (h + 1) * (h + 1)
    for j in range(2 * h + 1):
        weights[j] = (h + 1 - abs(j - h)) / total


@kernel
def largest(values, bins):
    """Return max(abs(v) for v in values[:bins]) as Python's ``max`` finds it (NaN: first only)."""
    best = abs(values[0])
    for i in range(1, bins):
        v = abs(values[i])
        if v > best:
            best = v
    return best


@kernel
def memory_add(values, bins, i, amount, m, field):
    """Add ``amount`` to values[i], keeping m[field] = ``largest(values, bins)``.

    It only changes when the new magnitude is above it, or when the largest one (or a NaN)
    changed: then it is found again (the health kernel reads it at every step).
    """
    old = abs(values[i])
    values[i] += amount
    new = abs(values[i])
    if new > m[field]:
        m[field] = new
    elif old != old or new != new or (old == m[field] and new != old):
        m[field] = largest(values, bins)


@kernel
def memory_read(values, bins, position):
    """Return the value of a periodic table of ``bins`` at ``position`` (linear interpolation)."""
    i = int(position)
    f = position - i
    return (1.0 - f) * values[i % bins] + f * values[(i + 1) % bins]


@kernel
def memory_learn(values, bins, positions, errors, count, weights, length, position, error,
                 rate, m, field):
    """Take the error of a step at its position; learn the window's middle. Return the count.

    The window holds the (position, error) of the last ``length`` = len(kernel) steps, oldest
    first (``count`` of them); once it is full it adds ``rate`` times their kernel average at
    the position in the middle of the window: a zero-phase filter (the Q filter of repetitive
    control), and no value ahead of the one in use changes within the period. m[field]: the
    memory's largest magnitude (``memory_add``).
    """
    if count == length:
        for j in range(length - 1):
            positions[j] = positions[j + 1]
            errors[j] = errors[j + 1]
        count -= 1
    positions[count] = position
    errors[count] = error
    count += 1
    if count < length:
        return count
    middle = positions[length // 2]
    amount = rate * dot_first(weights, errors, length)
    i = int(middle)
    f = middle - i
    memory_add(values, bins, i % bins, (1.0 - f) * amount, m, field)
    memory_add(values, bins, (i + 1) % bins, f * amount, m, field)
    return count


@kernel
def allocate(p, st):
    """Make the memories for the period just measured: one value per step of it.

    The memories take over what repeats; the network map, which learned faster within the
    first period, learns x slower from the first allocation on. A loaded state's memories of
    the same length are taken (once: a loaded state is dropped at the first allocation).
    """
    m = st.misc
    bins = max(1, int(round(m[PERIOD] / p.period)))
    half = p.smoothing * (1.0 + m[LAG])
    triangle(st.weights, half)
    if m[MEMORIES_READY] == 0.0:
        m[MAP_RATE_X] = p.map_share * m[MAP_RATE_X]
    use = m[LOADED_READY] != 0.0 and m[LOADED_BINS] == bins
    for row in range(2):
        values = st.memories[row]
        for i in range(bins):
            values[i] = st.loaded[row][i] if use else 0.0
        m[LARGEST_Y + row] = largest(values, bins)
    m[MEMORIES_READY], m[BINS], m[HALF], m[LOADED_READY] = 1.0, float(bins), half, 0.0
    m[WINDOW_Y], m[WINDOW_X] = 0.0, 0.0


# --- the loop's latency: PRBS dither and correlation ----------------------------------------

@kernel
def prbs_bit(state):
    """Return (next state, +-1.0): one step of the dither's integer LCG and its bit 16."""
    state = (1103515245 * state + 12345) & 0x7FFFFFFF
    return state, 1.0 if state & 0x10000 else -1.0


@kernel
def dither(p, st):
    """Return the dither (y, x) of this step and remember it."""
    m = st.misc
    state, bit_y = prbs_bit(int(m[PRBS]))
    state, bit_x = prbs_bit(state)
    m[PRBS] = float(state)
    d_y, d_x = bit_y * p.dither[0], bit_x * p.dither[1]
    slot = int(m[DITHERS]) % (MAX_LAG + 1)
    st.dithers[slot][0], st.dithers[slot][1] = d_y, d_x
    m[DITHERS] += 1.0
    return d_y, d_x


@kernel
def lag_gains(p, st, j):
    """Return the (y, x) gain estimate at lag j."""
    n, a_y, a_x = st.misc[IDENT_COUNT], p.dither[0], p.dither[1]
    return (-st.correlations[j][0] / (n * a_y * a_y),
            -st.correlations[j][1] / (n * a_x * a_x))


@kernel
def decide(p, st):
    """Return (lag, clear): the answering lag, and whether it stands out.

    Clear: positive gains on both axes, and a summed gain above every other lag's by
    ``identification_margin`` standard errors.
    """
    m = st.misc
    n = m[IDENT_COUNT]
    lag, best = 0, 0.0
    for j in range(MAX_LAG + 1):
        g_y, g_x = lag_gains(p, st, j)
        if j == 0 or g_y + g_x > best:
            lag, best = j, g_y + g_x
    # sum() of the two standard errors (two terms: plain addition in every CPython)
    error = (0.0 + math.sqrt(m[SQUARE_Y] / n) / (p.dither[0] * math.sqrt(n))
             + math.sqrt(m[SQUARE_X] / n) / (p.dither[1] * math.sqrt(n)))
    others, first = 0.0, True
    for j in range(MAX_LAG + 1):
        if j != lag:
            g_y, g_x = lag_gains(p, st, j)
            if first or g_y + g_x > others:
                others, first = g_y + g_x, False
    margin = p.identification_margin * error
    g_y, g_x = lag_gains(p, st, lag)
    return lag, g_y > 0.0 and g_x > 0.0 and best >= larger(others, 0.0) + margin


@kernel
def identify(p, st, residual_y, residual_x):
    """Correlate the normalized residual of the last step with the dithers before it.

    The normalized residual of a step answers the dither of the step the controller acted on,
    L steps before: r~_k = -G delta_{k-1-L} + (what the dither does not explain). The tracker
    answers a dither one step after it acted at the earliest, so the first answering lag is
    clean: its correlation gives G > 0 on both axes, the later lags the tracker's answer.
    Returns True when the identification ended with this step.
    """
    m = st.misc
    made = int(m[DITHERS])
    if made < MAX_LAG + 1 or m[IDENT_DONE] != 0.0:
        return False
    for j in range(MAX_LAG + 1):
        delta, s = st.dithers[(made - 1 - j) % (MAX_LAG + 1)], st.correlations[j]
        s[0] += residual_y * delta[0]
        s[1] += residual_x * delta[1]
    m[SQUARE_Y] += residual_y * residual_y
    m[SQUARE_X] += residual_x * residual_x
    m[IDENT_COUNT] += 1.0
    if m[IDENT_COUNT] >= p.identification_steps[0]:
        lag, clear_ = decide(p, st)
        if clear_ or m[IDENT_COUNT] >= p.identification_steps[1]:
            m[IDENT_DONE], m[IDENT_CLEAR], m[IDENT_LAG] = 1.0, 1.0 if clear_ else 0.0, lag
            return True
    return False


@kernel
def identified(p, st):
    """Set the gains for the latency just identified, and the x rescale if there is none."""
    m = st.misc
    lag = int(m[IDENT_LAG])
    m[LAG] = float(lag)
    factor = p.kappa[lag] / p.kappa[0]
    scale = m[SCALE]
    m[KAPPA_NOW] = p.kappa[0] * factor * scale
    share = p.map_share if m[MEMORIES_READY] != 0.0 else 1.0
    m[MAP_RATE_Y] = factor * scale * p.map_rates[0]
    m[MAP_RATE_X] = share * (factor * scale * p.map_rates[1])
    if m[MEMORIES_READY] != 0.0 and lag:
        # A loop delay lowers the tracker's resonance (to about 1 / (4 (1 + L)) of the
        # sampling rate): the memories' kernel widens to stay well below it.
        m[HALF] = p.smoothing * (1.0 + lag)
        triangle(st.weights, m[HALF])
        m[WINDOW_Y], m[WINDOW_X] = 0.0, 0.0
    found, gain = approach_gain(st.approach, m[APPROACH_N], p.approach_steps)
    if m[IDENT_CLEAR] != 0.0 and lag == 0 and found and m[RESCUE] == 0.0:
        m[X_GAIN] = clipped(p, gain)


# --- the x loop gain: the approach fit and the rescue ---------------------------------------

@kernel
def approach_gain(sums, n, least):
    """Return (found, G_xx) of a_x = G_xx V_f + G_xy V_p + c once ``least`` steps were fitted.

    V are the sealed controller's commands (``command``, with the y correction that was
    applied), a_x the measured acceleration; least squares in closed form. found is False
    before ``least`` steps or without a solution.
    """
    if n < least:
        return False, 0.0
    f, p, a, ff, fp, pp, fa, pa = (sums[0], sums[1], sums[2], sums[3], sums[4], sums[5],
                                   sums[6], sums[7])
    cff, cfp, cpp = ff - f * f / n, fp - f * p / n, pp - p * p / n
    cfa, cpa = fa - f * a / n, pa - p * a / n
    det = cff * cpp - cfp * cfp
    if not det > 1e-12 * cff * cpp:
        return False, 0.0
    return True, (cfa * cpp - cpa * cfp) / det


@kernel
def free_space(p, st, s):
    """Fit the approach's x gain; start the rescue if the controller alone diverges.

    Where the first steps already show the controller's own x loop unstable (B G_xx dt / m
    above ``rescue_limit``, G_xx from a ridge fit of a_x = G_xx (V_f + B phi_f / m)), its
    command is rescaled from free space on.
    """
    m, prev, sums = st.misc, st.prev, st.approach
    v_p, v_f = command(prev, p.gains)
    a_x = (s[VX] - prev[VX]) / p.period
    v_p = v_p + p.k_p * m[APPLIED_P]
    m[APPROACH_N] += 1.0
    sums[0] += v_f
    sums[1] += v_p
    sums[2] += a_x
    sums[3] += v_f * v_f
    sums[4] += v_f * v_p
    sums[5] += v_p * v_p
    sums[6] += v_f * a_x
    sums[7] += v_p * a_x
    commanded = v_f + p.k_f * m[APPLIED_F]
    m[FREE_CROSS] += commanded * a_x
    m[FREE_SQUARE] += commanded * commanded
    estimate = (m[FREE_CROSS] + p.rescue_ridge) / (m[FREE_SQUARE] + p.rescue_ridge)
    if m[RESCUE] == 0.0 and estimate * p.k_f * p.period > p.rescue_limit:
        m[RESCUE], m[X_GAIN] = 1.0, clipped(p, estimate)


# --- the wall's slope under the tool --------------------------------------------------------

@kernel
def slope_take(p, sums, vx, vy, force_rate):
    """Take one step's tool velocity and force rate in contact (forgetting the old ones).

    On a wall x_w = s(y) pressed with F_e = K_e (x - s(y)), the tool moves as
    xd = s' yd + Fd_e / K_e: a least-squares fit of xd to (yd, Fd_e) with forgetting gives s'
    (and 1 / K_e) without knowing the stiffness; the penetration term keeps the force's own
    motion out of the slope (without it a flat wall reads s' = -0.003, 0.03 N of error).
    """
    keep = 1.0 - p.slope_forgetting
    sums[0] = keep * sums[0] + vy * vy
    sums[1] = keep * sums[1] + vy * force_rate
    sums[2] = keep * sums[2] + force_rate * force_rate
    sums[3] = keep * sums[3] + vx * vy
    sums[4] = keep * sums[4] + vx * force_rate


@kernel
def slope_fit(p, sums):
    """Return the fitted wall slope s' (0 before any motion)."""
    yy, yf, ff, xy, xf = sums[0], sums[1], sums[2], sums[3], sums[4]
    yy += p.slope_ridge
    ff += 1e-12 + 1e-6 * ff
    det = yy * ff - yf * yf
    return (xy * ff - xf * yf) / det if det > 0.0 else 0.0


# --- the law --------------------------------------------------------------------------------

@kernel
def learn_from(p, st, s, slot):
    """Learn from the step prev -> s, which the output of the step in ``acted[slot]`` acted on.

    That row holds that output's tracker state, memory position, wall correction and contact
    state, ``acted_u[slot]`` its network input.
    """
    m, prev, row = st.misc, st.prev, st.acted[slot]
    theta_p, theta_f, has_position, position, wall = row[0], row[1], row[2], row[3], row[4]
    settled = row[5] != 0.0 and m[SETTLED] != 0.0
    k_p, k_f = p.k_p, p.k_f
    r_p, r_f = residuals(prev, s, p.gains, p.period)
    r_f = r_f + k_f * wall if prev[CONTACT] != 0.0 else 0.0  # w.r.t. the rewritten reference
    residual_y, residual_x = r_p / k_p, r_f / k_f
    m[SIGNAL_P], m[SIGNAL_F] = r_p, r_f
    if m[IDENT_DONE] == 0.0 and m[DITHERS] > 0.0 and settled:
        if identify(p, st, residual_y, residual_x):
            identified(p, st)
    keep, kappa = 1.0 - p.tracker_leak, m[KAPPA_NOW]
    m[THETA_P] = keep * m[THETA_P] + kappa * residual_y
    if settled:
        m[THETA_F] = keep * m[THETA_F] + kappa * residual_x
    # What that output lacked: the tracker's share then plus what was still missing.
    needed_y, needed_x = theta_p + residual_y, theta_f + residual_x if settled else 0.0
    forward(st.net, st.acted_u[slot])
    nlms_steps(st.net, (needed_y, needed_x), (m[MAP_RATE_Y], m[MAP_RATE_X]), p.normalization)
    momentum_step(st.net, 0.0)
    if m[MEMORIES_READY] != 0.0 and has_position != 0.0:
        bins, length, w = int(m[BINS]), 2 * int(m[HALF]) + 1, st.windows
        m[WINDOW_Y] = memory_learn(st.memories[0], bins, w[0], w[1], int(m[WINDOW_Y]),
                                   st.weights, length, position, needed_y, m[MEMORY_RATE_Y],
                                   m, LARGEST_Y)
        if settled:
            m[WINDOW_X] = memory_learn(st.memories[1], bins, w[2], w[3], int(m[WINDOW_X]),
                                       st.weights, length, position, needed_x,
                                       m[MEMORY_RATE_X], m, LARGEST_X)
        else:
            m[WINDOW_X] = 0.0
    if settled:
        slope_take(p, st.slope, 0.5 * (prev[VX] + s[VX]), 0.5 * (prev[VY] + s[VY]),
                   (s[FX] - prev[FX]) / p.period)


@kernel
def repetitive_step(p, st, s, learn):
    """Learn from what the output that acted on the last step did; return phi of this step.

    The kernel of ``RepetitiveLaw.step`` (module docstring); p: ``repetitive_params``; st:
    ``RepetitiveState``; s: the sample tuple.
    """
    m, prev = st.misc, st.prev
    if clock_update(p, m, s[T], s[RVY]) or (m[MEMORIES_READY] == 0.0
                                            and m[PERIOD_KNOWN] != 0.0):
        allocate(p, st)
    has_previous, contact = m[HAS_PREVIOUS] != 0.0, s[CONTACT] != 0.0
    settled = m[SETTLED] != 0.0
    if not contact:
        settled = False
    elif not settled and has_previous and prev[CONTACT] != 0.0 and s[FX] < prev[FX]:
        settled = True  # the impact's force peak has passed: x is the law's now
    m[SETTLED] = 1.0 if settled else 0.0
    m[SETTLED_STEPS] = m[SETTLED_STEPS] + 1.0 if settled else 0.0
    if has_previous and prev[CONTACT] == 0.0 and not contact:
        free_space(p, st, s)
    made = int(m[ACTED])
    if learn and has_previous and made > m[LAG]:
        learn_from(p, st, s, (made - 1 - int(m[LAG])) % HISTORY)
    # This step's output.
    map_inputs(st.u, s, p.scaling, p.direction_scale)
    forward(st.net, st.u)
    position, m_y, m_x = 0.0, 0.0, 0.0
    memories = m[MEMORIES_READY] != 0.0
    if memories:
        bins = m[BINS]
        position = (clock_position(m, s[T], bins) + m[LAG]) % bins  # read where it will act
        m_y = memory_read(st.memories[0], int(bins), position)
        if settled:
            m_x = memory_read(st.memories[1], int(bins), position)
    wall = slope_fit(p, st.slope) * (s[RVY] + s[RAY] / p.k_f) if settled else 0.0
    d_y, d_x = 0.0, 0.0
    if learn and m[IDENT_DONE] == 0.0 and m[SETTLED_STEPS] > p.identification_delay:
        d_y, d_x = dither(p, st)
    slot = made % HISTORY
    row, u = st.acted[slot], st.acted_u[slot]
    row[0], row[1], row[2], row[3] = m[THETA_P], m[THETA_F], 1.0 if memories else 0.0, position
    row[4], row[5] = wall, 1.0 if settled else 0.0
    for i in range(len(u)):
        u[i] = st.u[i]
    m[ACTED] = made + 1.0
    for i in range(len(prev)):
        prev[i] = s[i]
    m[HAS_PREVIOUS] = 1.0
    phi_p = m[THETA_P] + st.net.phi[0] + m_y + d_y
    if settled:
        parts = m[THETA_F] + st.net.phi[1] + m_x + wall + d_x
    elif m[RESCUE] != 0.0:
        parts = 0.0  # free space with the rescue: only the rescaled command
    else:
        m[APPLIED_P], m[APPLIED_F] = phi_p, 0.0
        return phi_p, 0.0  # free space is the controller's own in x
    inverse = 1.0 / m[X_GAIN]
    phi_f = (inverse - 1.0) * command(s, p.gains)[1] / p.k_f + inverse * parts
    m[APPLIED_P], m[APPLIED_F] = phi_p, phi_f
    return phi_p, phi_f


@kernel
def repetitive_health(p, st):
    """Return the network's weight norm or 10 x the largest memory / bound, the larger.

    10 is a memory at the envelope's bound; inf a tracker that is not finite.
    """
    m = st.misc
    if not (math.isfinite(m[THETA_P]) and math.isfinite(m[THETA_F])):
        return math.inf
    worst = weight_norm(st.net.w1, st.net.w2)
    if m[MEMORIES_READY] != 0.0:
        for row in range(2):
            worst = larger(worst, 10.0 * m[LARGEST_Y + row] / p.max_correction[row])
    return worst


@kernel
def repetitive_reset(p, st, scale):
    """Return to the initial state: nothing learned, the initial features, gains x scale."""
    for rows in (st.memories, st.loaded, st.windows, st.dithers, st.correlations, st.acted,
                 st.acted_u):
        zero_rows(rows)
    for values in (st.u, st.prev, st.weights, st.approach, st.slope):
        zero(values)
    repetitive_start(p, st, scale)


@kernel
def repetitive_start(p, st, scale):
    """Start from a state whose containers are zero: the initial features, gains x scale."""
    restart(st.net, st.w1, st.w2)
    m = st.misc
    clear(m, SCALE, scale)
    if p.task_period > 0.0:
        m[PERIOD_KNOWN], m[PERIOD], m[ANCHOR_KNOWN], m[ANCHOR] = 1.0, p.task_period, 1.0, 0.0
    m[X_GAIN], m[KAPPA_NOW] = 1.0, p.initial_kappa * scale
    m[MAP_RATE_Y], m[MAP_RATE_X] = scale * p.map_rates[0], scale * p.map_rates[1]
    m[MEMORY_RATE_Y], m[MEMORY_RATE_X] = scale * p.memory_rates[0], scale * p.memory_rates[1]
    m[PRBS], m[IDENT_DONE] = p.prbs, 1.0 - p.identifying


class RepetitiveLaw(KernelLaw):
    """Identified loop; tracker, network map, phase memories and wall motion (module doc)."""

    SECTIONS = {'repetitive': RepetitiveConfig, 'network': NetworkConfig,
                'scaling': InputScaling}
    velocity_channel = True
    KERNEL = LawKernel(repetitive_step, repetitive_health, repetitive_reset)
    SIGNALS = (SIGNAL_P, SIGNAL_F)

    def __init__(self, config, scale=1.0):
        """Start from nothing learned; ``scale`` multiplies every learning gain."""
        super().__init__(config, scale)
        rc, nc = config.repetitive, config.network
        self.network = NeuralNetwork(type(nc)(hidden=nc.hidden, learning_rates=(0.0, 0.0),
                                              momentum=0.0, init_scale=0.0, seed=nc.seed,
                                              inputs=4, outputs=2))
        rng = random.Random(nc.seed)
        self.network.set_weights(
            [[rng.uniform(-rc.feature_scale, rc.feature_scale) for _ in row]
             for row in self.network.w1],
            [[0.0] * len(row) for row in self.network.w2])
        self.params = repetitive_params(config)
        bins, width = state_sizes(config)

        def rows(n, length):
            return [[0.0] * length for _ in range(n)]

        self._data = RepetitiveState(
            None, [0.0] * 4, [0.0] * 15, [0.0] * len(MISC), rows(2, bins), rows(2, 1),
            rows(4, width), [0.0] * width, rows(MAX_LAG + 1, 2), rows(MAX_LAG + 1, 2),
            [0.0] * 8, [0.0] * 5, rows(HISTORY, len(ACTED_FIELDS)), rows(HISTORY, 4),
            *self.network.weights())
        repetitive_start(self.params, self.kernel_state(), scale)

    def kernel_state(self):
        """Return the ``RepetitiveState`` of this law (its own lists)."""
        return self._data._replace(net=self.network.data)

    @property
    def theta(self):
        """The tracker states (phi_p, phi_f)."""
        return (self._data.misc[THETA_P], self._data.misc[THETA_F])

    @theta.setter
    def theta(self, value):
        self._data.misc[THETA_P], self._data.misc[THETA_F] = value

    @property
    def lag(self):
        """The reference latency in steps the law works with (identified or loaded)."""
        return int(self._data.misc[LAG])

    @property
    def x_gain(self):
        """G_xx the x command is rescaled by (1.0: not rescaled)."""
        return self._data.misc[X_GAIN]

    @property
    def rescue(self):
        """True once the controller's own x loop was found unstable in free space."""
        return self._data.misc[RESCUE] != 0.0

    @property
    def period(self):
        """The task period in use [s] (measured or given), None before it is known."""
        m = self._data.misc
        return m[PERIOD] if m[PERIOD_KNOWN] != 0.0 else None

    @property
    def memories(self):
        """The memories (y, x) as lists of one value per step of the period (copies), or None."""
        m = self._data.misc
        if m[MEMORIES_READY] == 0.0:
            return None
        return tuple(list(values[:int(m[BINS])]) for values in self._data.memories)

    @property
    def identification(self):
        """(done, clear, steps) of the latency identification."""
        m = self._data.misc
        return m[IDENT_DONE] != 0.0, m[IDENT_CLEAR] != 0.0, int(m[IDENT_COUNT])

    def state(self):
        """Return what was learned (format ``nnref-repetitive-1``).

        The network's weights, the task period and both memories (one value per step of the
        period, phase 0 at an upward reversal of the reference's y velocity), the wall-slope
        fit, the identified latency and x gain. The tracker and the dither start again.
        """
        memories = self.memories
        return {'format': STATE_FORMAT, 'network': self.network.state(),
                'period': self.period, 'memories': None if memories is None else list(memories),
                'slope': list(self._data.slope), 'lag': self.lag, 'x_gain': self.x_gain}

    def load_state(self, state):
        """Take a state of ``state()``; ValueError (one line) and no change if it is bad.

        The memories are used once this run measures the same period (to 1 %).
        """
        check_format(state, STATE_FORMAT, STATE_KEYS)
        lag = state['lag']
        if type(lag) is not int or not 0 <= lag <= MAX_LAG:
            raise ValueError(f"'lag' must be an integer in [0, {MAX_LAG}]")
        x_gain = numbers(state['x_gain'], (), 'x_gain')
        low, high = self.config.repetitive.gain_range
        if not low <= x_gain <= high:
            raise ValueError(f"'x_gain' = {x_gain} is outside {self.config.repetitive.gain_range}")
        slope = numbers(state['slope'], (5,), 'slope')
        memories = None
        if state['period'] is not None or state['memories'] is not None:
            period = numbers(state['period'], (), 'period')
            if not 0.0 < period <= self.config.repetitive.max_period:
                raise ValueError(f"'period' = {period} s is outside (0, "
                                 f'{self.config.repetitive.max_period}] s')
            bins = max(1, int(round(period / self.config.period)))
            memories = numbers(state['memories'], (2, bins), 'memories')
        self.network.load_state(state['network'])
        m = self._data.misc
        m[LOADED_READY] = 0.0
        if memories is not None and m[MEMORIES_READY] != 0.0 and m[BINS] == len(memories[0]):
            for row, values in enumerate(memories):
                self._data.memories[row][:len(values)] = values
                m[LARGEST_Y + row] = largest(values, len(values))
        elif memories is not None:
            self._data = self._data._replace(loaded=memories)
            m[LOADED_READY], m[LOADED_BINS] = 1.0, float(len(memories[0]))
        self._data.slope[:] = slope
        m[LAG], m[X_GAIN] = float(lag), x_gain
