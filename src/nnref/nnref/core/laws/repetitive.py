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
   x command is large (``ApproachFit``: a_x = G_xx V_f + G_xy V_p + c). Where the first steps
   already show the controller's own x loop unstable (B G_xx dt / m above ``rescue_limit``)
   its command is rescaled from the free space on ("rescue"). In contact, after the impact's
   force peak, a short PRBS dither (``Identification``) finds the reference latency L (the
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
   - two memories of the needed correction indexed by the task's phase (``Memory``): the
     period is measured from the raw reference's velocity reversals (``PeriodEstimate``), each
     period learns ``memory_rates`` of what the last one still lacked, through a zero-phase
     kernel (a repetitive / iterative-learning controller); they take over from the tracker
     and the network and converge toward the exact-model limit;
   - the wall's own motion: on a wall x = s(y) the reference velocity that makes F_e = F_d
     once the impedance is realized is s' (yd_d + ydd_d m / B) (the xd, xdd terms of eq. 20);
     s' is fitted to the tool's motion in contact, xd = s' yd + Fd_e / K_e (``WallSlope``),
     without knowing K_e.
5. **Free space** is the controller's own in x (the approach and the impact are not
   rewritten) unless the rescue is on; y is compensated everywhere.

phi_f is always a velocity offset of the x reference (``velocity_channel``), phi_p shifts y_d.
docs/paper_map.md relates each part to eqs. (10)-(26) and measures it.
"""

from dataclasses import dataclass
import math
import random

from nnref.core.laws.base import (
    check_format,
    impedance_command,
    impedance_residuals,
    Law,
    numbers,
)
from nnref.core.laws.network import InputScaling
from nnref.core.network import NetworkConfig, NeuralNetwork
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


class PeriodEstimate:
    """The period of the raw reference's y motion, from the sign changes of its velocity.

    A crossing time is interpolated between the two samples around it. The period is the time
    between two crossings in the same direction, or twice that between the last two opposite
    ones until there are two of a kind. The phase is anchored at an upward crossing (or half a
    period after a downward one), so a memory means the same in every run of the same task.
    ``fixed`` > 0 gives the period instead (anchored at t = 0).
    """

    def __init__(self, fixed=0.0, longest=20.0):
        """Know nothing yet (or the fixed period)."""
        self.fixed, self.longest = fixed, longest
        self.period = fixed if fixed > 0.0 else None
        self.anchor = 0.0 if fixed > 0.0 else None
        self._previous = None  # (t, vy) of the last sample
        self._last = {1: None, -1: None}  # direction -> last crossing time

    def update(self, t, vy):
        """Take the raw reference velocity at t; return True when the period changed."""
        if self.fixed > 0.0:
            return False
        prev, self._previous = self._previous, (t, vy)
        if prev is None:
            return False
        t0, v0 = prev
        if (v0 < 0.0) == (vy < 0.0) or v0 == vy:
            return False
        direction = 1 if vy > v0 else -1
        tc = t0 + (t - t0) * (-v0) / (vy - v0)
        same, other = self._last[direction], self._last[-direction]
        self._last[direction] = tc
        if same is not None:
            estimate = tc - same
        elif other is not None:
            estimate = 2.0 * (tc - other)
        else:
            return False
        if not 0.0 < estimate <= self.longest:
            return False
        if direction == 1:
            self.anchor = tc
        elif self.anchor is None:
            self.anchor = tc - 0.5 * estimate
        changed = self.period is None or abs(estimate - self.period) > 0.01 * self.period
        if changed:
            self.period = estimate
        return changed

    def position(self, t, bins):
        """Return the position of time t in a table of ``bins`` per period, or None."""
        if self.period is None:
            return None
        return ((t - self.anchor) / self.period) % 1.0 * bins


def kernel(half_width):
    """Return the weights of a triangular zero-phase kernel of ``half_width`` steps a side."""
    weights = [half_width + 1 - abs(j) for j in range(-half_width, half_width + 1)]
    total = sum(weights)
    return tuple(w / total for w in weights)


class Memory:
    """A periodic table of ``bins`` values, read and written at fractional positions.

    ``learn`` takes the error of each step at its position; once a kernel's window of errors
    is in, it adds ``rate`` times their kernel average at the position in the middle of the
    window (``half`` steps back): a zero-phase filter (the Q filter of repetitive control),
    and no value ahead of the one in use changes within the period.
    """

    def __init__(self, bins, weights):
        """Start at zero with the kernel ``weights``."""
        self.values = [0.0] * bins
        self.bins = bins
        self.weights = weights
        self._window = []  # (position, error) of the last len(weights) steps

    def read(self, position):
        """Return the value at ``position`` (linear interpolation, periodic)."""
        i = int(position)
        f = position - i
        v, n = self.values, self.bins
        return (1.0 - f) * v[i % n] + f * v[(i + 1) % n]

    def learn(self, position, error, rate):
        """Take the error of a step at its position; learn the window's middle."""
        window = self._window
        window.append((position, error))
        if len(window) > len(self.weights):
            del window[0]
        if len(window) < len(self.weights):
            return
        middle = window[len(window) // 2][0]
        amount = rate * sum(w * e for w, (_, e) in zip(self.weights, window))
        i = int(middle)
        f = middle - i
        v, n = self.values, self.bins
        v[i % n] += (1.0 - f) * amount
        v[(i + 1) % n] += f * amount

    def restart(self, weights=None):
        """Start the window again (a step without a valid error), optionally a new kernel."""
        self._window = []
        if weights is not None:
            self.weights = weights


class Identification:
    """The reference latency L from a PRBS dither, and whether it stands out.

    The normalized residual of a step answers the dither of the step the controller acted on,
    L steps before: r~_k = -G delta_{k-1-L} + (what the dither does not explain). The tracker
    answers a dither one step after it acted at the earliest, so the first answering lag is
    clean: its correlation gives G > 0 on both axes, the later lags the tracker's answer.
    """

    def __init__(self, config, seed):
        """Start the dither's generator from ``seed``."""
        self.config = config
        self.amplitudes = config.dither
        self._state = (seed * 2654435761 + 1) & 0x7FFFFFFF
        self.dithers = []  # the dither of the last MAX_LAG + 1 steps, newest last
        self.sums = [[0.0, 0.0] for _ in range(MAX_LAG + 1)]  # per lag and axis
        self.squares = [0.0, 0.0]
        self.count = 0
        self.done = not all(a > 0.0 for a in self.amplitudes)
        self.clear = False
        self.lag = 0

    def _bit(self):
        self._state = (1103515245 * self._state + 12345) & 0x7FFFFFFF
        return 1.0 if self._state & 0x10000 else -1.0

    def dither(self):
        """Return the dither (y, x) of this step and remember it."""
        d = (self._bit() * self.amplitudes[0], self._bit() * self.amplitudes[1])
        self.dithers.append(d)
        del self.dithers[:-(MAX_LAG + 1)]
        return d

    def take(self, residual):
        """Correlate the normalized residual of the last step with the dithers before it."""
        if len(self.dithers) < MAX_LAG + 1 or self.done:
            return
        for j in range(MAX_LAG + 1):
            delta, s = self.dithers[-1 - j], self.sums[j]
            s[0] += residual[0] * delta[0]
            s[1] += residual[1] * delta[1]
        self.squares[0] += residual[0] * residual[0]
        self.squares[1] += residual[1] * residual[1]
        self.count += 1
        low, high = self.config.identification_steps
        if self.count >= low:
            lag, clear = self.decide()
            if clear or self.count >= high:
                self.done, self.clear, self.lag = True, clear, lag

    def gains(self):
        """Return the (y, x) gain estimate at every lag."""
        n, (a_y, a_x) = self.count, self.amplitudes
        return [(-s[0] / (n * a_y * a_y), -s[1] / (n * a_x * a_x)) for s in self.sums]

    def decide(self):
        """Return (lag, clear): the answering lag, and whether it stands out.

        Clear: positive gains on both axes, and a summed gain above every other lag's by
        ``identification_margin`` standard errors.
        """
        n, amplitudes = self.count, self.amplitudes
        gains = self.gains()
        sizes = [g_y + g_x for g_y, g_x in gains]
        lag = max(range(len(sizes)), key=lambda j: sizes[j])
        error = sum(math.sqrt(sq / n) / (a * math.sqrt(n))
                    for sq, a in zip(self.squares, amplitudes))
        others = max(v for j, v in enumerate(sizes) if j != lag)
        margin = self.config.identification_margin * error
        g_y, g_x = gains[lag]
        return lag, g_y > 0.0 and g_x > 0.0 and sizes[lag] >= max(others, 0.0) + margin


class ApproachFit:
    """G_xx from the approach in free space: a_x = G_xx V_f + G_xy V_p + c, least squares.

    V are the sealed controller's commands (``impedance_command``, with the y correction
    that was applied), a_x the measured acceleration; the fit is solved in closed form.
    """

    def __init__(self):
        """No sample yet."""
        self.n = 0
        self.sums = [0.0] * 8  # V_f, V_p, a, V_f^2, V_f V_p, V_p^2, V_f a, V_p a

    def take(self, v_f, v_p, a_x):
        """Take one step's commands and x acceleration."""
        self.n += 1
        for i, v in enumerate((v_f, v_p, a_x, v_f * v_f, v_f * v_p, v_p * v_p, v_f * a_x,
                               v_p * a_x)):
            self.sums[i] += v

    def gain(self, least):
        """Return G_xx once ``least`` steps were fitted (None without a solution)."""
        n = self.n
        if n < least:
            return None
        f, p, a, ff, fp, pp, fa, pa = self.sums
        cff, cfp, cpp = ff - f * f / n, fp - f * p / n, pp - p * p / n
        cfa, cpa = fa - f * a / n, pa - p * a / n
        det = cff * cpp - cfp * cfp
        if not det > 1e-12 * cff * cpp:
            return None
        return (cfa * cpp - cpa * cfp) / det


class WallSlope:
    """The wall's slope s' = dx/dy under the tool, from the tool's motion in contact.

    On a wall x_w = s(y) pressed with F_e = K_e (x - s(y)), the tool moves as
    xd = s' yd + Fd_e / K_e: a least-squares fit of xd to (yd, Fd_e) with forgetting gives s'
    (and 1 / K_e) without knowing the stiffness; the penetration term keeps the force's own
    motion out of the slope (without it a flat wall reads s' = -0.003, 0.03 N of error).
    """

    def __init__(self, forgetting, ridge):
        """No sample yet."""
        self.forgetting, self.ridge = forgetting, ridge
        self.sums = [0.0] * 5  # yd^2, yd Fd, Fd^2, xd yd, xd Fd

    def take(self, vx, vy, force_rate):
        """Take one step's tool velocity and force rate in contact."""
        keep = 1.0 - self.forgetting
        s = self.sums
        for i, v in enumerate((vy * vy, vy * force_rate, force_rate * force_rate, vx * vy,
                               vx * force_rate)):
            s[i] = keep * s[i] + v

    def slope(self):
        """Return the fitted s' (0 before any motion)."""
        yy, yf, ff, xy, xf = self.sums
        yy += self.ridge
        ff += 1e-12 + 1e-6 * ff
        det = yy * ff - yf * yf
        return (xy * ff - xf * yf) / det if det > 0.0 else 0.0


def reference_inputs(raw, scaling, direction_scale):
    """Return the network map's input: y_d, yd_d, ydd_d (scaled) and the direction."""
    s = scaling
    return [raw.y / s.position, raw.vy / s.velocity, raw.ay / s.acceleration,
            math.tanh(raw.vy / direction_scale)]


class RepetitiveLaw(Law):
    """Identified loop; tracker, network map, phase memories and wall motion (module doc)."""

    SECTIONS = {'repetitive': RepetitiveConfig, 'network': NetworkConfig,
                'scaling': InputScaling}
    velocity_channel = True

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
        self.clock = PeriodEstimate(rc.task_period, rc.max_period)
        self.memories = None  # (y, x) once a period is known
        self._loaded = None  # memories of a loaded state, used once the period matches
        self.theta = (0.0, 0.0)
        self.wall = WallSlope(rc.slope_forgetting, rc.slope_ridge)
        self.approach = ApproachFit()
        self.ident = Identification(rc, nc.seed)
        self.lag = 0
        self.x_gain = 1.0  # G_xx the x command is rescaled by (1: not rescaled)
        self.rescue = False
        self._kappa = rc.initial_kappa * scale
        self._map_rates = tuple(scale * r for r in rc.map_rates)
        self._memory_rates = tuple(scale * r for r in rc.memory_rates)
        self._free = [0.0, 0.0]  # the rescue's fit of a_x = G (V_f + B phi_f / m): sums
        self._settled = False  # in contact and past the impact's force peak
        self._settled_steps = 0
        self._acted = []  # (theta, memory read position, inputs, wall, settled) per step
        self._applied = (0.0, 0.0)  # phi of the last step
        self._previous = None

    # --- the loop -------------------------------------------------------------------------

    def _allocate(self):
        """Make the memories for the period just measured: one value per step of it."""
        rc = self.config.repetitive
        bins = max(1, int(round(self.clock.period / self.config.period)))
        weights = kernel(rc.smoothing * (1 + self.lag))
        if self.memories is None:
            # The memories take over what repeats; the network map, which learned faster
            # within the first period, learns x slower from now on.
            self._map_rates = (self._map_rates[0], rc.map_share * self._map_rates[1])
        self.memories = (Memory(bins, weights), Memory(bins, weights))
        loaded, self._loaded = self._loaded, None
        if loaded is not None and len(loaded[0]) == bins:
            for memory, values in zip(self.memories, loaded):
                memory.values = list(values)

    def _identified(self):
        """Set the gains for the latency just identified, and the x rescale if there is none."""
        rc, ident = self.config.repetitive, self.ident
        self.lag = ident.lag
        factor = KAPPA[ident.lag] / KAPPA[0]
        self._kappa = KAPPA[0] * factor * self.scale
        share = rc.map_share if self.memories is not None else 1.0
        rate_y, rate_x = (factor * self.scale * r for r in rc.map_rates)
        self._map_rates = (rate_y, share * rate_x)
        if self.memories is not None and ident.lag:
            # A loop delay lowers the tracker's resonance (to about 1 / (4 (1 + L)) of the
            # sampling rate): the memories' kernel widens to stay well below it.
            for memory in self.memories:
                memory.restart(kernel(rc.smoothing * (1 + ident.lag)))
        gain = self.approach.gain(rc.approach_steps)
        if ident.clear and ident.lag == 0 and gain is not None and not self.rescue:
            low, high = rc.gain_range
            self.x_gain = min(high, max(low, gain))

    def _free_space(self, prev, sample):
        """Fit the approach's x gain; start the rescue if the controller alone diverges."""
        c, rc, g = self.config, self.config.repetitive, self.config.gains
        k_p = g.position_stiffness / g.position_mass
        k_f = g.force_damping / g.force_mass
        v_p, v_f = impedance_command(prev, g)
        a_x = (sample.vx - prev.vx) / c.period
        self.approach.take(v_f, v_p + k_p * self._applied[0], a_x)
        commanded = v_f + k_f * self._applied[1]
        self._free[0] += commanded * a_x
        self._free[1] += commanded * commanded
        estimate = (self._free[0] + rc.rescue_ridge) / (self._free[1] + rc.rescue_ridge)
        if not self.rescue and estimate * k_f * c.period > rc.rescue_limit:
            low, high = rc.gain_range
            self.rescue, self.x_gain = True, min(high, max(low, estimate))

    def step(self, sample, learn):
        """Learn from what the output that acted on the last step did; return phi."""
        c, rc, g = self.config, self.config.repetitive, self.config.gains
        k_p = g.position_stiffness / g.position_mass
        k_f = g.force_damping / g.force_mass
        if self.clock.update(sample.t, sample.raw.vy) or (
                self.memories is None and self.clock.period is not None):
            self._allocate()
        prev = self._previous
        if not sample.contact:
            self._settled = False
        elif not self._settled and prev is not None and prev.contact and sample.fx < prev.fx:
            self._settled = True  # the impact's force peak has passed: x is the law's now
        self._settled_steps = self._settled_steps + 1 if self._settled else 0
        if prev is not None and not prev.contact and not sample.contact:
            self._free_space(prev, sample)
        if learn and prev is not None and len(self._acted) > self.lag:
            self._learn(prev, sample, *self._acted[-1 - self.lag], k_p, k_f)
        # This step's output.
        inputs = reference_inputs(sample.raw, c.scaling, rc.direction_scale)
        out = self.network.forward(inputs)
        mem = self.memories
        position = None
        if mem is not None:
            now = self.clock.position(sample.t, mem[0].bins)
            if now is not None:
                position = (now + self.lag) % mem[0].bins  # read where it will act
        m_y = mem[0].read(position) if position is not None else 0.0
        m_x = mem[1].read(position) if position is not None and self._settled else 0.0
        wall = (self.wall.slope() * (sample.raw.vy + sample.raw.ay / k_f)
                if self._settled else 0.0)
        d_y = d_x = 0.0
        if learn and not self.ident.done and self._settled_steps > rc.identification_delay:
            d_y, d_x = self.ident.dither()
        self._acted.append((self.theta, position, inputs, wall, self._settled))
        del self._acted[:-(MAX_LAG + 2)]
        self._previous = sample
        phi_p = self.theta[0] + out[0] + m_y + d_y
        if self._settled:
            parts = self.theta[1] + out[1] + m_x + wall + d_x
        elif self.rescue:
            parts = 0.0  # free space with the rescue: only the rescaled command
        else:
            self._applied = (phi_p, 0.0)
            return self._applied  # free space is the controller's own in x
        inverse = 1.0 / self.x_gain
        phi_f = (inverse - 1.0) * impedance_command(sample, g)[1] / k_f + inverse * parts
        self._applied = (phi_p, phi_f)
        return self._applied

    def _learn(self, prev, sample, theta, position, inputs, wall, settled, k_p, k_f):
        """Learn from the step prev -> sample, which the output of an earlier step acted on.

        theta, position, inputs, wall, settled: that output's tracker state, memory position,
        network input, wall correction and contact state.
        """
        c, rc = self.config, self.config.repetitive
        settled = settled and self._settled
        r_p, r_f = impedance_residuals(prev, sample, c.gains, c.period)
        r_f = r_f + k_f * wall if prev.contact else 0.0  # w.r.t. the wall-rewritten reference
        residual = (r_p / k_p, r_f / k_f)
        self.training_signal = (r_p, r_f)
        ident = self.ident
        if not ident.done and ident.dithers and settled:
            ident.take(residual)
            if ident.done:
                self._identified()
        keep, kappa, now = 1.0 - rc.tracker_leak, self._kappa, self.theta
        self.theta = (keep * now[0] + kappa * residual[0],
                      keep * now[1] + kappa * residual[1] if settled else now[1])
        # What that output lacked: the tracker's share then plus what was still missing.
        needed = (theta[0] + residual[0], theta[1] + residual[1] if settled else 0.0)
        self.network.forward(inputs)
        self.network.normalized_update(needed, self._map_rates, rc.normalization)
        mem = self.memories
        if mem is not None and position is not None:
            mem[0].learn(position, needed[0], self._memory_rates[0])
            if settled:
                mem[1].learn(position, needed[1], self._memory_rates[1])
            else:
                mem[1].restart()
        if settled:
            self.wall.take(0.5 * (prev.vx + sample.vx), 0.5 * (prev.vy + sample.vy),
                           (sample.fx - prev.fx) / c.period)

    # --- the interface --------------------------------------------------------------------

    def health(self):
        """Return the network's weight norm or 10 x the largest memory / bound, the larger.

        10 is a memory at the envelope's bound; inf a tracker that is not finite.
        """
        if not (math.isfinite(self.theta[0]) and math.isfinite(self.theta[1])):
            return math.inf
        worst = self.network.norm()
        if self.memories is not None:
            for memory, bound in zip(self.memories, self.config.envelope.max_correction):
                worst = max(worst, 10.0 * max(abs(v) for v in memory.values) / bound)
        return worst

    def state(self):
        """Return what was learned (format ``nnref-repetitive-1``).

        The network's weights, the task period and both memories (one value per step of the
        period, phase 0 at an upward reversal of the reference's y velocity), the wall-slope
        fit, the identified latency and x gain. The tracker and the dither start again.
        """
        memories = None if self.memories is None else [list(m.values) for m in self.memories]
        return {'format': STATE_FORMAT, 'network': self.network.state(),
                'period': self.clock.period, 'memories': memories,
                'slope': list(self.wall.sums), 'lag': self.lag, 'x_gain': self.x_gain}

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
        self._loaded = memories
        if memories is not None and self.memories is not None:
            if self.memories[0].bins == len(memories[0]):
                for memory, values in zip(self.memories, memories):
                    memory.values = list(values)
                self._loaded = None
        self.wall.sums = slope
        self.lag, self.x_gain = lag, x_gain
