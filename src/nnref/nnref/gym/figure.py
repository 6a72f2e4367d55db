"""The figure of a training: its learning curve, and the uncertain cell with each method."""

import csv
import os

import numpy as np

from nnref.core.scenarios import scenario, with_factors
from nnref.core.simulation import simulate

DURATION = 5.0


def method_runs(policy_path, duration=DURATION):
    """Return {label: SimulationResult} of the uncertain cell without and with each method."""
    compensated = scenario('compensated')
    runs = {'none': scenario('uncertain'), 'network': compensated,
            'pi': with_factors(compensated, {'compensator.method': 'pi'}),
            'policy': with_factors(compensated, {'compensator.method': 'policy',
                                                 'compensator.policy.path': policy_path})}
    return {label: simulate(s, duration) for label, s in runs.items()}


def write_figure(directory, output):
    """Draw DIR/training.csv and the runs of DIR/policy.json into the PNG ``output``."""
    from matplotlib.figure import Figure

    with open(os.path.join(directory, 'training.csv'), encoding='utf-8') as f:
        curve = np.array([[float(v) for v in row] for row in list(csv.reader(f))[1:]])
    runs = method_runs(os.path.join(directory, 'policy.json'))
    figure = Figure(figsize=(12, 3.6), dpi=100)
    learning, force, y = figure.subplots(1, 3)
    learning.semilogy(curve[:, 0], -curve[:, 1], color='tab:blue', label='policy')
    learning.axhline(-curve[0, 1], color='0.5', ls='--', label='no compensation')
    learning.set(xlabel='ARS iteration', ylabel='cost of an episode (- return)',
                 title='training on the uncertain cell')
    learning.legend(fontsize=8)
    for label, r in runs.items():
        force.plot(r.t, r.desired_force - r.true_force[:, 0], lw=0.8, label=label)
        y.plot(r.t, 1e3 * (r.desired[:, 1] - r.tool[:, 1]), lw=0.8, label=label)
    force.set(xlabel='t [s]', ylabel='F_d - F_e [N]', ylim=(-3, 3),
              title='force error (noise-free)')
    y.set(xlabel='t [s]', ylabel='y_d - y [mm]', title='y error')
    y.legend(fontsize=8, ncol=2)
    figure.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
    figure.savefig(output)
