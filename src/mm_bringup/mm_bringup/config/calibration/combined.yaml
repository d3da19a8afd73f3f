# Hypothesis family "combined": friction (friction.yaml), each group's drive and command scale (drive.yaml)
# and the arm's initial error (initial_state.yaml) searched together: the most freedom any family here has.
name: combined
seed: 36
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
  hardware.actuators.wheel_drive: {choice: [torque, voltage]}
  hardware.actuators.servo_drive: {choice: [torque, voltage]}
  hardware.actuators.wheel_command_scale: {loguniform: [0.1, 40.0]}
  hardware.actuators.servo_command_scale: {loguniform: [0.1, 40.0]}
  trajectory.initial_state.arm_error[0]: {uniform: [-0.3, 0.1]}
  trajectory.initial_state.arm_error[1]: {uniform: [-0.3, 0.1]}
  trajectory.initial_state.arm_error[2]: {uniform: [-0.3, 0.1]}
