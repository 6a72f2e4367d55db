# Each node of the nnref graph as its own service, talking over DDS (Fast DDS, UDP) on the
# compose network. Run from the repository root:
#   docker compose -f docker/compose.yaml up --build
# Recordings land in ./bags on the host. Node parameters: see README '## Topic interface'.
x-nnref: &nnref
  image: nnref:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  environment:
    ROS_DOMAIN_ID: '42'
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
    # Containers do not share /dev/shm: keep Fast DDS on UDP so discovery and data both work.
    FASTDDS_BUILTIN_TRANSPORTS: UDPv4
  networks: [nnref]
  init: true

services:
  plant:
    <<: *nnref
    command: [ros2, run, nnref, plant]
  controller:
    <<: *nnref
    command: [ros2, run, nnref, controller]
    depends_on: [plant]
  trajectory:
    <<: *nnref
    command: [ros2, run, nnref, trajectory]
    depends_on: [plant]
  compensator:
    <<: *nnref
    command: [ros2, run, nnref, compensator]
    depends_on: [controller]
  recorder:
    <<: *nnref
    command: [ros2, run, nnref, recorder]
    volumes:
      - ../bags:/nnref/bags
    depends_on: [plant]

networks:
  nnref: {}
