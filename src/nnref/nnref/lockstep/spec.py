"""The graph, specified once: which nodes run, with which files, remaps and start counts.

ROS-free. ``graph(scenario, ...)`` returns the node runs of a scenario in start order, each
with its ``--ros-args`` (parameter files, remaps, parameters). The in-process runner
(``in_process.run_graph``) hands those very arguments to rclpy; the scripts get them from the
command line of this module (``nnref_start_graph`` in scripts/lib/graph.sh). Everything else
is derived here from the scenario presets (``core.scenarios``) and the wiring
(``lockstep.topics.ENDPOINTS``):

- scenario -> files: ``config/<node>.yaml``, then the cell's overlay
  (``config/scenarios/<cell>.yaml``), then ``compensated.yaml`` for a compensated scenario;
- without a compensator the task's trajectory is remapped onto the controller's reference;
- the plant's ``lockstep.subscribers``: the nodes with a /joint_states subscription (nodes
  started elsewhere included), the recorder and any extra ones (a probe), by name; with a
  recorder in lockstep its ``lockstep.recorder_lead`` (``lockstep.plant.RecorderPace``);
- the recorder's ``wait_for_topics``: the recorded topics the graph publishes.

Command line (for scripts): ``python -m nnref.lockstep.spec scenarios
[--cells|--demo|--paper|--harsh]`` prints scenario names; ``... launch --scenario NAME [options]``
prints, per node to start, its name and its arguments, each ended by a NUL byte, a node
ended by an empty field; ``... steps --scenario NAME [the same options]`` prints the recorded
topics that have a message for every step (``Graph.step_topics``), one a line; ``...
priorities`` prints the real-time priorities (``NAME:PRIORITY`` per line); ``... compose``
prints docker/compose.yaml.
"""

import argparse
from dataclasses import dataclass
import importlib
import os
import sys

from nnref.core.scenarios import CELLS, SCENARIO_NAMES
from nnref.lockstep.plant import RECORDER_LEAD
from nnref.lockstep.topics import (
    CLOCK,
    COMPENSATOR,
    CONTROLLER,
    DEFAULT_RECORDED_TOPICS,
    DESIRED_TRAJECTORY,
    DIAGNOSTICS,
    ENDPOINTS,
    NODE_NAMES,
    PLANT,
    RECORDER,
    REFERENCE_TRAJECTORY,
    STEP_CLOCK,
    TIMING_PROBE,
    TRAJECTORY,
)

PRIORITIES = {PLANT: 80, CONTROLLER: 70, COMPENSATOR: 60, TRAJECTORY: 60}
"""SCHED_FIFO priorities of the real-time graph (``--fifo``): the plant (the robot) first, then
the sealed controller; the recorder stays on the default policy."""
COMPENSATED_FILE = 'compensated.yaml'
PAPER_SCENARIOS = ('nominal', 'uncertain', 'compensated')
"""The paper's three runs (Sec. V-B and V-C)."""
HARSH_SCENARIOS = ('unknown_model', 'unknown_model_compensated')
"""The paper's model 'assumed to be unknown' (Sec. V-A), without and with the compensator."""
DEMO_SCENARIOS = PAPER_SCENARIOS + HARSH_SCENARIOS
"""What scripts/demo.sh runs by default: the paper's three runs, then the harsh pair."""
CELL_NAMES = tuple(name for name in SCENARIO_NAMES if name not in CELLS)
"""The scenarios without a compensator: the robot cells (scripts/cell.sh)."""
REMAPS_WITHOUT_COMPENSATOR = {TRAJECTORY: ((DESIRED_TRAJECTORY, REFERENCE_TRAJECTORY),)}
"""Without a compensator the task's trajectory is the controller's reference."""
PROCESS_START_DELAY = 1.0
"""s the plant of separate processes waits, once its subscribers are there, for the rest."""


class SpecError(ValueError):
    """A graph that cannot be specified (unknown scenario or node); the message is one line."""


def node_module(name):
    """Return the module of node ``name``: ``nnref.nodes.<name>_node`` (its ``main``)."""
    return f'nnref.nodes.{name}_node'


def node_class(name):
    """Return the node class of node ``name``, ``<Name>Node`` (imports it: needs rclpy)."""
    return getattr(importlib.import_module(node_module(name)), f'{name.capitalize()}Node')


def config_dir():
    """Return the directory of the package's parameter files (installed share, else source)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        share = os.path.join(get_package_share_directory('nnref'), 'config')
        if os.path.isdir(share):
            return share
    except (ImportError, LookupError, OSError, ValueError):
        pass
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.normpath(os.path.join(here, '..', '..', '..', '..', 'config'))


def check_scenario(name):
    """Return ``name`` if it is a scenario preset; raise SpecError naming the choices."""
    if name not in SCENARIO_NAMES:
        raise SpecError(f"unknown scenario '{name}'; choose one of {', '.join(SCENARIO_NAMES)}")
    return name


def scenario_files(scenario):
    """Return the overlay file names of ``scenario`` (in config/scenarios/), in load order."""
    check_scenario(scenario)
    if scenario in CELLS:
        return (f'{CELLS[scenario]}.yaml', COMPENSATED_FILE)
    return (f'{scenario}.yaml',)


def node_param_files(node, scenario, directory=None):
    """Return the parameter files of ``node`` in ``scenario``: its own, then the overlays."""
    d = directory or config_dir()
    overlays = scenario_files(scenario)
    if node == RECORDER:
        overlays = ()
    return (os.path.join(d, f'{node}.yaml'),
            *(os.path.join(d, 'scenarios', f) for f in overlays))


def ros_value(value):
    """Return ``value`` as the text of a ``-p name:=value`` argument (YAML)."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (tuple, list)):
        return '[' + ','.join(ros_value(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"  # a YAML string, whatever it looks like
    return repr(value)


@dataclass(frozen=True)
class NodeRun:
    """One node of a graph: its name (= executable) and its ROS arguments.

    files: parameter files in load order; remaps: (from, to) topic pairs; parameters:
    (name, value) pairs given after the files (they win over them).
    """

    name: str
    files: tuple
    remaps: tuple = ()
    parameters: tuple = ()

    def ros_args(self):
        """Return the arguments after the executable: ``--ros-args --params-file ...``."""
        args = ['--ros-args']
        for path in self.files:
            args += ['--params-file', path]
        for source, target in self.remaps:
            args += ['-r', f'{source}:={target}']
        for name, value in self.parameters:
            args += ['-p', f'{name}:={ros_value(value)}']
        return args


@dataclass(frozen=True)
class Graph:
    """The nodes of one run, in start order; ``compensator``: the graph has one.

    step_topics: the recorded topics with a message for every step 0 .. N-1 of a complete
    bag (the scripts' completeness check): in lockstep every step topic of the nodes this run
    starts (one started elsewhere, a compensator on another machine, may be killed and
    restarted, its steps held by the controller), in real time the plant's (the other nodes
    answer the latest data, not every step).
    """

    scenario: str
    compensator: bool
    runs: tuple
    step_topics: tuple = ()

    def run(self, name):
        """Return the NodeRun of node ``name``."""
        for run in self.runs:
            if run.name == name:
                return run
        raise SpecError(f'node {name} is not started in this graph')


def graph(scenario, *, timing='lockstep', compensator=None, start=None, elsewhere=(),
          record=None, overwrite=False, extra_subscribers=(), processes=True, files=None,
          directory=None):
    """Return the Graph of ``scenario``.

    compensator: None = when the scenario has one; True/False forces it (a cell with a
    compensator in front, started elsewhere). start: the nodes to start (default: all of the
    graph but ``elsewhere``); the others are started elsewhere, and waited for as subscribers.
    record: bag path: a recorder is started too (overwrite: replace an existing bag).
    extra_subscribers: the names of more /joint_states subscribers to wait for (a probe).
    processes: the nodes run as separate processes (the plant then also waits
    ``PROCESS_START_DELAY``). files: parameter files for every node instead of its own and
    the scenario's. directory: where the parameter files are (default: ``config_dir()``).
    """
    check_scenario(scenario)
    with_compensator = scenario in CELLS if compensator is None else bool(compensator)
    members = [name for name in ENDPOINTS if with_compensator or name != COMPENSATOR]
    started = [n for n in members if n not in elsewhere] if start is None else list(start)
    unknown = [name for name in [*started, *elsewhere] if name not in members]
    if unknown:
        raise SpecError(f"node {', '.join(unknown)} is not in the graph of '{scenario}' "
                        f"({', '.join(members)})")
    remaps = {} if with_compensator else REMAPS_WITHOUT_COMPENSATOR
    subscribers = [name for name in NODE_NAMES
                   if name in members and STEP_CLOCK in ENDPOINTS[name].subscribes]
    published = [_remapped(topic, remaps.get(name, ()))
                 for name in members for topic in ENDPOINTS[name].publishes]
    runs = {}
    recorded = [t for t in DEFAULT_RECORDED_TOPICS
                if t in published and t not in (CLOCK, DIAGNOSTICS)]
    own = {_remapped(topic, remaps.get(name, ())) for name in started
           for topic in ENDPOINTS[name].publishes
           if timing == 'lockstep' or name == PLANT}
    stepped = [t for t in recorded if t in own]
    if record:
        waits = [t for t in recorded if t != STEP_CLOCK]
        runs[RECORDER] = NodeRun(RECORDER, _files(RECORDER, scenario, files, directory),
                                 parameters=(('output', record), ('overwrite', overwrite),
                                             ('wait_for_topics', waits)))
        subscribers.insert(0, RECORDER)
    for name in started:
        parameters = [] if timing == 'lockstep' else [('timing', timing)]  # the files: lockstep
        if name == PLANT:
            parameters.append(('lockstep.subscribers', [*subscribers, *extra_subscribers]))
            if record and timing == 'lockstep':
                parameters.append(('lockstep.recorder_lead', RECORDER_LEAD))
            if processes:
                parameters.append(('start_delay', PROCESS_START_DELAY))
        runs[name] = NodeRun(name, _files(name, scenario, files, directory),
                             remaps=remaps.get(name, ()), parameters=tuple(parameters))
    return Graph(scenario, with_compensator,
                 tuple(runs[name] for name in NODE_NAMES if name in runs),
                 tuple(stepped) if record else ())


def _remapped(topic, remaps):
    return dict(remaps).get(topic, topic)


def _files(name, scenario, files, directory):
    if files is not None and name != RECORDER:
        return tuple(files)
    return node_param_files(name, scenario, directory)


def main(argv=None):
    """Command line (see the module docstring); exit 2 with one line on a bad argument."""
    parser = argparse.ArgumentParser(prog='python -m nnref.lockstep.spec')
    sub = parser.add_subparsers(dest='command', required=True)
    names = sub.add_parser('scenarios', help='print the scenario names, one per line')
    names.add_argument('--cells', action='store_true', help='only those without compensator')
    names.add_argument('--demo', action='store_true', help="only the demo's scenarios")
    names.add_argument('--paper', action='store_true', help="only the paper's three runs")
    names.add_argument('--harsh', action='store_true', help='only the harsh pair')
    sub.add_parser('priorities', help='print the real-time priorities, NAME:PRIORITY per line')
    sub.add_parser('compose', help='print docker/compose.yaml')
    for command, text in (('launch', 'print the nodes to start and their arguments'),
                          ('steps', 'print the recorded topics with a message every step')):
        launch = sub.add_parser(command, help=text)
        launch.add_argument('--scenario', required=True)
        launch.add_argument('--timing', default='lockstep', choices=('lockstep', 'realtime'))
        launch.add_argument('--compensator', default='auto', choices=('auto', 'yes', 'no'))
        launch.add_argument('--start', help='comma-separated nodes to start (default: all)')
        launch.add_argument('--elsewhere', default='',
                            help='comma-separated nodes of the graph started elsewhere')
        launch.add_argument('--record', help='bag to record (starts a recorder)')
        launch.add_argument('--overwrite', action='store_true', help='replace an existing bag')
        launch.add_argument('--probe', action='store_true', help=f'the timing probe '
                            f'({TIMING_PROBE}) subscribes to /joint_states too')
        launch.add_argument('--config', help='directory of the parameter files')
    ns = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if ns.command == 'scenarios':
        chosen = (CELL_NAMES if ns.cells else DEMO_SCENARIOS if ns.demo else
                  PAPER_SCENARIOS if ns.paper else HARSH_SCENARIOS if ns.harsh else
                  SCENARIO_NAMES)
        print('\n'.join(chosen))
        return 0
    if ns.command == 'priorities':
        print('\n'.join(f'{name}:{priority}' for name, priority in PRIORITIES.items()))
        return 0
    if ns.command == 'compose':
        from nnref.lockstep.compose import compose_yaml
        sys.stdout.write(compose_yaml())
        return 0
    try:
        spec = graph(ns.scenario, timing=ns.timing,
                     compensator={'auto': None, 'yes': True, 'no': False}[ns.compensator],
                     start=ns.start.split(',') if ns.start else None,
                     elsewhere=tuple(filter(None, ns.elsewhere.split(','))), record=ns.record,
                     overwrite=ns.overwrite, extra_subscribers=(TIMING_PROBE,) if ns.probe else (),
                     directory=ns.config and os.path.abspath(ns.config))
    except SpecError as exc:
        print(f'{parser.prog}: error: {exc}', file=sys.stderr)
        return 2
    out = sys.stdout
    if ns.command == 'steps':
        out.write(''.join(f'{topic}\n' for topic in spec.step_topics))
        return 0
    for run in spec.runs:
        out.write(''.join(f'{word}\0' for word in (run.name, *run.ros_args(), '')))
    return 0


if __name__ == '__main__':
    sys.exit(main())
