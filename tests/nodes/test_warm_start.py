"""The compensator saves its weights at exit and warm-starts from them, by parameter."""

import json

import numpy as np

from nnref.core.scenarios import scenario
from nnref.core.simulation import ClosedLoop
from nnref.nodes.graph.in_process import run_graph


def test_save_then_warm_start_continues_from_the_saved_weights(tmp_path):
    """A warm-started graph run equals the core loop started from the saved weights."""
    path = tmp_path / 'weights.json'
    learned = run_graph('compensated', 2.0, timeout=60.0,
                        overrides={'compensator': {'weights.save_path': str(path)}})
    assert learned.steps == 400
    saved = json.loads(path.read_text())
    # nnref's law: 6 hidden units on 7 inputs (+ bias), 3 outputs (phi_p, phi_f, force)
    assert saved['hidden'] == 6 and len(saved['w1']) == 6 and len(saved['w2']) == 3
    assert len(saved['w1'][0]) == 8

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
