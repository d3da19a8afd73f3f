# Hypothesis family "initial state": the arm's initial error [rad] per joint. The `paper` trajectory starts
# it at (-0.140, -0.140, -0.260) rad, read from Fig. 10; the range spans that reading and a start on the
# reference (0), an argument, not a source. The paper preset's hardware, 125 Hz.
name: initial_state
seed: 34
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  trajectory.initial_state.arm_error[0]: {uniform: [-0.3, 0.1]}
  trajectory.initial_state.arm_error[1]: {uniform: [-0.3, 0.1]}
  trajectory.initial_state.arm_error[2]: {uniform: [-0.3, 0.1]}
