# The standard suite of nnref (issues 12 and 21): where does the compensator work, where does it
# break, and is it better than the strongest classical rivals? Run:
#   scripts/study.sh config/studies/robustness.yaml        (format: nnref/study/spec.py)
#
# Every condition starts from the 'compensated' preset (the paper's uncertain cell: diagonal
# model guess, joint friction (4, 2) + (2, 1)) unless it says otherwise, and varies it one
# factor at a time (sweep), in full products, in chosen hard combinations or in seeded random
# samples. Every point runs with seeds 1-5 (network weights, dither and sensor noise) for every
# method, plus its two reference runs (uncompensated; nominal: exact model, no friction),
# against which the verdicts of nnref/study/verdict.py are judged. A point where even the
# nominal controller stops, never touches the wall or loses contact is beyond the sealed
# controller: counted apart, not as a fail.
name: robustness
description: >-
  The standard suite: wall stiffness, slope and offset, desired force level and profile
  (steps, ramps), controller model family and scale, friction, payload, tilt, sensor noise, y
  frequency, amplitude and centre, approach speed, latency 0-3, the harsh preset alone and
  crossed, hard combinations and random samples (5 s runs), and 60 s convergence runs; seeds
  1-5; the default law against nnref's network law, two PI outer loops and the paper's law.
duration: 5.0
seeds: [1, 2, 3, 4, 5]
base: compensated

methods:
  # Pass-through: the compensator in front of the controller, learning and correction off.
  none: {compensator.mode: 'off'}
  # nnref's default law (method 'repetitive'), as configured.
  repetitive: {}
  # nnref's earlier default: the residual-trained network with trackers (issue 13).
  network: {compensator.method: network}
  # A classical PI outer loop through the same reference-only interface, tuned for y.
  pi: {compensator.method: pi}
  # The same PI tuned for force (issue 21): phi_f = (2 e_F + 100 int e_F) / B in contact.
  pi_force: {compensator.method: pi, compensator.outer_loop.force_gains: [0.02, 1.0]}
  # The paper as printed.
  paper: {compensator.method: paper}

conditions:
  - name: base
    description: the compensated preset itself
  - name: wall_stiffness
    sweep: {wall_stiffness: [1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 50000.0]}
  - name: wall_slope
    sweep: {wall_slope: [-0.2, -0.1, 0.0, 0.1, 0.2]}
  - name: wall_offset
    description: the wall moved against where the task expects it (0.5 m)
    sweep: {wall_offset: [-0.01, -0.005, 0.0, 0.005, 0.01]}
  - name: desired_force
    sweep: {desired_force: [5.0, 10.0, 20.0, 35.0, 50.0]}
  - name: force_profile
    description: >-
      F_d steps every second or a 1 s ramp from 2 s on, by -10 or +10 N; judged from 0.5 s
      after each change on
    product:
      force_profile: [steps, ramp]
      force_change: [-10.0, 10.0]
  - name: model_family
    description: D-hat scaled from 0.5 to 1.5 in every model family (h-hat of rigid_body exact)
    product:
      model_kind: [rigid_body, diagonal, identity]
      model_inertia_scale: [0.5, 0.75, 1.0, 1.25, 1.5]
  - name: model_bias
    description: h-hat scaled in the rigid-body family (D-hat exact)
    set: {model_kind: rigid_body}
    sweep: {model_bias_scale: [0.0, 0.5, 1.0, 1.5]}
  - name: friction
    description: joint friction from none to viscous (5, 5) + Coulomb (2, 2)
    product:
      viscous_friction: [0.0, 2.5, 5.0]
      coulomb_friction: [0.0, 1.0, 2.0]
  - name: payload
    description: a payload on link 2 the controller's model does not know [kg]
    sweep: {payload: [1.0, 2.0, 5.0]}
  - name: tilt
    description: the arm's plane tilted about x (unmodelled gravity 9.81 sin(tilt) along -y) [deg]
    sweep: {tilt: [5.0, 10.0, 20.0, 30.0, 45.0]}
  - name: noise
    sweep: {noise_std: [0.0, 0.25, 0.5, 1.0]}
  - name: y_frequency
    sweep: {y_frequency: [0.25, 0.5, 0.75, 1.0]}
  - name: y_amplitude
    sweep: {y_amplitude: [0.01, 0.02, 0.05, 0.1]}
  - name: y_centre
    description: the task (and the start) moved along the wall [m]
    sweep: {y_centre: [-0.2, -0.1, 0.1, 0.2]}
  - name: approach_speed
    description: peak speed of the approach in x [m/s] (0.1 in the presets)
    sweep: {approach_speed: [0.02, 0.05, 0.2, 0.3]}
  - name: latency
    sweep: {latency: [0, 1, 2, 3]}
  - name: harsh
    description: the unknown_model preset (D-hat = 0.5 D, h-hat = 0, friction (5, 5) + (2, 2))
    base: unknown_model_compensated
    targets: {force_ratio: 0.1}
  - name: harsh_crossed
    description: the unknown_model preset crossed with stiffness, latency, noise and F_d profiles
    base: unknown_model_compensated
    sweep:
      wall_stiffness: [2000.0, 50000.0]
      latency: [1, 2]
      noise_std: [0.5, 1.0]
      force_profile: [steps, ramp]
  - name: hard
    description: combinations of several hard factors
    points:
      - {wall_stiffness: 1000.0, desired_force: 50.0, latency: 2}
      - {wall_stiffness: 50000.0, noise_std: 1.0, latency: 2}
      - {model_kind: identity, model_inertia_scale: 0.5, viscous_friction: 5.0,
         coulomb_friction: 2.0, y_frequency: 1.0}
      - {wall_slope: 0.2, wall_offset: 0.01, noise_std: 1.0}
      - {desired_force: 5.0, wall_offset: -0.01, wall_slope: -0.2, y_frequency: 1.0}
      - {model_kind: rigid_body, model_inertia_scale: 0.5, model_bias_scale: 0.0,
         viscous_friction: 5.0, coulomb_friction: 2.0, wall_stiffness: 50000.0, latency: 2}
  - name: random
    description: seeded random samples over every factor's range
    sample:
      n: 30
      seed: 12
      factors:
        wall_stiffness: {log_uniform: [1000.0, 50000.0]}
        desired_force: {uniform: [5.0, 50.0]}
        model_kind: {choice: [rigid_body, diagonal, identity]}
        model_inertia_scale: {uniform: [0.5, 1.5]}
        viscous_friction: {uniform: [0.0, 5.0]}
        coulomb_friction: {uniform: [0.0, 2.0]}
        wall_slope: {uniform: [-0.2, 0.2]}
        wall_offset: {uniform: [-0.01, 0.01]}
        noise_std: {uniform: [0.0, 1.0]}
        y_frequency: {uniform: [0.25, 1.0]}
        latency: {integers: [0, 2]}
  - name: convergence
    description: 60 s of the compensated preset, judged per 10 s window (convergence)
    duration: 60.0
  - name: convergence_harsh
    description: 60 s of the unknown_model preset, judged per 10 s window
    duration: 60.0
    base: unknown_model_compensated
    targets: {force_ratio: 0.1}
  - name: convergence_noise
    description: 60 s with sensor noise of 1 N, judged per 10 s window
    duration: 60.0
    set: {noise_std: 1.0}
