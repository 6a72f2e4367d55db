"""The compensator saves its law's state at exit and warm-starts from it, by parameter."""

import json

import numpy as np

from nnref.core.scenarios import scenario
from nnref.core.simulation import ClosedLoop
from nnref.nodes.graph.in_process import run_graph


def test_save_then_warm_start_continues_from_the_saved_weights(tmp_path):
    """A warm-started graph run equals the core loop started from the saved state.

    The default law saves its network map, the task period and both phase memories (a 2 s
    period: 400 values each, learned since the period was measured).
    """
    path = tmp_path / 'weights.json'
    learned = run_graph('compensated', 4.0, timeout=90.0,
                        overrides={'compensator': {'weights.save_path': str(path)}})
    assert learned.steps == 800
    saved = json.loads(path.read_text())
    assert saved['format'] == 'nnref-repetitive-1'
    assert saved['network']['hidden'] == 6 and len(saved['network']['w1'][0]) == 5
    assert abs(saved['period'] - 2.0) < 1e-6
    assert [len(m) for m in saved['memories']] == [400, 400]
    assert max(abs(v) for v in saved['memories'][1]) > 0.0

    warm = run_graph('compensated', 0.5, timeout=60.0,
                     overrides={'compensator': {'weights.load_path': str(path)}}).result
    cold = run_graph('compensated', 0.5, timeout=60.0).result

    loop = ClosedLoop(scenario('compensated'))
    loop.compensator.load_state(str(path))
    phi = []
    for _ in range(len(warm.t)):
        loop.step()
        phi.append(loop.compensator.phi)
    assert np.array_equal(warm.phi, np.array(phi))
    assert not np.array_equal(warm.phi, cold.phi)
