"""A node whose period differs from the plant's reports it instead of running wrong silently."""

from builtin_interfaces.msg import Time

from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.graph.in_process import run_graph


def test_plant_with_a_longer_period_is_reported_as_step_gaps():
    """Plant at 10 ms, everyone else at 5 ms: every /joint_states skips a step."""
    run = run_graph('uncertain', 0.1, timeout=60.0, overrides={'plant': {'period': 0.01}})
    for node in ('controller', 'trajectory'):
        assert run.counters[node].get('step_gaps', 0) >= 5, run.counters[node]


def test_stamp_off_the_step_grid_is_reported(ros_context):
    """A stamp between two 5 ms steps (a plant at 2.5 ms, say) latches 'period_mismatch'."""
    node = ControllerNode(context=ros_context)
    try:
        assert node.step_of(Time(sec=0, nanosec=10_000_000)) == 2
        assert 'period_mismatch' not in node.faults
        node.step_of(Time(sec=0, nanosec=12_500_000))
        assert node.counters['off_grid_stamps'] == 1
        assert 'period_mismatch' in node.faults
    finally:
        node.destroy_node()
