# NOT THE PAPER'S GAINS. A retuned variant for a radio link with 30 ms of command latency (15 ticks at
# 500 Hz, e.g. a busy Zigbee channel), kept beside the paper's config/gains.yaml, which stays the default.
# Use it explicitly: `mm run --gains src/mm_control/mm_control/config/gains_latency_30ms.yaml`.
# Only the arm gains K and K_dr differ from Fareh et al. (Robotica 2019, Section 5); every other value
# is the paper's, copied unchanged. Same ROS 2 params-file format as gains.yaml.
#
# Why (tests/test_faults_link.py, README "Findings"): the closed loop of eq. 32 (eq. 34) has, per joint,
# the modes K_i of e and lambda_i = K_dr,i / M22,ii of r; the torque feeds back e_dot with the
# derivative gain M22 (K + lambda). With the servos' reflected inertia, M22,11 falls from 0.019 (arm
# stretched, t = 0) to 0.0049 kg m^2 (folded, t = 40 s) and M22,33 = 0.0048; the paper's gains give
# lambda_1 = 26-105 1/s and K = 15-25 1/s, i.e. loop rates of 30-120 1/s against 1 / 30 ms = 33 1/s.
# The sampled linear loop (2 ms ticks, the servos' differenced and 10 ms low-passed velocity, the
# command latency) then tolerates only 14 ms at t = 0 (measured: 14 ms fine, 16 ms with 20 % loss a
# limit cycle at the servo torque limit, and the platform falls behind).
# Rule used here: every mode of every joint at most ~12 1/s (<= 0.4 / latency) at that joint's
# smallest inertia along the paper trajectory, K equal on the three joints. The same linear analysis
# then tolerates 40 ms over the whole trajectory (42 ms at t = 0), a margin of 1.3 over 30 ms.
# Price: the arm is softer against the servos' 0.09 N m Coulomb friction, which the law does not
# compensate: the stiffness K_dr K is 0.6 / 2.4 / 0.6 N m/rad against the paper's 8.75 / 2.5 / 1.52
# (15x softer on q1, 2.5x on q3), so q1 and q3 track worse than with the paper's gains when there is
# no latency (RMSE numbers in the README and tests/test_faults_link.py).

/**:
  ros__parameters:
    # eq. 22, 25, 32: K = diag(12, 12, 12) [1/s] (paper: 17.5, 25.0, 15.2). The e-mode of each joint;
    # 12 1/s = 0.36 / 30 ms. Lowering K_dr alone is not enough: with the paper's K and K_dr below, the
    # linear analysis tolerates 36 ms only. K also enters the platform law (eq. 25).
    K: [12.0, 12.0, 12.0]

platform_controller:
  ros__parameters:
    # Unchanged from the paper: the platform's loops are slow enough for 30 ms. K_dv gives velocity modes
    # M11_bar^-1 K_dv = 1.05 (v) and 2.6-4.1 (w) 1/s along the trajectory, and eq. 17 runs at kx = 1.5 1/s
    # and k1 v_r, k2 v_r: a delay of 30 ms costs them at most 0.12 rad of phase.
    # eq. 17, kinematic controller: kx = 1.5 [1/s], k1 = 6.5 [1/m^2], k2 = 1.2 [1/m]
    kx: 1.5
    k1: 6.5
    k2: 1.2
    # eq. 25, velocity-error gain K_dv = [3.9 0; 0 0.09] ([N s/m] on v, [N m s/rad] on w)
    K_dv: [3.9, 0.09]

arm_controller:
  ros__parameters:
    # eq. 32, K_dr = diag(0.05, 0.2, 0.05) [N m s/rad] (paper: 0.5, 0.1, 0.1). lambda_i = K_dr,i / M22,ii
    # at each joint's smallest inertia along the paper trajectory: q1 0.05 / 0.0049 = 10.3 1/s (2.6 1/s
    # at t = 0, where M22,11 = 0.019), q2 0.2 / 0.019 = 10.5 1/s, q3 0.05 / 0.0048 = 10.4 1/s.
    # (q2 is the one joint made stiffer: its inertia is large and constant, so 0.2 still keeps it slow.)
    K_dr: [0.05, 0.2, 0.05]

computed_torque_controller:
  ros__parameters:
    # Unchanged from the paper (this variant is for the decentralized law only).
    # Section 5, computed-torque baseline on q = [x, y, phi, q1, q2, q3]:
    # Kp = diag(15, 15, 3, 50, 105, 85) [1/s^2], Kd = diag(0.01, 0.01, 0.03, 15, 0.06, 0.105) [1/s].
    Kp: [15.0, 15.0, 3.0, 50.0, 105.0, 85.0]
    Kd: [0.01, 0.01, 0.03, 15.0, 0.06, 0.105]
