# Hypothesis family "radio": the Zigbee link's latency in seconds and command loss. A ~40-byte IEEE 802.15.4
# frame takes 1.3 ms on air plus 0.3-2.2 ms of CSMA-CA backoff; retries and a busy channel add more (the range
# is an argument beyond one frame). A board acts on a tick boundary, so a latency counts in whole 8 ms ticks
# at the 125 Hz default (mm_sim.config.ticks_at_least): the latencies are searched as those ticks, a choice,
# so that no latency (the edge of a continuous range) is a point the search can land on.
name: radio_family
seed: 35
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  hardware.link.command_latency_s: {choice: [0.0, 0.008, 0.016, 0.024, 0.032, 0.04]}
  hardware.link.sensor_latency_s: {choice: [0.0, 0.008, 0.016]}
  hardware.link.command_loss: {uniform: [0.0, 0.3]}
