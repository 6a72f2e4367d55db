"""The fast path: the whole closed loop of ``simulate`` compiled by numba (nopython mode).

Importing this module imports numba and registers every ``@kernel`` of ``nnref.core`` with it
(``numba.extending.register_jitable``), so ``run`` below compiles the very functions the
objects call as plain Python: the plant's RK4, the task, the compensator and its law, the
envelope and divergence guard, the reference guard, the protective stop and the sealed
controller. ``run`` composes them in the order of ``ClosedLoop.step`` and ``simulate``; tests
prove it computes what the objects compute (tests/core/test_core_fused.py).

The law's kernels (``LAWS[method].KERNEL``) are globals of the loop: ``for_method(method)``
compiles a copy of ``_run`` per law, cached on disk under its own name (``cache=True``); the
cache is stamped with a hash of the source files of all kernels (``kernel.source_stamp``), so
editing any kernel recompiles. The ROS nodes never import this module.
"""

import inspect
import math
from types import FunctionType

import numba
from numba.core import caching
from numba.extending import overload, register_jitable
import numpy as np

from nnref.core import kernel as kernels
from nnref.core.compensator import fault, learning, measured_sample, NO_FAULT, rewrite, SATURATED
from nnref.core.controller import protected_torque
from nnref.core.envelope import clamp, healthy, window_push
from nnref.core.laws.base import CONTACT
from nnref.core.laws.registry import LAWS
from nnref.core.model import kinematics
from nnref.core.plant import rk4_step, sensor_reading, true_contact_force
from nnref.core.reference_guard import (
    ACCEPTED,
    arrival_reason,
    HOLD,
    LOST,
    NOTHING,
    order_reason,
    RATE,
    rate_exceeded,
    REJECTION_REASONS,
    REUSE,
    USE,
    use_reason,
    watchdog,
)
from nnref.core.supervisor import valid_target
from nnref.core.trajectory import desired_force, task_sample

_REGISTERED = set()


def register(function):
    """Make the plain Python ``function`` callable from compiled code (once); return it."""
    if function not in _REGISTERED:
        register_jitable(function)
        _REGISTERED.add(function)
    return function


for _function in kernels.KERNELS:
    register(_function)


def _typer(function, equivalent):
    def typer(*args):
        return equivalent
    typer.__signature__ = inspect.signature(function)
    return typer


for _function, _equivalent in kernels.COMPILED.items():
    overload(_function)(_typer(_function, _equivalent))

COLUMNS = 29
"""Values per row of ``run``'s output: the series of ``SimulationResult`` in SERIES order."""
C_REJECTIONS = 0
"""Index of the first of ``run``'s counters: one per reason of REJECTION_REASONS, then:"""
(C_HELD, C_REUSED, C_LOST_EVENTS, C_SATURATIONS, C_TARGETS_REJECTED, C_MEASUREMENTS_REJECTED,
 C_STOP_STEPS, C_LATCH_STEP, C_FORCE_OK, C_MAGNITUDE, C_SPEED, C_TRIPS, C_TRIP_REASON,
 C_CLAMPED, C_RATE_CLAMPED, C_MAX_HEALTH, C_FINAL_HEALTH, C_DIVERGED_STEP,
 N_COUNTERS) = range(len(REJECTION_REASONS), len(REJECTION_REASONS) + 19)
FRAME = REJECTION_REASONS.index('frame')


class _StampedLocator:
    """Mixin of a numba cache locator whose stamp is every kernel's source (module doc)."""

    def get_source_stamp(self):
        """Return the hash of every kernel's source file and of this one."""
        return kernels.source_stamp(__file__)


class _InTree(_StampedLocator, caching.InTreeCacheLocator):
    pass


class _UserWide(_StampedLocator, caching.UserWideCacheLocator):
    pass


class _Cache(caching.FunctionCache):
    """numba's function cache, with the locators above for this module's functions."""

    _impl_class = type('_Impl', (caching.CompileResultCacheImpl,),
                       {'_locator_classes': [caching.UserProvidedCacheLocator, _InTree,
                                             _UserWide]})


def _stamped(dispatcher):
    """Make ``dispatcher`` (njit, cache=True) use ``_Cache``."""
    dispatcher._cache = _Cache(dispatcher.py_func)
    return dispatcher


def _no_step(p, st, s, learn):
    return 0.0, 0.0


def _no_health(p, st):
    return 0.0


def _no_reset(p, st, scale):
    pass


for _function in (_no_step, _no_health, _no_reset):
    register(_function)


def law_kernels(method):
    """Return the (step, health, reset) kernels of ``method`` ('' for none: never called)."""
    if not method:
        return _no_step, _no_health, _no_reset
    return tuple(register(f) for f in LAWS[method].KERNEL)


law_step = law_health = law_reset = None
"""The law's kernels in ``_run``: bound per law by ``for_method`` (the globals of its copy)."""


@register_jitable
def _trip(window, trip_count, env, steps, period):
    """Trip the divergence guard: (trip_count, relearn now, rearm step) ('relearn')."""
    for i in range(len(window)):
        window[i] = 0.0
    trip_count += 1
    relearn, max_relearns, relearn_delay = env[5], env[6], env[8]
    if relearn != 0.0 and trip_count <= max_relearns:
        return trip_count, True, steps + max(1, int(round(relearn_delay / period)))
    return trip_count, False, 0


def _run(n, period, plant, h, substeps, state, sensor, noise, task, compensated,
        comp, velocity, env, law_p, law_st, guard, latest, frame_ok, latency, max_target,
        ctrl, stop, health_every, rows, counters, trip_times):
    """Run ``n`` control steps of the closed loop; write rows, counters and trip times.

    Returns the number of divergence trips recorded in ``trip_times``. Arguments: the
    kernel constants of each component (``simulate`` builds them from the scenario), the
    plant's initial state, the sensor noise of every step (n x 2), the compensator's law
    (``method``, its ``kernel_data``), the output arrays.
    """
    q1, q2, w1, w2 = state
    n_trips = 0
    # compensator
    steps, paused, rearming, rearm_step, tripped, trip_count = 0, 0, False, 0, False, 0
    phi_p, phi_f, has_previous = 0.0, 0.0, False
    ring, window = np.zeros(int(env[4])), np.zeros(3)
    max_health = 0.0
    # latency: references in flight (stamp, point)
    flight_k = np.zeros(latency + 1, dtype=np.int64)
    flight = np.zeros((latency + 1, 6))
    head, count = 0, 0
    # reference guard: one slot (simulate offers one reference per step)
    slot, slot_k, slot_full = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0, False
    newest, has_newest = 0, False
    last, last_step, last_used, has_last = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0, 0, False
    missed, fresh, lost = 0, 0, False
    # supervisor, stop, controller
    target, has_target = 0.0, False
    latched, hold_x, hold_y, in_contact = False, 0.0, 0.0, False
    for k in range(n):
        t = k * period
        tfx, tfy = true_contact_force(plant, q1, q2)
        fx, fy = sensor_reading(sensor, tfx, tfy, noise[k, 0], noise[k, 1])
        desired = task_sample(task, t)
        f_d = desired_force(task, t)
        published = desired
        if compensated and comp[5]:
            steps += 1
            s = measured_sample(comp, t, desired, q1, q2, w1, w2, fx, f_d)
            rearm, learn, paused = learning(comp, tripped, rearming, rearm_step, steps, paused)
            if rearm:
                tripped, rearming = False, False
            p_p, p_f = law_step(law_p, law_st, s, learn)
            finite = math.isfinite(p_p) and math.isfinite(p_f)
            why = fault(tripped, finite, tripped or not finite
                        or healthy(env[9], law_health(law_p, law_st)))
            if why != NO_FAULT:
                tripped = True
                counters[C_TRIP_REASON] = why
                trip_count, rearming, rearm_step = _trip(window, trip_count, env, steps, period)
                if rearming:
                    law_reset(law_p, law_st, env[7] ** trip_count)
            if not finite or tripped:
                p_p, p_f = 0.0, 0.0
            phi_p, c_p, r_p = clamp(p_p, has_previous, phi_p, env[0], env[2])
            phi_f, c_f, r_f = clamp(p_f, has_previous, phi_f, env[1], env[3])
            has_previous = True
            counters[C_CLAMPED] += c_p + c_f
            counters[C_RATE_CLAMPED] += r_p + r_f
            if learn and not tripped:
                clamped = 1.0 if c_p + c_f + r_p + r_f > 0 else 0.0
                if window_push(ring, window, clamped) > env[10]:
                    tripped = True
                    counters[C_TRIP_REASON] = SATURATED
                    trip_count, rearming, rearm_step = _trip(window, trip_count, env, steps,
                                                             period)
                    if rearming:
                        law_reset(law_p, law_st, env[7] ** trip_count)
            published = rewrite(desired, phi_p, phi_f, velocity, s[CONTACT] != 0.0)
        # the reference reaches the controller `latency` steps later
        stamp, sent, arrives = k, published, True
        if latency > 0:
            tail = (head + count) % (latency + 1)
            flight_k[tail] = k
            for i in range(6):
                flight[tail, i] = published[i]
            count += 1
            arrives = count > latency
            if arrives:
                stamp = flight_k[head]
                sent = (flight[head, 0], flight[head, 1], flight[head, 2], flight[head, 3],
                        flight[head, 4], flight[head, 5])
                head = (head + 1) % (latency + 1)
                count -= 1
        if arrives:  # ReferenceGuard.offer(stamp, 'base_link', sent, k_now=k, k_done=k - 1)
            code = ACCEPTED if frame_ok else FRAME
            if code == ACCEPTED:
                code = arrival_reason(guard, sent, stamp, True, k)
            if code == ACCEPTED and latest:
                code = order_reason(guard, stamp, True, k, has_newest, newest)
            if code == ACCEPTED and has_last and rate_exceeded(guard, sent[0], sent[1], stamp,
                                                               last[0], last[1], last_step):
                code = RATE
            if code == ACCEPTED:
                slot, slot_k, slot_full = sent, stamp, True
                if not has_newest or stamp > newest:
                    newest, has_newest = stamp, True
            else:
                counters[C_REJECTIONS + code] += 1
        # ControllerSupervisor.step(k, q, qd, force, f_d)
        tau1, tau2 = 0.0, 0.0
        if valid_target(max_target, f_d):
            target, has_target = f_d, True
        else:
            counters[C_TARGETS_REJECTED] += 1
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(w1)
                and math.isfinite(w2)):
            counters[C_MEASUREMENTS_REJECTED] += 1
        elif has_target:
            arm = ctrl[0]
            x, y, _, _, _, _ = kinematics(arm[5], arm[6], q1, q2)
            found, candidate, step = False, slot, slot_k
            if slot_full and (latest or slot_k == k):
                code = use_reason(guard, slot[0], slot[1], k, has_last, last[0], last[1],
                                  last_used, True, x, y)
                if code == ACCEPTED:
                    found = True
                else:
                    counters[C_REJECTIONS + code] += 1
            slot_full = False
            if not latest:
                step = k
            missed, fresh, lost, action, event = watchdog(guard, latest, found, missed, fresh,
                                                          lost, has_last)
            if event == LOST:
                counters[C_LOST_EVENTS] += 1
            reference = last
            if action == USE:
                last, last_step, last_used, has_last = candidate, step, k, True
                reference = candidate
            elif action == REUSE:
                counters[C_REUSED] += 1
            elif action == HOLD:
                counters[C_HELD] += 1
                reference = (last[0], last[1], 0.0, 0.0, 0.0, 0.0)
            if action != NOTHING:
                (tau1, tau2, in_contact, saturated, latch_now, force_ok, magnitude, speed,
                 hold_x, hold_y) = protected_torque(ctrl, stop, latched, hold_x, hold_y, q1,
                                                    q2, w1, w2, fx, fy, reference, target)
                if latch_now:
                    latched = True
                    counters[C_LATCH_STEP] = k
                    counters[C_FORCE_OK] = 1.0 if force_ok else 0.0
                    counters[C_MAGNITUDE], counters[C_SPEED] = magnitude, speed
                if latched:
                    counters[C_STOP_STEPS] += 1
                if saturated:
                    counters[C_SATURATIONS] += 1
        x, y, _, _, _, _ = kinematics(plant[0][5], plant[0][6], q1, q2)
        row = rows[k]
        row[0], row[1], row[2], row[3], row[4], row[5], row[6] = t, q1, q2, w1, w2, fx, fy
        row[7], row[8] = x, y
        for i in range(6):
            row[9 + i] = desired[i]
            row[15 + i] = published[i]
        row[21], row[22], row[23], row[24], row[25] = f_d, tau1, tau2, phi_p, phi_f
        row[26], row[27], row[28] = 1.0 if in_contact else 0.0, tfx, tfy
        if trip_count != counters[C_TRIPS]:
            counters[C_TRIPS] = trip_count
            trip_times[n_trips] = t
            n_trips += 1
        if compensated and k % health_every == 0:
            health = law_health(law_p, law_st)
            if health > max_health:
                max_health = health
        q1, q2, w1, w2 = rk4_step(plant, h, substeps, q1, q2, w1, w2, tau1, tau2)
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(w1)
                and math.isfinite(w2)):
            counters[C_DIVERGED_STEP] = k
            return n_trips
    if compensated:
        counters[C_FINAL_HEALTH] = law_health(law_p, law_st)
    counters[C_MAX_HEALTH] = max_health
    return n_trips



plant_step = _stamped(numba.njit(cache=True)(rk4_step))
"""``plant.rk4_step`` compiled alone (``Plant(compiled=True)``)."""

_RUNS = {}


def for_method(method):
    """Return the compiled closed loop (``_run``) with the kernels of the law ``method``.

    '' for a run without compensator. One numba dispatcher per law, cached on disk under its
    own name (``run_<method>``); compiled on its first call.
    """
    if method not in _RUNS:
        step, health, reset = law_kernels(method)
        name = f'run_{method or "none"}'
        namespace = dict(_run.__globals__, law_step=step, law_health=health, law_reset=reset)
        function = FunctionType(_run.__code__, namespace, name, _run.__defaults__)
        function.__qualname__, function.__doc__ = name, _run.__doc__
        _RUNS[method] = _stamped(numba.njit(cache=True)(function))
    return _RUNS[method]
