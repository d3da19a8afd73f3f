# The hardware of the `paper` preset with Coulomb friction switched off (viscous friction stays).
# The paper's laws (eq. 25, 32) do not compensate Coulomb friction: with it, the wheels' 0.02 N m and
# the servos' 0.09 N m leave steady velocity errors z = tau_c / K_dv that the small gains
# (K_dv = 0.09 on w, K_dr = 0.1 on q2, q3) turn into a 15 cm lag in x and 2-3 deg joint errors.
# This preset separates that effect from everything else the hardware does.
extends: paper
actuators:
  coulomb: false
