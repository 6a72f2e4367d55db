# Task: approach the wall, press with F_d, follow a sinusoid in y.
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
trajectory:
  ros__parameters:
    # lockstep: wait for every step; realtime: 200 Hz wall clock
    timing: 'lockstep'
    # control period [s]
    period: 0.005
    task:
      # tool position the task starts from [m]
      start: [0.48, 0.0]
      # X'_e: estimated wall position, placed inside the wall [m]
      environment_estimate: 0.505
      # approach time [s]
      approach_duration: 0.25
      # y sinusoid amplitude [m]
      amplitude: 0.05
      # y sinusoid period [s]
      period: 2.0
      # F_d along x [N]
      desired_force: 20.0
