"""The study's table (one row per run), its verdicts and the markdown summary.

Nothing here depends on timing or on where a run was computed: the table and the summary are
the same bit for bit for the same spec (floats are written with ``repr``, which round-trips).
"""

import csv
import math

from nnref.study.measures import (
    COLUMNS,
    failed_run,
    WINDOW_MIN_DURATION_S,
    WINDOW_S,
    WINDOWS,
)
from nnref.study.verdict import judge

IDENTITY = ('run_id', 'condition', 'point', 'seed', 'method', 'role', 'duration_s')
VERDICT = ('verdict', 'failed', 'force_ratio', 'y_ratio')


def factor_names(spec):
    """Return every factor a condition of ``spec`` sets or varies, in first-use order."""
    names = []
    for c in spec.conditions:
        for key in [k for k, _ in c.fixed] + list(c.varied):
            if key not in names:
                names.append(key)
    return names


def table_columns(spec):
    """Return the columns of the study table."""
    return list(IDENTITY) + factor_names(spec) + list(COLUMNS) + list(VERDICT)


def assemble(spec, runs, keys, results):
    """Return the table rows (dicts, in run order) with the verdict of every method run.

    runs: ``plan.plan_runs`` of spec; keys: the simulation key of each run (None: the run
    could not be built); results: {key: (measures, seconds)}.
    """
    rows = []
    for run, key in zip(runs, keys):
        measures = failed_run(run.error) if key is None else dict(results[key][0])
        row = {'run_id': run.run_id, 'condition': run.condition, 'point': run.point,
               'seed': run.seed, 'method': run.method, 'role': run.role,
               'duration_s': run.duration}
        row.update(dict(run.factors))
        row.update(measures)
        rows.append(row)
    targets = {c.name: c.targets for c in spec.conditions}
    references = {(r['condition'], r['point'], r['seed'], r['method']): r
                  for r in rows if r['role'] == 'reference'}
    for row in rows:
        if row['role'] != 'method':
            continue
        at = (row['condition'], row['point'], row['seed'])
        verdict, failed, force_ratio, y_ratio = judge(
            row, references[at + ('uncompensated',)], references[at + ('nominal',)],
            targets[row['condition']])
        row.update(verdict=verdict, failed=' '.join(failed), force_ratio=force_ratio,
                   y_ratio=y_ratio)
    return rows


def format_value(value):
    """Return a table cell: full-precision repr for floats, '' for None, lists as [a, b]."""
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    return str(value)


def write_csv(rows, columns, path):
    """Write the rows to a CSV file (one line per run, every column, full precision)."""
    with open(path, 'w', encoding='utf-8', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(columns)
        for row in rows:
            writer.writerow([format_value(row.get(c)) for c in columns])


def method_rows(rows, condition, method):
    """Return the rows of one method in one condition."""
    return [r for r in rows if r['condition'] == condition and r['method'] == method
            and r['role'] == 'method']


def tally(rows):
    """Return (passed, judged, {criterion: count}) of method rows, criteria by count.

    Runs 'beyond' the sealed controller (``verdict.beyond``) are not judged: they count
    neither as passed nor in the total.
    """
    counts = {}
    judged = [r for r in rows if r['verdict'] != 'beyond']
    for r in judged:
        for criterion in r['failed'].split():
            counts[criterion] = counts.get(criterion, 0) + 1
    ordered = dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
    return sum(r['verdict'] == 'pass' for r in judged), len(judged), ordered


def verdict_cell(rows, top=3):
    """Return the summary cell of one method in one condition, e.g. '**fail** 3/5: y 2'.

    Runs beyond the sealed controller are added apart: '(+2 beyond)'.
    """
    passed, total, counts = tally(rows)
    beyond = len(rows) - total
    extra = f' (+{beyond} beyond)' if beyond else ''
    if total == 0:
        return f'beyond {beyond}/{beyond}'
    if passed == total:
        return f'pass {passed}/{total}{extra}'
    if counts.get('error', 0) == total:
        return f'error {total}/{total}{extra}'
    reasons = ', '.join(f'{k} {v}' for k, v in list(counts.items())[:top])
    return f'**fail** {passed}/{total}: {reasons}{extra}'


def _number_text(value):
    return f'{value:g}' if isinstance(value, float) else str(value)


def _range_text(values):
    numbers = [v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if len(numbers) == len(values) and len(set(values)) > 2:
        return f'{_number_text(min(numbers))} .. {_number_text(max(numbers))}'
    distinct = list(dict.fromkeys(format_value(v) for v in values))
    return ', '.join(distinct)


def varies_text(condition):
    """Return what a condition varies, e.g. 'wall_stiffness 1000 .. 50000' ('-' if nothing).

    Chosen points and samples name their factors only (the values are in the condition's
    own table).
    """
    if condition.design in ('points', 'sample'):
        what = 'combinations' if condition.design == 'points' else 'random samples'
        return f"{len(condition.points)} {what} of {', '.join(condition.varied)}"
    parts = []
    for key in condition.varied:
        values = [v for point in condition.points for k, v in point if k == key]
        parts.append(f'{key} {_range_text(values)}')
    return '; '.join(parts) or '-'


def setting_text(condition):
    """Return the base and fixed factors of a condition, e.g. 'compensated, latency=2'."""
    fixed = ', '.join(f'{k}={format_value(v)}' for k, v in condition.fixed)
    return condition.base + (f', {fixed}' if fixed else '')


def verdict_table(spec, rows):
    """Return the markdown verdict table: one line per condition, one column per method."""
    methods = [m.name for m in spec.methods]
    lines = ['| condition | setting | varies | points x seeds | ' + ' | '.join(methods) + ' |',
             '|---|---|---|---:|' + '---|' * len(methods)]
    for c in spec.conditions:
        cells = [verdict_cell(method_rows(rows, c.name, m)) for m in methods]
        lines.append(f'| {c.name} | {setting_text(c)} | {varies_text(c)} | '
                     f'{len(c.points)} x {len(c.seeds)} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def convergence_table(spec, rows):
    """Return the markdown table of the long conditions: the RMS errors per 10 s window.

    A cell is the worst seed's RMS true-force error [N] / RMS y error [mm] of one window, per
    method and for the nominal reference (the exact-model limit). '' when the spec has no long
    condition.
    """
    long = [c for c in spec.conditions if c.duration >= WINDOW_MIN_DURATION_S]
    if not long:
        return ''
    count = max(min(WINDOWS, int(round(c.duration / WINDOW_S))) for c in long)
    heads = [f'{i * WINDOW_S:g}-{(i + 1) * WINDOW_S:g} s' for i in range(count)]
    lines = ['| condition | method | ' + ' | '.join(heads) + ' |',
             '|---|---|' + '---:|' * count]
    for c in long:
        for m in [m.name for m in spec.methods] + ['nominal', 'uncompensated']:
            these = [r for r in rows if r['condition'] == c.name and r['method'] == m]
            cells = []
            for i in range(count):
                force = _worst(these, f'force_rms_w{i}_N', 1.0)
                y = _worst(these, f'y_rms_w{i}_m', 1e3)
                cells.append(f'{force} / {y}')
            lines.append(f'| {c.name} | {m} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _worst(rows, column, scale):
    values = [r[column] for r in rows if r['status'] == 'ok']
    if not values:
        return '-'
    bad = [v for v in values if v is None or not math.isfinite(v)]
    if bad:
        return 'n/a'
    return f'{max(values) * scale:.3g}'


def condition_table(spec, rows, condition):
    """Return the markdown table of one condition: per point, per method passes and worst errors.

    A cell is 'passed/seeds, worst RMS force error [N], worst RMS y error [mm]'.
    """
    methods = [m.name for m in spec.methods] + ['uncompensated']
    lines = ['| point | factors | ' + ' | '.join(methods) + ' |',
             '|---:|---|' + '---|' * len(methods)]
    for index, point in enumerate(condition.points):
        factors = ', '.join(f'{k}={format_value(v)}' for k, v in point) or '-'
        cells = []
        for m in methods:
            these = [r for r in rows if r['condition'] == condition.name
                     and r['point'] == index and r['method'] == m]
            force = _worst(these, 'force_rms_last_1s_N', 1.0)
            y = _worst(these, 'y_rms_after_0_5s_m', 1e3)
            if m == 'uncompensated':
                cells.append(f'{force} N, {y} mm')
            else:
                passed, total, _ = tally(these)
                cells.append(f'{passed}/{total}, {force} N, {y} mm')
        lines.append(f'| {index} | {factors} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def format_summary(spec, rows, simulations):
    """Return the study's markdown summary (deterministic: no wall times)."""
    methods = ', '.join(m.name for m in spec.methods)
    n_method = sum(r['role'] == 'method' for r in rows)
    out = [f'# Study {spec.name}', '']
    if spec.description:
        out += [spec.description, '']
    out += [f'{len(rows)} runs ({n_method} of the methods {methods}, {len(rows) - n_method} '
            f'reference runs), {simulations} distinct simulations, {len(spec.conditions)} '
            'conditions.', '',
            'A method passes a condition point and seed when it meets every target against '
            'the reference runs of the same point and seed (uncompensated; the nominal '
            'controller, exact model without joint friction, for the first-contact peak): see '
            '`nnref/study/verdict.py`. Cells: passed/total and the failed criteria with their '
            'counts. A point where even the nominal controller stops, never touches the wall '
            'or loses contact is beyond the sealed controller: its runs are counted apart '
            '(+n beyond), not as fails.', '',
            '## Verdict per condition', '', verdict_table(spec, rows).rstrip(), '']
    convergence = convergence_table(spec, rows)
    if convergence:
        out += ['## Convergence', '',
                "The long conditions, per 10 s window: the worst seed's RMS true-force error "
                '[N] / RMS y error [mm]; nominal is the exact-model limit.', '',
                convergence.rstrip(), '']
    errors = {}
    for r in rows:
        if r['status'] != 'ok':
            errors.setdefault((r['method'], r['error']), []).append(r['run_id'])
    if errors:
        out += ['## Errors', '', '| method | reason | runs | first |', '|---|---|---:|---|']
        for (method, reason), ids in errors.items():
            out.append(f'| {method} | {reason} | {len(ids)} | {ids[0]} |')
        out.append('')
    out += ['## Conditions', '',
            'Per point: for each method passed/seeds, the worst RMS true-force error over the '
            'last second [N] and the worst RMS y error after 0.5 s [mm] over the seeds; the '
            'uncompensated reference for comparison.', '']
    for c in spec.conditions:
        out += [f'### {c.name}', '']
        if c.description:
            out += [c.description, '']
        out += [f'{setting_text(c)}; {c.duration:g} s runs; seeds '
                f"{', '.join(str(s) for s in c.seeds)}; targets: "
                + ', '.join(f'{k} {format_value(v)}' for k, v in vars(c.targets).items()),
                '', condition_table(spec, rows, c).rstrip(), '']
    return '\n'.join(out)


def severity(row, targets):
    """Return how far a method run misses its force and y targets (max of the two ratios).

    inf when an error is not a number (a run that blew up); None for a run that raised.
    """
    if row['status'] != 'ok':
        return None
    scores = []
    for column, limit in (('force_rms_last_1s_N', targets.force_rms),
                          ('y_rms_after_0_5s_m', targets.y_rms)):
        value = row[column]
        if value is None or not math.isfinite(value):
            return math.inf
        scores.append(value / limit if limit > 0 else math.inf)
    return max(scores)


def worst_runs(spec, rows, count):
    """Return {method: its worst rows that ran, from ``count`` different conditions}.

    The worst row of each condition (by ``severity``, then table order), the ``count`` worst
    of those.
    """
    targets = {c.name: c.targets for c in spec.conditions}
    worst = {}
    for m in spec.methods:
        per_condition = {}
        for index, r in enumerate(rows):
            if r['role'] != 'method' or r['method'] != m.name:
                continue
            score = severity(r, targets[r['condition']])
            best = per_condition.get(r['condition'])
            if score is not None and (best is None or score > best[0]):
                per_condition[r['condition']] = (score, index, r)
        scored = sorted(per_condition.values(), key=lambda s: (-s[0], s[1]))
        worst[m.name] = [r for _, _, r in scored[:count]]
    return worst
