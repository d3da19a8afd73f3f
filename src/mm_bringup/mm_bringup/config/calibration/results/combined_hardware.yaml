# NOT THE PAPER'S HARDWARE. The best point of the 'combined' calibration (mm study calibrate
# src/mm_bringup/mm_bringup/config/calibration/combined.yaml, 2,048 runs, seed 0; docs/hardware.md): a hypothesis
# fitted to the paper's decentralized results at 125 Hz, every value inside its family's range.
extends: paper
sensors:
  velocity_filter_tau_s: 0.005413797655470793
actuators:
  wheel_drive: torque
  servo_drive: voltage
  wheel_command_scale: 15.18308963754356
  servo_command_scale: 1.2685250091714237
robot:
  servo_coulomb: 0.10198416870027517
  servo_viscous: 0.020628625915929805
  servo_armature: 0.010221757783942215
  wheel_coulomb: 0.025934523966710105
  wheel_viscous: 0.005566058931035147
  wheel_armature: 0.0008009544271899659
