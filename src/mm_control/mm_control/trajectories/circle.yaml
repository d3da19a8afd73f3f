# Circle of radius 1 m in 60 s (v_r = 0.105 m/s, w_r = 0.105 rad/s), counter-clockwise; the arm
# points 45 deg to the left, towards the circle's centre, and moves its end effector up and down.
name: circle
description: Circle of radius 1 m in 60 s; arm to the left at 45 deg, end effector oscillating in height.
duration: 60.0
elbow: down
platform:
  x:                                     # sin(2 pi t / 60)
    - sine: {amplitude: 1.0, period: 60.0}
  y:                                     # 1 - cos(2 pi t / 60)
    - poly: [1.0]
    - sine: {amplitude: -1.0, period: 60.0, phase: 1.5707963267948966}
end_effector:
  frame: cylindrical
  azimuth: 0.7853981633974483
  radius:
    - poly: [0.2]
    - sine: {amplitude: 0.03, period: 20.0}
  z:
    - poly: [0.42]
    - sine: {amplitude: 0.05, period: 12.0}
initial_state:
  platform_error: [0.0, 0.0, 0.0]
  platform_velocity: [0.0, 0.0]
  arm_error: [0.0, 0.0, 0.0]
  arm_velocity: [0.0, 0.0, 0.0]
