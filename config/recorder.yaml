# MCAP recorder (docs/bags.md). Doubles are written with a decimal point: parameters are typed.
recorder:
  ros__parameters:
    # follow /clock; log time = the message's header stamp (sim time of its control step)
    use_sim_time: true
    # .mcap file to write; empty: nnref_<date>_<time>.mcap in the working directory
    output: ''
    # replace an existing file at output (otherwise the recorder refuses to start)
    overwrite: false
    # recorded topics: the interface without /clock (every message carries its sim time)
    topics:
      - /joint_states
      - /ft_sensor/wrench
      - /desired_trajectory
      - /controller/reference_trajectory
      - /controller/target_wrench
      - /controller/joint_command
      - /compensator/correction
      - /diagnostics
    # keep_last depth of each reliable subscription
    queue_depth: 1000
    # chunk compression: zstd, lz4 or none
    compression: 'zstd'
    # uncompressed bytes per chunk
    chunk_size: 262144
    # seconds (wall clock) between forced chunk writes: at most this much is lost on SIGKILL
    flush_period: 1.0
    # recorded topics that must each have a matched publisher before /joint_states is
    # subscribed: a lockstep plant, which counts its /joint_states subscribers, then starts only
    # once the recorder hears every node (scripts/cell.sh sets them); empty: all at once
    wait_for_publishers: []
