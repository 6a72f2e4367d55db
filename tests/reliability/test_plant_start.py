"""A passive foreign /joint_states subscriber cannot stand in for the recorder (issue 19 item 2).

Separate processes: a foreign node ('listener') subscribes to /joint_states first; then the
recorded cell starts, the recorder last of all, 3 s after the plant. The plant waits for the
nodes it needs by name, so it starts only once the recorder is matched and the bag holds every
step from step 0. Before, it counted subscriptions: the listener made the count and the plant
ran its steps before the recorder subscribed (seen 1 of 3 runs, 1200 step-topic pairs missing,
cell.sh said 'done').
"""

import os
import re
import signal
import sys
import time

from outage import recorded_steps
from processes import node_args, recorder_args
import pytest

from nnref.analysis.reader import read_bag

DURATION = 2.0
STEPS = 400
HERE = os.path.dirname(os.path.abspath(__file__))
CELL = ('controller', 'trajectory', 'compensator')


@pytest.mark.timeout(180)
def test_the_plant_waits_for_the_recorder_by_name(procs, tmp_path):
    procs.start('listener', [sys.executable, os.path.join(HERE, 'listener.py'), 'listener'])
    procs.wait_for('listener', 'listening', 60)
    for name in CELL:
        procs.start(name, node_args(name, 'compensated'))
    plant = procs.start('plant', node_args('plant', 'compensated', '-p',
                                           f'duration:={DURATION}', recorded=True))
    procs.wait_for('plant', 'timing, period', 60, also_alive=CELL)
    time.sleep(3.0)  # long enough for a plant that would not wait to run all its steps
    assert 'starting:' not in procs.log('plant'), 'the plant started without the recorder'
    bag = tmp_path / 'late_recorder.mcap'
    procs.start('recorder', recorder_args(bag))
    assert procs.wait('plant', 120) == 0, procs.log('plant')
    for name in (*CELL, 'recorder', 'listener'):
        assert procs.stop(name, signal.SIGINT) == 0, procs.log(name)
    log = procs.log('plant')
    started = float(re.search(r'\[(\d+\.\d+)\] \[plant\]: starting:', log).group(1))
    assert plant.returncode == 0 and 'finished 400 steps' in log
    messages = read_bag(bag)
    for topic in ('/joint_states', '/controller/reference_trajectory',
                  '/compensator/correction', '/controller/joint_command'):
        assert recorded_steps(messages, topic) == list(range(STEPS)), topic
    print(f'the plant waited for the recorder (started {started:.1f}); every step of every '
          'topic is in the bag')
