# Sealed impedance controller: gains of eq. (10) (paper Sec. V-B) and its own nominal model.
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
controller:
  ros__parameters:
    # lockstep: wait for every step; realtime: 200 Hz wall clock
    timing: 'lockstep'
    # control period [s]
    period: 0.005
    model:
      rigid_body:
        # nominal model link lengths [m]
        link_lengths: [0.4, 0.4]
        # nominal model link masses [kg]
        link_masses: [5.0, 5.0]
        # nominal model mass distribution
        mass_model: 'rod'
        # nominal model gravity along -y [m/s^2]
        gravity: 0.0
      # nominal model D-hat, h-hat
      kind: 'rigid_body'
      # constant diagonal D-hat of kind 'diagonal' [kg m^2]
      inertia: [1.0, 0.3]
    gains:
      # M in y
      position_mass: 1.0
      # B in y (k_d)
      position_damping: 20.0
      # K in y (k_p)
      position_stiffness: 100.0
      # m in x
      force_mass: 1.0
      # b in x
      force_damping: 100.0
      # k in x, free space
      free_space_stiffness: 2500.0
    # contact when F_x exceeds it [N]
    contact_threshold: 0.5
    # per-joint torque saturation [N m]
    torque_limit: [200.0, 200.0]
    lockstep:
      # lockstep: wall time to wait for the reference of a step before holding the last valid one [s]
      reference_timeout: 0.2
