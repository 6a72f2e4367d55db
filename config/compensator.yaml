# Reference compensator: network, the controller's published gains, training.
# Generated from the configuration dataclasses (python -m nnref.nodes.graph.config_files config/).
# Doubles are written with a decimal point (100.0): ROS 2 parameters are typed.
compensator:
  ros__parameters:
    # learn, frozen (no learning) or off (raw trajectory passes)
    mode: 'learn'
    # the law that computes phi: repetitive, network, paper, pi, action, policy
    method: 'repetitive'
    repetitive:
      # tracker loop gain per step before the loop's latency is identified
      initial_kappa: 0.3
      # tracker leak per step
      tracker_leak: 0.01
      # normalized rates of the network map (y, x): the fraction of the needed correction learned per step at its input
      map_rates: [0.1, 0.1]
      # factor on the network x rate once the memories learn (two integrators of one residual add up)
      map_share: 0.2
      # initial W1 uniform in [-s, s] (random features; W2 starts at zero)
      feature_scale: 0.5
      # scale of the direction input tanh(yd_d / s) [m/s]
      direction_scale: 0.005
      # eps of the normalized update
      normalization: 0.001
      # fraction of the needed correction the memories learn per period (y, x)
      memory_rates: [0.5, 0.5]
      # half width of the memories' zero-phase kernel without latency [steps] (times 1 + L with L steps of latency)
      smoothing: 5
      # period of the task (0: measured from the raw reference) [s]
      task_period: 0.0
      # longest task period learned [s]
      max_period: 20.0
      # PRBS amplitudes of the latency identification (y [m], x [m/s])
      dither: [0.0003, 0.001]
      # steps after the impact before the dither starts
      identification_delay: 20
      # fewest and most steps of dither
      identification_steps: [200, 1000]
      # standard errors by which the latency must stand out to end the dither
      identification_margin: 3.0
      # free-space steps the x gain fit needs
      approach_steps: 10
      # range of the identified x gain G_xx
      gain_range: [0.3, 8.0]
      # B G_xx dt / m of the controller's own x loop above which its x command is rescaled from free space (2: unstable)
      rescue_limit: 1.2
      # ridge of the first-steps estimate of G_xx (towards 1) [m^2/s^4]
      rescue_ridge: 100.0
      # forgetting per step of the wall-slope fit
      slope_forgetting: 0.001
      # ridge of the wall-slope fit [m^2/s^2]
      slope_ridge: 0.05
    network:
      # hidden units (paper: 6)
      hidden: 6
      # eta per output [phi_p, phi_f] (eq. 25)
      learning_rates: [0.001, 0.0003]
      # alpha of eq. (25)
      momentum: 0.9
      # initial weights uniform in [-s, s]
      init_scale: 0.03
      # seed of the initial weights
      seed: 1
    scaling:
      # input scale of y_d [m]
      position: 0.1
      # input scale of yd_d [m/s]
      velocity: 0.2
      # input scale of ydd_d [m/s^2]
      acceleration: 0.5
      # input scale of F_d - F_e [N]
      force: 20.0
      # input scale of eps [m]
      error: 0.005
      # input scale of eps_dot [m/s]
      error_rate: 0.05
    learning:
      # tracker step per residual (y, x) [s^2]
      tracker_gains: [0.004, 0.003]
      # tracker leak per step
      tracker_leak: 0.01
      # normalized rates of the network outputs (y, x)
      map_rates: [0.1, 0.02]
      # normalized rate of the force-tracking output
      force_rate: 0.01
      # eps of the normalized update
      normalization: 0.001
      # initial W1 uniform in [-s, s] (W2 starts at zero)
      feature_scale: 0.5
      # scale of the direction input tanh(yd_d / s) [m/s]
      direction_scale: 0.005
      # learn phi_f in free space too (eq. 21)
      free_space_learning: false
    training:
      # v_f in contact of method 'paper': eq. (19) or eq. (22)
      contact_signal: 'force_error'
      # include finite-difference acceleration errors in v (method 'paper')
      acceleration_terms: true
    outer_loop:
      # PI gains (k_p, k_i [1/s]) on the y error
      y_gains: [16.0, 80.0]
      # PI gains (k_p [m/s/N], k_i [m/s^2/N]) on the force error in contact
      force_gains: [0.0, 0.2]
    policy:
      # policy file (nnref-policy-1 JSON) of method 'policy'
      path: ''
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
    # contact space when the measured F_x exceeds it [N]
    contact_threshold: 0.5
    # link lengths [m]
    link_lengths: [0.4, 0.4]
    # control period (sampling time) [s]
    period: 0.005
    envelope:
      # bounds of |phi_p| [m] and |phi_f| [m or m/s]
      max_correction: [0.1, 0.5]
      # largest change of phi_p, phi_f per control step
      max_rate: [0.025, 0.1]
      # health measure of the law (a network's weight norm) above which it has diverged
      max_health: 100.0
      # after divergence: relearn (pass through, then learn again from the initial weights), last_good weights (frozen) or pass_through
      fallback: 'relearn'
      # pass-through time before 'relearn' learns again [s]
      relearn_delay: 1.0
      # trips after which 'relearn' stays in pass-through
      max_relearns: 3
      # factor on the learning gains at every 'relearn'
      relearn_scale: 0.5
      # steps over which saturation is counted
      saturation_window: 100
      # the guard trips when the envelope clamped phi in more than this many of the last saturation_window steps
      saturation_limit: 20
    # lockstep: wait for every step; realtime: a wall-clock period
    timing: 'lockstep'
    weights:
      # warm start: JSON law state (a network: its weights) to load at start ("" = none)
      load_path: ''
      # JSON file to save the law state to at exit ("" = none)
      save_path: ''
    # wall time without /joint_states before 'inputs lost' is reported [s]
    sensor_timeout: 2.0
