"""Start nnref nodes as separate `ros2 run` processes and watch their logs (test helper)."""

import contextlib
import os
import signal as signals
import subprocess
import time

from nnref.lockstep.spec import graph

CONFIG = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', 'config'))


def recorder_args(output, *extra, scenario='compensated'):
    """Return the `ros2 run nnref recorder` command line of ``scenario``'s graph, + ``extra``."""
    run = graph(scenario, record=str(output), start=(), directory=CONFIG).run('recorder')
    return ['ros2', 'run', 'nnref', 'recorder', *run.ros_args(), *extra]


def node_args(name, scenario, *extra, recorded=False, subscribers=()):
    """Return the `ros2 run nnref <name>` command line of the scripts' graph, then ``extra``.

    Without a compensator the trajectory is remapped; the plant waits for the /joint_states
    subscriptions of the graph's nodes, of a recorder when ``recorded`` and of the nodes
    named in ``subscribers`` (a test's own node).
    """
    run = graph(scenario, start=[name], record='bag' if recorded else None,
                extra_subscribers=subscribers, directory=CONFIG).run(name)
    return ['ros2', 'run', 'nnref', name, *run.ros_args(), *extra]


@contextlib.contextmanager
def own_context(domain_id):
    """Yield (context, executor): an rclpy context of the test's own on ``domain_id``.

    The EventsExecutor is shut down and the context with it afterwards; the test destroys its
    nodes before that.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = EventsExecutor(context=context)
    try:
        yield context, executor
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


class Processes:
    """Processes in their own process groups, logs in files, all killed by ``close()``."""

    _domains = 0

    def __init__(self, directory):
        """Write logs into ``directory``; use a ROS domain of its own (no stale participants).

        A SIGKILLed node stays in the DDS graph until its lease expires; a fresh domain per
        test keeps those ghosts from counting as subscribers in the next test.
        """
        Processes._domains += 1
        self.domain_id = 150 + (os.getpid() + Processes._domains) % 80
        self.directory = directory
        self.procs = {}
        self._n = 0

    def start(self, key, args, env=None):
        """Start ``args`` as ``key`` (stdin closed, stdout+stderr to a log file).

        env: the environment (default os.environ); the ROS domain is always this object's.
        """
        self._n += 1
        log = os.path.join(self.directory, f'{self._n:02d}_{key}.log')
        with open(log, 'w') as out:
            proc = subprocess.Popen(args, env=dict(os.environ if env is None else env,
                                                   PYTHONUNBUFFERED='1',
                                                   ROS_DOMAIN_ID=str(self.domain_id)),
                                    stdin=subprocess.DEVNULL, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        proc.log = log
        self.procs[key] = proc
        return proc

    def log(self, key):
        """Return the log text of process ``key`` so far."""
        with open(self.procs[key].log) as f:
            return f.read()

    def wait_for(self, key, text, timeout, also_alive=()):
        """Wait until ``text`` appears in the log of ``key``; fail after ``timeout`` s."""
        return self.wait_for_file(self.procs[key].log, text, timeout, also_alive)

    def wait_for_file(self, path, text, timeout, also_alive=()):
        """Wait until ``text`` appears in the file ``path`` (a node's log, say).

        Fails after ``timeout`` s, or when a process of ``also_alive`` exits first.
        """
        deadline = time.monotonic() + timeout

        def read():
            try:
                with open(path) as f:
                    return f.read()
            except FileNotFoundError:
                return ''
        while text not in read():
            for other in also_alive:
                if self.procs[other].poll() is not None:
                    raise AssertionError(f'{other} died: {self.log(other)[-2000:]}')
            if time.monotonic() > deadline:
                raise AssertionError(f'{path}: no {text!r} within {timeout} s:\n'
                                     f'{read()[-3000:]}')
            time.sleep(0.02)
        return time.monotonic()

    def signal(self, key, signum):
        """Send ``signum`` to the process group of ``key`` (like Ctrl-C in its terminal)."""
        proc = self.procs[key]
        if proc.poll() is None:
            os.killpg(proc.pid, signum)

    def fifo(self, key, priority):
        """Move every thread of process ``key`` to SCHED_FIFO at ``priority``; False if refused."""
        done = subprocess.run(['chrt', '-a', '-f', '-p', str(priority),
                               str(self.procs[key].pid)], capture_output=True)
        return done.returncode == 0

    def wait(self, key, timeout):
        """Wait for ``key`` to exit; return its status (fail on timeout)."""
        try:
            return self.procs[key].wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f'{key} did not exit within {timeout} s:\n'
                                 f'{self.log(key)[-2000:]}') from None

    def stop(self, key, signum=signals.SIGINT, timeout=15.0):
        """Signal ``key`` and return its exit status."""
        self.signal(key, signum)
        return self.wait(key, timeout)

    def __enter__(self):
        """Use as a context manager: ``close()`` on exit."""
        return self

    def __exit__(self, *exc_info):
        """Kill what is still running."""
        self.close()

    def close(self):
        """Kill every process group that is still running."""
        for proc in self.procs.values():
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signals.SIGKILL)
                except ProcessLookupError:
                    pass
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    pass
