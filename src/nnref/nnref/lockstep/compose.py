"""docker/compose.yaml, written from the graph spec: one service per node of the graph.

ROS-free. Each service runs what ``spec.graph('compensated', record='bags/compose.mcap',
overwrite=True, directory='config')`` gives its node, with the environment the two-host test
proves (``nnref.bench.hosts.ros_environment``); every node depends on the recorder (compose
starts it first and stops it last, after the nodes handed over their last messages).
tests/test_lint.py checks that the committed file is what this module writes; after a change of
the spec run ``python -m nnref.lockstep.spec compose > docker/compose.yaml``.
"""

import json

from nnref.bench.hosts import ros_environment
from nnref.lockstep.spec import graph
from nnref.lockstep.topics import RECORDER

SCENARIO = 'compensated'
BAG = 'bags/compose.mcap'
DOMAIN_ID = 42
WIDTH = 99
HEADER = """\
# Generated from the graph spec (nnref/lockstep/spec.py) by
#   python -m nnref.lockstep.spec compose > docker/compose.yaml
# (tests/test_lint.py checks it). Each node of the nnref graph as its own service, talking over
# DDS (Fast DDS, UDP) on the compose network. Run from the repository root:
#   docker compose -f docker/compose.yaml up --build
# Recordings land in ./bags on the host. Node parameters: see README '## Topic interface'.
# The plant stops after its 'duration' (5 s of sim time); Ctrl-C then stops the other services
# (SIGTERM: the recorder finalizes bags/compose.mcap).
#
# The environment is the one tests/reliability/test_two_hosts.py proves across two hosts
# (README: 'Running the compensator on another machine'): one domain, multicast discovery on the
# subnet, Fast DDS on UDPv4. To run the compensator on another machine, start only the
# `compensator` service there (same image, same environment, a network that carries multicast,
# e.g. `network_mode: host`), or replace the discovery by
# ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST plus ROS_STATIC_PEERS: <the other machine's address>.
# Containers do not share /dev/shm: Fast DDS stays on UDP (FASTDDS_BUILTIN_TRANSPORTS).
x-nnref: &nnref
  image: nnref:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
"""
SERVICES_NOTE = """\
  networks: [nnref]
  init: true

services:
  # The '{scenario}' scenario as the graph spec gives it, recorded to {bag}: in
  # lockstep the plant waits for the /joint_states subscriptions of the nodes
  # {subscribers}; the recorder subscribes to it once it hears
  # every other publisher of the graph. Every node depends on the recorder: compose starts it
  # first and stops it last, after the nodes have handed their last messages over (each waits
  # for them to be acknowledged before it exits).
"""
FOOTER = """
networks:
  nnref: {}
"""


def _flow(words, indent):
    """Return ``words`` as a YAML flow sequence of JSON strings, wrapped at ``WIDTH``."""
    lines, line = [], indent + 'command: ['
    for i, word in enumerate(words):
        item = json.dumps(word) + (', ' if i < len(words) - 1 else ']')
        if len(line) + len(item.rstrip()) > WIDTH:
            lines.append(line.rstrip())
            line = indent + ' ' * len('command: [')
        line += item
    return '\n'.join([*lines, line])


def services(scenario=SCENARIO, bag=BAG):
    """Return {service: (command, depends_on)} in start order (the recorder first)."""
    spec = graph(scenario, record=bag, overwrite=True, directory='config')
    return {run.name: (['ros2', 'run', 'nnref', run.name, *run.ros_args()],
                       [] if run.name == RECORDER else [RECORDER]) for run in spec.runs}


def compose_yaml():
    """Return the text of docker/compose.yaml."""
    environment = ros_environment(DOMAIN_ID, 'subnet')
    text = HEADER + ''.join(f'    {key}: {json.dumps(value)}\n'
                            for key, value in environment.items())
    plant = graph(SCENARIO, record=BAG, directory='config').run('plant')
    names = dict(plant.parameters)['lockstep.subscribers']
    text += SERVICES_NOTE.format(scenario=SCENARIO, bag=BAG, subscribers=', '.join(names))
    for name, (command, depends_on) in services().items():
        text += f'  {name}:\n    <<: *nnref\n'
        if depends_on:
            text += f'    depends_on: {json.dumps(depends_on)}\n'
        text += _flow(command, '    ') + '\n'
        if name == RECORDER:
            text += '    volumes:\n      - ../bags:/nnref/bags\n'
    return text + FOOTER
