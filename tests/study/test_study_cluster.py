"""The study on Dask: serial == LocalCluster == separate scheduler and workers, bit for bit.

Also when a worker is killed mid-study. Localhost only (everything binds to 127.0.0.1).
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from study_helpers import outputs, ROOT, study, TINY, write_spec

KILL = """
name: kill
duration: 3.0
seeds: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
methods:
  network: {}
conditions:
  - name: stiffness
    sweep: {wall_stiffness: [2000.0, 5000.0, 10000.0, 20000.0]}
"""
"""48 simulations of 3 s: long enough to kill a worker while it computes."""


def _dask(*args):
    executable = shutil.which('dask') or os.path.join(os.path.dirname(sys.executable), 'dask')
    return [executable, *args]


class Cluster:
    """A ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, stopped at the end."""

    def __init__(self, directory):
        """Start the scheduler; its address is read from its scheduler file."""
        self.directory = directory
        self.file = directory / 'scheduler.json'
        self.processes = {}
        self._start('scheduler', _dask('scheduler', '--host', '127.0.0.1', '--port', '0',
                                       '--no-dashboard', '--scheduler-file', str(self.file)))
        deadline = time.monotonic() + 60
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline, self._logs()
            assert self.processes['scheduler'].poll() is None, self._logs()
            time.sleep(0.1)
        time.sleep(0.2)  # the file is complete once written; let the writer close it
        self.address = json.loads(self.file.read_text())['address']
        assert self.address.startswith('tcp://127.0.0.1:')

    def _start(self, name, command):
        log = open(self.directory / f'{name}.log', 'w')
        self.processes[name] = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                                stdin=subprocess.DEVNULL, cwd=ROOT)

    def _logs(self):
        return '\n'.join(f'--- {p.name}\n{p.read_text()[-2000:]}'
                         for p in sorted(self.directory.glob('*.log')))

    def add_worker(self, name):
        """Start one worker process (no nanny: killing it kills the worker), one thread."""
        self._start(name, _dask('worker', '--scheduler-file', str(self.file), '--name', name,
                                '--nworkers', '1', '--nthreads', '1', '--no-nanny',
                                '--no-dashboard', '--host', '127.0.0.1'))

    def client(self, workers):
        """Return a Client once ``workers`` workers are connected."""
        from distributed import Client

        client = Client(self.address, timeout=30)
        client.wait_for_workers(workers, timeout=60)
        return client

    def stop(self):
        """Terminate every process (workers first), kill what does not exit."""
        for name in sorted(self.processes, key=lambda n: n == 'scheduler'):
            process = self.processes[name]
            if process.poll() is None:
                process.terminate()
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait(timeout=10)


@pytest.fixture
def cluster(tmp_path):
    """Yield a Cluster (scheduler only) in tmp_path/cluster; stop it afterwards."""
    directory = tmp_path / 'cluster'
    directory.mkdir()
    c = Cluster(directory)
    try:
        yield c
    finally:
        c.stop()


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_serial_local_cluster_and_separate_scheduler_give_the_same_table(tmp_path, cluster):
    """The same spec, three ways: runs.csv and summary.md are identical bytes."""
    spec = write_spec(tmp_path, TINY)
    serial = study([spec, '--serial', '--no-figures', '--output', tmp_path / 'serial'])
    assert serial.returncode == 0, serial.stderr
    local = study([spec, '--workers', '2', '--no-figures', '--output', tmp_path / 'local'])
    assert local.returncode == 0, local.stderr
    assert 'LocalCluster of 2 worker processes' in local.stderr
    cluster.add_worker('w1')
    cluster.add_worker('w2')
    cluster.client(2).close()
    remote = study([spec, '--scheduler', cluster.address, '--output', tmp_path / 'remote'])
    assert remote.returncode == 0, remote.stderr + cluster._logs()
    assert f'on the Dask cluster at {cluster.address}' in remote.stderr
    reference = outputs(tmp_path / 'serial')
    assert outputs(tmp_path / 'local') == reference
    assert outputs(tmp_path / 'remote') == reference
    assert (tmp_path / 'remote' / 'figures' / 'overview.png').exists()


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_worker_killed_mid_study_changes_nothing(tmp_path, cluster):
    """SIGKILL a worker while it computes: the other worker does its simulations.

    The table equals the serial one bit for bit.
    """
    spec = write_spec(tmp_path, KILL)
    serial = study([spec, '--serial', '--no-figures', '--output', tmp_path / 'serial'])
    assert serial.returncode == 0, serial.stderr
    cluster.add_worker('victim')
    cluster.add_worker('survivor')
    client = cluster.client(2)
    try:
        victim = next(address for address, info in client.scheduler_info()['workers'].items()
                      if info['name'] == 'victim')
        run = subprocess.Popen(
            [sys.executable, '-m', 'nnref.study.cli', str(spec), '--scheduler', cluster.address,
             '--no-figures', '--output', str(tmp_path / 'remote')], cwd=ROOT,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 120
            while not client.processing(workers=[victim]).get(victim):
                assert run.poll() is None, 'the study ended before the worker could be killed'
                assert time.monotonic() < deadline, 'the victim never got work'
                time.sleep(0.01)
            in_flight = client.processing(workers=[victim])[victim]
            os.kill(cluster.processes['victim'].pid, signal.SIGKILL)
            assert run.poll() is None  # killed mid-study
            out, err = run.communicate(timeout=300)
        finally:
            if run.poll() is None:
                run.kill()
                run.communicate()
        assert run.returncode == 0, err + cluster._logs()
        assert in_flight, 'the victim held no simulation when it was killed'
        assert cluster.processes['victim'].wait(timeout=10) == -signal.SIGKILL
        deadline = time.monotonic() + 30
        while len(client.scheduler_info()['workers']) != 1:
            assert time.monotonic() < deadline
            time.sleep(0.1)
    finally:
        client.close()
    with open(tmp_path / 'serial' / 'runs.csv', encoding='utf-8') as f:
        assert {row['status'] for row in csv.DictReader(f)} == {'ok'}  # every run computed
    assert outputs(tmp_path / 'remote') == outputs(tmp_path / 'serial')


def _exit_worker(job):
    """Kill the worker process that runs this job (as a segfaulting simulation would)."""
    os._exit(1)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_job_that_kills_every_worker_it_runs_on_is_an_error_row():
    """The cluster gives up on such a job after a few workers; the others still finish."""
    from nnref.study.measures import failed_run
    from nnref.study.runner import DaskExecutor

    jobs = {'deadly': None, 'fine-1': 1, 'fine-2': 2}
    with DaskExecutor(workers=2) as executor:
        results = executor.map(_choose, jobs, on_error=lambda reason: (failed_run(reason), 0.0))
    row, _ = results['deadly']
    assert row['status'] == 'error' and row['error'].startswith('cluster: KilledWorker'), row
    assert results['fine-1'] == ('ok', 1) and results['fine-2'] == ('ok', 2)


def _choose(job):
    """Return ('ok', job), or kill the worker when job is None."""
    if job is None:
        _exit_worker(job)
    return 'ok', job
