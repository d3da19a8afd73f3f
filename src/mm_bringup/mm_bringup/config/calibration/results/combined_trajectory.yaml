# The paper trajectory with the arm's initial error of the 'combined' calibration's best point (docs/hardware.md);
# NOT the paper's Fig. 10 reading.
name: paper_combined_best
description: 'Paper-like run (Figs. 5-10): 40 s, x 0 to 3 m at 0.075 m/s, y 0 to 0.25
  m, heading up to 0.13 rad; arm q1 30-60 deg, q2 4-77 deg, q3 72-21 deg; initial
  arm error (-8, -8, -15) deg.

  '
duration: 40.0
elbow: down
platform:
  x:
  - poly:
    - 0.0
    - 0.075
  y:
  - poly:
    - 0.125
  - sine:
      amplitude: -0.125
      period: 80.0
      phase: 1.5707963267948966
end_effector:
  frame: cylindrical
  azimuth:
  - poly:
    - 0.5235987755982988
  - step:
      t0: 0.0
      t1: 40.0
      delta: 0.5235987755982988
      order: 7
  radius:
  - poly:
    - 0.23
  - step:
      t0: 0.0
      t1: 40.0
      delta: -0.202
      order: 7
  z:
  - poly:
    - 0.39
  - step:
      t0: 0.0
      t1: 40.0
      delta: 0.1835
      order: 7
initial_state:
  platform_error:
  - 0.0
  - 0.0
  - 0.0
  platform_velocity:
  - 0.0
  - 0.0
  arm_error:
  - 0.010846776802977631
  - -0.07640355385777392
  - -0.28876028263059167
  arm_velocity:
  - 0.0
  - 0.0
  - 0.0
