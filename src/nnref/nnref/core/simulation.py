"""Closed-loop simulation of plant + task + (compensator) + sealed controller.

This is the ground truth that the ROS node graph must reproduce in lockstep. One control step
k at t_k = k * period runs in exactly the order the graph does:

1. the plant reports its measurement at t_k;
2. the task gives the raw desired reference and F_d at t_k;
3. the compensator (if any) learns from the measurement and rewrites the reference;
4. the controller's supervisor validates the (rewritten) reference (``ReferenceGuard``) and
   computes tau_k from the measurement and the reference it chose (hold on a miss, protective
   stop on excessive force), exactly as the controller node does;
5. the plant integrates tau_k over [t_k, t_{k+1}].
"""

from dataclasses import dataclass

import numpy as np

from nnref.core.compensator import ReferenceCompensator
from nnref.core.controller import ImpedanceController
from nnref.core.plant import Plant
from nnref.core.signals import ReferencePoint
from nnref.core.supervisor import ControllerSupervisor
from nnref.core.trajectory import TaskTrajectory


def reference_array(r):
    """Return a ReferencePoint as the array [x, y, vx, vy, ax, ay]."""
    return (r.x, r.y, r.vx, r.vy, r.ax, r.ay)


@dataclass
class SimulationResult:
    """Time series of a closed-loop run, one row per control step k (arrays, SI units).

    t (N,), q (N, 2), qd (N, 2), force (N, 2) measured F_e, tool (N, 2) true tool position,
    desired (N, 6) raw task reference [x, y, vx, vy, ax, ay], reference (N, 6) what the
    controller got, desired_force (N,), tau (N, 2) commanded torque, phi (N, 2)
    [phi_p, phi_f], contact (N,) the controller's contact decision.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray
    tool: np.ndarray
    desired: np.ndarray
    reference: np.ndarray
    desired_force: np.ndarray
    tau: np.ndarray
    phi: np.ndarray
    contact: np.ndarray


class ClosedLoop:
    """The objects of one scenario wired in the lockstep order above."""

    def __init__(self, scenario, reference_fault=None, plant_kernel='auto'):
        """Instantiate plant, task, controller and (optional) compensator of ``scenario``.

        reference_fault: optional fault injection ``f(k, reference)`` returning what reaches
        the controller at step k: a ReferencePoint, None (nothing arrives) or a
        (frame_id, ReferencePoint) pair.
        plant_kernel: the plant's integrator, 'auto', 'c' or 'python' (see ``Plant``).
        """
        self.scenario = scenario
        self.plant = Plant(scenario.plant, kernel=plant_kernel)
        self.task = TaskTrajectory(scenario.task)
        self.controller = ImpedanceController(scenario.controller)
        self.supervisor = ControllerSupervisor(scenario.controller, self.controller)
        self.compensator = (ReferenceCompensator(scenario.compensator)
                            if scenario.compensator is not None else None)
        self.reference_fault = reference_fault

    def step(self):
        """Run one control step; return (measurement, desired, reference, F_d, tau).

        reference is the one the controller used (the held one on a miss).
        """
        m = self.plant.measure()
        k = self.plant.step_index
        desired = self.task.sample(m.t)
        f_d = self.task.desired_force(m.t)
        reference = (self.compensator.step(m, desired, f_d)
                     if self.compensator is not None else desired)
        sent = reference if self.reference_fault is None else self.reference_fault(k, reference)
        if sent is not None:
            frame, point = sent if isinstance(sent, tuple) else ('base_link', sent)
            self.supervisor.offer(k, frame, point, k_now=k, k_done=k - 1)
        tau = self.supervisor.step(k, m.q, m.qd, m.force, f_d)
        if tau is None:  # nothing valid ever arrived: the node would not command either
            tau = (0.0, 0.0)
        used = self.supervisor.reference
        self.plant.step(tau)
        return m, desired, used if used is not None else ReferencePoint(0.0, 0.0), f_d, tau


def simulate(scenario, duration=5.0, plant_kernel='auto'):
    """Run ``scenario`` for ``duration`` seconds of sim time and return a SimulationResult."""
    loop = ClosedLoop(scenario, plant_kernel=plant_kernel)
    n = int(round(duration / scenario.plant.period))
    rows = []
    for _ in range(n):
        m, desired, reference, f_d, tau = loop.step()
        x, y = loop.plant.arm._kinematics(m.q[0], m.q[1])[:2]
        phi = loop.compensator.phi if loop.compensator is not None else (0.0, 0.0)
        rows.append((m.t, *m.q, *m.qd, *m.force, x, y, *reference_array(desired),
                     *reference_array(reference), f_d, *tau, *phi,
                     float(loop.controller.in_contact)))
    a = np.array(rows, dtype=float).reshape(n, 27)
    return SimulationResult(t=a[:, 0], q=a[:, 1:3], qd=a[:, 3:5], force=a[:, 5:7],
                            tool=a[:, 7:9], desired=a[:, 9:15], reference=a[:, 15:21],
                            desired_force=a[:, 21], tau=a[:, 22:24], phi=a[:, 24:26],
                            contact=a[:, 26].astype(bool))
