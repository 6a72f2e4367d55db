"""Running the launch-free scripts from tests: a cell with a compensator in front of it."""

import os
import pathlib
import signal
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[1]


def start(args, env=None):
    """Start ``bash ARGS...`` in its own session (output merged, text)."""
    return subprocess.Popen(['bash', *args], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ if env is None else env),
                            start_new_session=True)


def cell_with_compensator(cell_args, compensator_args, env=None, timeout=150):
    """Run scripts/cell.sh with scripts/compensator.sh in front; return both outputs.

    The cell runs to its end (it must exit 0), then the compensator is stopped with SIGINT (it
    must exit 0 too); whatever is left is killed.
    """
    cell = start([str(ROOT / 'scripts' / 'cell.sh'), *cell_args], env)
    comp = start([str(ROOT / 'scripts' / 'compensator.sh'), *compensator_args], env)
    try:
        cell_out, _ = cell.communicate(timeout=timeout)
        assert cell.returncode == 0, cell_out
        comp.send_signal(signal.SIGINT)
        comp_out, _ = comp.communicate(timeout=30)
        assert comp.returncode == 0, comp_out
    finally:
        for p in (cell, comp):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
    return cell_out, comp_out
