# Plant: the simulated two-link arm, its joint friction, the wall, the F/T sensor.
# Generated from the configuration dataclasses (python -m nnref.nodes.graph.config_files config/).
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
plant:
  ros__parameters:
    arm:
      # link lengths [m]
      link_lengths: [0.4, 0.4]
      # link masses [kg]
      link_masses: [5.0, 5.0]
      # mass distribution of the links
      mass_model: 'rod'
      # gravity along -y (0: horizontal plane) [m/s^2]
      gravity: 0.0
    friction:
      # viscous joint friction per joint [N m s/rad]
      viscous: [0.0, 0.0]
      # Coulomb joint friction per joint [N m]
      coulomb: [0.0, 0.0]
      # Coulomb smoothing velocity [rad/s]
      velocity_scale: 0.01
    wall:
      # wall surface x at y = 0 [m]
      position: 0.5
      # wall stiffness K_e [N/m]
      stiffness: 10000.0
      # wall surface shape
      profile: 'flat'
      # slope dx/dy of a 'sloped' wall
      slope: 0.0
      # amplitude of a 'sinusoidal' wall [m]
      amplitude: 0.0
      # wavelength of a 'sinusoidal' wall [m]
      wavelength: 0.2
    sensor:
      # F/T sensor noise standard deviation per axis [N]
      force_noise_std: 0.0
      # F/T sensor bias (x, y) [N]
      force_bias: [0.0, 0.0]
      # seed of the sensor noise
      seed: 0
    # control period (sampling time) [s]
    period: 0.005
    # RK4 sub-steps per control period
    substeps: 10
    # tool position at t = 0, at rest [m]
    initial_position: [0.48, 0.0]
    # sign of q2 of the initial configuration
    elbow: 1.0
    # lockstep: wait for every step; realtime: a wall-clock period
    timing: 'lockstep'
    # sim time to run, then stop; 0 = run until stopped [s]
    duration: 5.0
    lockstep:
      # waiting for a command before a step is published again (when every subscriber has it, or one joined since; real time: the handshake step 0) [s]
      resend_timeout: 5.0
      # the nodes whose /joint_states subscriptions must be matched before the first step (by node name)
      subscribers: []
      # steps the plant may run ahead of the recorder's /recorder/progress (0: do not wait for a recorder)
      recorder_lead: 0
    drive:
      # consecutive real-time cycles without a fresh command before the drive stops on its own (Franka: 20)
      missed_commands: 20
      # joint damping of the drive stop [N m s/rad]
      brake_damping: 20.0
      # largest braking torque per joint [N m]
      brake_torque: 50.0
      # joint speed below which the brakes engage [rad/s]
      standstill_speed: 0.01
    # wall time to wait once the subscribers are there, before the first step, so that every other endpoint is matched too [s]
    start_delay: 0.0
    # log the sim time reached every this many sim seconds; 0 = never [s]
    progress_period: 1.0
