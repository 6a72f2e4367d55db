# Sealed impedance controller: eq. (10) gains, nominal model, safety limits.
# Generated from the configuration dataclasses (python -m nnref.nodes.graph.config_files config/).
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
controller:
  ros__parameters:
    gains:
      # M of eq. (10) in y
      position_mass: 1.0
      # B of eq. (10) in y (k_d)
      position_damping: 20.0
      # K of eq. (10) in y (k_p)
      position_stiffness: 100.0
      # m of eq. (10) in x
      force_mass: 1.0
      # b of eq. (10) in x
      force_damping: 100.0
      # k of eq. (10) in x, free space
      free_space_stiffness: 2500.0
    model:
      # nominal model family of D-hat, h-hat
      kind: 'rigid_body'
      rigid_body:
        # link lengths [m]
        link_lengths: [0.4, 0.4]
        # link masses [kg]
        link_masses: [5.0, 5.0]
        # mass distribution of the links
        mass_model: 'rod'
        # gravity along -y (0: horizontal plane) [m/s^2]
        gravity: 0.0
      # constant diagonal D-hat of kind 'diagonal' [kg m^2]
      inertia: [1.0, 0.3]
      # factor on D-hat (every kind)
      inertia_scale: 1.0
      # factor on h-hat of kind 'rigid_body' (0: h-hat = 0)
      bias_scale: 1.0
    # contact space when the measured F_x exceeds it [N]
    contact_threshold: 0.5
    # per-joint torque saturation [N m]
    torque_limit: [200.0, 200.0]
    safety:
      reference:
        # frame every reference must be given in
        frame_id: 'base_link'
        # consecutive steps without a valid reference before 'reference lost' latches
        max_missed_steps: 10
        # after 'reference lost': auto (follow fresh references again) or latch (hold until restart)
        recovery: 'auto'
        # consecutive fresh references that end 'reference lost' (recovery auto)
        recovery_steps: 1
        # largest reference position change per elapsed control step [m]
        max_step: 0.05
        # admissible annulus [r_min, r_max] around the base [m]
        workspace_radius: [0.05, 0.79]
        # admissible box [x_min, x_max, y_min, y_max] [m]
        workspace_box: [-0.8, 0.8, -0.8, 0.8]
        # largest reference speed [m/s]
        max_velocity: 5.0
        # largest reference acceleration [m/s^2]
        max_acceleration: 100.0
        # references stamped more steps ahead of the sensor data are rejected
        max_lead_steps: 20
        # references farther than this from the measured tool position are rejected [m]
        max_offset: 0.15
        # real time: consecutive cycles without a new reference that use the last valid one as published before it is held as a stationary point
        reuse_steps: 2
      stop:
        # protective stop when |F_e| exceeds it [N]
        force_limit: 100.0
        # protective stop when the tool speed exceeds it [m/s]
        speed_limit: 1.0
        # Cartesian hold stiffness after a protective stop [N/m]
        hold_stiffness: 1000.0
        # Cartesian hold damping after a protective stop [N s/m]
        hold_damping: 100.0
        # hold point set back against the force [m]
        retreat: 0.01
      # larger (or negative) target forces are rejected [N]
      max_desired_force: 80.0
    # lockstep: wait for every step; realtime: a wall-clock period
    timing: 'lockstep'
    # control period (sampling time) [s]
    period: 0.005
    lockstep:
      # waiting for the reference of a step before holding the last valid one (a stalled process or machine does not count; longer than a node stopped for 10 s, which a lockstep run rides out unchanged) [s]
      reference_timeout: 15.0
      # the wait per step while the previous step was held (short, so the run goes on; long enough for a restarted compensator to answer) [s]
      held_reference_timeout: 0.02
    # wall time without /joint_states before 'sensors lost' is reported [s]
    sensor_timeout: 2.0
