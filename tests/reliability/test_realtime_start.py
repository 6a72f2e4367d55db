"""Real time: the handshake of step 0 cannot deadlock when an answer is lost (issue 16 item 9).

The plant publishes its handshake step 0 and waits for its command, re-publishing step 0 every
``lockstep.resend_timeout``. Seen once in a bench run: the compensator answered step 0, the
controller never got that reference, and nothing ever sent it again. Now every node answers a
re-published step again (``StepJoin`` repeats its answer, in real time too), so the controller
gets the reference of step 0 at the plant's next re-publication and commands it.
"""

import re
import time

from processes import node_args
import pytest

REALTIME = ('-p', 'timing:=realtime')


@pytest.mark.timeout(120)
def test_a_reference_lost_at_the_handshake_is_sent_again(procs):
    """The compensator answers step 0 before any controller exists; the run still starts.

    A placeholder publisher on /controller/joint_command (the plant starts only once the
    command topic has a publisher) lets the plant publish its handshake with only the task and
    the compensator listening: the compensator's reference of step 0 reaches nobody. The
    controller starts after that; the plant's re-published step 0 is answered again by the
    task and the compensator, the controller commands it and the 1 s run ends on time.
    """
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState

    from nnref.lockstep.topics import JOINT_COMMAND
    from nnref.nodes.interface.qos import STEP_QOS

    context = Context()
    rclpy.init(context=context, domain_id=procs.domain_id)
    placeholder = rclpy.create_node('placeholder_command', context=context)
    try:
        placeholder.create_publisher(JointState, JOINT_COMMAND, STEP_QOS)
        procs.start('trajectory', node_args('trajectory', 'compensated', *REALTIME))
        procs.start('compensator', node_args('compensator', 'compensated', *REALTIME))
        procs.start('plant', node_args(
            'plant', 'compensated', *REALTIME, '-p', 'duration:=1.0',
            '-p', "lockstep.subscribers:=['trajectory','compensator']",
            '-p', 'lockstep.resend_timeout:=1.0',
            '-p', 'start_delay:=0.5'))
        procs.wait_for('plant', 'handshake: step 0 published', 60,
                       also_alive=('trajectory', 'compensator'))
        time.sleep(0.5)  # the compensator answers step 0 into the void
    finally:
        placeholder.destroy_node()
        rclpy.try_shutdown(context=context)
    procs.start('controller', node_args('controller', 'compensated', *REALTIME))
    alive = ('trajectory', 'compensator', 'controller')
    procs.wait_for('plant', 'starting: 200 steps', 60, also_alive=alive)
    assert procs.wait('plant', 60) == 0
    plant = procs.log('plant')
    assert 'finished 200 steps' in plant, plant[-2000:]
    # Step 0 went unanswered at first: it was re-published (every 1 s) before the start.
    times = {m.group(2): float(m.group(1)) for m in re.finditer(
        r'\[(\d+\.\d+)\] \[plant\]: (handshake|starting)', plant)}
    assert times['starting'] - times['handshake'] > 1.0, plant
    for key in alive:
        assert procs.stop(key) == 0, procs.log(key)
        assert 'Traceback' not in procs.log(key)
