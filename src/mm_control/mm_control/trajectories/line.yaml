# Straight line along x at 0.1 m/s for 30 s, the platform starting 5 cm to the right of it; the end
# effector nods up and down in front of the platform. SI units; term syntax as in paper.yaml.
name: line
description: Straight line at 0.1 m/s, 30 s, 5 cm initial lateral error; end effector nodding in front.
duration: 30.0
elbow: down
platform:
  x:
    - poly: [0.0, 0.1]
  y: 0.0
end_effector:
  frame: platform
  x: 0.15
  y:
    - sine: {amplitude: 0.04, period: 15.0}
  z:
    - poly: [0.42]
    - sine: {amplitude: 0.04, period: 10.0}
initial_state:
  platform_error: [0.0, 0.05, 0.0]     # reference 5 cm to the left of the robot
  platform_velocity: [0.0, 0.0]
  arm_error: [0.1, -0.1, 0.1]          # (5.7, -5.7, 5.7) deg
  arm_velocity: [0.0, 0.0, 0.0]
