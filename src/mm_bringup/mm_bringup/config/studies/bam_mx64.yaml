# Rhoban BAM's six identifications of the Dynamixel MX-64 (repository Rhoban/bam, bam/params/mx64/m1.json to
# m6.json; mm_description.params.BAM_MX64), one sample each, as the servos of the paper preset (a study, not a
# calibration family: six points, nothing searched):
#   0 m1 Coulomb and viscous   1 m2 with Stribeck   2 m3 load-dependent   3 m4 load-dependent with Stribeck
#   4 m5 directional           5 m6 directional and quadratic
# Each sets BAM's armature, friction and viscous terms; the rest is the paper preset's, 125 Hz.
name: bam_mx64
seed: 43
samples: 6
sampler: random
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  robot.servo_armature: {values: [0.012, 0.0119, 0.0112, 0.011, 0.0117, 0.0123]}
  robot.servo_coulomb: {values: [0.0904, 0.0561, 0.102, 0.0615, 0.075, 0.0]}
  robot.servo_viscous: {values: [0.0117, 0.0192, 0.00063, 0.0148, 0.0149, 0.0253]}
  robot.servo_stribeck: {values: [0.0, 0.0819, 0.0, 0.0239, 0.0222, 0.123]}
  robot.servo_stribeck_velocity: {values: [1.12, 1.12, 1.12, 1.52, 0.746, 2.58]}
  robot.servo_stribeck_exponent: {values: [3.0, 3.0, 3.0, 1.33, 1.29, 0.841]}
  robot.servo_load_friction_motor: {values: [0.0, 0.0, 0.0758, 0.0, 0.385, 0.311]}
  robot.servo_load_friction_external: {values: [0.0, 0.0, 0.0758, 0.0, 0.0, 0.0]}
  robot.servo_load_friction_motor_stribeck: {values: [0.0, 0.0, 0.0, 0.234, 0.0301, 0.188]}
  robot.servo_load_friction_external_stribeck: {values: [0.0, 0.0, 0.0, 0.234, 0.166, 0.0141]}
  robot.servo_load_friction_motor_quad: {values: [0.0, 0.0, 0.0, 0.0, 0.0, 0.00691]}
  robot.servo_load_friction_external_quad: {values: [0.0, 0.0, 0.0, 0.0, 0.0, 0.01]}
