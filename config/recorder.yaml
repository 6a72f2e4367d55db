# MCAP recorder (docs/bags.md): the topics, the file and how it is written.
# Generated from the configuration dataclasses (python -m nnref.nodes.graph.config_files config/).
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
recorder:
  ros__parameters:
    # path of the .mcap file to write; empty: nnref_<date>_<time>.mcap in the working directory
    output: ''
    # replace an existing file at output (otherwise refuse to start)
    overwrite: false
    # topics to record; interface topics have known types, others are subscribed once a publisher shows their type
    topics:
      - '/joint_states'
      - '/ft_sensor/wrench'
      - '/desired_trajectory'
      - '/controller/reference_trajectory'
      - '/controller/target_wrench'
      - '/controller/joint_command'
      - '/compensator/correction'
      - '/diagnostics'
    # keep_last depth of each reliable subscription
    queue_depth: 1000
    # chunk compression
    compression: 'zstd'
    # uncompressed bytes per chunk [B]
    chunk_size: 262144
    # wall time between forced chunk writes: at most this much is lost on SIGKILL [s]
    flush_period: 1.0
    # subscribe to /joint_states only once each of these recorded topics has a matched publisher
    wait_for_topics: []
    # log time = the message's leading stamp (the sim time of its step); false: the reception time (wall clock)
    stamp_log_time: true
