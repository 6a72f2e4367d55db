"""PNG figures like the paper's Figs. 4-11, several runs overlaid (matplotlib, Agg backend).

force_tracking.png (Figs. 4, 7), x_position.png (Figs. 5, 8), y_tracking.png (Figs. 6, 9),
nn_correction_force.png (Fig. 10), nn_correction_position.png (Fig. 11).
"""

import os

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402


def _save(figure, path):
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def plot_force_tracking(runs, path):
    """Plot measured force x against the desired force; runs are (label, RunSignals)."""
    figure, axes = plt.subplots(figsize=(7, 4))
    for label, run in runs:
        axes.plot(run.force.t, run.force['fx'], label=label)
    target = next((run.target for _, run in runs if run.target is not None), None)
    if target is not None:
        axes.step(target.t, target['fd'], 'k--', where='post', label='desired')
    axes.set(xlabel='time [s]', ylabel='force x [N]', title='Force tracking')
    axes.grid(True)
    axes.legend()
    return _save(figure, path)


def plot_x_position(runs, path):
    """Plot tool x against the raw desired X'_e and the rewritten reference x."""
    figure, axes = plt.subplots(figsize=(7, 4))
    desired_drawn = False
    for label, run in runs:
        if run.tool is not None:
            axes.plot(run.tool.t, run.tool['x'], label=f'{label}: actual x')
        if run.reference is not None:
            axes.plot(run.reference.t, run.reference['x'], ':', label=f'{label}: reference x')
        if run.desired is not None and not desired_drawn:
            axes.plot(run.desired.t, run.desired['x'], 'k--', label="desired X'e")
            desired_drawn = True
    axes.set(xlabel='time [s]', ylabel='x [m]', title='X axis position')
    axes.grid(True)
    axes.legend(fontsize='small')
    return _save(figure, path)


def plot_y_tracking(runs, path):
    """Plot desired and actual tool y (top) and the tracking error (bottom)."""
    import numpy as np

    figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    desired_drawn = False
    for label, run in runs:
        if run.desired is not None and not desired_drawn:
            top.plot(run.desired.t, run.desired['y'], 'k--', label='desired y')
            desired_drawn = True
        if run.tool is None:
            continue
        top.plot(run.tool.t, run.tool['y'], label=label)
        if run.desired is not None:
            error = np.interp(run.tool.t, run.desired.t, run.desired['y']) - run.tool['y']
            bottom.plot(run.tool.t, error * 1e3, label=label)
    top.set(ylabel='y [m]', title='Y axis position tracking')
    bottom.set(xlabel='time [s]', ylabel='y error [mm]')
    for axes in (top, bottom):
        axes.grid(True)
        axes.legend(fontsize='small')
    return _save(figure, path)


def plot_correction(runs, path, component):
    """Plot one NN correction ('phi_f' or 'phi_p') of every run that has one."""
    figure, axes = plt.subplots(figsize=(7, 4))
    for label, run in runs:
        if run.correction is not None:
            axes.plot(run.correction.t, run.correction[component], label=label)
    title = {'phi_f': 'NN compensation, force direction (phi_f)',
             'phi_p': 'NN compensation, position direction (phi_p)'}[component]
    axes.set(xlabel='time [s]', ylabel=component, title=title)
    axes.grid(True)
    if axes.get_legend_handles_labels()[0]:
        axes.legend()
    return _save(figure, path)


def write_figures(runs, directory):
    """Write all figures of the runs ((label, RunSignals) pairs) to directory; return paths."""
    os.makedirs(directory, exist_ok=True)
    join = os.path.join
    return [
        plot_force_tracking(runs, join(directory, 'force_tracking.png')),
        plot_x_position(runs, join(directory, 'x_position.png')),
        plot_y_tracking(runs, join(directory, 'y_tracking.png')),
        plot_correction(runs, join(directory, 'nn_correction_force.png'), 'phi_f'),
        plot_correction(runs, join(directory, 'nn_correction_position.png'), 'phi_p'),
    ]
