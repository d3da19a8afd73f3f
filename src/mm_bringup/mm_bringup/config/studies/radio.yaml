# A slower, lossier Zigbee link than the paper's: command latency 0-40 ms (rounded up to whole control
# ticks: 0-5 at the 125 Hz default) and command loss 0-30 %, on the paper's hardware, on the batched engine
# (the exact-model plant; docs/studies.md compares it with PyBullet).
name: radio
seed: 5
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  hardware.link.command_latency_s: {uniform: [0.0, 0.04]}
  hardware.link.command_loss: {uniform: [0.0, 0.3]}
