# Hypothesis family "radio": the Zigbee link's latency in seconds (rounded up to whole 8 ms ticks at the
# 125 Hz default) and command loss. A ~40-byte IEEE 802.15.4 frame takes 1.3 ms on air plus 0.3-2.2 ms of
# CSMA-CA backoff; retries and a busy channel add more (the range is an argument beyond one frame).
name: radio_family
seed: 35
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  hardware.link.command_latency_s: {uniform: [0.0, 0.04]}
  hardware.link.sensor_latency_s: {uniform: [0.0, 0.016]}
  hardware.link.command_loss: {uniform: [0.0, 0.3]}
