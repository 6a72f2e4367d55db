# Scenario 'unknown_model': the paper's "robot dynamics model assumed to be unknown" (Sec. V-A)
# taken literally. The controller's model is half the true inertia, D-hat = 0.5 D(q), with no
# Coriolis model (h-hat = 0); both joints have viscous 5 N m s/rad and Coulomb 2 N m friction;
# the task is centred at y = 0.1 m, where the x row of the Jacobian is J11 = -y = -0.1 m, so
# joint-1 friction pushes on the wall. 'unknown_model_compensated' loads this very file, then
# compensated.yaml.
plant:
  ros__parameters:
    friction:
      viscous: [5.0, 5.0]
      coulomb: [2.0, 2.0]
      velocity_scale: 0.01
    initial_position: [0.48, 0.1]
controller:
  ros__parameters:
    model:
      kind: 'rigid_body'
      inertia_scale: 0.5
      bias_scale: 0.0
trajectory:
  ros__parameters:
    task:
      start: [0.48, 0.1]
