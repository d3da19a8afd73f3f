# The paper's hardware fitted to its decentralized experiment: `mm study fit` (optuna TPE, 30 trials
# after the 100 samples of the paper_box study; docs/hardware.md). Every value lies inside its
# plausible range (the paper preset's ranges:). Not the paper's data: the hardware of the box that
# comes closest to its Table II-III and largest errors, still 2-10x off on most figures (see the docs).
extends: paper
# Fitted at 500 Hz with one 2 ms tick of command latency; it runs at the default rate like any preset.
sensors:
  velocity_filter_tau_s: 0.0015922114634484084
link:
  command_latency_s: 0.002
contact:
  wheel_friction: 0.8997928683702261
actuators:
  drive: torque
robot:
  servo_armature: 0.011187855255101686
  servo_coulomb: 0.06319581765821569
  servo_viscous: 0.0725746592091995
  wheel_coulomb: 0.012435612623186015
  wheel_viscous: 0.0013265131686734846
  wheel_armature: 0.00032474558054245887
