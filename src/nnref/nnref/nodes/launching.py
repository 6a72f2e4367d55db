"""The Jazzy main() of every node: init, spin, clean shutdown, one-line errors."""

import argparse
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.utilities import remove_ros_args

from nnref.nodes.parameters import ConfigurationError


def parse_cli(args, description):
    """Handle the non-ROS command line (``--help``); return the arguments for rclpy."""
    argv = sys.argv if args is None else args
    parser = argparse.ArgumentParser(
        prog=f'ros2 run nnref {argv[0].rsplit("/", 1)[-1]}' if argv else None,
        description=description,
        epilog='Parameters: --ros-args --params-file FILE.yaml -p NAME:=VALUE')
    parser.parse_args(remove_ros_args(args=argv)[1:])
    return argv


def run_node(node_class, args=None, description='', until_done=False):
    """Create ``node_class()`` and spin it until shutdown (or its ``done`` future).

    A ConfigurationError at start-up prints one line and exits with status 2.
    """
    argv = parse_cli(args, description)
    rclpy.init(args=argv)
    node = None
    status = 0
    try:
        node = node_class()
        executor = EventsExecutor()
        executor.add_node(node)
        # EventsExecutor.spin() and spin_until_future_complete() do not return when SIGINT or
        # SIGTERM shuts the context down (rclpy Jazzy); a bounded spin_once loop does.
        context = node.context
        while context.ok() and not (until_done and node.done.done()):
            executor.spin_once(timeout_sec=0.1)
    except ConfigurationError as exc:
        print(f'{node_class.__name__}: {exc}', file=sys.stderr)
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return status
