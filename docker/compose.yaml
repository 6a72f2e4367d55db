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
    ROS_DOMAIN_ID: "42"
    FASTDDS_BUILTIN_TRANSPORTS: "UDPv4"
    ROS_AUTOMATIC_DISCOVERY_RANGE: "SUBNET"
  networks: [nnref]
  init: true

services:
  # The 'compensated' scenario as the graph spec gives it, recorded to bags/compose.mcap: in
  # lockstep the plant waits for the /joint_states subscriptions of the nodes
  # recorder, controller, compensator, trajectory; the recorder subscribes to it once it hears
  # every other publisher of the graph. Every node depends on the recorder: compose starts it
  # first and stops it last, after the nodes have handed their last messages over (each waits
  # for them to be acknowledged before it exits).
  recorder:
    <<: *nnref
    command: ["ros2", "run", "nnref", "recorder", "--ros-args", "--params-file",
              "config/recorder.yaml", "-p", "output:='bags/compose.mcap'", "-p", "overwrite:=true",
              "-p",
              "wait_for_topics:=['/ft_sensor/wrench','/desired_trajectory','/controller/reference_trajectory','/controller/target_wrench','/controller/joint_command','/compensator/correction']"]
    volumes:
      - ../bags:/nnref/bags
  controller:
    <<: *nnref
    depends_on: ["recorder"]
    command: ["ros2", "run", "nnref", "controller", "--ros-args", "--params-file",
              "config/controller.yaml", "--params-file", "config/scenarios/uncertain.yaml",
              "--params-file", "config/scenarios/compensated.yaml"]
  compensator:
    <<: *nnref
    depends_on: ["recorder"]
    command: ["ros2", "run", "nnref", "compensator", "--ros-args", "--params-file",
              "config/compensator.yaml", "--params-file", "config/scenarios/uncertain.yaml",
              "--params-file", "config/scenarios/compensated.yaml"]
  trajectory:
    <<: *nnref
    depends_on: ["recorder"]
    command: ["ros2", "run", "nnref", "trajectory", "--ros-args", "--params-file",
              "config/trajectory.yaml", "--params-file", "config/scenarios/uncertain.yaml",
              "--params-file", "config/scenarios/compensated.yaml"]
  plant:
    <<: *nnref
    depends_on: ["recorder"]
    command: ["ros2", "run", "nnref", "plant", "--ros-args", "--params-file", "config/plant.yaml",
              "--params-file", "config/scenarios/uncertain.yaml", "--params-file",
              "config/scenarios/compensated.yaml", "-p",
              "lockstep.subscribers:=['recorder','controller','compensator','trajectory']", "-p",
              "lockstep.recorder_lead:=50", "-p", "start_delay:=1.0"]

networks:
  nnref: {}
