# The hardware of Fareh et al., Robotica 2019, Section 5, as the microcontrollers see it.
# Actuator VALUES live once, in mm_description.params.RobotParams (PAPER); this preset switches the
# effects on and documents where each value comes from. Change values for the simulated robot with `robot:`.
#
#   servo_armature     = 4.0e-3 kg m^2  MX-64T: rotor ~1e-7 kg m^2 x (200:1 gear)^2 (ROBOTIS MX-64 e-manual:
#                                       gear ratio 200:1). Published identifications of the MX-64 gear train
#                                       give up to ~1.2e-2 kg m^2; the rotor-only figure is the conservative one.
#   servo_viscous      = 0.012 N m s/rad  published MX-64 friction identifications (viscous term)
#   servo_coulomb      = 0.09 N m       same identifications (Coulomb term)
#   servo_torque_limit = 6.0 N m        MX-64T stall torque at 12 V (ROBOTIS e-manual)
#   servo_speed_limit  = 6.60 rad/s     MX-64T no-load speed 63 rpm at 12 V (ROBOTIS e-manual)
#   wheel_armature     = 4.75e-4 kg m^2 HN-GH12-2217Y 12 V 200 rpm 30:1 gear motor: ~6e-4 kg m^2 per wheel
#                                       including the wheel disc (0.5 m_wheel r^2 = 1.25e-4 in the URDF)
#   wheel_torque_limit = 0.5 N m        gear-motor torque limit at the output shaft (drive data, ~0.5 N m)
#   wheel_speed_limit  = 20.9 rad/s     200 rpm no-load at the gearbox output (motor name plate)
#   wheel_viscous      = 0.002 N m s/rad, wheel_coulomb = 0.02 N m  gearbox friction, order of magnitude
#                                       of small 30:1 spur gear motors (no data sheet value; chosen)
robot: {}                     # the simulated robot only: Table I overrides (mm run --robot adds to them)

actuators:
  armature: true                # reflected rotor inertia of servos and wheel motors
  viscous: true
  coulomb: true                 # separate switch: the paper's laws do not compensate it
  coulomb_velocity_scale: 0.05  # rad/s; smooth Coulomb tau_c tanh(omega / 0.05): stable at the 2 kHz step
  torque_saturation: true       # |tau| <= stall torque (6 N m servos, 0.5 N m wheels)
  speed_saturation: true        # DC-motor torque-speed envelope; top speed = no-load speed

sensors:
  wheel_counts_per_rev: 12000   # E4P-100 (US Digital E4P): 100 CPR, x4 quadrature = 400 counts per motor
                                # revolution, at the motor shaft, times the 30:1 gear = 12000 per wheel rev
  servo_counts_per_rev: 4096    # MX-64T: 12-bit absolute position, 0.088 deg per count (ROBOTIS e-manual)
  velocity: differencing        # the ATmega32 differences counts over one control tick ...
  velocity_filter_tau_s: 0.01   # ... and low-passes them (first order, 10 ms; 1 wheel count per 2 ms tick
                                # is 0.26 rad/s, so unfiltered wheel rates are very coarse)
  odometry: encoders            # dead reckoning from the wheel counts on the microcontroller

link:                         # in seconds; at a control rate each time is rounded up to whole ticks
  command_latency_s: 0.002      # Zigbee (IEEE 802.15.4, 250 kbit/s): a ~40-byte frame takes 1.3 ms on air, plus
                                # CSMA-CA backoff (0.3-2.2 ms): one tick at 125 Hz (8 ms) or at 500 Hz (2 ms)
  command_jitter_s: 0.0
  command_loss: 0.0             # the paper reports no loss; set > 0 to study it
  command_period_s: 0.0         # a command frame every control tick
  sensor_latency_s: 0.0         # the sensor frame is sent at the start of the tick and arrives within it
  sensor_jitter_s: 0.0
  sensor_loss: 0.0
  sensor_period_s: 0.0

contact:
  wheel_friction: 1.0           # rubber on a hard floor, mu ~ 1
  solver_iterations: 50

# What no data sheet fixes, as plausible ranges beside today's values (a study takes them with
# `ranges: paper`; docs/hardware.md discusses them).
ranges:
  robot.servo_armature:
    range: [4.0e-3, 1.2e-2]
    source: "low: MX-64 rotor about 1e-7 kg m^2 times its 200:1 gear squared (ROBOTIS MX-64 e-manual); high: the whole-gear-train armature of Rhoban BAM's MX-64 identification, about 1.2e-2 (arXiv 2410.08650); mujoco_menagerie's system-identified dynamixel_2r uses 5e-3"
  robot.servo_coulomb:
    range: [0.05, 0.25]
    source: "identified Dynamixel joint friction: frictionloss 0.1 N m for MX-64/MX-106 (mujoco_menagerie dynamixel_2r); static friction 0.212 N m for the MX-106 in Rhoban BAM's repository notes (not in its paper, arXiv 2410.08650)"
  robot.servo_viscous:
    range: [0.0, 0.1]
    source: "Rhoban BAM's MX-64 friction models carry a viscous term beside the back-EMF one, k_t^2 / R = 1.463^2 / 2.1 = 1.0 N m s/rad (ROBOTIS: 1.463 N m/A; BAM: R = 2.1 ohm); the range bounds the mechanical term at a tenth of the back-EMF one, an argument, not BAM's fitted value"
  robot.wheel_coulomb:
    range: [0.0, 0.05]
    source: "no data sheet gives it; a small spur gearmotor draws about 5-10 % of its stall current at no load (e.g. Pololu 37D gearmotors, 0.2 A of 5.5 A), i.e. at most 0.05 N m of the 0.5 N m stall torque"
  robot.wheel_viscous:
    range: [0.0, 0.01]
    source: "none published; 0.01 N m s/rad loses 0.2 N m at the 20.9 rad/s no-load speed, 40 % of stall, an upper bound for a 30:1 spur gearbox"
  robot.wheel_armature:
    range: [2.5e-4, 1.0e-3]
    source: "a 12 V 200 rpm 30:1 gearmotor's rotor (about 3e-7 to 1e-6 kg m^2, small brushed DC motor data sheets) times 30^2, plus the gear train"
  hardware.sensors.velocity_filter_tau_s:
    range: [0.0, 0.02]
    source: "Section 5 does not say how the ATmega32 estimates speed: from raw count differencing (0) to a 20 ms low-pass (ten ticks)"
  hardware.link.command_latency_s:
    range: [0.0016, 0.0035]
    source: "a ~40-byte IEEE 802.15.4 frame at 250 kbit/s takes 1.3 ms on air, plus CSMA-CA backoff of 0.3-2.2 ms (IEEE 802.15.4-2006, unit backoff 320 us, macMinBE 3); rounded up to whole control ticks: always one at 125 Hz, one or two at 500 Hz"
  hardware.contact.wheel_friction:
    range: [0.6, 1.2]
    source: "rubber tyre on a hard indoor floor, static friction coefficient 0.6-1.2 (engineering handbook values)"
  hardware.actuators.drive:
    choice: [torque, voltage]
    source: "Section 5: the ATmega32 turns the torque command into PWM on the 12 V supply (voltage drive); whether a current loop closes around it (torque drive) is not said"
