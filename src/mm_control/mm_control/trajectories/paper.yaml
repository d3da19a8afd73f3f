# The paper-like run of Fareh et al. (Robotica 2019), Section 5, Figs. 5-10: 40 s, the platform
# drives x 0 -> 3 m while drifting to y = 0.25 m with a small heading (phi_r <= 0.13 rad, Fig. 7),
# and the arm sweeps q1 30 -> 60 deg, q2 4 -> 77 deg, q3 72 -> 21 deg (Fig. 9: q1 30-60, q2 0-100,
# q3 20-80 deg; q2 cannot reach 100 deg with q3 >= 20 deg and the end effector in front of joint 1 in
# this geometry). The arm starts off its reference, as in the paper (Fig. 10: "despite the different
# initial conditions").
# Signals are sums of terms: poly [c0, c1, ...] in t [s]; sine {amplitude, period [s], phase [rad]};
# step {t0, t1 [s], delta, order (7: C3, 5: C2)}. SI units (m, rad, s).
name: paper
description: >
  Paper-like run (Figs. 5-10): 40 s, x 0 to 3 m at 0.075 m/s, y 0 to 0.25 m, heading up to 0.13 rad;
  arm q1 30-60 deg, q2 4-77 deg, q3 72-21 deg; initial arm error (-8, -8, -15) deg.
duration: 40.0
elbow: down
platform:            # path of the wheel-axle midpoint G in odom [m]; heading along its tangent
  x:
    - poly: [0.0, 0.075]                            # 0.075 m/s: 3 m in 40 s (Fig. 7a)
  y:                                                # 0.125 (1 - cos(pi t / 40)): 0 -> 0.25 m (Fig. 7b)
    - poly: [0.125]
    - sine: {amplitude: -0.125, period: 80.0, phase: 1.5707963267948966}
end_effector:
  frame: cylindrical  # about the vertical through C, in the reference platform frame
  azimuth:            # = q1: 30 -> 60 deg
    - poly: [0.5235987755982988]
    - step: {t0: 0.0, t1: 40.0, delta: 0.5235987755982988, order: 7}
  radius:             # horizontal distance from the joint-1 axis [m]: 0.23 -> 0.028
    - poly: [0.23]
    - step: {t0: 0.0, t1: 40.0, delta: -0.202, order: 7}
  z:                  # height above the ground [m]: 0.39 -> 0.5735 (Fig. 6: 0.39-0.48 m)
    - poly: [0.39]
    - step: {t0: 0.0, t1: 40.0, delta: 0.1835, order: 7}
initial_state:
  platform_error: [0.0, 0.0, 0.0]      # q_v_r(0) - q_v(0) [m, m, rad]
  platform_velocity: [0.0, 0.0]        # V(0) [m/s, rad/s]: starts at rest
  arm_error: [-0.14, -0.14, -0.26]     # e(0) = q_r_des(0) - q_r(0) [rad] = (-8.0, -8.0, -14.9) deg (Fig. 10)
  arm_velocity: [0.0, 0.0, 0.0]        # q_r_dot(0) [rad/s]
