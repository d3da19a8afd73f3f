# Hypothesis family "load_friction": the servos' friction as Rhoban BAM's MX-64 models m1-m6 write it (repository
# Rhoban/bam, bam/model.py): a Coulomb level friction_base, a Stribeck term, the load-dependent terms
# |k_e tau_e - k_m tau_m| (plus their Stribeck and quadratic parts) and a viscous term. Ranges: BAM's own search
# box for each parameter (bam/model.py: base and Stribeck friction 0-0.2 N m, load coefficients 0-0.5, their
# Stribeck parts 0-1, quadratic 0-0.01 /N m, Stribeck velocity 0.1-3 rad/s), the exponent widened to 0.5-10 (its m6
# fit is 0.84), viscous 0-0.1 and the armature 4e-3-1.2e-2 as the paper preset's ranges; its six MX-64 fits lie
# inside, but for m6's armature (0.0123). Wheels, drive, radio, initial arm error: the paper preset's, 125 Hz.
# `mm study calibrate` searches it (CMA-ES); `mm study` draws it as a box.
name: load_friction
seed: 41
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  robot.servo_coulomb: {uniform: [0.0, 0.2]}
  robot.servo_stribeck: {uniform: [0.0, 0.2]}
  robot.servo_stribeck_velocity: {uniform: [0.1, 3.0]}
  robot.servo_stribeck_exponent: {uniform: [0.5, 10.0]}
  robot.servo_load_friction_motor: {uniform: [0.0, 0.5]}
  robot.servo_load_friction_external: {uniform: [0.0, 0.5]}
  robot.servo_load_friction_motor_stribeck: {uniform: [0.0, 1.0]}
  robot.servo_load_friction_external_stribeck: {uniform: [0.0, 1.0]}
  robot.servo_load_friction_motor_quad: {uniform: [0.0, 0.01]}
  robot.servo_load_friction_external_quad: {uniform: [0.0, 0.01]}
  robot.servo_viscous: {uniform: [0.0, 0.1]}
  robot.servo_armature: {uniform: [4.0e-3, 1.2e-2]}
