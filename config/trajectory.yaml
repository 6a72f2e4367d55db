# Task: approach the wall, press with F_d, follow a sinusoid in y.
# Generated from the configuration dataclasses (python -m nnref.nodes.graph.config_files config/).
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
trajectory:
  ros__parameters:
    task:
      # tool position the task starts from [m]
      start: [0.48, 0.0]
      # X'_e: estimated wall position, placed inside the wall [m]
      environment_estimate: 0.505
      # approach time from start to the estimate [s]
      approach_duration: 0.25
      # amplitude of the y sinusoid [m]
      amplitude: 0.05
      # frequency of the y sinusoid [Hz]
      frequency: 0.5
      # F_d along x [N]
      desired_force: 20.0
      # shape of F_d(t)
      force_profile: 'constant'
      # change of F_d of the 'steps' and 'ramp' profiles [N]
      force_change: 10.0
      # when F_d first changes [s]
      force_change_time: 2.0
      # length of a step or of the ramp [s]
      force_change_duration: 1.0
    # lockstep: wait for every step; realtime: a wall-clock period
    timing: 'lockstep'
    # control period (sampling time) [s]
    period: 0.005
