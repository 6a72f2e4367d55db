# Scenario 'nominal' (paper Sec. V-B, Figs. 4-6): exact controller model, no joint friction.
# Loaded after the per-node files: --params-file config/<node>.yaml --params-file this file.
plant:
  ros__parameters:
    friction:
      viscous: [0.0, 0.0]
      coulomb: [0.0, 0.0]
controller:
  ros__parameters:
    model:
      kind: 'rigid_body'
