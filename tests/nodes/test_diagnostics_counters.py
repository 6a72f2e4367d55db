"""Every /diagnostics counter is published from 0, as ROS diagnostics conventionally are.

A reader of /diagnostics (a test, a dashboard, the two-host bench) can take any counter from
the first message of a clean run: a counter that is created only once its event happens fails
exactly the clean run (issue 19 item 8: ``KeyError: 'missed_commands'``).
"""

import pytest

from nnref.nodes.compensator_node import CompensatorNode
from nnref.nodes.controller_node import ControllerNode
from nnref.nodes.graph.in_process import run_graph
from nnref.nodes.plant_node import PlantNode
from nnref.nodes.trajectory_node import TrajectoryNode

NODES = (PlantNode, TrajectoryNode, CompensatorNode, ControllerNode)


@pytest.mark.parametrize('node_class', NODES, ids=lambda c: c.NAME)
def test_counters_exist_at_zero_before_the_first_step(ros_context, node_class):
    """A node just built reports every counter it has, each at 0."""
    node = node_class(context=ros_context)
    try:
        counters = node.report()
        assert counters, node_class.NAME
        nonzero = {k: n for k, n in counters.items() if n}
        assert nonzero == {}
        for key in node_class.COUNTERS:
            assert key in counters
    finally:
        node.destroy_node()


def test_a_clean_run_reports_no_counter_that_did_not_exist_at_the_start(ros_context):
    """The counters at the end of a clean lockstep run are those of a node just built."""
    at_start = {}
    for node_class in NODES:
        node = node_class(context=ros_context)
        at_start[node_class.NAME] = set(node.report())
        node.destroy_node()
    run = run_graph('compensated', 0.2, timeout=60.0)
    for name, keys in at_start.items():
        assert set(run.counters[name]) == keys, name
    assert run.counters['plant']['missed_commands'] == 0
    assert run.counters['plant']['steps_published'] == 40
    assert run.counters['controller']['commands'] == 40
