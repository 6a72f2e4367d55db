"""Run the jobs of a study: serially, on a LocalCluster, or on an existing Dask cluster.

Dask distributed does the parallel work: ``client.map`` of ``measures.run_simulation`` (and of
the re-simulation of the worst runs for the figures) with a content key per simulation
(``plan.simulation_key``: the same simulation has the same key on any cluster) and
``retries``, results collected with ``as_completed``. A worker that dies has its
simulations redone elsewhere by the scheduler; a simulation that raises is an 'error' row
(``measures.run_simulation``), and one the cluster gives up on (e.g. it killed every worker it
ran on) is an 'error' row naming the cluster's reason. Results do not depend on where or in
which order they ran: the table is the same bit for bit serially and on any cluster.
"""

import logging
import os
import signal
import sys
import time
import warnings

RETRIES = 2
CONNECT_TIMEOUT_S = 20


class ClusterError(RuntimeError):
    """The Dask cluster could not be reached or started (one line)."""


class Progress:
    """A plain-text progress bar on a stream: done/total, percent, elapsed, estimate, errors.

    weights: {key: work} of the items (e.g. seconds of sim time): the percentage and the
    estimate of the time left count work, not items (long runs are not cheap ones). On a
    terminal it redraws one line; otherwise it writes a line every ``every`` seconds.
    """

    def __init__(self, weights, stream=sys.stderr, label='simulations', every=10.0):
        """Start the clock for the items of ``weights``."""
        self.weights, self.stream, self.label, self.every = weights, stream, label, every
        self.total, self.work = len(weights), float(sum(weights.values()))
        self.start = time.monotonic()
        self.last = -every
        self.tty = hasattr(stream, 'isatty') and stream.isatty()
        self.done = self.errors = 0
        self.work_done = 0.0

    def update(self, key, failed=False):
        """Count the item ``key`` done (``failed``: it is an error) and redraw if due."""
        self.done += 1
        self.errors += bool(failed)
        self.work_done += self.weights.get(key, 0.0)
        now = time.monotonic()
        if self.done == self.total or now - self.last >= (0.2 if self.tty else self.every):
            self.last = now
            self._draw(now)

    def _draw(self, now):
        elapsed = now - self.start
        fraction = self.work_done / self.work if self.work else 1.0
        width = 30
        bar = '#' * int(width * fraction) + '.' * (width - int(width * fraction))
        eta = elapsed / fraction - elapsed if fraction > 0 else 0.0
        line = (f'[study] [{bar}] {self.done}/{self.total} {self.label} {100 * fraction:3.0f}% '
                f'{_clock(elapsed)} elapsed, {_clock(eta)} left, {self.errors} errors')
        end = '\n' if not self.tty or self.done == self.total else ''
        self.stream.write(('\r' if self.tty else '') + line + end)
        self.stream.flush()


def _clock(seconds):
    seconds = int(round(seconds))
    return f'{seconds // 60}:{seconds % 60:02d}'


def quiet_distributed():
    """Let distributed's loggers of this process say only what is critical (a worker's too)."""
    logging.getLogger('distributed').setLevel(logging.CRITICAL)


def default_workers():
    """Return the number of cores this process may use (one worker process per core)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _failure(exc):
    reason = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {reason[0] if reason else ''}".strip(': ')


class SerialExecutor:
    """Runs every job in this process, one after the other (``--serial``)."""

    where = 'serially in this process'

    def __enter__(self):
        """Return the executor (nothing to start)."""
        return self

    def __exit__(self, *exc):
        """Nothing to stop."""
        return False

    def map(self, function, jobs, progress=None, results=None, on_error=None, on_result=None):
        """Return {key: function(job)} of jobs {key: job}, filled into ``results`` as they end.

        progress: a ``Progress`` told of every finished job (a result (measures, CPU seconds)
        whose status is not 'ok' counts as an error); on_error(reason) gives the result of a
        job the executor could not run (only a cluster gives up on a job); on_result(key,
        result) is called for every finished job (the study's journal).
        """
        results = {} if results is None else results
        for key, job in jobs.items():
            results[key] = function(job)
            _finished(progress, on_result, key, results[key])
        return results


def _finished(progress, on_result, key, result):
    if progress is not None:
        progress.update(key, isinstance(result, tuple) and result[0]['status'] != 'ok')
    if on_result is not None:
        on_result(key, result)


class DaskExecutor(SerialExecutor):
    """Runs jobs on Dask: an existing scheduler, else an embedded LocalCluster.

    scheduler: address of a running ``dask scheduler`` (tcp://host:8786); workers: worker
    processes of the LocalCluster (default: one per core, one thread each). Entering raises
    ClusterError when no cluster can be had.
    """

    def __init__(self, scheduler=None, workers=None):
        """Remember where to run (nothing starts before ``with``)."""
        self.scheduler, self.workers = scheduler, workers or default_workers()
        self.where = (f'on the Dask cluster at {scheduler}' if scheduler else
                      f'on a Dask LocalCluster of {self.workers} worker processes')
        self.client = self.cluster = None

    def __enter__(self):
        """Connect to the scheduler, or start the LocalCluster.

        The LocalCluster's worker processes never see SIGINT (Ctrl-C goes to the whole
        foreground process group): its thread, and every process it starts (restarted
        workers too), keeps SIGINT blocked, so only this process stops, and closes the
        cluster; before, each worker and its nanny died with a traceback of its own.
        """
        from multiprocessing import resource_tracker

        from distributed import Client, LocalCluster

        # The tracker's first start unblocks SIGINT in the thread that starts it (CPython's
        # resource_tracker.ensure_running): started here, the cluster's thread cannot.
        resource_tracker.ensure_running()
        blocked = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            if self.scheduler:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
            else:
                # Its HTTP server (health, metrics) on a free local port: 8787 may be another
                # cluster's (distributed then warns on stderr).
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=True, host='127.0.0.1',
                                            dashboard_address='127.0.0.1:0',
                                            silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError, ValueError) as exc:
            self.__exit__()
            where = f'the scheduler at {self.scheduler}' if self.scheduler else 'a LocalCluster'
            raise ClusterError(f'cannot connect to {where}: {exc}') from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, blocked)  # a Ctrl-C meanwhile: now
        return self

    def __exit__(self, *exc):
        """Close the client and the embedded cluster.

        Left on an exception (an interruption), the futures still in flight are cancelled by
        the close, and the scheduler logs each one it can no longer gather ('Couldn't gather
        keys ... forgotten'): expected then, and not the user's business, so distributed's
        loggers say only what is critical from there on.
        """
        if exc and exc[0] is not None:
            quiet_distributed()
            if self.cluster is not None and self.client is not None:
                # The embedded workers too: one whose heartbeat meets the closed scheduler
                # logged 'Failed to communicate with scheduler' with a traceback (1 of 3).
                self.client.run(quiet_distributed, on_error='ignore')
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None
        return False

    def map(self, function, jobs, progress=None, results=None, on_error=None, on_result=None):
        """Run ``function`` on every job with ``client.map`` (the keys are the jobs' keys).

        Jobs are submitted in the given order (Dask runs earlier ones first: give the long
        ones first). A job the cluster gives up on (it raised RETRIES + 1 times, or killed
        the workers it ran on) gets ``on_error('cluster: ' + reason)`` as its result. Dask
        blames every job assigned to a worker that died, also one only queued behind the job
        that killed it: a KilledWorker job is run once more, alone, after the others, and only
        a second KilledWorker makes it an error.
        """
        from distributed import as_completed, KilledWorker, wait

        results = {} if results is None else results
        keys = list(jobs)
        with warnings.catch_warnings():
            # The figures' jobs carry their series (10-20 MB in all, sent once): distributed's
            # advice on large graphs is for data sent again and again, not for this.
            warnings.filterwarnings('ignore', 'Sending large graph', UserWarning)
            futures = self.client.map(function, [jobs[k] for k in keys], key=keys,
                                      retries=RETRIES)
        suspects = []
        for future in as_completed(futures):
            if future.status != 'finished' and isinstance(future.exception(), KilledWorker):
                suspects.append(future.key)
                future.release()
                continue
            self._finish(future, future.key, results, progress, on_error, on_result)
        for key in suspects:  # one at a time: nothing else runs on its worker
            future = self.client.submit(function, jobs[key], key=f'{key} (alone)',
                                        retries=RETRIES)
            wait([future])
            self._finish(future, key, results, progress, on_error, on_result)
        return results

    @staticmethod
    def _finish(future, key, results, progress, on_error, on_result):
        """Store the result of a finished future, or on_error's for a failed one."""
        if future.status == 'finished':
            results[key] = future.result()
        else:
            reason = f'cluster: {_failure(future.exception())}'
            results[key] = on_error(reason) if on_error else None
        future.release()
        _finished(progress, on_result, key, results[key])
