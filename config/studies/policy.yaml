# The learned policy (scripts/train.sh: ARS on the uncertain cell, nnref/gym/ars.py) on the
# standard suite, beside no compensation, nnref's network and the PI outer loop. The conditions
# are those of config/studies/robustness.yaml (tests/gym/test_gym_comparison.py keeps them the
# same). Run from the repository root: scripts/study.sh config/studies/policy.yaml
# (scripts/train.sh runs it for a newly trained policy, --publish puts the table in README.md).
name: policy
description: >-
  The standard suite (config/studies/robustness.yaml) with a learned policy (method policy,
  config/policies/uncertain_ars.json) beside none, network and pi.
duration: 5.0
seeds: [1, 2, 3, 4, 5]
base: compensated

methods:
  none: {compensator.mode: 'off'}
  network: {}
  pi: {compensator.method: 'pi'}
  # The policy trained by scripts/train.sh, published with --publish.
  policy: {compensator.method: 'policy',
           compensator.policy.path: 'config/policies/uncertain_ars.json'}

conditions:
  - name: base
    description: the compensated preset itself
  - name: wall_stiffness
    sweep: {wall_stiffness: [1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 50000.0]}
  - name: desired_force
    sweep: {desired_force: [5.0, 10.0, 20.0, 35.0, 50.0]}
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
  - name: wall_slope
    sweep: {wall_slope: [-0.2, -0.1, 0.0, 0.1, 0.2]}
  - name: wall_offset
    description: the wall moved against where the task expects it (0.5 m)
    sweep: {wall_offset: [-0.01, -0.005, 0.0, 0.005, 0.01]}
  - name: noise
    sweep: {noise_std: [0.0, 0.25, 0.5, 1.0]}
  - name: y_frequency
    sweep: {y_frequency: [0.25, 0.5, 0.75, 1.0]}
  - name: latency
    sweep: {latency: [0, 1, 2]}
  - name: harsh
    description: the unknown_model preset (D-hat = 0.5 D, h-hat = 0, friction (5, 5) + (2, 2))
    base: unknown_model_compensated
    targets: {force_ratio: 0.1}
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
  - name: drift
    description: 180 s of the compensated preset (drift, bounded weights)
    duration: 180.0
  - name: drift_noise
    description: 180 s with sensor noise of 1 N
    duration: 180.0
    set: {noise_std: 1.0}
  - name: drift_harsh
    description: 180 s of the unknown_model preset
    duration: 180.0
    base: unknown_model_compensated
    targets: {force_ratio: 0.1}
