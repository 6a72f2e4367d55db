"""A node that ends hands its last messages over: a lagging recorder still records them.

Seen in a CI run of the quick bench: the real-time bag held 588 /joint_states for 600 commands.
The plant ends by itself after its last step; the samples its reliable writers still held
unacknowledged died with its process, so a recorder that lagged at that moment (a loaded
machine) lost the run's last steps. Now every node waits, before it exits, until its
subscribers have acknowledged what it published (``NnrefNode.hand_over``, at most 3 s).
"""

import signal
import time

from outage import step_of
from processes import node_args, recorder_args
import pytest

from nnref.analysis.reader import read_bag

REALTIME = ('-p', 'timing:=realtime')
DURATION = 2.0
STEPS = int(round(DURATION / 0.005))


@pytest.mark.timeout(120)
def test_a_stalled_recorder_gets_every_step_after_the_plant_ended(procs, tmp_path):
    """The recorder is stopped (SIGSTOP) 0.25 s before the end until 1 s after it.

    0.25 s is 50 steps, within the writers' history (keep_last 100), so nothing is dropped
    while it is stopped; the plant has finished when it resumes. The bag has every step
    0..N-1 of /joint_states and of the command, and the plant's final /diagnostics.
    Without the hand-over the plant exits at once and the bag misses the last ~50 steps.
    """
    bag_path = tmp_path / 'stalled.mcap'
    procs.start('recorder', recorder_args(bag_path))
    for name in ('controller', 'trajectory', 'compensator'):
        procs.start(name, node_args(name, 'compensated', *REALTIME))
    procs.start('plant', node_args('plant', 'compensated', *REALTIME,
                                   '-p', f'duration:={DURATION}', recorded=True))
    alive = ('recorder', 'controller', 'trajectory', 'compensator')
    started = procs.wait_for('plant', f'starting: {STEPS} steps', 90, also_alive=alive)
    time.sleep(max(0.0, started + DURATION - 0.25 - time.monotonic()))
    procs.signal('recorder', signal.SIGSTOP)
    try:
        procs.wait_for('plant', f'finished {STEPS} steps', 30, also_alive=alive[1:])
        time.sleep(1.0)
    finally:
        procs.signal('recorder', signal.SIGCONT)
    assert procs.wait('plant', 30) == 0, procs.log('plant')[-2000:]
    plant = procs.log('plant')
    assert 'not acknowledged' not in plant, plant[-2000:]
    for key in ('controller', 'trajectory', 'compensator', 'recorder'):
        assert procs.stop(key, signal.SIGINT) == 0, procs.log(key)[-2000:]
    bag = read_bag(bag_path, topics=['/joint_states', '/controller/joint_command',
                                     '/diagnostics'])
    assert not bag.truncated
    for topic in ('/joint_states', '/controller/joint_command'):
        recorded = {step_of(msg) for _, msg in bag.messages[topic]}
        assert recorded == set(range(STEPS)), (topic, sorted(set(range(STEPS)) - recorded))
    final = [kv.value for _, msg in bag.messages['/diagnostics'] for status in msg.status
             if status.name == 'plant' for kv in status.values if kv.key == 'steps_published']
    assert final and int(final[-1]) >= STEPS, final[-3:]
