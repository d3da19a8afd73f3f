# Hypothesis family "friction": the servos' and wheel motors' friction and reflected inertia and the
# ATmega32's velocity filter, over the paper preset's plausible ranges (mm_sim/presets/paper.yaml, ranges:,
# each with its source), the servos' Stribeck friction (Rhoban BAM's MX-64 "m2" identification: 0.082 N m
# above a 0.056 N m Coulomb level, at 1.12 rad/s, exponent 3; searched 0-0.15 N m), and the tyres' rolling
# resistance (0-0.02: hard rubber on a hard indoor floor is about 0.005-0.015, engineering handbook values);
# torque drive, command scale 1, the paper's initial arm error, 125 Hz.
# `mm study calibrate` searches it (CMA-ES); `mm study` draws it as a box.
name: friction
seed: 31
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  robot.servo_coulomb: {uniform: [0.05, 0.25]}
  robot.servo_viscous: {uniform: [0.0, 0.1]}
  robot.servo_armature: {uniform: [4.0e-3, 1.2e-2]}
  robot.wheel_coulomb: {uniform: [0.0, 0.05]}
  robot.wheel_viscous: {uniform: [0.0, 0.01]}
  robot.wheel_armature: {uniform: [2.5e-4, 1.0e-3]}
  hardware.sensors.velocity_filter_tau_s: {uniform: [0.0, 0.02]}
  hardware.actuators.rolling_resistance: {uniform: [0.0, 0.02]}
  robot.servo_stribeck: {uniform: [0.0, 0.15]}
