# How eq. 25 / eq. 32 and computed torque hold up when the model the controllers believe is wrong:
# every mass and every Table I inertia of the model off by up to 20 %, an unmodelled payload of up to
# 0.3 kg at the end effector, and a centre of mass C up to 5 cm ahead of the axle (eq. 14) in the
# robot only. Hardware without wheel Coulomb friction, so that the model error is what the errors show
# (the 0.02 N m of the paper preset has no source and sets the x lag on its own).
# The exact-model plant (the batched engine): at 125 Hz PyBullet loses this friction-free robot's
# platform at about 25 s even with no model error (docs/findings.md, finding 19); the model plant keeps it.
name: model_error
seed: 11
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper_no_coulomb, plant: model}
controllers: [decentralized, computed_torque]
vary:
  model.mass_scale: {uniform: [0.8, 1.2]}
  model.inertia_scale: {uniform: [0.8, 1.2]}
  robot.payload_mass: {uniform: [0.0, 0.3]}
  robot.d: {uniform: [0.0, 0.05]}
