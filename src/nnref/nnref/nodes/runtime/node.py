"""What every nnref node shares: parameters into config, step topics, clock, diagnostics.

``ConfiguredNode`` (every node, the recorder included): its configuration is declared once, as
dataclasses (``nnref.core.schema``), and becomes its ROS parameters. ``NnrefNode`` (the graph's
nodes) adds the step topics of ``lockstep.topics.ENDPOINTS``, the step clock, the step join,
the sensor sequence and /diagnostics. What a node decides about steps and time is the step
protocol (``nnref.lockstep``, ROS-free); here it is fed with messages, timers and the ROS graph.
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from nnref.bag.writer import leading_time
from nnref.core.schema import param
from nnref.lockstep.join import StepJoin
from nnref.lockstep.sensors import SensorSequence
from nnref.lockstep.topics import (
    CLOCK,
    DESIRED_TRAJECTORY,
    DIAGNOSTICS,
    ENDPOINTS,
    JOINT_STATES,
    REFERENCE_TRAJECTORY,
    STEP_CLOCK,
    TARGET_WRENCH,
    WRENCH,
)
from nnref.lockstep.waiting import Silence
from nnref.nodes.interface.messages import (
    force_from_msg,
    joint_sample_from_msg,
    MESSAGE_TYPES,
    StepClock,
)
from nnref.nodes.interface.qos import LOCKSTEP_INPUT_QOS, STEP_QOS
from nnref.nodes.runtime.parameters import declare_config, reject_unknown

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
TIMING_MODES = ('lockstep', 'realtime')
HEARD_CHECK = 0.01  # s between the checks of ``when_heard``
HEARD_PATIENCE = 5.0  # s of waiting in ``when_heard`` before the unheard topics are logged
SENSOR_CHECK = 0.1  # s between the checks of the sensor watchdog (watch_sensors)
PUBLISHER_CHECK = 1.0  # s between the checks for a second publisher (check_publishers)
SINGLE_SOURCE = (JOINT_STATES, WRENCH, REFERENCE_TRAJECTORY, TARGET_WRENCH, DESIRED_TRAJECTORY)
PLANT_TOPICS = {JOINT_STATES, WRENCH, CLOCK}
HAND_OVER_TIMEOUT = 3.0  # s a node that ends by itself waits for its subscribers (hand_over)
REJECTIONS = {
    JOINT_STATES: ('names', 'malformed', 'non_finite', 'bounds', 'backward', 'future'),
    WRENCH: ('frame', 'non_finite', 'bounds', 'future'),
}
"""Why an input of every graph node that reads it can be rejected (``reject``); a node adds
its own in ``REJECTS``."""
COUNTERS = ('sensor_timeouts', 'off_grid_stamps', 'step_gaps', 'duplicates_answered',
            'time_jumps')
"""The counters every graph node reports; a node adds its own in ``COUNTERS``."""


def rejection_key(topic, reason):
    """Return the /diagnostics counter of inputs on ``topic`` rejected for ``reason``."""
    return f'{topic.rsplit("/", 1)[-1]}_rejected_{reason}'


def timing_param():
    """Declare the 'timing' option every graph node has (one spec for all)."""
    return param('lockstep', 'lockstep: wait for every step; realtime: a wall-clock period',
                 choices=TIMING_MODES)


def sensor_timeout_param(fault):
    """Declare the 'sensor_timeout' option of a node whose ``watch_sensors`` latches ``fault``."""
    return param(2.0, f"wall time without /joint_states before '{fault}' is reported",
                 unit='s', low=0.01, high=3600.0)


class ConfiguredNode(Node):
    """A Node whose parameters are the leaves of its configuration dataclasses.

    A subclass names itself (``NAME``, the node and executable name, one of
    ``lockstep.topics.NODE_NAMES``; ``TITLE``, what its parameter file holds) and its
    configuration:
    ``CONFIG`` (a core configuration class, its parameters under ``PREFIX``; None when the
    node has none) and ``OPTIONS`` (the node's own options), and calls ``configure()``. Sim
    time is on by default (the plant's /clock). Keyword arguments go to rclpy's Node
    (``context``, ``parameter_overrides``, ``cli_args``), so tests build nodes in one process.
    """

    NAME = None
    TITLE = ''  # what the node's parameter file configures (its header line)
    CONFIG = None
    OPTIONS = None
    PREFIX = ''
    SIM_TIME = True

    def __init__(self, **kwargs):
        """Create node ``NAME``; ``use_sim_time`` is ``SIM_TIME`` unless overridden."""
        overrides = list(kwargs.pop('parameter_overrides', None) or [])
        if self.SIM_TIME and not any(p.name == 'use_sim_time' for p in overrides):
            overrides.append(Parameter('use_sim_time', value=True))
        super().__init__(self.NAME, parameter_overrides=overrides, **kwargs)
        self.exit_status = 0  # set by shutdown() when its work failed (the process exits so)

    def configure(self):
        """Declare ``CONFIG`` and ``OPTIONS``; return (config, options) or raise one line.

        Parameters given to the node that it does not declare are refused.
        """
        config = declare_config(self, self.CONFIG, self.PREFIX) if self.CONFIG else None
        options = declare_config(self, self.OPTIONS)
        reject_unknown(self, ('use_sim_time',))
        return config, options

    def when_heard(self, topics, action, period=HEARD_CHECK):
        """Call ``action()`` once each topic of ``topics`` has a matched publisher.

        topics: {topic: this node's subscription}. Checked now and then every ``period`` wall
        seconds; after ``HEARD_PATIENCE`` s the topics still unheard are logged, once. This is
        how a lockstep run starts with every endpoint matched: a node subscribes to the step
        clock (/joint_states) only once it hears its other inputs, and the plant takes its
        first step only once it has every /joint_states subscriber (DDS discovery of one
        participant can lag the others by seconds on a loaded machine).
        """
        def unheard():
            return [t for t, sub in topics.items() if sub.get_publisher_count() == 0]
        if not unheard():
            action()
            return
        since = time.monotonic()
        logged = []

        def check():
            missing = unheard()
            if not missing:
                timer.cancel()
                action()
            elif not logged and time.monotonic() - since > HEARD_PATIENCE:
                logged.append(True)
                self.get_logger().info(f"waiting for a publisher on {', '.join(missing)}")
        timer = self.create_timer(period, check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def hand_over(self):
        """Wait until subscribers have what this node published (run_node calls it at exit).

        Nothing to hand over here; the graph's nodes (``NnrefNode``) wait for their
        reliable step topics to be acknowledged.
        """
        return []

    def shutdown(self):
        """Release resources before destruction (subclasses extend)."""


class NnrefNode(ConfiguredNode):
    """A graph node: step topics from ``ENDPOINTS[name]``, step clock, /diagnostics.

    ``OPTIONS`` has ``timing`` and, unless ``CONFIG`` has it, ``period``. A graph node does
    not run on ROS time (``SIM_TIME`` False): it stamps and counts by step (``StepClock``)
    and times on the steady clock, so a foreign /clock (rclpy's time source dies on one
    before 0 s) cannot touch it; the compensator reads /clock itself, validated.
    """

    SIM_TIME = False
    COUNTERS = ()
    REJECTS = {}

    def __init__(self, **kwargs):
        """Create node ``NAME`` and the publishers of its step topics (``self.out[topic]``).

        Every counter the node can report exists from the start, at 0 (as ROS diagnostics
        publish them): ``COUNTERS`` and those of the base class, and a rejection counter per
        reason of every input it reads (``REJECTIONS``, ``REJECTS``).
        """
        super().__init__(**kwargs)
        self.endpoints = ENDPOINTS[self.NAME]
        self.counters = dict.fromkeys(COUNTERS + self.COUNTERS, 0)
        for topic in (*self.endpoints.subscribes, *self.REJECTS):
            for reason in REJECTIONS.get(topic, ()) + self.REJECTS.get(topic, ()):
                self.counters[rejection_key(topic, reason)] = 0
        self.measurements = {}  # name -> float, published with the counters (3 decimals)
        self.faults = {}
        self.join = None
        self._published_step = -1
        self.sequence = SensorSequence()  # the plant's /joint_states steps, as accepted
        self.silence = None  # the sensor watchdog (watch_sensors)
        self._sensor_fault = None  # (fault, consequence, level) of watch_sensors
        self.publisher_counts = {}  # topic -> publishers of an input (check_publishers)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.out = {topic: self.create_publisher(MESSAGE_TYPES[topic], topic, STEP_QOS)
                    for topic in self.endpoints.publishes}
        self.wall_clock = Clock(clock_type=ClockType.STEADY_TIME)

    def hand_over(self, timeout=HAND_OVER_TIMEOUT):
        """Wait until every subscriber has acknowledged what this node published.

        ``run_node`` calls it before the node is destroyed: the samples a reliable writer still
        holds unacknowledged die with its process, so a subscriber that lags at that moment (a
        recorder on a loaded machine, when the plant ends after its last step) would lose the
        run's last steps and the final /diagnostics. Waits at most ``timeout`` wall seconds
        in all (a SIGKILLed subscriber stays matched until its DDS lease expires); logs the
        topics not acknowledged in time and returns them.
        """
        deadline = time.monotonic() + timeout
        late = []
        for topic, publisher in [*self.out.items(), (DIAGNOSTICS, self._diag_pub)]:
            left = max(0.0, deadline - time.monotonic())
            if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(topic)
        if late:
            self.get_logger().warning(
                f"not acknowledged by every subscriber within {timeout} s: {', '.join(late)} "
                '(a subscriber that lags or died may miss the last messages)')
        return late

    def configure(self):
        """Declare the configuration; set up timing, step clock and the diagnostics timer."""
        config, options = super().configure()
        period = getattr(config, 'period', None) or options.period
        self.lockstep = options.timing == 'lockstep'
        self.steps = StepClock(period)
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall_clock)
        self.wall_timer(PUBLISHER_CHECK, self.check_publishers)
        # Also warms the logger up: rclpy's first log call looks its caller up through every
        # loaded module's path (measured 7-17 ms), which must not happen in the first cycles.
        self.get_logger().info(f'{options.timing} timing, period {period} s')
        return config, options

    def subscribe(self, handlers):
        """Subscribe ``handlers[topic](msg)`` to every step topic this node subscribes to.

        A sample is judged by its stamp first (``unread``): one that cannot matter any more is
        not read (deserialized) at all. The step clock (/joint_states) comes last, once every
        other input has a publisher (``when_heard``): when the plant starts, each input of this
        node is matched.
        """
        if set(handlers) != set(self.endpoints.subscribes):
            raise ValueError(f'{self.get_name()} subscribes to {self.endpoints.subscribes}, '
                             f'handlers given for {tuple(handlers)}')

        def create(topic):
            handler, msg_type = handlers[topic], MESSAGE_TYPES[topic]

            def on_data(data):
                stamp = leading_time(data)
                if stamp is not None and self.unread(
                        topic, self.steps.locate_ns(stamp[0] * 1_000_000_000 + stamp[1])[0]):
                    return
                handler(deserialize_message(data, msg_type))
            qos = LOCKSTEP_INPUT_QOS if self.lockstep else STEP_QOS
            return self.create_subscription(msg_type, topic, on_data, qos, raw=True)
        inputs = {topic: create(topic) for topic in self.endpoints.subscribes
                  if topic != STEP_CLOCK}
        if STEP_CLOCK in handlers:
            self.when_heard(inputs, lambda: create(STEP_CLOCK))

    def unread(self, topic, k):
        """Return True when a sample of ``topic`` stamped step k is judged by its stamp alone.

        A joint state that is 'backward' whatever it holds is rejected as such; a sample of
        another input more than ``lockstep.join.READ_BEHIND`` steps older than the last
        answered step is ignored, as the join would (``StepJoin.behind``). Either way it is not
        read: a flood of old samples costs its stamp. Subclasses extend.
        """
        if topic == STEP_CLOCK:
            self.sequence.heard(self.wall_now())
            if self.sequence.behind(k):
                self.reject(JOINT_STATES, 'backward', k)
                return True
            return False
        return self.join is not None and self.join.behind(k)

    def join_steps(self, compute, *, required=None, jump=None):
        """Create ``self.join``, the StepJoin of this node's subscriptions (see ``StepJoin``).

        The first accepted sample of an input for a step wins: a later one (a second
        publisher racing the graph's) cannot replace it.
        """
        self.join = StepJoin(self.endpoints.subscribes, compute, self.publish_answer,
                             jump=jump, required=required, keep='first')
        return self.join

    @staticmethod
    def publish_answer(answer):
        """Publish a step's answer: (publisher, message) pairs, in order."""
        for publisher, msg in answer:
            publisher.publish(msg)

    @property
    def last_step(self):
        """The last step this node answered (the plant: published); -1 before the first."""
        return self.join.last_step if self.join is not None else self._published_step

    @last_step.setter
    def last_step(self, k):
        self._published_step = k

    def watch_sensors(self, timeout, fault, consequence, level):
        """Latch ``fault`` when no /joint_states was accepted for ``timeout`` s of waiting.

        A report only (``lockstep.waiting.Silence``: a stall of this process is no waiting);
        ``sensor_step`` clears it at the next accepted joint state.
        """
        self.silence = Silence(timeout, 2 * SENSOR_CHECK)
        self._sensor_fault = (fault, consequence, level)
        self.wall_timer(SENSOR_CHECK, self._check_sensors)

    def sensor_step(self, msg):
        """Return (k, JointSample) of a /joint_states message, or None when it is rejected.

        Rejected before it can replace anything, counted as 'joint_states_rejected_<reason>'
        (``reject``): a sample that is not the plant's (``messages.joint_sample_from_msg``:
        'names', 'malformed', 'non_finite', 'bounds') or that does not fit the plant's own
        sequence of steps (``lockstep.sensors.SensorSequence``: 'backward', 'future'). Off-grid
        stamps and step gaps are reported; the sensor watchdog (``watch_sensors``) hears every
        accepted sample and its fault clears.
        """
        k = self.step_of(msg.header.stamp)
        sample, reason = joint_sample_from_msg(msg)
        if reason is None:
            reason = self.sequence.problem(k, lambda: self.count_publishers(JOINT_STATES))
        if reason is not None:
            self.reject(JOINT_STATES, reason, k)
            return None
        gap = self.sequence.accept(k)
        if gap is not None:
            self.count('step_gaps')
            self.set_fault('step_gap', f'/joint_states jumped from step {gap[0]} to {k}: '
                           "a different 'period' in the plant, or lost steps", level=WARN)
        if self.silence is not None:
            self.silence.heard(self.wall_now())
            self.clear_fault(self._sensor_fault[0])
        return k, sample

    def on_wrench(self, msg):
        """Offer a /ft_sensor/wrench sample to the join: its (F_x, F_y), or reject it.

        Rejected ('wrench_rejected_<reason>'): not the plant's (``force_from_msg``: 'frame',
        'non_finite', 'bounds') or ahead of what the plant can be at ('future').
        """
        k = self.step_of(msg.header.stamp)
        force, reason = force_from_msg(msg)
        if reason is None and self.sequence.ahead(k):
            reason = 'future'
        if reason is not None:
            self.reject(WRENCH, reason, k)
            return
        self.join.offer(WRENCH, k, force)

    def reject(self, topic, reason, k):
        """Count a rejected input as '<topic>_rejected_<reason>'; log its first one."""
        key = rejection_key(topic, reason)
        self.count(key)
        if self.counters[key] == 1:
            self.get_logger().warning(f'{topic} stamped step {k} rejected ({reason}); '
                                      'further rejections are counted in /diagnostics')

    def _check_sensors(self):
        if self.silence.check(self.wall_now()):
            fault, consequence, level = self._sensor_fault
            self.count('sensor_timeouts')
            self.set_fault(fault, f'no /joint_states for {self.silence.timeout} s '
                           f'(last step {self.last_step}): {consequence}', level=level)

    def step_of(self, stamp):
        """Return the step index of a stamp; report a stamp off this node's step grid."""
        k, offset = self.steps.locate(stamp)
        if offset:
            self.count('off_grid_stamps')
            self.set_fault('period_mismatch', f'stamp {stamp.sec}.{stamp.nanosec:09d} s is not '
                           f'on the {self.steps.period} s step grid: every node needs the same '
                           "'period'", level=ERROR)
        return k

    def check_publishers(self):
        """Report a second publisher on an input that has one source ('second_publisher').

        Every step topic a node subscribes to, and /clock, has one publisher in the graph
        (the plant, the task, the compensator or the task remapped). More publishers are a
        foreign participant (or a killed one whose DDS lease has not yet expired): ERROR for
        the plant's topics, WARN for the others; cleared when one publisher is left. The
        first valid sample of each step still wins (``join_steps``).
        """
        topics = [t for t in self.endpoints.subscribes if t in SINGLE_SOURCE]
        if self.NAME != 'plant':
            topics.append(CLOCK)
        extra = {}
        for topic in topics:
            n = self.count_publishers(topic)
            self.publisher_counts[topic] = n
            if n > 1:
                extra[topic] = n
        if extra:
            level = ERROR if set(extra) & PLANT_TOPICS else WARN
            text = ', '.join(f'{t} ({n})' for t, n in sorted(extra.items()))
            self.set_fault('second_publisher', f'more than one publisher on {text}: the first '
                           'valid sample of a step is used', level=level)
        else:
            self.clear_fault('second_publisher')

    def wall_timer(self, period, callback):
        """Create a timer on the steady wall clock (it runs whatever sim time does)."""
        return self.create_timer(period, callback, clock=self.wall_clock)

    @staticmethod
    def wall_now():
        """Return steady wall-clock time [s] (the clock of ``wall_timer``)."""
        return time.monotonic()

    def count(self, key, n=1):
        """Increment counter ``key`` reported in /diagnostics."""
        self.counters[key] = self.counters.get(key, 0) + n

    def report(self):
        """Return every counter of this node: its own, the join's and ``core_counters()``."""
        counters = dict(self.counters)
        if self.join is not None:
            counters.update(duplicates_answered=self.join.repeats, time_jumps=self.join.jumps)
        counters.update(self.core_counters())
        return counters

    def core_counters(self):
        """Return the counters kept by the core objects the node runs (subclasses extend)."""
        return {}

    def set_fault(self, key, message, level=ERROR):
        """Latch a fault and report it at once."""
        first = key not in self.faults
        self.faults[key] = (level, message)
        if first:
            self.get_logger().warning(f'{key}: {message}')
            self.publish_diagnostics()

    def clear_fault(self, key):
        """Clear a latched fault and report it at once."""
        if key in self.faults:
            del self.faults[key]
            self.get_logger().info(f'{key} cleared')
            self.publish_diagnostics()

    def publish_diagnostics(self):
        """Publish this node's health, faults and counters, stamped with its last step."""
        level = max([OK] + [lv for lv, _ in self.faults.values()])
        message = '; '.join(f'{k}: {m}' for k, (_, m) in sorted(self.faults.items())) or 'ok'
        status = DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                  hardware_id='nnref')
        status.values = [KeyValue(key=k, value=str(v)) for k, v in sorted(self.report().items())]
        status.values += [KeyValue(key=k, value=f'{v:.3f}')
                          for k, v in sorted(self.measurements.items())]
        status.values.append(KeyValue(key='last_step', value=str(self.last_step)))
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.steps.stamp(max(self.last_step, 0))
        self._diag_pub.publish(msg)
