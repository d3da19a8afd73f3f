# Hypothesis family "command scale at 500 Hz": the command-scale family (command_scale.yaml) with the loop at
# 500 Hz, the rate the paper's Zigbee radio cannot carry (docs/hardware.md, the radio's budget), so that the
# rate's share of each miss shows: one 2 ms tick of command latency instead of an 8 ms one. Every other value
# is the paper preset's.
name: command_scale_500hz
seed: 32
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model, control_rate: 500}
controllers: [decentralized, computed_torque]
vary:
  hardware.actuators.wheel_command_scale: {loguniform: [0.1, 40.0]}
  hardware.actuators.servo_command_scale: {loguniform: [0.1, 40.0]}
