"""Two hosts: the sealed cell on host A, the compensator on host B, over a network link.

An integrator runs the sealed cell on the robot's side and the compensator on a separate PC
(like an RSI/EGM correction computer). Here host A and host B are network namespaces joined by
a veth pair (``nnref.bench.hosts``): each has its own loopback, its own empty /dev/shm and one
address on the link; Fast DDS is restricted to UDPv4 (as between containers), discovery runs
over the link (multicast, ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``, or ``ROS_STATIC_PEERS``).
Host A runs ``scripts/cell.sh`` (plant, sealed controller, task, recorder), host B
``scripts/compensator.sh``, exactly as the README tells an integrator. Needs root (network
namespaces); skipped with the reason where they cannot be made.
"""

import pathlib
import signal
import time

from mcap.reader import make_reader
import numpy as np
from outage import (
    check_compensator_outage,
    check_resumed,
    counters,
    FORCE_LIMIT,
    recorded_steps,
    statuses,
    step_of,
    TORQUE_LIMIT,
)
import pytest

from nnref.analysis.reader import read_bag
from nnref.bench.hosts import TwoHosts, unavailable
from nnref.core.scenarios import scenario
from nnref.core.simulation import simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
CELL = str(ROOT / 'scripts' / 'cell.sh')
COMPENSATOR = str(ROOT / 'scripts' / 'compensator.sh')
# What crosses the link: the compensator's inputs from host A, its outputs from host B.
A_TO_B = ('/joint_states', '/ft_sensor/wrench', '/desired_trajectory',
          '/controller/target_wrench')
B_TO_A = ('/controller/reference_trajectory', '/compensator/correction')
STEP_TOPICS = A_TO_B + B_TO_A + ('/controller/joint_command',)

pytestmark = pytest.mark.slow


@pytest.fixture
def hosts():
    """Yield hosts A and B (namespaces, veth pair), removed afterwards even on failure."""
    reason = unavailable()
    if reason is not None:
        pytest.skip(f'two hosts cannot be made here: {reason}')
    with TwoHosts() as made:
        yield made


class Cell:
    """scripts/cell.sh on host A and scripts/compensator.sh on host B, logs in a directory."""

    def __init__(self, procs, hosts, directory, discovery='subnet', realtime=False):
        """Remember where things go; nothing starts yet."""
        self.procs, self.hosts, self.discovery = procs, hosts, discovery
        self.bag = directory / 'cell.mcap'
        self.logs = directory / 'cell-logs'
        self.timing = ['--realtime'] if realtime else []
        self.alive = ('cell',)

    def start_cell(self, duration):
        """Start the cell (recorded) on host A."""
        args = ['bash', CELL, '--scenario', 'uncertain', '--duration', str(duration),
                '--record', str(self.bag), '--logs', str(self.logs), *self.timing]
        self.procs.start('cell', self.hosts.a.command(args), env=self._env(self.hosts.a))

    def start_compensator(self, key='compensator'):
        """Start a compensator on host B."""
        self.procs.start(key, self.hosts.b.command(['bash', COMPENSATOR, *self.timing]),
                         env=self._env(self.hosts.b))

    def _env(self, host):
        return host.environment(self.procs.domain_id, self.discovery)

    def node_log(self, node):
        """Return the path of a cell node's log (plant, controller, ...)."""
        return self.logs / f'{node}.log'

    def wait_node(self, node, text, timeout, also_alive=()):
        """Wait for ``text`` in a cell node's log while the cell (and also_alive) run."""
        return self.procs.wait_for_file(self.node_log(node), text, timeout,
                                        also_alive=self.alive + tuple(also_alive))

    def finish(self, compensator='compensator', timeout=240):
        """Wait for the cell to finish cleanly, stop the compensator; return the bag."""
        assert self.procs.wait('cell', timeout) == 0, self.procs.log('cell')[-3000:]
        assert 'finished' in self.procs.log('cell')
        assert self.procs.stop(compensator, signal.SIGINT, timeout=20) == 0, \
            self.procs.log(compensator)[-3000:]
        for key in ('cell', compensator):
            assert 'Traceback' not in self.procs.log(key), self.procs.log(key)
        for node in ('plant', 'controller', 'trajectory', 'recorder'):
            assert 'Traceback' not in self.node_log(node).read_text(), node
        return read_bag(str(self.bag))


def payload_bytes(path, topics):
    """Return the CDR bytes of every message of ``topics`` in the bag at ``path``.

    The recorder stores the bytes exactly as received: a lower bound of what the link carried
    for these topics (no RTPS, UDP, IP or Ethernet headers, no discovery, heartbeats or
    acknowledgements).
    """
    with open(path, 'rb') as f:
        return sum(len(message.data) for _, _, message
                   in make_reader(f).iter_messages(topics=list(topics)))


def last_counters(bag, node):
    """Return the counters of the last /diagnostics status of ``node`` in the bag."""
    found = statuses(bag, node)
    assert found, f'no /diagnostics of {node} in the bag'
    return counters(found[-1][1])


def check_link_traffic(before, after, path):
    """Assert that the step data crossed the link in both directions; return the bytes."""
    a = {k: after['a'][k] - before['a'][k] for k in after['a']}
    b = {k: after['b'][k] - before['b'][k] for k in after['b']}
    to_b, to_a = payload_bytes(path, A_TO_B), payload_bytes(path, B_TO_A)
    assert b['rx_bytes'] > to_b and a['rx_bytes'] > to_a, (a, b, to_b, to_a)
    return a, b, to_b, to_a


@pytest.mark.timeout(300)
@pytest.mark.parametrize('discovery', ['subnet', 'static'])
def test_compensated_lockstep_across_hosts_equals_the_core(procs, hosts, tmp_path, discovery):
    """The compensated run with the compensator on host B is the one-host run, to 1e-9.

    subnet: multicast discovery on the link; static: ROS_STATIC_PEERS (LOCALHOST range, no
    multicast). The processes run where they should, and the traffic crossed the veth.
    """
    cell = Cell(procs, hosts, tmp_path, discovery)
    before = {'a': hosts.a.counters(), 'b': hosts.b.counters()}
    cell.start_compensator()
    cell.start_cell(5.0)
    cell.wait_node('plant', 'starting:', 150, also_alive=('compensator',))
    on_a, on_b = set(hosts.a.nodes().values()), set(hosts.b.nodes().values())
    assert on_a == {'plant', 'controller', 'trajectory', 'recorder'}, on_a
    assert on_b == {'compensator'}, on_b
    bag = cell.finish()
    after = {'a': hosts.a.counters(), 'b': hosts.b.counters()}
    assert not bag.truncated
    n = 1000
    for topic in STEP_TOPICS:  # nothing lost, from the first step on
        assert recorded_steps(bag, topic) == list(range(n)), topic
    core = simulate(scenario('compensated'), 5.0)
    tau = {step_of(m): list(m.effort) for _, m in bag.messages['/controller/joint_command']}
    force = {step_of(m): m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']}
    tau_diff = float(np.max(np.abs(np.array([tau[k] for k in range(n)]) - core.tau)))
    force_diff = float(np.max(np.abs(np.array([force[k] for k in range(n)])
                                     - core.force[:, 0])))
    assert tau_diff <= 1e-9 and force_diff <= 1e-9
    a, b, to_b, to_a = check_link_traffic(before, after, cell.bag)
    # Discovery took the configured way: multicast crossed the link only with 'subnet'.
    if discovery == 'subnet':
        assert b['in_mcast_packets'] > 0 and a['in_mcast_packets'] > 0, (a, b)
    else:
        assert b['in_mcast_packets'] == 0 and a['in_mcast_packets'] == 0, (a, b)
    print(f'{discovery}: max |tau - core| {tau_diff:.1e} N m, max |F - core| {force_diff:.1e} N;'
          f' A -> B {b["rx_bytes"]} bytes in {b["rx_packets"]} packets (payload {to_b}), '
          f'B -> A {a["rx_bytes"]} bytes in {a["rx_packets"]} packets (payload {to_a}); '
          f'multicast packets received A {a["in_mcast_packets"]}, B {b["in_mcast_packets"]}')


@pytest.mark.timeout(300)
def test_sigkill_compensator_on_host_b_then_restart(procs, hosts, tmp_path):
    """SIGKILL of host B's compensator mid-run: the one-host fault behaviour, nothing lost.

    10 s of sim time: the plant runs on at one step per 'lost' reference timeout (0.02 s)
    while scripts/compensator.sh starts again (set-up check, imports: 10-20 s when loaded).
    """
    cell = Cell(procs, hosts, tmp_path)
    cell.start_compensator()
    cell.start_cell(10.0)
    cell.wait_node('plant', 'sim time 1.00 s', 150, also_alive=('compensator',))
    procs.signal('compensator', signal.SIGKILL)
    procs.wait('compensator', 10)
    cell.wait_node('controller', 'reference_lost', 60)
    time.sleep(1.0)  # a while without any compensator
    cell.start_compensator('compensator2')
    cell.wait_node('controller', 'reference_lost cleared', 90, also_alive=('compensator2',))
    bag = cell.finish('compensator2')
    print(check_compensator_outage(bag, 2000, max_first_step=0))


@pytest.mark.timeout(360)
def test_link_down_and_up_mid_run(procs, hosts, tmp_path):
    """Host A's link down mid-run, then up: the controller holds, the run resumes.

    While the link is down the lockstep plant advances one step per reference timeout (15 s,
    then 0.02 s once 'reference_lost' latched), the controller holding the last reference, up
    to 50 steps past the last of the compensator's messages that host A's recorder wrote
    (``nnref.bag.progress``); the recorder gives them up after 5 s of waiting, and the plant
    runs on for ``run_on`` s more, past what host B can be replayed. When the link is back the
    publishers replay up to 100 old steps to the compensator (some of them: the rest reaches it
    as one step gap); it skips what the plant has passed, pauses learning (a resync), and
    compensation resumes without a force spike or a contact loss; the run completes and the
    bag holds every step. (A fresh clone's run with the link up 3 s after 'reference_lost':
    the plant was still held for the recorder, nothing was late, no resync.)
    """
    run_on = 3.0  # s: about 150 held steps of 0.02 s, beyond the 100 a publisher replays
    cell = Cell(procs, hosts, tmp_path)
    cell.start_compensator()
    cell.start_cell(5.0)
    cell.wait_node('plant', 'sim time 1.00 s', 150, also_alive=('compensator',))
    hosts.a.link(False)
    try:
        cell.wait_node('controller', 'reference_lost', 60, also_alive=('compensator',))
        cell.wait_node('recorder', 'no longer held back', 60, also_alive=('compensator',))
        time.sleep(run_on)
    finally:
        hosts.a.link(True)
    cell.wait_node('controller', 'reference_lost cleared', 90, also_alive=('compensator',))
    bag = cell.finish()
    n = 1000
    assert not bag.truncated
    for topic in A_TO_B + ('/controller/joint_command',):
        assert recorded_steps(bag, topic) == list(range(n)), topic
    tau = np.array([m.effort for _, m in bag.messages['/controller/joint_command']])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TORQUE_LIMIT)
    controller = last_counters(bag, 'controller')
    compensator = last_counters(bag, 'compensator')
    assert int(controller['reference_lost_events']) == 1
    assert int(controller['protective_stop']) == 0
    # How much of the backlog reaches host B differs from run to run (1-170 steps skipped as
    # too late in 6 runs; the rest came as one step gap, 'step_gaps'), so the skipped steps
    # are reported, not required; the skip itself: tests/nodes/test_compensator_resync.py.
    assert int(compensator['resyncs']) >= 1
    assert 'inputs back at step' in procs.log('compensator')
    phi_steps = recorded_steps(bag, '/compensator/correction')
    gaps = [(a, b) for a, b in zip(phi_steps, phi_steps[1:]) if b > a + 1]
    assert phi_steps[-1] == n - 1 and gaps
    resumed = max(b for _, b in gaps)  # the first step answered after the outage
    force = {step_of(m): m.wrench.force.x for _, m in bag.messages['/ft_sensor/wrench']}
    peak = float(np.max(simulate(scenario('compensated'), 5.0).force[:, 0]))
    after = [force[k] for k in range(resumed, n)]
    # Contact kept and no force above the clean run's impact peak once compensation resumed
    # (learning from the replayed outage drove the force to 0..69 N before it was fixed).
    assert min(after) > 5.0 and max(after) < min(peak, FORCE_LIMIT), (min(after), max(after))
    check_resumed(bag, resumed)
    print(f'link down: {controller["references_held"]} steps held, '
          f'{controller.get("references_rejected_stale", 0)} replayed references rejected as '
          f'stale, compensator skipped {compensator.get("late_steps_skipped", 0)} late steps '
          f'({compensator["resyncs"]} resyncs), answered again from k = {resumed}; force '
          f'after {min(after):.1f}..{max(after):.1f} N (clean peak {peak:.1f} N)')


@pytest.mark.timeout(300)
def test_realtime_across_hosts_measures_the_reference_latency(procs, hosts, tmp_path):
    """Real time: the run completes, the bag holds every cycle, the latency is measured.

    The controller measures, on its own clock, how long the compensator's reference of a
    step takes to arrive after the sensor data of that step (plant -> task -> compensator on
    host B -> controller) and how old it is when first used, p50/p99/max in /diagnostics.
    """
    cell = Cell(procs, hosts, tmp_path, realtime=True)
    before = {'a': hosts.a.counters(), 'b': hosts.b.counters()}
    cell.start_compensator()
    cell.start_cell(3.0)
    bag = cell.finish()
    after = {'a': hosts.a.counters(), 'b': hosts.b.counters()}
    assert not bag.truncated
    plant = last_counters(bag, 'plant')
    cycles = 600  # 3 s at 200 Hz
    for topic in ('/joint_states', '/ft_sensor/wrench'):
        assert recorded_steps(bag, topic) == list(range(cycles)), topic
    check_link_traffic(before, after, cell.bag)
    timing = last_counters(bag, 'controller')
    samples = float(timing['reference_latency_samples'])
    p50, p99, top = (float(timing[f'reference_latency_{q}_ms']) for q in ('p50', 'p99', 'max'))
    age50, age99 = (float(timing[f'reference_age_{q}_ms']) for q in ('p50', 'p99'))
    assert 0 < samples <= cycles
    assert 0.0 < p50 <= p99 <= top and 0.0 < age50 <= age99
    print(f'real time across hosts, {cycles} cycles: reference latency p50 {p50:.2f} ms, '
          f'p99 {p99:.2f} ms, max {top:.2f} ms ({samples:.0f} references); age at use p50 '
          f'{age50:.2f} ms, p99 {age99:.2f} ms; missed commands {plant["missed_commands"]}')


@pytest.mark.timeout(300)
def test_realtime_link_down_and_up(procs, hosts, tmp_path):
    """Real time, host A's link down for 1.5 s: the cell runs on, holding; the bag is whole.

    The 200 Hz plant does not wait: the controller holds the last reference ('reference_lost'
    10 cycles after the last one), the compensator sees no inputs; when the link is back it
    skips the replayed steps and resyncs, and the run ends on time with a finalized bag.
    """
    cell = Cell(procs, hosts, tmp_path, realtime=True)
    cell.start_compensator()
    cell.start_cell(6.0)
    cell.wait_node('plant', 'sim time 2.00 s', 150, also_alive=('compensator',))
    hosts.a.link(False)
    try:
        time.sleep(1.5)
    finally:
        hosts.a.link(True)
    bag = cell.finish()
    assert not bag.truncated
    cycles = 1200
    for topic in ('/joint_states', '/ft_sensor/wrench'):
        assert recorded_steps(bag, topic) == list(range(cycles)), topic
    tau = np.array([m.effort for _, m in bag.messages['/controller/joint_command']])
    assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TORQUE_LIMIT)
    phi_steps = recorded_steps(bag, '/compensator/correction')
    longest = max((b - a for a, b in zip(phi_steps, phi_steps[1:])), default=0)
    assert longest >= 200, longest  # 1.5 s without an answer: 300 cycles, less what lagged
    controller, compensator = last_counters(bag, 'controller'), last_counters(bag, 'compensator')
    assert int(controller['reference_lost_events']) >= 1
    assert int(compensator['resyncs']) >= 1
    log = procs.log('compensator')
    assert 'inputs back at step' in log
    print(f'real time, link down 1.5 s: longest gap in the answers {longest} cycles, '
          f'{controller["references_held"]} cycles held, {compensator["resyncs"]} resyncs, '
          f'{compensator.get("late_steps_skipped", 0)} late steps skipped, '
          f'protective stop {controller["protective_stop"]}')
