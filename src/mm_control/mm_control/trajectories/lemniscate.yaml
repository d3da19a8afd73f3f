# Lemniscate of Gerono (figure eight), 2 m by 1 m in 60 s: x = sin(2 pi t / 60),
# y = 0.5 sin(4 pi t / 60). The speed never vanishes (0.069 to 0.15 m/s); the heading turns through
# +-pi. The end effector stays ahead of the platform, swinging sideways.
name: lemniscate
description: Figure eight 2 m x 1 m in 60 s; end effector ahead, swinging sideways.
duration: 60.0
elbow: down
platform:
  x:
    - sine: {amplitude: 1.0, period: 60.0}
  y:
    - sine: {amplitude: 0.5, period: 30.0}
end_effector:
  frame: platform
  x: 0.18
  y:
    - sine: {amplitude: 0.06, period: 20.0}
  z: 0.40
initial_state:
  platform_error: [0.02, -0.02, 0.05]
  platform_velocity: [0.0, 0.0]
  arm_error: [0.05, 0.05, -0.05]
  arm_velocity: [0.0, 0.0, 0.0]
