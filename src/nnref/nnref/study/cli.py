"""Command line: ros2 run nnref study SPEC.yaml [--output DIR] [--scheduler ADDRESS] ...

Runs the study of SPEC (see ``nnref.study.spec``) on an embedded Dask LocalCluster (one worker
process per core), on an existing cluster (``--scheduler tcp://host:8786``) or serially in this
process (``--serial``), with a progress bar on stderr. Writes to DIR (default
bags/study/<spec name>/): ``runs.csv`` (one row per run), ``summary.md`` (verdict per condition
and method), ``figures/`` and ``timing.json`` (wall and CPU times, µs per simulated step: the
only output that depends on the machine). A bad spec or option is one line on stderr and exit 2,
and so is a spec of more runs than ``--max-runs`` (counted before anything is built). Before the
workers start, the fused closed loop of every law in the study is compiled (or loaded from
numba's cache) here once, so that the workers load it from the cache.

Interrupted (Ctrl-C, SIGTERM): one line, exit 130. Every finished simulation is kept as it
ends, one JSON line each, in ``runs.partial.jsonl`` (a simulation's content key and its
measures, exact: JSON floats round-trip), and the finished runs (with their reference runs) are
written as ``runs.partial.csv``. ``--resume`` reads the journal, runs only the simulations it
lacks and writes the same ``runs.csv`` and ``summary.md`` an uninterrupted study writes, bit for
bit; a finished study removes both partial files. A study into a directory that holds partial
files without ``--resume`` is refused (their runs would be lost).
"""

import argparse
import json
import os
import signal
import sys
import time

from nnref.core.simulation import fused_unavailable, prepare_fused
from nnref.study.measures import (
    failed_run,
    plot_series,
    run_simulation,
    WINDOW_MIN_DURATION_S,
)
from nnref.study.plan import canonical, plan_runs, simulation_key, unique_simulations
from nnref.study.publish import publish, published_figures
from nnref.study.report import (
    assemble,
    convergence_table,
    format_summary,
    table_columns,
    verdict_table,
    worst_runs,
    write_csv,
)
from nnref.study.runner import ClusterError, DaskExecutor, Progress, SerialExecutor
from nnref.study.spec import load_spec, MAX_RUNS, SpecError

WORST = 3
PARTIAL_CSV = 'runs.partial.csv'
JOURNAL = 'runs.partial.jsonl'


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        """Print one line and exit 2 (no usage block)."""
        self.exit(2, f'study: error: {message} (see --help)\n')


def build_parser():
    """Return the argument parser of the study command."""
    parser = _Parser(prog='study', description='Robustness study: a grid of closed-loop runs '
                     'on Dask distributed, with verdicts, table and figures.')
    parser.add_argument('spec', metavar='SPEC.yaml', help='study specification')
    parser.add_argument('--output', metavar='DIR',
                        help='output directory (default bags/study/<spec name>)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--scheduler', metavar='ADDRESS',
                       help='run on an existing Dask cluster (tcp://host:8786)')
    where.add_argument('--serial', action='store_true',
                       help='run every simulation in this process (no Dask)')
    parser.add_argument('--workers', type=int, metavar='N',
                        help='worker processes of the embedded LocalCluster (default: cores)')
    parser.add_argument('--only', action='append', metavar='CONDITION',
                        help='run only this condition (repeatable)')
    parser.add_argument('--worst', type=int, default=WORST, metavar='N',
                        help=f'worst runs per method to plot (default {WORST}; 0: none)')
    parser.add_argument('--no-figures', action='store_true', help='write no figures')
    parser.add_argument('--resume', action='store_true',
                        help='complete an interrupted study in DIR (its runs.partial.jsonl)')
    parser.add_argument('--max-runs', type=int, default=MAX_RUNS, metavar='N',
                        help=f'refuse a study of more runs (default {MAX_RUNS})')
    parser.add_argument('--publish', action='store_true',
                        help='put the verdict table into ./README.md and the figures into '
                             './docs/figures/study/ (run from the repository root)')
    return parser


def _fail(message, code=2):
    print(f'study: error: {message}', file=sys.stderr)
    raise SystemExit(code)


def _terminate(signum, frame):
    raise KeyboardInterrupt


def _check_options(args):
    if args.workers is not None and (args.workers < 1 or args.scheduler or args.serial):
        _fail('--workers needs a positive number and the embedded cluster (no --scheduler, '
              '--serial)')
    if args.worst < 0:
        _fail('--worst needs a number >= 0')
    if args.max_runs < 1:
        _fail('--max-runs needs a positive number')
    if args.publish and (args.only or args.no_figures):
        _fail('--publish needs the whole study with figures (no --only, --no-figures)')


def _simulate_worst(executor, spec, runs, rows, count):
    """Return {method: [(row, series, uncompensated series), ...]} of the worst runs."""
    by_id = {r.run_id: r for r in runs}
    chosen, jobs = {}, {}
    for method, worst in worst_runs(spec, rows, count).items():
        chosen[method] = []
        for row in worst:
            run = by_id[row['run_id']]
            reference = by_id[run.run_id.rsplit('/', 1)[0] + '/uncompensated']
            pair = []
            for r in (run, reference):
                task = (canonical(r.scenario), r.duration)
                key = 'series-' + simulation_key(*task)
                jobs[key] = task
                pair.append(key)
            chosen[method].append((row, *pair))
    series = executor.map(plot_series, _longest_first(jobs))
    return {method: [(row, series[a], series[b]) for row, a, b in picks
                     if series[a] is not None and series[b] is not None]
            for method, picks in chosen.items()}


def _simulate_long(executor, spec, runs):
    """Return {condition: [(method, series)]} of the long conditions' runs, first seed.

    Every method and the nominal reference (the exact-model limit), simulated again for
    ``figures.plot_convergence``.
    """
    long = [c for c in spec.conditions if c.duration >= WINDOW_MIN_DURATION_S]
    chosen, jobs = {}, {}
    for c in long:
        mine = [r for r in runs if r.condition == c.name and r.point == 0
                and r.seed == c.seeds[0] and r.scenario is not None
                and (r.role == 'method' or r.method == 'nominal')]
        chosen[c.name] = []
        for r in mine:
            task = (canonical(r.scenario), r.duration)
            key = 'series-' + simulation_key(*task)
            jobs[key] = task
            chosen[c.name].append((r.method, key))
    series = executor.map(plot_series, _longest_first(jobs))
    return {name: [(m, series[k]) for m, k in picks if series[k] is not None]
            for name, picks in chosen.items()}


def _longest_first(jobs):
    """Order jobs {key: (scenario, duration)} by duration, longest first (stable).

    A cluster runs earlier submissions first: long runs started last would leave the other
    workers idle at the end.
    """
    return dict(sorted(jobs.items(), key=lambda kv: -kv[1][1]))


def _cpu_by_method(runs, keys, results):
    """Return {method or reference: CPU seconds of its simulations}.

    A simulation that several runs share counts once, for the first of them.
    """
    cpu, seen = {}, set()
    for run, key in zip(runs, keys):
        if key is not None and key not in seen:
            seen.add(key)
            cpu[run.method] = cpu.get(run.method, 0.0) + results[key][1]
    return cpu


def _report_unapplied(runs):
    unapplied = {}
    for run in runs:
        if run.scenario is None:
            unapplied.setdefault(run.method, [run.error, 0])[1] += 1
    for method, (reason, count) in unapplied.items():
        print(f'study: method {method!r} does not apply: {reason} ({count} runs are error '
              'rows)', file=sys.stderr)


def _outputs(spec, runs, keys, results, simulations, output):
    """Write runs.csv and summary.md; return (rows, table path, summary path)."""
    rows = assemble(spec, runs, keys, results)
    table_path = os.path.join(output, 'runs.csv')
    write_csv(rows, table_columns(spec), table_path)
    summary_path = os.path.join(output, 'summary.md')
    with open(summary_path, 'w', encoding='utf-8') as f:
        f.write(format_summary(spec, rows, simulations))
    return rows, table_path, summary_path


def _per_step(tasks, results, wall):
    """Return the simulated steps and the µs per simulated step (CPU, and wall of the study).

    Also how many simulations ran on the fused path and how many on the python path.
    """
    steps = sum(int(round(duration / s.plant.period)) for s, duration in tasks.values())
    cpu = sum(s for _, s in results.values())
    fused = sum(1 for s, _ in tasks.values() if fused_unavailable(s) is None)
    return {'steps': steps, 'cpu_us_per_step': cpu / steps * 1e6 if steps else None,
            'wall_us_per_step': wall / steps * 1e6 if steps else None,
            'fused_simulations': fused, 'python_simulations': len(tasks) - fused}


class Journal:
    """The finished simulations of a study, one JSON line each, kept as they end (--resume).

    A line is {"key": simulation key, "measures": {...}, "cpu_s": seconds}; JSON numbers
    round-trip exactly, so a resumed study writes the same table. Results the cluster gave up
    on (``cluster: ...`` errors) are not kept: a resumed study tries them again.
    """

    def __init__(self, path):
        """Keep the journal at ``path`` (opened by ``open``)."""
        self.path = path
        self.file = None

    def read(self, keys):
        """Return {key: (measures, cpu_s)} of the journal's lines whose key is in ``keys``.

        A line that does not parse (the last one of a killed study) is skipped.
        """
        results = {}
        try:
            with open(self.path, encoding='utf-8') as f:
                for line in f:
                    try:
                        entry = json.loads(line)
                        key, result = entry['key'], (entry['measures'], entry['cpu_s'])
                    except (ValueError, KeyError, TypeError):
                        continue
                    if key in keys:
                        results[key] = result
        except FileNotFoundError:
            pass
        return results

    def open(self, results):
        """Start the journal with ``results`` (those it already has, on --resume)."""
        self.file = open(self.path, 'w', encoding='utf-8')
        for key, result in results.items():
            self.add(key, result)

    def add(self, key, result):
        """Keep a finished simulation (the executors' on_result)."""
        measures, cpu_s = result
        if self.file is None or measures['error'].startswith('cluster: '):
            return
        try:
            self.file.write(json.dumps({'key': key, 'measures': measures, 'cpu_s': cpu_s})
                            + '\n')
            self.file.flush()
        except (OSError, TypeError, ValueError) as exc:
            print(f'study: warning: cannot keep finished simulations in {self.path} ({exc}); '
                  'an interrupted study cannot be resumed', file=sys.stderr)
            self.close()

    def close(self):
        """Close the journal (it stays on disk)."""
        if self.file is not None:
            self.file.close()
            self.file = None


def _interrupted(spec, runs, keys, results, simulations, output, journal):
    done = [(r, k) for r, k in zip(runs, keys) if k is None or k in results]
    path = os.path.join(output, PARTIAL_CSV)
    partial = assemble_partial(spec, done, results)
    if partial:
        write_csv(partial, table_columns(spec), path)
        kept = f'; the finished runs are in {path} (--resume completes them)'
    elif results and os.path.exists(journal.path):
        kept = (f'; no run is complete yet, its finished simulations are kept in '
                f'{journal.path} (--resume completes them)')
    else:
        kept = ''
    print(f'study: interrupted after {len(results)}/{simulations} simulations{kept}',
          file=sys.stderr)
    return 130


def _partial_files(output):
    return [os.path.join(output, name) for name in (PARTIAL_CSV, JOURNAL)
            if os.path.exists(os.path.join(output, name))]


def main(argv=None):
    """Run a study; exit 0 when it ran (whatever its verdicts), 2 on a bad spec or option."""
    args = build_parser().parse_args(argv)
    _check_options(args)
    signal.signal(signal.SIGTERM, _terminate)
    try:
        return _study(args)
    except KeyboardInterrupt:  # while loading the spec or starting (later: _study's own)
        print('study: interrupted before any simulation ran', file=sys.stderr)
        return 130


def _study(args):
    try:
        spec = load_spec(args.spec, only=args.only, max_runs=args.max_runs)
    except SpecError as exc:
        _fail(str(exc))
    output = args.output or os.path.join('bags', 'study', spec.name)
    figures_dir = os.path.join(output, 'figures')
    partial = _partial_files(output)
    if partial and not args.resume:
        _fail(f'{output} holds the finished runs of an interrupted study ({partial[0]}): '
              '--resume completes them; remove the partial files to start over')
    try:
        os.makedirs(figures_dir, exist_ok=True)
    except OSError as exc:
        _fail(f'cannot create {output}: {exc.strerror}')
    runs = plan_runs(spec)
    _report_unapplied(runs)
    tasks, keys = unique_simulations(runs)
    journal = Journal(os.path.join(output, JOURNAL))
    results = journal.read(tasks) if args.resume else {}
    todo = {key: task for key, task in tasks.items() if key not in results}
    executor = SerialExecutor() if args.serial else DaskExecutor(args.scheduler, args.workers)
    print(f'[study] {spec.name}: {len(spec.conditions)} conditions, {len(runs)} runs, '
          f'{len(tasks)} distinct simulations, {executor.where}'
          + (f'; resumed: {len(results)} finished before' if args.resume else ''),
          file=sys.stderr)
    start = time.monotonic()
    loops = prepare_fused(s for s, _ in todo.values())
    prepared = time.monotonic() - start
    print(f'[study] fast path: {loops} compiled closed loops ready in {prepared:.1f} s',
          file=sys.stderr)
    start = time.monotonic()
    figures = []
    try:
        journal.open(results)
        with executor:
            progress = Progress({key: duration for key, (_, duration) in todo.items()})
            executor.map(run_simulation, _longest_first(todo), progress, results,
                         on_error=lambda reason: (failed_run(reason), 0.0),
                         on_result=journal.add)
            wall = time.monotonic() - start
            rows, table_path, summary_path = _outputs(spec, runs, keys, results, len(tasks),
                                                      output)
            if not args.no_figures:
                from nnref.study.figures import write_figures

                print('[study] figures (the worst runs simulated again)', file=sys.stderr)
                picks = _simulate_worst(executor, spec, runs, rows, args.worst)
                figures = write_figures(executor, spec, rows, picks, figures_dir,
                                        _simulate_long(executor, spec, runs))
    except ClusterError as exc:
        _fail(str(exc))
    except KeyboardInterrupt:
        return _interrupted(spec, runs, keys, results, len(tasks), output, journal)
    finally:
        journal.close()
    for path in _partial_files(output):  # the study is complete: nothing to resume
        os.remove(path)
    timing = {'wall_s': wall, 'where': executor.where, 'simulations': len(tasks),
              'runs': len(runs), 'cpu_s': sum(s for _, s in results.values()),
              'cpu_s_by_method': _cpu_by_method(runs, keys, results),
              'figures_s': time.monotonic() - start - wall, 'prepare_s': prepared,
              **_per_step(tasks, results, wall)}
    with open(os.path.join(output, 'timing.json'), 'w', encoding='utf-8') as f:
        json.dump(timing, f, indent=2)
        f.write('\n')
    print(verdict_table(spec, rows), end='')
    print(f'[study] {len(runs)} runs ({len(tasks)} simulations) in {wall:.1f} s '
          f"({timing['cpu_s']:.1f} s of CPU, {timing['cpu_us_per_step'] or 0.0:.1f} us per "
          f"simulated step), figures {timing['figures_s']:.1f} s; "
          f'{table_path}, {summary_path}'
          + (f', {len(figures)} figures in {figures_dir}' if figures else ''), file=sys.stderr)
    if args.publish:
        try:
            shown = os.path.relpath(args.spec)
            shown = args.spec if shown.startswith('..') else shown
            written = publish('.', shown, verdict_table(spec, rows),
                              published_figures(spec, figures), summary_path,
                              convergence_table(spec, rows))
        except (OSError, ValueError) as exc:
            _fail(f'--publish: {exc}')
        print(f'[study] published: the table in {written[0]}, the summary in {written[1]}, '
              f'{len(written) - 2} figures', file=sys.stderr)
    return 0


def assemble_partial(spec, done, results):
    """Return the rows of an interrupted study whose simulations (and references) finished."""
    complete = {}
    for run, key in done:
        complete.setdefault((run.condition, run.point, run.seed), []).append((run, key))
    runs, keys = [], []
    for group in complete.values():
        if {r.method for r, _ in group} >= {'uncompensated', 'nominal'}:
            runs += [r for r, _ in group]
            keys += [k for _, k in group]
    return assemble(spec, runs, keys, results)


if __name__ == '__main__':
    sys.exit(main())
