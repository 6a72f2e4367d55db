# Plant: the simulated two-link arm, its joint friction, the wall and the F/T sensor.
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
plant:
  ros__parameters:
    # lockstep: wait for every step; realtime: 200 Hz wall clock
    timing: 'lockstep'
    # control period [s]
    period: 0.005
    arm:
      # true link lengths [m]
      link_lengths: [0.4, 0.4]
      # true link masses [kg]
      link_masses: [5.0, 5.0]
      # true mass distribution
      mass_model: 'rod'
      # true gravity along -y [m/s^2]
      gravity: 0.0
    # sim time to run, then stop [s]; 0 = run until stopped
    duration: 5.0
    # RK4 sub-steps per control period
    substeps: 10
    # tool position at t = 0 [m]
    initial_position: [0.48, 0.0]
    # sign of q2 in the initial configuration
    elbow: 1.0
    friction:
      # viscous joint friction [N m s/rad]
      viscous: [0.0, 0.0]
      # Coulomb joint friction [N m]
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
      # slope dx/dy of a sloped wall
      slope: 0.0
      # amplitude of a sinusoidal wall [m]
      amplitude: 0.0
      # wavelength of a sinusoidal wall [m]
      wavelength: 0.2
    sensor:
      # F/T sensor noise std [N]
      force_noise_std: 0.0
      # seed of the sensor noise
      seed: 0
    lockstep:
      # lockstep: wall time before a step is re-published when no command arrives (real time: the handshake step 0) [s]
      resend_timeout: 5.0
      # lockstep: matched /joint_states subscriptions to wait for before the first step
      wait_for_subscribers: 1
    # wall time to wait once the subscribers are there, before the first step [s]
    start_delay: 0.0
    # log the sim time reached every this many sim seconds; 0 = never
    progress_period: 1.0
