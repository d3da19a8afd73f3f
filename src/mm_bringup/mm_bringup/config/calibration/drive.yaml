# Hypothesis family "drive": each group's driver on its own drive (torque: a current loop; voltage: PWM on
# the 12 V supply, the back-EMF damping T_s / omega_0 added) with its command scale. Section 5 says the
# ATmega32 turns torques into PWM; the MX-64T also has a current-based torque mode behind its serial bus
# (ROBOTIS MX-64 e-manual, 2.0 protocol). The scales' range is an argument (command_scale.yaml).
name: drive
seed: 33
samples: 100
sampler: lhs
base: {trajectory: paper, hardware: paper, plant: model}
controllers: [decentralized, computed_torque]
vary:
  hardware.actuators.wheel_drive: {choice: [torque, voltage]}
  hardware.actuators.servo_drive: {choice: [torque, voltage]}
  hardware.actuators.wheel_command_scale: {loguniform: [0.1, 40.0]}
  hardware.actuators.servo_command_scale: {loguniform: [0.1, 40.0]}
