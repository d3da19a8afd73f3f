# Hypothesis family "command scale": the factor between the laws' torque and the torque each group's driver
# is asked for. Section 5 turns torques into PWM through a map it does not give, so no source bounds it: the
# range is an argument, a decade either side of the gear ratio (30:1 at the wheels: a map written for the
# motor shaft applied at the wheel) down to a tenth. Every other value is the paper preset's.
name: command_scale
seed: 32
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  hardware.actuators.wheel_command_scale: {loguniform: [0.1, 40.0]}
  hardware.actuators.servo_command_scale: {loguniform: [0.1, 40.0]}
