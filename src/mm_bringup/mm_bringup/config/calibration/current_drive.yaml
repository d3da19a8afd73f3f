# Hypothesis family "current drive": each group's driver an ideal torque source or a current loop of finite
# bandwidth (the MX-64's current-based torque mode behind its serial bus, ROBOTIS MX-64 e-manual, 2.0
# protocol; a current loop around the wheels' PWM). No source gives either loop's bandwidth: the range is an
# argument, from a loop slower than the 125 Hz control (5 Hz, a 32 ms time constant) to one far above it
# (2 kHz, 0.08 ms: the torque drive within the 2 ms physics step). Every other value is the paper preset's.
name: current_drive
seed: 34
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  hardware.actuators.wheel_drive: {choice: [torque, current]}
  hardware.actuators.servo_drive: {choice: [torque, current]}
  hardware.actuators.wheel_current_bandwidth_hz: {loguniform: [5.0, 2000.0]}
  hardware.actuators.servo_current_bandwidth_hz: {loguniform: [5.0, 2000.0]}
