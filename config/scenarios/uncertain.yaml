# Scenario 'uncertain' (paper Sec. V-C, Figs. 7 and 9): the controller does not know the robot's
# dynamics (constant diagonal inertia guess, no Coriolis/centrifugal model) and the joints have
# viscous and Coulomb friction. Scenario 'compensated' loads this very file, then
# compensated.yaml, so the sealed controller's configuration is identical in both.
plant:
  ros__parameters:
    friction:
      viscous: [4.0, 2.0]
      coulomb: [2.0, 1.0]
      velocity_scale: 0.01
controller:
  ros__parameters:
    model:
      kind: 'diagonal'
      inertia: [1.0, 0.3]
