# Tables II-III as intervals: every value of the paper's hardware that no data sheet fixes, drawn over
# its plausible range (the `ranges:` of the paper preset, each with its source), both controllers on
# the same samples, the 40 s experiment. Is the paper's experiment inside what its hardware can give?
# The exact-model plant, on the batched engine (minutes, not hours): the same samples on PyBullet
# (base.plant: pybullet) agree within 5 % on every metric of every pair (docs/hardware.md). The floor's
# friction (hardware.contact.wheel_friction) acts on PyBullet only; on PyBullet it moved no metric.
name: paper_box
seed: 12
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
ranges: paper
