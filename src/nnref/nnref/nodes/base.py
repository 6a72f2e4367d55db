"""What every nnref node shares: parameters into config, step clock, diagnostics, wall timers."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from nnref.core.schema import param
from nnref.nodes.interface import DIAGNOSTICS, StepClock
from nnref.nodes.parameters import declare_config, reject_unknown

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
TIMING_MODES = ('lockstep', 'realtime')


def timing_param():
    """Declare the 'timing' option every graph node has (one spec for all)."""
    return param('lockstep', 'lockstep: wait for every step; realtime: a wall-clock period',
                 choices=TIMING_MODES)


class NnrefNode(Node):
    """A Node whose configuration comes from declared parameters, with /diagnostics.

    A subclass names its configuration: ``CONFIG`` (the core configuration class it runs, its
    parameters under ``PREFIX``) and ``OPTIONS`` (the node's own options, with ``timing`` and,
    unless ``CONFIG`` has it, ``period``), and calls ``configure()``. Keyword arguments go to
    rclpy's Node (``context``, ``parameter_overrides``, ``cli_args``), so tests build nodes in
    one process.
    """

    CONFIG = None
    OPTIONS = None
    PREFIX = ''

    def __init__(self, name, **kwargs):
        """Create the node; sim time is on by default (lockstep)."""
        overrides = list(kwargs.pop('parameter_overrides', None) or [])
        if not any(p.name == 'use_sim_time' for p in overrides):
            overrides.append(Parameter('use_sim_time', value=True))
        super().__init__(name, parameter_overrides=overrides, **kwargs)
        self.counters = {}
        self.measurements = {}  # name -> float, published with the counters (3 decimals)
        self.faults = {}
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self.last_step = -1
        self.exit_status = 0  # set by shutdown() when its work failed (the process exits so)

    def configure(self):
        """Declare ``CONFIG`` and ``OPTIONS``; return (config, options) or raise one line.

        Parameters given to the node that it does not declare are refused.
        """
        config = declare_config(self, self.CONFIG, self.PREFIX)
        options = declare_config(self, self.OPTIONS)
        reject_unknown(self, ('use_sim_time',))
        period = getattr(config, 'period', None) or options.period
        self.lockstep = options.timing == 'lockstep'
        self.steps = StepClock(period)
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall_clock)
        # Also warms the logger up: rclpy's first log call looks its caller up through every
        # loaded module's path (measured 7-17 ms), which must not happen in the first cycles.
        self.get_logger().info(f'{options.timing} timing, period {period} s')
        return config, options

    def watch_sensors(self, timeout, fault, consequence, level):
        """Latch ``fault`` when no /joint_states arrived for ``timeout`` wall seconds.

        Call ``sensors_seen()`` on every joint state; the check runs on a 0.1 s wall timer.
        """
        self._sensor_timeout = timeout
        self._sensor_fault = (fault, consequence, level)
        self._last_sensor_wall = None
        self.wall_timer(0.1, self._check_sensors)

    def sensors_seen(self):
        """Note that sensor data arrived now (see ``watch_sensors``)."""
        self._last_sensor_wall = self.wall_now()

    def _check_sensors(self):
        last = self._last_sensor_wall
        if last is not None and self.wall_now() - last > self._sensor_timeout:
            fault, consequence, level = self._sensor_fault
            self.count('sensor_timeouts')
            self.set_fault(fault, f'no /joint_states for {self._sensor_timeout} s '
                           f'(last step {self.last_step}): {consequence}', level=level)
            self._last_sensor_wall = None

    def step_of(self, stamp):
        """Return the step index of a stamp; report a stamp off this node's step grid."""
        k = self.steps.index(stamp)
        if self.steps.offset_ns(stamp, k):
            self.count('off_grid_stamps')
            self.set_fault('period_mismatch', f'stamp {stamp.sec}.{stamp.nanosec:09d} s is not '
                           f'on the {self.steps.period} s step grid: every node needs the same '
                           "'period'", level=ERROR)
        return k

    def note_sensor_step(self, k):
        """Report a gap between consecutive /joint_states steps (another period, lost steps).

        Returns True when step k is such a gap.
        """
        previous = getattr(self, '_sensor_step_seen', None)
        gap = previous is not None and k > previous + 1
        if gap:
            self.count('step_gaps')
            self.set_fault('step_gap', f'/joint_states jumped from step {previous} to {k}: '
                           "a different 'period' in the plant, or lost steps", level=WARN)
        if previous is None or k != previous:
            self._sensor_step_seen = k
        return gap

    def wall_timer(self, period, callback):
        """Create a timer on the steady wall clock (it runs whatever sim time does)."""
        return self.create_timer(period, callback, clock=self.wall_clock)

    def wall_now(self):
        """Return steady wall-clock time [s]."""
        return self.wall_clock.now().nanoseconds * 1e-9

    def count(self, key, n=1):
        """Increment counter ``key`` reported in /diagnostics."""
        self.counters[key] = self.counters.get(key, 0) + n

    def set_fault(self, key, message, level=ERROR):
        """Latch a fault and report it at once."""
        first = key not in self.faults
        self.faults[key] = (level, message)
        if first:
            self.get_logger().warning(f'{key}: {message}')
            self.publish_diagnostics()

    def clear_fault(self, key):
        """Clear a latched fault and report it at once."""
        if self.faults.pop(key, None) is not None:
            self.get_logger().info(f'{key} cleared')
            self.publish_diagnostics()

    def publish_diagnostics(self):
        """Publish this node's health, faults and counters, stamped with its last step."""
        level = max([OK] + [lv for lv, _ in self.faults.values()])
        message = '; '.join(f'{k}: {m}' for k, (_, m) in sorted(self.faults.items())) or 'ok'
        status = DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                  hardware_id='nnref')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(self.counters.items())]
        status.values += [KeyValue(key=k, value=f'{v:.3f}')
                          for k, v in sorted(self.measurements.items())]
        status.values.append(KeyValue(key='last_step', value=str(self.last_step)))
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.steps.stamp(max(self.last_step, 0))
        self._diag_pub.publish(msg)

    def shutdown(self):
        """Release resources before destruction (subclasses extend)."""
