# Controller gains of Fareh et al., "Trajectory tracking and stability analysis for mobile
# manipulators based on decentralized control", Robotica 2019, Section 5 ("the trial-and-error method
# is used to select the appropriate controller gains"). The single source of truth for every gain:
# mm_control.gains.load_gains() reads this file, and the nodes take their parameter defaults from it.
#
# ROS 2 params-file format keyed by node name. K, the gain of the sliding surface r = e_dot + K e
# (eq. 22), enters both the platform law (eq. 25) and the arm law (eq. 32), so it sits once under
# the wildcard `/**` that every node reads; a node-specific section would override it.
# Diagonal matrices are written as their diagonals; a full matrix may be given as a list of rows.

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
    # Section 5, computed-torque baseline on q = [x, y, phi, q1, q2, q3]:
    # Kp = diag(15, 15, 3, 50, 105, 85) [1/s^2], Kd = diag(0.01, 0.01, 0.03, 15, 0.06, 0.105) [1/s].
    # Damping ratios Kd / (2 sqrt(Kp)): 0.0013, 0.0013, 0.0087, 1.06, 0.0029, 0.0057.
    Kp: [15.0, 15.0, 3.0, 50.0, 105.0, 85.0]
    Kd: [0.01, 0.01, 0.03, 15.0, 0.06, 0.105]
