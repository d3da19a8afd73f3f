# The friendliest corner of each hypothesis family, one sample each (the paper preset's value elsewhere):
#   0 friction: every friction at the bottom of its range, the lightest armatures, no velocity filter
#   1 command scale: both groups at the top of the range (40)
#   2 initial state: the arm starting on its reference
#   3 radio: no latency, no loss
#   4 all of them at once (the servos without friction, as in 5)
#   5 servo friction (the load_friction family, Rhoban BAM's model): every servo friction term at 0, the lightest
#     armature
# The errors are not monotone in friction (docs/findings.md, finding 20): a corner that misses a paper
# number does not by itself rule out the values inside its family; the calibrations search them.
name: corners
seed: 37
samples: 6
sampler: random
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  robot.servo_coulomb: {values: [0.05, 0.09, 0.09, 0.09, 0.0, 0.0]}
  robot.servo_viscous: {values: [0.0, 0.012, 0.012, 0.012, 0.0, 0.0]}
  robot.servo_armature: {values: [4.0e-3, 4.0e-3, 4.0e-3, 4.0e-3, 4.0e-3, 4.0e-3]}
  robot.wheel_coulomb: {values: [0.0, 0.02, 0.02, 0.02, 0.0, 0.02]}
  robot.wheel_viscous: {values: [0.0, 0.002, 0.002, 0.002, 0.0, 0.002]}
  robot.wheel_armature: {values: [2.5e-4, 4.75e-4, 4.75e-4, 4.75e-4, 2.5e-4, 4.75e-4]}
  hardware.sensors.velocity_filter_tau_s: {values: [0.0, 0.01, 0.01, 0.01, 0.0, 0.01]}
  hardware.actuators.wheel_command_scale: {values: [1.0, 40.0, 1.0, 1.0, 40.0, 1.0]}
  hardware.actuators.servo_command_scale: {values: [1.0, 40.0, 1.0, 1.0, 40.0, 1.0]}
  trajectory.initial_state.arm_error[0]: {values: [-0.14, -0.14, 0.0, -0.14, 0.0, -0.14]}
  trajectory.initial_state.arm_error[1]: {values: [-0.14, -0.14, 0.0, -0.14, 0.0, -0.14]}
  trajectory.initial_state.arm_error[2]: {values: [-0.26, -0.26, 0.0, -0.26, 0.0, -0.26]}
  hardware.link.command_latency_s: {values: [0.002, 0.002, 0.002, 0.0, 0.0, 0.002]}
