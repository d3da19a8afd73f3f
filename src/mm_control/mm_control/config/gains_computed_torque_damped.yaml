# NOT THE PAPER'S GAINS. The computed-torque baseline with its derivative gains raised to a damping ratio
# of 0.7, kept beside the paper's config/gains.yaml (which stays the default) to separate two readings of
# Section 5: the paper's Kd as stated give damping ratios Kd / (2 sqrt(Kp)) of 0.001-0.009 on every
# coordinate but q1, so the baseline rings even on the ideal model. Only Kd of computed_torque_controller
# differs: Kd_i = 2 * 0.7 * sqrt(Kp_i) on x, y, phi, q2, q3; q1 keeps the paper's 15 (ratio 1.06).
# Kp and every other gain are the paper's, copied unchanged. Use it explicitly:
# `mm run --controller computed_torque --gains src/mm_control/mm_control/config/gains_computed_torque_damped.yaml`.

/**:
  ros__parameters:
    # eq. 22, 25, 32: K = diag(17.5, 25.0, 15.2) [1/s]
    K: [17.5, 25.0, 15.2]

platform_controller:
  ros__parameters:
    # eq. 17, kinematic controller: kx = 1.5 [1/s], k1 = 6.5 [1/m^2], k2 = 1.2 [1/m]
    kx: 1.5
    k1: 6.5
    k2: 1.2
    # eq. 25, velocity-error gain K_dv = [3.9 0; 0 0.09] ([N s/m] on v, [N m s/rad] on w)
    K_dv: [3.9, 0.09]

arm_controller:
  ros__parameters:
    # eq. 32, sliding-surface gain K_dr = diag(0.5, 0.1, 0.1) [N m s/rad]
    K_dr: [0.5, 0.1, 0.1]

computed_torque_controller:
  ros__parameters:
    # The baseline's law (Section 5) on q = [x, y, phi, q1, q2, q3]:
    # Kp = diag(15, 15, 3, 50, 105, 85) [1/s^2] (the paper's); Kd = 1.4 sqrt(Kp) but q1 [1/s] (not the paper's).
    # Damping ratios Kd / (2 sqrt(Kp)): 0.7, 0.7, 0.7, 1.06, 0.7, 0.7.
    Kp: [15.0, 15.0, 3.0, 50.0, 105.0, 85.0]
    Kd: [5.42, 5.42, 2.42, 15.0, 14.35, 12.91]
