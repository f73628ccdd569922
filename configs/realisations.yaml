# Vehicle realisations: how far the simulated plant may differ from the nominal vehicle file.
# `python -m dapcf.fly --realisation PROFILE` and `python -m dapcf.experiments ... --realisation
# PROFILE` pick one (default `typical`); every flight draws its own plant from its seed
# (sim/vehicle_realisation.hpp), while the controller, observers and planner keep the nominal
# vehicle. Fields: RealisationProfile in docs/parameters.md; sources and reasoning: docs/vehicle.md.
# Relative spreads are standard deviations of a normal clipped at ±3σ. "Team's choice" marks a
# spread for which we found no published figure for this vehicle class.

# The nominal vehicle and a perfect IMU: today's plant, bit for bit.
exact: {}

# A well-built, freshly charged 250-class quadrotor.
typical:
  mass_rel_std: 0.02                 # team's choice: ±21 g (1σ) of pack, strap and camera mass on 1.05 kg
  inertia_rel_std: 0.05              # team's choice: battery placement along the frame
  com_offset_std_m: 0.004            # team's choice: ±4 mm (1σ) battery placement on the strap
  thrust_coeff_rel_std: 0.03         # team's choice: prop-to-prop spread of moulded 5-inch propellers
  motor_gain_rel_std: 0.02           # team's choice: motor Kv and ESC spread, rotor speed per command
  motor_time_constant_rel_std: 0.10  # team's choice: σ = 35 ms (paper Table I) identified to ±10 %
  yaw_torque_coeff_rel_std: 0.05     # team's choice: drag-torque spread follows the propeller spread
  arm_position_std_m: 0.001          # team's choice: motor screw-slot play on a CNC carbon frame
  rotor_tilt_std_rad: 0.0087         # team's choice: 0.5° motor-mount tilt
  rotor_drag_rel_std: 0.10           # team's choice: Γ (paper Table I) identified in flight to ±10 %
  battery:
    enabled: true
    cells_series: 4                  # 4S LiPo of a 5-inch quadrotor
    capacity_Ah: 1.5                 # team's choice: 1500 mAh 4S pack
    cell_resistance_ohm: 0.008       # team's choice: new high-rate LiPo cell, 8 mΩ
    cell_resistance_rel_std: 0.15    # team's choice
    initial_soc_min: 0.8             # team's choice: take-off between 80 % and 100 % charge
    initial_soc_max: 1.0
    hover_power_W: 230.0             # momentum theory: 4 T^1.5/√(2ρA) = 95 W ideal at T = m g/4, over
                                     # figure of merit 0.55 and motor+ESC efficiency 0.75 (team's choice)
    reference_cell_voltage_V: 3.9    # team's choice: a 90 % pack under hover load, where k_n holds
  imu:                               # ICM-42688-P, TDK DS-000347 rev 1.7; the datasheet's ± typ as 1σ
    accel_scale_factor_std: 0.005    # sensitivity initial tolerance ±0.5 % (Table 2)
    gyro_scale_factor_std: 0.005     # sensitivity initial tolerance ±0.5 % (Table 1)
    accel_cross_axis_std: 0.0125     # team's choice: the gyro's cross-axis figure, applied to the accelerometer
    gyro_cross_axis_std: 0.0125      # cross-axis sensitivity ±1.25 % (Table 1)
    accel_bias_temp_coeff_m_s2_K: 1.471e-3   # zero-g level change ±0.15 mg/°C (Table 2)
    gyro_bias_temp_coeff_rad_s_K: 8.727e-5   # ZRO variation ±0.005 dps/°C (Table 1)
    scale_temp_coeff_per_K: 5.0e-5   # sensitivity change ±0.005 %/°C (Tables 1, 2)
    temperature_change_std_K: 5.0    # team's choice: flight-controller warm-up since the boot calibration
    accel_noise_density_m_s2_rtHz: 6.865e-4  # 70 µg/√Hz (Z axis; X, Y 65 µg/√Hz)
    gyro_noise_density_rad_s_rtHz: 4.887e-5  # 2.8 mdps/√Hz

# An old vehicle: chipped propellers, worn bearings, a bent arm, an aged half-charged pack and a
# loose flight-controller mount.
worn:
  mass_rel_std: 0.04                 # team's choice: added mounts and cabling
  inertia_rel_std: 0.08              # team's choice
  com_offset_std_m: 0.008            # team's choice
  thrust_coeff_rel_std: 0.06         # team's choice: chipped or repaired propellers
  motor_gain_rel_std: 0.04           # team's choice: worn bearings, ageing magnets
  motor_time_constant_rel_std: 0.20  # team's choice
  yaw_torque_coeff_rel_std: 0.08     # team's choice
  arm_position_std_m: 0.002          # team's choice: a bent or re-glued arm
  rotor_tilt_std_rad: 0.026          # team's choice: 1.5° motor-mount tilt
  rotor_drag_rel_std: 0.20           # team's choice
  battery:
    enabled: true
    cells_series: 4
    capacity_Ah: 1.3                 # team's choice: a 1500 mAh pack that has lost 13 % capacity
    cell_resistance_ohm: 0.020       # team's choice: internal resistance of an aged cell, 2.5 × new
    cell_resistance_rel_std: 0.20    # team's choice
    initial_soc_min: 0.4             # team's choice: a second flight on a half-used pack
    initial_soc_max: 0.8
    hover_power_W: 230.0             # as `typical`
    reference_cell_voltage_V: 3.9    # as `typical`: the vehicle file was identified on a fresh pack
  imu:                               # ICM-42688-P (as `typical`), the ± typ as 2σ, a warmer board
    accel_scale_factor_std: 0.010
    gyro_scale_factor_std: 0.010
    accel_cross_axis_std: 0.025
    gyro_cross_axis_std: 0.025
    accel_bias_temp_coeff_m_s2_K: 1.471e-3
    gyro_bias_temp_coeff_rad_s_K: 8.727e-5
    scale_temp_coeff_per_K: 5.0e-5
    temperature_change_std_K: 15.0   # team's choice
    accel_noise_density_m_s2_rtHz: 6.865e-4
    gyro_noise_density_rad_s_rtHz: 4.887e-5
