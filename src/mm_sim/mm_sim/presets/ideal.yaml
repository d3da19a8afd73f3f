# Ideal hardware: exact state, no quantization, no delay, no loss, ideal actuators (no friction, no
# saturation). The robot keeps its physics, including the actuators' reflected rotor inertia, so
# that the plant equals mm_description's Model(params, armature=True): the verification setting.
robot: {}                     # the simulated robot only: Table I overrides (mm run --robot adds to them)

actuators:
  armature: true
  viscous: false
  coulomb: false
  coulomb_velocity_scale: 0.05
  torque_saturation: false
  speed_saturation: false

sensors:
  wheel_counts_per_rev: 0       # 0 = exact angles
  servo_counts_per_rev: 0
  velocity: exact
  velocity_filter_tau_s: 0.0
  odometry: truth

link:
  command_latency_s: 0.0
  command_jitter_s: 0.0
  command_loss: 0.0
  command_period_s: 0.0
  sensor_latency_s: 0.0
  sensor_jitter_s: 0.0
  sensor_loss: 0.0
  sensor_period_s: 0.0

contact:
  wheel_friction: 1.0
  solver_iterations: 50
