"""Figures of a study (matplotlib, Agg): verdict overview, maps per factor, the worst runs.

- ``overview.png``: conditions x methods, the share of points and seeds that pass;
- ``map_<condition>.png``: per factor the condition varies, for each method and value of the
  factor: the share that passes, and the worst (largest over seeds and the other factors) ratio
  of the method's RMS force and y errors to the uncompensated run's;
- ``worst_<method>.png``: force and y error over time of the method's worst runs, simulated
  again (deterministic: the very runs of the table), against the uncompensated run;
- ``convergence.png``: for each long condition (60 s runs), the RMS force and y errors per 1 s
  window of every method and of the nominal reference (the exact-model limit), first seed,
  simulated again: does a law keep learning toward the limit, or settle on a floor?

Each figure is a job (``render``: PNG bytes) that the study's executor runs, in parallel on a
cluster.
"""

import io
import math
import os
import uuid

import matplotlib

matplotlib.use('Agg')
from matplotlib.colors import LogNorm  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from nnref.study.report import format_value, method_rows, tally  # noqa: E402

PASS_COLORS = 'RdYlGn'
RATIO_COLORS = 'RdBu_r'
RATIO_LIMITS = (1e-2, 1e2)
ANNOTATE_MAX = 16  # cells per row up to which values are written into the cells
DPI = 80


def _save(figure, path):
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
    return path


def _pass_share(rows):
    passed, total, counts = tally(rows)
    if not total or counts.get('error', 0) == total:
        return math.nan, 'error' if total else ''
    return passed / total, f'{passed}/{total}'


def plot_overview(spec, rows, path):
    """Heat map of the share of passing points x seeds per condition and method."""
    methods = [m.name for m in spec.methods]
    conditions = [c.name for c in spec.conditions]
    share = np.full((len(conditions), len(methods)), math.nan)
    figure, axes = plt.subplots(layout='constrained', figsize=(2.0 + 1.3 * len(methods),
                                         1.2 + 0.38 * len(conditions)))
    for i, c in enumerate(conditions):
        for j, m in enumerate(methods):
            share[i, j], text = _pass_share(method_rows(rows, c, m))
            axes.text(j, i, text, ha='center', va='center', fontsize=8)
    cmap = plt.get_cmap(PASS_COLORS).copy()
    cmap.set_bad('0.8')
    image = axes.imshow(np.ma.masked_invalid(share), cmap=cmap, vmin=0.0, vmax=1.0,
                        aspect='auto')
    axes.set_xticks(range(len(methods)), methods)
    axes.set_yticks(range(len(conditions)), conditions)
    axes.xaxis.tick_top()
    axes.set_title(f'{spec.name}: passed / points x seeds (grey: error)', fontsize=10, pad=24)
    figure.colorbar(image, ax=axes, fraction=0.04, label='share passed')
    return _save(figure, path)


def _distinct(values):
    distinct = list(dict.fromkeys(values))
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct):
        distinct.sort()
    return distinct


def _label(value):
    return f'{value:.6g}' if isinstance(value, float) else format_value(value)


def _worst_ratio(rows, column):
    values = [r[column] for r in rows if r['verdict'] != 'error']
    if not values:
        return math.nan
    return math.inf if any(v is None or math.isnan(v) for v in values) else max(values)


def _heat(axes, data, texts, columns, methods, cmap, norm, title):
    cmap = plt.get_cmap(cmap).copy()
    cmap.set_bad('0.8')
    image = axes.imshow(np.ma.masked_invalid(data), cmap=cmap, norm=norm, aspect='auto')
    if len(columns) <= ANNOTATE_MAX:
        for (i, j), text in np.ndenumerate(texts):
            axes.text(j, i, text, ha='center', va='center', fontsize=7)
    axes.set_yticks(range(len(methods)), methods, fontsize=8)
    axes.set_xticks(range(len(columns)), [_label(v) for v in columns], fontsize=7,
                    rotation=45 if len(columns) > 6 else 0, ha='right' if len(columns) > 6
                    else 'center')
    axes.set_title(title, fontsize=9)
    return image


def plot_condition_maps(spec, rows, condition, path):
    """Pass share and worst error ratios per value of each factor the condition varies."""
    methods = [m.name for m in spec.methods]
    factors = list(condition.varied) or ['(base)']
    figure, grid = plt.subplots(3, len(factors), squeeze=False, layout='constrained',
                                figsize=(max(4.5, 4.2 * len(factors)), 2.0 + 0.55 * 3 *
                                         len(methods)))
    mine = [r for r in rows if r['condition'] == condition.name and r['role'] == 'method']
    for col, factor in enumerate(factors):
        values = ([''] if factor == '(base)' else
                  _distinct([v for p in condition.points for k, v in p if k == factor]))
        shape = (len(methods), len(values))
        share, ratio_f, ratio_y = (np.full(shape, math.nan) for _ in range(3))
        texts = [np.full(shape, '', dtype=object) for _ in range(3)]
        for i, m in enumerate(methods):
            for j, v in enumerate(values):
                these = [r for r in mine if r['method'] == m
                         and (factor == '(base)' or r.get(factor) == v)]
                share[i, j], texts[0][i, j] = _pass_share(these)
                ratio_f[i, j] = _worst_ratio(these, 'force_ratio')
                ratio_y[i, j] = _worst_ratio(these, 'y_ratio')
                texts[1][i, j] = '' if math.isnan(ratio_f[i, j]) else f'{ratio_f[i, j]:.2g}'
                texts[2][i, j] = '' if math.isnan(ratio_y[i, j]) else f'{ratio_y[i, j]:.2g}'
        norm = LogNorm(*RATIO_LIMITS)
        images = [
            _heat(grid[0, col], share, texts[0], values, methods, PASS_COLORS, None,
                  f'{factor}: passed'),
            _heat(grid[1, col], np.clip(ratio_f, *RATIO_LIMITS), texts[1], values, methods,
                  RATIO_COLORS, norm, f'{factor}: worst force error / uncompensated'),
            _heat(grid[2, col], np.clip(ratio_y, *RATIO_LIMITS), texts[2], values, methods,
                  RATIO_COLORS, norm, f'{factor}: worst y error / uncompensated'),
        ]
        images[0].set_clim(0.0, 1.0)
    for row, label in enumerate(('share passed', 'error ratio', 'error ratio')):
        figure.colorbar(images[row], ax=list(grid[row, :]), fraction=0.04 / len(factors) ** 0.5,
                        label=label)
    figure.suptitle(f'{spec.name} / {condition.name} ({condition.base}; '
                    f'{len(condition.seeds)} seeds, {condition.duration:g} s)', fontsize=10)
    return _save(figure, path)


def plot_worst_runs(method, picks, path):
    """Force and y error over time of runs (row, series, uncompensated series) of a method.

    series: ``measures.plot_series`` of a run.
    """
    figure, grid = plt.subplots(2, len(picks), squeeze=False, sharex='col', layout='constrained',
                                figsize=(4.2 * len(picks), 5.5))
    for col, (row, series, reference) in enumerate(picks):
        top, bottom = grid[0, col], grid[1, col]
        top.plot(reference['t'], reference['force'], color='0.6', label='uncompensated')
        top.plot(series['t'], series['force'], label=method)
        top.step(series['t'], series['desired_force'], 'k--', where='post', label='F_d')
        bottom.plot(reference['t'], reference['y_error'] * 1e3, color='0.6')
        bottom.plot(series['t'], series['y_error'] * 1e3)
        top.set_title(f"{row['run_id']}\n{row['verdict']}: {row['failed'] or '-'}", fontsize=8)
        top.set_ylabel('true force x [N]')
        bottom.set(xlabel='time [s]', ylabel='y error [mm]')
        for axes in (top, bottom):
            axes.grid(True)
        top.legend(fontsize=7)
    return _save(figure, path)


CONVERGENCE_WINDOW_S = 1.0


def window_rms(t, error, window=CONVERGENCE_WINDOW_S):
    """Return (window ends [s], RMS of ``error`` per window of ``window`` s)."""
    index = np.floor(np.asarray(t) / window).astype(int)
    ends, rms = [], []
    for i in range(index.max() + 1):
        chunk = np.asarray(error)[index == i]
        if chunk.size:
            ends.append((i + 1) * window)
            rms.append(float(np.sqrt(np.mean(chunk ** 2))))
    return np.array(ends), np.array(rms)


def plot_convergence(spec, long_series, path):
    """RMS force and y errors per 1 s window to the end of each long condition's runs.

    long_series: {condition: [(method, series)]} of ``measures.plot_series``, the nominal
    reference among them (drawn dashed: the exact-model limit).
    """
    names = list(long_series)
    figure, grid = plt.subplots(2, len(names), squeeze=False, layout='constrained',
                                figsize=(5.0 * len(names), 6.5))
    for col, name in enumerate(names):
        top, bottom = grid[0, col], grid[1, col]
        for method, series in long_series[name]:
            style = {'linestyle': '--', 'color': 'k'} if method == 'nominal' else {}
            ends, force = window_rms(series['t'], series['force'] - series['desired_force'])
            top.semilogy(ends, force, label=method, **style)
            ends, y = window_rms(series['t'], series['y_error'])
            bottom.semilogy(ends, y * 1e3, label=method, **style)
        top.set_title(f'{name}: RMS error per {CONVERGENCE_WINDOW_S:g} s window', fontsize=9)
        top.set_ylabel('true force [N]')
        bottom.set(xlabel='time [s]', ylabel='y [mm]')
        for axes in (top, bottom):
            axes.grid(True, which='both', alpha=0.4)
        top.legend(fontsize=7, ncol=2)
    figure.suptitle(f'{spec.name}: convergence (first seed; nominal = exact model, no '
                    'friction)', fontsize=10)
    return _save(figure, path)


PLOTS = {'overview': plot_overview, 'map': plot_condition_maps, 'worst': plot_worst_runs,
         'convergence': plot_convergence}


def figure_jobs(spec, rows, worst, long_series=None):
    """Return {file name: job for ``render``} of every figure of a study.

    worst: {method: picks for ``plot_worst_runs``}; long_series: for ``plot_convergence`` (no
    figure when empty); a map job gets only its condition's rows.
    """
    jobs = {'overview.png': ('overview', (spec, rows))}
    if long_series:
        jobs['convergence.png'] = ('convergence', (spec, long_series))
    for c in spec.conditions:
        mine = [r for r in rows if r['condition'] == c.name]
        jobs[f'map_{c.name}.png'] = ('map', (spec, mine, c))
    for method, picks in worst.items():
        if picks:
            jobs[f'worst_{method}.png'] = ('worst', (method, picks))
    return jobs


def render(job):
    """Return the PNG bytes of a figure job (kind, arguments) (a worker's job)."""
    kind, args = job
    buffer = io.BytesIO()
    PLOTS[kind](*args, buffer)
    return buffer.getvalue()


def write_figures(executor, spec, rows, worst, directory, long_series=None):
    """Render every figure of a study with ``executor`` (in parallel on a cluster); return paths.

    worst: {method: picks for ``plot_worst_runs``}; long_series: for ``plot_convergence``.
    """
    os.makedirs(directory, exist_ok=True)
    # Keys unique to this study: a shared cluster must not hand it another study's figure.
    token = uuid.uuid4().hex[:16]
    jobs = {f'nnref-figure-{token}-{name}': job
            for name, job in figure_jobs(spec, rows, worst, long_series).items()}
    images = executor.map(render, jobs)
    paths = []
    for key, data in images.items():
        if data is None:  # the cluster gave up on it
            continue
        path = os.path.join(directory, key.split('-', 3)[3])
        with open(path, 'wb') as f:
            f.write(data)
        paths.append(path)
    return paths
