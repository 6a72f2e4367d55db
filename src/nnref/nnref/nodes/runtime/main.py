"""Every node's Jazzy main(), the recorder's too: init, spin, clean exit, one-line errors."""

import argparse
import contextlib
import faulthandler
import gc
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from nnref.nodes.runtime.param_files import check_params_files, declared_names
from nnref.nodes.runtime.parameters import ConfigurationError


class _OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block): 'prog: error: ...'."""

    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message} (see --help)\n')


def ros_error_line(exc):
    """Return the first, user-facing part of an rcl error (without the C source locations)."""
    text = str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__
    return text.split(', at /')[0]


def parse_cli(args, description, node_class=None):
    """Handle the non-ROS command line (``--help``); return the arguments for rclpy.

    Bad ROS arguments (a missing or malformed --params-file, a bad -p) exit with one line and
    status 2. With ``node_class``, its parameter files are checked first
    (``param_files.check_params_files``: rcl parses them with the arguments, and takes
    minutes over a file of many unknown keys): ``<node>: error: ...``, status 2.
    """
    argv = sys.argv if args is None else args
    if node_class is not None:
        try:
            check_params_files(argv, node_class.NAME, declared_names(node_class))
        except ConfigurationError as exc:
            print(f'{node_class.NAME}: error: {exc}', file=sys.stderr)
            raise SystemExit(2) from None
    parser = _OneLineParser(
        prog=f'ros2 run nnref {argv[0].rsplit("/", 1)[-1]}' if argv else None,
        description=description,
        epilog='Parameters: --ros-args --params-file FILE.yaml -p NAME:=VALUE')
    try:
        rest = remove_ros_args(args=argv)[1:]
    except _rclpy.RCLError as exc:
        parser.exit(2, f'{parser.prog}: error: {ros_error_line(exc)}\n')
    parser.parse_args(rest)
    return argv


@contextlib.contextmanager
def frozen_heap():
    """Run the body with everything allocated so far frozen out of garbage collection.

    What exists when a graph starts (modules, message classes, the nodes) lives until it
    stops: a full collection while running then scans only new objects (measured: 10-30 ms
    gen-2 pauses per node otherwise, each one a missed 5 ms real-time cycle). Unfrozen after.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def run_node(node_class, args=None, description='', until_done=False):
    """Create ``node_class()`` and spin it until SIGINT/SIGTERM (or its ``done`` future).

    A ConfigurationError at start-up (a bad parameter, an output that exists, ...) prints one
    line, ``<node>: error: ...``, and exits with status 2; the parameter files are checked
    before rcl reads them (``param_files``: duplicate and unknown keys, size). SIGINT and
    SIGTERM only set a flag that the spin loop checks every 0.1 s at most; the context is shut
    down after the loop. rclpy's own handlers would shut it down from another thread while
    EventsExecutor may be converting a message for a callback, which fails now and then
    ('Unable to convert call argument', seen in a fresh-clone run).
    """
    argv = parse_cli(args, description, node_class)
    # `kill -USR1 <pid>` prints every thread's Python stack to stderr (the scripts do this
    # before they SIGKILL a node that did not stop).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = []

    def request_stop(signum, frame):
        stop.append(signum)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request_stop)
    node = None
    status = 0
    try:
        node = node_class()
        executor = EventsExecutor()
        executor.add_node(node)
        # A bounded spin_once loop (EventsExecutor.spin() does not return on a shutdown in
        # rclpy Jazzy), which also sees the stop flag.
        context = node.context
        with frozen_heap():
            while context.ok() and not stop and not (until_done and node.done.done()):
                executor.spin_once(timeout_sec=0.1)
    except ConfigurationError as exc:
        print(f'{node_class.NAME}: error: {exc}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.hand_over()  # what it published reaches a lagging recorder before it exits
            node.shutdown()
            status = status or node.exit_status  # e.g. the compensator could not save
            node.destroy_node()
        rclpy.try_shutdown()
    return status
