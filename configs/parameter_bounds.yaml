# Plausible ranges of every parameter a file or the command line can set (docs/inputs.md).
#
# One table for all params structs, keyed by struct and field (the names of core/params.hpp's
# describe()). python/dapcf/config.py checks every value against it before the value reaches C++,
# then the struct's own validate() checks the relations between fields; docs/parameters.md shows
# each bound with its reason. tests/python/test_input_limits.py checks that every numeric, list
# and string field of the described structs has an entry here and that every default and every
# file in configs/ lies inside.
#
# Entries:
#   field: [lo, hi, why]                      number or each element of a fixed array, lo <= x <= hi
#   field: {items: N, why}                    list of structs: at most N items
#   field: {items: N, range: [lo, hi], why}   list of numbers
#   field: {chars: N, why}                    string: at most N characters
# NaN is never accepted; +-inf only where the bound itself is .inf (a field whose meaning says
# "inf: off"); a subnormal float (|x| < 2.2e-308, not 0) never. Booleans, enums and nested structs
# are bounded by their type. The bounds are chosen values: wide enough for any quadrotor of the
# DAPCF class (20 g to 50 kg) and any tunnel a vehicle flies through, narrow enough that the numbers
# stay physical and the float arithmetic finite; the reason says which physical limit sets each.

# ---- sites: tunnels, corridors, scenes -------------------------------------------------------
CorridorSpec: &corridor
  entry_m: [-10000, 10000, "a site within 10 km of the world origin (the map's OctoMap keys and float precision stay sane)"]
  heading_deg: [-360, 360, "one turn either way; anything larger is the same heading"]
  width_m: [0.05, 50, "narrower than 5 cm nothing flies; wider than 50 m it is a hall, not a tunnel"]
  height_m: [0.05, 50, "lower than 5 cm nothing flies; higher than 50 m it is a shaft or a hall"]
  pieces: {items: 200, why: "the paper's tunnels have 1 piece, generated ones < 20; each piece costs the corridor's searches (1e5 pieces took > 60 s)"}
  profile: {items: 2000, why: "one section every 5 cm over a 100 m tunnel; each point is interpolated on every query"}
TunnelSpec:
  <<: *corridor
  name: {chars: 100, why: "a label for logs and figure titles"}
  boxes: {items: 500, why: "each box is tested by every distance query of the world"}
  fans: {items: 50, why: "each fan's jet is evaluated at every physics step"}
  openings: {items: 200, why: "each opening is a mesh cut-out of the side wall"}
TunnelPiece:
  length_m: [0.01, 1000, "a piece shorter than 1 cm is below the map's 5 cm voxel; a 1 km straight is longer than any flight's 3600 s limit at 0.3 m/s"]
  radius_m: [0.05, 1000, "the centre-line radius must exceed half the width (validate()); 1 km is a straight for a 0.6 m tunnel"]
  angle_deg: [0, 360, "an arc sweeps (0, 360) degrees (validate())"]
  rise_m: [-1000, 1000, "|rise| < length_m (validate()), itself <= 1 km"]
  pitch_deg: [-60, 60, "a quadrotor climbing steeper than 60 degrees is a vertical shaft (validate())"]
ProfilePoint:
  s_m: [-1, 200000, "arc length along the centre line: at most 200 pieces of 1 km"]
  width_m: [0.05, 50, "the section there: 5 cm to 50 m, as the tunnel's width_m"]
  height_m: [0.05, 50, "the section there: 5 cm to 50 m, as the tunnel's height_m"]
BoxSpec:
  min_m: [-10000, 10000, "inside the 10 km site of entry_m"]
  max_m: [-10000, 10000, "inside the 10 km site of entry_m"]
FanSpec:
  position_m: [-10000, 10000, "inside the 10 km site of entry_m"]
  axis: [-1000, 1000, "a direction (normalised on use); |component| <= 1000 keeps its norm finite"]
  speed_m_s: [0, 60, "an outlet jet; 60 m/s is a strong industrial blower, far above anything flyable"]
  diameter_m: [0.01, 10, "a 1 cm nozzle to a 10 m tunnel ventilation fan"]
OpeningSpec:
  s_start_m: [-1, 200000, "arc length along the centre line (see ProfilePoint.s_m)"]
  s_end_m: [-1, 200000, "arc length along the centre line (see ProfilePoint.s_m)"]
  bottom_m: [0, 50, "above the tunnel floor, within the 50 m section"]
  top_m: [0, 50, "above the tunnel floor, within the 50 m section"]
WallSpec:
  point_m: [-10000, 10000, "a point within the 10 km site (as BoxSpec)"]
  normal: [-1000, 1000, "a direction (normalised on use); |component| <= 1000 keeps its norm finite"]
RoomSpec:
  name: {chars: 100, why: "a label for logs and figure titles"}
  floor_z_m: [-1000, 1000, "a floor within 1 km of the origin's height"]
  ceiling_z_m: [-1000, 1000, "a ceiling within 1 km of the origin's height"]
  walls: {items: 200, why: "each wall plane is tested by every distance query"}
  boxes: {items: 500, why: "each box is tested by every distance query"}
  fans: {items: 50, why: "each fan's jet is evaluated at every physics step"}

# ---- the vehicle ------------------------------------------------------------------------------
VehicleParams:
  mass_kg: [0.02, 50, "a 20 g micro quadrotor to a 50 kg heavy lifter (the paper's is 1.05 kg)"]
  inertia_kg_m2: [1.0e-6, 10, "a 20 g, 5 cm micro quad (~1e-5) to a 50 kg, 2 m lifter (~5); per principal axis"]
  yaw_torque_coeff_m: [1.0e-4, 0.2, "drag torque per newton of thrust: 0.005-0.05 m for propellers of 2-30 inches"]
  motor_time_constant_s: [0.001, 1, "faster than 1 ms no motor spins up (and the 1 kHz physics cannot resolve it); 1 s is a very large rotor"]
  arm_length_m: [0.01, 3, "a 1 cm micro frame to a 3 m motor-to-motor diagonal"]
  thrust_coeff_N_per_rpm2: [1.0e-12, 1.0e-4, "k_n of 2-40 inch propellers (~1e-10 to ~1e-5 N/rpm^2) with a decade of margin"]
  rotor_drag_kg_s: [0, 10, "rotor drag Gamma: 0.5 kg/s for the paper's 1 kg vehicle, ~5 for a 50 kg one; 1e9 made the physics non-finite"]
  rotor_thrust_min_N: [0, 500, "an idle rotor's thrust, below rotor_thrust_max_N (validate())"]
  rotor_thrust_max_N: [0.01, 500, "per rotor: enough to lift a 50 kg vehicle at a thrust-to-weight of 4"]
  yaw_rate_max_rad_s: [0.01, 20, "about 3 turns per second; racing quads reach ~ 20 rad/s"]
  propeller_radius_m: [0.005, 1, "1 cm (micro quad) to 1 m (a 2 m propeller of a heavy lifter)"]
  rotor_plane_offset_m: [-0.5, 0.5, "the rotor plane within 0.5 m of the centre of mass (validate())"]
  collision_radius_m: [0.01, 3, "the body's half-width: a 2 cm micro quad to a 6 m lifter; 1e308 never collided"]
  collision_height_m: [0.005, 3, "the body's height, 5 mm to 3 m"]
  gravity_m_s2: [1, 30, "the Moon's 1.62 to beyond Jupiter's 24.8 m/s^2; Earth's is 9.81"]

# ---- the simulator ----------------------------------------------------------------------------
SimulatorParams:
  physics_rate_hz: [10, 100000, "10 Hz resolves nothing faster than a slow airframe; above 100 kHz a 60 s flight is 6e6 steps"]
  parasitic_drag_kg_m: [0, 10, "0.5 rho C_d A of the airframe: ~0.01 kg/m for a 1 kg quad, 10 is a sail"]
ImuParams:
  rate_hz: [10, 100000, "MEMS IMUs sample at 100 Hz-32 kHz"]
  accel_noise_m_s2: [0, 50, "white noise per sample; 50 m/s^2 (5 g) is a badly mounted IMU on a vibrating frame"]
  gyro_noise_rad_s: [0, 10, "white noise per sample; 10 rad/s is a broken gyro"]
  accel_bias_m_s2: [0, 5, "MEMS accelerometer biases are < 0.5 m/s^2; 5 is ten times that"]
  gyro_bias_rad_s: [0, 1, "MEMS gyro biases are < 0.1 rad/s; 1 is ten times that"]
ImuErrorParams:
  accel_scale_factor_std: [0, 0.5, "relative scale-factor spread; MEMS datasheets give ~0.5 % (ICM-42688-P), 50 % is a broken sensor"]
  gyro_scale_factor_std: [0, 0.5, "relative scale-factor spread; MEMS datasheets give ~0.5 %, 50 % is a broken sensor"]
  accel_cross_axis_std: [0, 0.5, "relative cross-axis term; datasheets give ~1-2 %"]
  gyro_cross_axis_std: [0, 0.5, "relative cross-axis term; datasheets give ~1-2 % (ICM-42688-P: 1.25 %)"]
  accel_bias_temp_coeff_m_s2_K: [0, 0.1, "bias drift per kelvin; datasheets give ~1.5e-3 m/s^2/K, 0.1 is 70 times that"]
  gyro_bias_temp_coeff_rad_s_K: [0, 0.01, "bias drift per kelvin; datasheets give ~1e-4 rad/s/K, 0.01 is 100 times that"]
  scale_temp_coeff_per_K: [0, 0.01, "relative scale drift per kelvin; datasheets give ~5e-5, 0.01 is 200 times that"]
  temperature_change_std_K: [0, 100, "temperature change since calibration; electronics run within ~100 K of their calibration"]
  accel_noise_density_m_s2_rtHz: [0, 0.1, "white-noise density; MEMS parts give ~7e-4 (m/s^2)/rtHz, 0.1 is a broken sensor"]
  gyro_noise_density_rad_s_rtHz: [0, 0.01, "white-noise density; MEMS parts give ~5e-5 (rad/s)/rtHz, 0.01 is a broken sensor"]
BatteryProfile:
  cells_series: [1, 24, "LiPo packs of drones run 1S to 24S (a 100 V heavy-lift pack)"]
  capacity_Ah: [0.01, 100, "a 10 mAh micro cell to a 100 Ah heavy-lift pack"]
  cell_resistance_ohm: [0, 1, "internal resistance per cell: 2-50 mOhm for LiPo cells; 1 Ohm is a dead cell"]
  cell_resistance_rel_std: [0, 1, "a relative spread, at most 100 %"]
  initial_soc_min: [0, 1, "a state of charge is a fraction"]
  initial_soc_max: [0, 1, "a state of charge is a fraction"]
  hover_power_W: [0.1, 100000, "hover power: ~1 W for a 20 g micro quad to ~20 kW for a 50 kg lifter"]
  reference_cell_voltage_V: [2.5, 4.5, "a loaded lithium cell lies between its 2.5 V cut-off and 4.5 V (HV LiPo at full charge)"]
RealisationProfile:
  mass_rel_std: [0, 0.5, "a relative spread of the mass; beyond 50 % it is another vehicle (drawn within +-3 sigma)"]
  inertia_rel_std: [0, 0.5, "a relative spread of each inertia; beyond 50 % it is another vehicle"]
  com_offset_std_m: [0, 0.5, "centre-of-mass offset spread; beyond 0.5 m it lies outside the 3 m frame's centre half"]
  thrust_coeff_rel_std: [0, 0.5, "propeller spread of k_n; beyond 50 % it is a broken propeller"]
  motor_gain_rel_std: [0, 0.5, "motor and ESC spread; beyond 50 % it is a failing motor"]
  motor_time_constant_rel_std: [0, 0.5, "spread of sigma; 3 sigma of 50 % would reach a non-positive time constant"]
  yaw_torque_coeff_rel_std: [0, 0.5, "spread of k_t, as the propeller spread"]
  arm_position_std_m: [0, 0.1, "rotor position spread; 10 cm is a bent arm on a large frame"]
  rotor_tilt_std_rad: [0, 0.5, "rotor-axis tilt spread; 0.5 rad (29 degrees) is a broken mount"]
  rotor_drag_rel_std: [0, 0.5, "spread of each entry of Gamma; beyond 50 % it is another vehicle"]
RotorSpeedParams:
  rate_hz: [1, 100000, "ESC telemetry (bidirectional DShot ~ 1-8 kHz)"]
  noise_rpm: [0, 10000, "white noise std; 10 000 rpm is the whole range of a small motor"]
  quantisation_rpm: [0, 10000, "telemetry resolution (0: none)"]
  latency_s: [0, 1, "telemetry latency (validate())"]
OdometryParams:
  rate_hz: [1, 10000, "motion capture and VIO run at 10 Hz to 1 kHz"]
  latency_s: [0, 1, "a fix older than 1 s is not odometry to fly on (the range validate() accepts)"]
  position_noise_m: [0, 10, "white position noise; 10 m is no odometry in a tunnel"]
  velocity_noise_m_s: [0, 10, "white velocity noise std; 10 m/s exceeds any flyable speed in a tunnel"]
  attitude_noise_rad: [0, 3.2, "white attitude noise std; more than half a turn (pi) is no attitude at all"]
  rate_noise_rad_s: [0, 10, "white body-rate noise std; 10 rad/s is a broken gyro"]
LidarParams:
  horizontal_beams: [1, 10000, "azimuth samples; 1024-2048 for spinning LiDARs, and the scan's cost scales with beams"]
  vertical_beams: [1, 512, "elevation lines; 16-128 for spinning LiDARs"]
  fov_up_deg: [-90, 90, "an elevation angle lies within +-90 degrees (validate())"]
  fov_down_deg: [-90, 90, "an elevation angle lies within +-90 degrees (validate())"]
  rate_hz: [0.1, 1000, "spinning LiDARs scan at 5-20 Hz, solid-state ones up to ~100 Hz"]
  min_range_m: [0, 100, "the blind range, below max_range_m"]
  max_range_m: [0.01, 1000, "longest return; 1 km is a long-range LiDAR"]
  range_noise_m: [0, 10, "range error std; ~0.01-0.03 m for real units"]
  mount_position_B: [-5, 5, "on the body, within 5 m of the centre of mass"]
  mount_rpy_deg: [-360, 360, "one turn either way per angle; anything larger is the same orientation"]
Mid360Params:
  points_per_s: [1, 10000000, "fired points per second; the Mid-360 fires 200 000, the densest units ~5e6, and every point is a ray cast"]
  frame_rate_hz: [0.1, 1000, "frames per second; the Mid-360 publishes 10 Hz (livox_ros_driver2 allows 5-50)"]
  fov_up_deg: [-90, 90, "an elevation angle lies within +-90 degrees"]
  fov_down_deg: [-90, 90, "an elevation angle lies within +-90 degrees"]
  min_range_m: [0, 100, "the blind zone (0.1 m for the Mid-360), below max_range_m"]
  max_range_m: [0.01, 1000, "detection range (40 m for the Mid-360); 1 km is a long-range LiDAR"]
  range_noise_near_m: [0, 10, "range error 1-sigma near the sensor (<= 3 cm for the Mid-360)"]
  range_noise_near_range_m: [0, 1000, "range of the near noise figure, within the 1 km range bound"]
  range_noise_far_m: [0, 10, "range error 1-sigma far from the sensor (<= 2 cm for the Mid-360)"]
  range_noise_far_range_m: [0, 1000, "range of the far noise figure, within the 1 km range bound"]
  angular_noise_deg: [0, 10, "direction error 1-sigma (< 0.15 deg for the Mid-360); 10 deg is no longer a LiDAR"]
  decimation: [1, 100000, "keep every k-th point; 1 is the real rate, 1e5 leaves a handful of points per frame"]
LioOdometryParams:
  latency_s: [0, 10, "frame end to availability (25 ms for FAST-LIVO2-class code); a 10 s late odometry is lost"]
  latency_tail_s: [0, 10, "longest latency (75 ms), at most 10 s"]
  latency_gamma_shape: [0.1, 1000, "shape of the latency distribution; 1 is exponential, 1000 nearly constant"]
  degeneracy_ratio: [0, 1, "a ratio of eigenvalues, lambda_k / lambda_max"]
  position_floor_m: [0, 10, "registration error floor (1 cm); 10 m is no registration at all"]
  velocity_std_m_s: [0, 10, "velocity error of a registered direction (1 cm/s)"]
  accel_noise_density: [0, 1, "accelerometer white noise, m/s^2/sqrt(Hz); MEMS parts are 1e-4-1e-2"]
  gyro_noise_density: [0, 1, "gyro white noise, rad/s/sqrt(Hz); MEMS parts are 1e-5-1e-3"]
  accel_bias_residual_m_s2: [0, 10, "unestimated accelerometer bias (0.01 m/s^2); 10 m/s^2 is a broken sensor"]
  gyro_rate_bandwidth_hz: [0.1, 10000, "bandwidth of the reported body rate (100 Hz), up to a 10 kHz IMU"]
  attitude_std_rad: [0, 3.15, "attitude error 1-sigma (0.1 deg), at most half a turn"]
  max_pending: [1, 10000, "samples waiting for their latency (8); preallocated"]
CollisionParams:
  azimuth_samples: [3, 4096, "points around each rim of the collision cylinder; 3 is a triangle"]
  margin_m: [0, 1, "contact when the body comes closer than this"]
AeroParams:
  ground_gain: [0, 100, "kappa_g: the fitted 2.66 gives 1.4 N at 0.2 m; 100 makes ground effect dominate any thrust"]
  body_coeff: [0, 100, "K_b of the fuselage's ground effect"]
  induced_velocity_m_s: [0.1, 100, "hover induced velocity: ~9 m/s for 5-inch propellers, tens for small high-loading rotors"]
  ceiling_k1: [0.001, 100, "K1 of the ceiling effect (fitted 1.17)"]
  ceiling_k2_m: [0, 100, "K2 of the ceiling-effect model (0 fitted); 100 m makes the effect reach any ceiling"]
  wall_suction: [0, 10, "c_w0: suction per rotor thrust at one radius (0.05 fitted)"]
  wall_range_radii: [0, 1000, "no suction beyond this many propeller radii"]
  wall_thrust_loss: [0, 0.5, "k_wT: a wall takes at most half of a rotor's thrust (validate())"]
  wall_loss_decay: [0.001, 1000, "lambda_w in propeller radii: 1e-3 (a step) to 1000 (no decay)"]
  factor_max: [0, 100, "clip of each thrust factor (1.6 by default)"]
  min_distance_radii: [0.001, 100, "distances clipped to at least this many radii"]
  turbulence_sigma0: [0, 10, "sigma_0 (0.159 fitted); 2^64 used to make the physics non-finite"]
  confinement_ref: [1.0e-4, 100, "Gamma_ref (0.256 for the 0.6 x 0.6 m tunnel)"]
  confinement_exp: [0, 10, "exponent p of the confinement (0.5 fitted); 10 is already a step function"]
  confinement_range_m: [0.001, 100, "L: farther surfaces do not close the recirculation"]
  surface_boost: [0, 100, "a_n of the near-surface turbulence boost (1 fitted)"]
  surface_decay_m: [0.001, 100, "lambda_n: decay length of the near-surface boost, 1 mm to 100 m"]
  rotor_correlation: [0, 1, "a correlation coefficient (validate())"]
  buffet_lateral: [0, 100, "r_lat: lateral buffet per vertical (0.6 fitted), 100 times that at most"]
  buffet_longitudinal: [0, 100, "r_long: longitudinal buffet per vertical (0.3 fitted), 100 times that at most"]
  speed_ref_m_s: [0.001, 100, "v_c of the turbulence's speed dependence (0.577 fitted), 1 mm/s to 100 m/s"]
  speed_exp: [0, 10, "p_v of the speed dependence (1.47 fitted); 10 is already a step function"]
  correlation_length_m: [0.001, 100, "L_c of the turbulence along the path"]
  recirculation_speed_m_s: [0, 100, "u_r of the recirculating flow (2 m/s), at most a gale's 100 m/s"]
  frontal_area_m2: [0, 10, "the airframe's frontal area; a 50 kg lifter's is < 2 m^2"]
  blockage_max: [0, 0.95, "beta: the vehicle blocks at most 95 % of the section (validate())"]
  surface_range_m: [0.001, 1000, "box faces farther than this are ignored"]
WindParams:
  constant_m_s: [-60, 60, "steady wind per axis; 60 m/s is a hurricane, nothing flies in it"]
  gust_std_m_s: [0, 30, "OU gust std per axis; 30 m/s is storm gusting"]
  gust_time_constant_s: [0.001, 3600, "OU correlation time of the gusts"]
  fan_turbulence: [0, 10, "fan-jet fluctuation relative to its local speed"]

# ---- estimation --------------------------------------------------------------------------------
ObserverParams:
  step_rate_hz: [1, 100000, "rate of step() (500 Hz flown); IMUs sample at most ~32 kHz"]
  calibration_duration_s: [0.001, 600, "hover-offset averaging window, at most 10 min"]
  sensor_timeout_s: [0.0001, 60, "a stream silent for longer makes the observer not ready"]
ForceObserverParams:
  cutoff_hz: [0.01, 50000, "Butterworth cut-off, below the sample rate's Nyquist limit in use"]
  max_force_N: [0.001, 10000, "clamp on the force estimate (about 2 m g of the 50 kg vehicle is 1000 N)"]
TorqueObserverParams:
  cutoff_hz: [0.01, 50000, "Butterworth cut-off, below the sample rate's Nyquist limit in use"]
  max_torque_Nm: [1.0e-5, 10000, "clamp on the torque estimate; 1e4 N m exceeds a 50 kg lifter's authority"]
DisturbanceIntensityParams:
  force_weight: [0, 1000, "w_f of the intensity d = w_f |f| + w_tau |tau| (1 by default)"]
  torque_weight_1_m: [0, 10000, "w_tau of the intensity (10 /m by default)"]
  window_s: [0.001, 600, "sliding-window length; with max_sample_rate_hz it sizes the window's storage"]
  max_sample_rate_hz: [1, 100000, "sizes the window storage (window_s x this <= 6e7 samples)"]
ButterworthParams:
  cutoff_hz: [0.01, 50000, "the -3 dB frequency, below Nyquist (validate())"]
  sample_rate_hz: [0.1, 100000, "the rate step() is called at: 0.1 Hz to 100 kHz"]
ObserverProfileParams:
  seed: [0, 9223372036854775807, "any 63-bit seed (JSON carries it as a signed 64-bit integer)"]
  tunnel_duration_s: [0, 3600, "length of the tunnel hover segment"]
  timing_repeats: [1, 10000, "replays of the recorded stream for the timing"]

# ---- control -----------------------------------------------------------------------------------
IndiParams:
  rate_gain_1_s: [0, 1000, "K_omega: the rate loop's bandwidth in 1/s, below the 500 Hz loop rate x 2 pi"]
  yaw_rate_max_rad_s: [0.01, 20, "as VehicleParams.yaw_rate_max_rad_s"]
  angular_accel_max_rad_s2: [0.1, 100000, "racing quads reach ~ 1e4 rad/s^2"]
MpcParams:
  horizon_steps: [1, 200, "N (20 in the paper); the QP's cost grows with N and 200 x 50 ms is 10 s of look-ahead"]
  dt_s: [1.0e-4, 1, "the shooting interval (validate())"]
  rk4_substeps: [1, 100, "RK4 steps per shooting interval; each multiplies the model's cost"]
  q_position: [0, 1.0e+8, "weights: the defaults are 1-1e4; 1e8 keeps the QP's conditioning within double precision"]
  q_attitude: [0, 1.0e+8, "a weight, as q_position: 1e8 keeps the QP's conditioning in double precision"]
  q_velocity: [0, 1.0e+8, "a weight, as q_position: 1e8 keeps the QP's conditioning in double precision"]
  q_rate: [0, 1.0e+8, "a weight, as q_position: 1e8 keeps the QP's conditioning in double precision"]
  q_thrust: [0, 1.0e+8, "a weight, as q_position: 1e8 keeps the QP's conditioning in double precision"]
  q_input: [1.0e-8, 1.0e+8, "positive (validate()), as q_position"]
  q_cross_track: [0, 1.0e+8, "a weight, as q_position; 0 is off (Table II's world-frame Q_p)"]
  yaw_rate_penalty: [0, 1.0e+10, "soft-bound penalty (1e4 by default)"]
  rti_iterations_per_sample: [1, 100, "SQP iterations per sample, each a full QP"]
  qp_max_iterations: [1, 10000, "interior-point iterations per QP (40 by default); each costs a Riccati sweep"]
  qp_tolerance: [1.0e-14, 0.01, "complementarity tolerance (validate())"]
  ipopt_max_iter: [1, 100000, "Ipopt iterations per solve (100 by default)"]
  ipopt_max_wall_time_s: [0, 60, "deadline of one Ipopt solve; a 100 Hz loop needs 0.01 s, 60 s is offline"]
  ipopt_tolerance: [1.0e-14, 0.01, "Ipopt's tolerance (validate())"]
  fallback_max_steps: [0, 1000, "samples that reuse the shifted previous solution"]
MdnmpcParams:
  solver: {chars: 16, why: "the name of a back end: rti or ipopt"}
  rate_lookahead_s: [0, 1, "within one shooting interval (validate())"]
GeometricControllerParams:
  position_gain_1_s2: [1.0e-4, 10000, "K_p: a natural frequency below ~100 rad/s, far under the 1 kHz loop"]
  velocity_gain_1_s: [1.0e-4, 10000, "K_v, positive (validate()); 1e4 /s is far above the 1 kHz loop's reach"]
  attitude_gain_1_s: [1.0e-4, 10000, "K_R, positive (validate()); 1e4 /s is far above the loop's reach"]
  max_tilt_rad: [0.05, 1.4, "3 to 80 degrees of commanded tilt (validate())"]
  pass_through_rate_gain_1_s: [1.0e-4, 10000, "rate gain of the folded torque"]
EmergencyDescentParams:
  descent_thrust_ratio: [0.5, 1, "collective per hover collective (validate())"]
  attitude_gain_1_s: [0, 10000, "K_R of the descent law, non-negative (validate()), as the fallback's"]
  rate_gain_1_s: [1.0e-4, 10000, "K_omega of the descent law, positive (validate())"]
  brake_gain_1_s: [0, 100, "velocity gain of the brake, non-negative; 100 /s exceeds any attitude bandwidth"]
  hold_gain_1_s2: [0, 1000, "position gain of the hold, non-negative"]
  descent_speed_m_s: [0, 20, "sink rate, 0 (hover) to 20 m/s"]
  max_tilt_rad: [0, 1.2, "0 to ≈ 70° (validate())"]
PidCascadeParams:
  position_p_1_s: [0, 100, "PX4 MPC_XY_P/MPC_Z_P are 0-2 /s; 100 /s exceeds any position loop's bandwidth"]
  velocity_p_1_s: [0, 100, "PX4 MPC_*_VEL_P_ACC are 1.2-15 /s"]
  velocity_i_1_s2: [0, 100, "PX4 MPC_*_VEL_I_ACC are 0-60 /s^2"]
  velocity_d: [0, 10, "PX4 MPC_*_VEL_D_ACC are 0-2 (dimensionless)"]
  velocity_integral_limit_m_s2: [0, 100, "a bound on the integral acceleration, at most 10 g"]
  velocity_derivative_cutoff_hz: [0.01, 1000, "PX4 MPC_VELD_LP is 0-10 Hz; below a 2 kHz loop's Nyquist"]
  max_tilt_rad: [0.05, 1.57, "PX4 MPC_TILTMAX_AIR is 20-89 degrees"]
  attitude_p_1_s: [0, 100, "PX4 MC_*_P are 0-12 /s"]
  rate_max_rad_s: [0.1, 100, "PX4 MC_ROLLRATE_MAX is 0-1800 degrees/s (31 rad/s)"]
  rate_p: [0, 10, "PX4 MC_*RATE_P are 0.01-0.6 (normalised torque per rad/s)"]
  rate_i: [0, 10, "PX4 MC_*RATE_I are 0-0.5"]
  rate_d: [0, 1, "PX4 MC_*RATE_D are 0-0.01"]
  rate_integral_limit: [0, 1, "PX4 MC_*_INT_LIM: a normalised torque, at most 1"]
PositionIntegratorParams:
  gain_1_s3: [0, 1000, "K_I on the position error (1-2 /s^3 by default); 1000 integrates to the limit at once"]
  limit_m_s2: [0, 100, "the integral acceleration's clamp, at most 10 g"]
  max_step_s: [0.0001, 60, "a longer gap between steps restarts the integrator"]
RatePidParams:
  p: [0, 1000, "ArduPilot's ATC_RAT_*_P is 0-2 (normalised output per rad/s); 1000 saturates at any error"]
  i: [0, 1000, "ATC_RAT_*_I is 0-2 in ArduPilot; 1000 integrates to saturation at once"]
  d: [0, 100, "ATC_RAT_*_D, 0-0.05 in ArduPilot"]
  ff: [0, 100, "ATC_RAT_*_FF, 0-0.5 in ArduPilot"]
  imax: [0, 1, "|I term| limit of the normalised output (ArduPilot's IMAX is 0-1)"]
  fltt_hz: [0, 1000, "target filter (0: off), below a 2 kHz loop's Nyquist"]
  flte_hz: [0, 1000, "error filter (0: off), below a 2 kHz loop's Nyquist"]
  fltd_hz: [0, 1000, "derivative filter (0: off), below a 2 kHz loop's Nyquist"]

# ---- planning ----------------------------------------------------------------------------------
VoxelGridParams:
  resolution_m: [0.005, 10, "voxel edge: 5 mm (below any LiDAR's noise) to 10 m"]
  origin_W: [-10000, 10000, "a corner within the 10 km site"]
  size_m: [0.005, 10000, "extent per axis, one voxel to 10 km"]
  max_distance_m: [0.001, 1000, "distance clamp, 1 mm to 1 km"]
OccupancyMapParams:
  resolution_m: [0.005, 10, "voxel edge: 5 mm to 10 m (the voxel count is capped at 2e8 by validate())"]
  bounds_min_W: [-10000, 10000, "a corner within the 10 km site"]
  bounds_max_W: [-10000, 10000, "a corner within the 10 km site"]
  max_range_m: [0.01, 1000, "free space is carved up to here along each beam"]
  max_distance_m: [0.001, 1000, "the distance field's clamp, 1 mm to 1 km"]
  prob_hit: [0.5, 1, "occupancy probability of a hit, above 0.5 (validate())"]
  prob_miss: [0, 0.5, "occupancy probability of a miss, below 0.5 (validate())"]
  hysteresis_log_odds: [0, 1.5, "log-odds band 0-1.5 (its doc and validate())"]
  free_space_commit_scans: [1, 10, "scans gathered per free-space commit (1-10, its doc)"]
AStarParams:
  required_clearance_m: [0, 10, "collision radius plus a margin (0.205 m)"]
  preferred_clearance_m: [0.001, 100, "d_pref: no clearance cost beyond it; 1 mm to 100 m"]
  clearance_weight: [0, 10000, "w_c of the clearance cost (4 by default)"]
  max_expansions: [1, 100000000, "search budget; 1e8 cells take minutes"]
  max_detour_m: [0, .inf, "inf: nothing pruned (the default)"]
  prune_tolerance_m: [0, 10, "clearance a shortcut may lose, at most 10 m"]
  max_segment_length_m: [0.001, 1000, "longest straight segment of the path, 1 mm to 1 km"]
OmplFrontEndParams:
  time_limit_s: [0.0001, 60, "wall-clock budget per search: 0.1 ms to a minute"]
  required_clearance_m: [0, 10, "as AStarParams.required_clearance_m"]
  range_m: [0.001, 1000, "RRT* extension length, 1 mm to 1 km"]
  max_segment_length_m: [0.001, 1000, "longest straight segment of the path, 1 mm to 1 km"]
MincoParams:
  weight_time: [0, 1.0e+8, "lambda_t (100); weights above 1e8 swamp L-BFGS's double precision"]
  weight_smoothness: [0, 1.0e+8, "lambda_s (1 by default), below the 1e8 that swamps double precision"]
  weight_dynamics: [0, 1.0e+10, "lambda_d (1e4 by default), below 1e10"]
  weight_collision: [0, 1.0e+10, "lambda_c (1e5 by default), below 1e10"]
  a_max_m_s2: [0.01, 100, "acceleration limit: 10 g is a racing quad's peak"]
  j_max_m_s3: [0.01, 10000, "jerk limit, 0.01 to 1e4 m/s^3 (racing quads reach ~ 1e3)"]
  safety_margin_m: [0, 10, "C_o, about the collision radius plus a margin (0.28 m); 2^64 was accepted"]
  samples_per_piece: [1, 1000, "sample intervals per piece (the cost's work scales with it)"]
  penalty_smoothing: [1.0e-9, 100, "mu of the C1 hinge, in the squared units of each limit"]
  limit_scale: [0.5, 1, "fraction of the limits used (validate())"]
  max_iterations: [1, 100000, "L-BFGS iterations per optimisation (300 by default)"]
  rel_cost_tolerance: [0, 1, "a relative change of the cost: within [0, 1]"]
  grad_tolerance: [0, 1, "a relative gradient norm: within [0, 1]"]
  memory: [1, 1000, "L-BFGS history length (8 by default); each pair is a full vector"]
CertifierParams:
  collision_radius_m: [0, 3, "as VehicleParams.collision_radius_m"]
  clearance_margin_m: [0, 1, "extra clearance beyond the radius"]
  limit_tolerance: [0, 0.5, "relative slack on the limits, at most 50 % (validate())"]
  sample_dt_s: [1.0e-5, 1, "time step of the dense check; below 10 us a 60 s plan is 6e6 samples"]
SpeedSchedulerParams:
  v_nom_m_s: [0.01, 50, "speed limit without disturbance; 50 m/s is a racing quad's top speed"]
  v_min_m_s: [0.01, 50, "the lowest speed limit (<= v_nom_m_s, validate())"]
  alpha_v: [0, 100, "m/s per unit of disturbance intensity"]
  clearance_low_m: [0, 10, "c_lo of the clearance term: 3 cm by default, at most 10 m"]
  clearance_high_m: [0, 10, "c_hi of the clearance term: 15 cm by default, at most 10 m"]
  reaction_latency_s: [0, 10, "tau: odometry latency + a mapping frame + a planner period (0.2 s), at most 10 s"]
  brake_decel_m_s2: [0.01, 100, "a_b of the perception term (1 m/s^2), 10 g at most"]
  degenerate_v_max_m_s: [0, 50, "speed limit while the estimator is degenerate (0.5 m/s), within the 50 m/s speed range"]
  change_threshold_m_s: [0, 50, "|delta v_max| that re-times, at most the 50 m/s speed range"]
PlannerParams:
  retime_threshold_m_s: [0, 50, "a v_max change larger than this re-times"]
  initial_speed_fraction: [0.1, 1, "a fraction of v_max, 0.1-1 (validate())"]
  min_piece_duration_s: [0.001, 60, "shortest trajectory piece, 1 ms to 60 s"]
  max_attempts: [1, 100, "back-end attempts per plan, each a full optimisation"]
  goal_tolerance_m: [0.001, 100, "a plan ending this near the goal reaches it"]
  extend_partial_within_s: [0, .inf, "remaining time of a partial plan that triggers its extension; inf: on every map change (its doc)"]

# ---- the flight --------------------------------------------------------------------------------
ErrorStateFilterParams:
  accel_noise_density: [0, 1, "accelerometer white noise, m/s^2/sqrt(Hz); MEMS parts are 1e-4-1e-2 (ICM-42688-P 6.9e-4)"]
  gyro_noise_density: [0, 1, "gyro white noise, rad/s/sqrt(Hz); MEMS parts are 1e-5-1e-3 (ICM-42688-P 4.9e-5)"]
  accel_bias_walk: [0, 1, "accelerometer bias random walk, m/s^3/sqrt(Hz) (1e-4, chosen)"]
  gyro_bias_walk: [0, 1, "gyro bias random walk, rad/s^2/sqrt(Hz) (1e-5, chosen)"]
  initial_accel_bias_std: [0, 10, "initial accelerometer bias 1-sigma (0.05 m/s^2); 10 m/s^2 is a broken sensor"]
  initial_gyro_bias_std: [0, 10, "initial gyro bias 1-sigma (0.003 rad/s); 10 rad/s is a broken sensor"]
  initial_velocity_std_m_s: [0, 100, "initial velocity 1-sigma (0.1 m/s), within twice the 50 m/s speed range"]
  odometry_position_std_m: [0, 10, "odometry position 1-sigma when the sample gives none (2 mm)"]
  odometry_attitude_std_rad: [0, 3.15, "odometry attitude 1-sigma when the sample gives none (2 mrad), at most half a turn"]
  odometry_velocity_std_m_s: [0, 10, "odometry velocity 1-sigma when the sample gives none (1 cm/s)"]
  min_position_information_per_m2: [0, 1.0e+12, "information below which a direction is not corrected (1 /m^2: sigma 1 m); 1e12 is sigma 1 um"]
  degenerate_velocity_std_m_s: [0, 100, "1 sigma of the odometry velocity along degenerate directions, 0 = not fused; 100 m/s is no information"]
  history_s: [0.01, 10, "buffered IMU history for delayed odometry (0.3 s); the ring is preallocated, so 10 s at most"]
  max_imu_rate_hz: [1, 10000, "IMU rate the history is sized for (1 kHz), up to a 10 kHz IMU"]
FlightParams:
  fixed_speed_m_s: [0.05, 10, "the fixed policy's v_max (validate())"]
  realtime_priority: [0, 80, "SCHED_FIFO priority (validate()); the kernel's range is 1-99"]
  seed: [0, 9223372036854775807, "any 63-bit seed (logs and JSON carry it as a signed 64-bit integer)"]
  map_margin_m: [0, 10, "map bounds grow the world's box by this (validate())"]
LoopRates:
  vehicle_hz: [10, 100000, "equals the physics rate (SimulatorParams.physics_rate_hz)"]
  inner_hz: [1, 100000, "observers and INDI (500 Hz flown)"]
  mpc_hz: [1, 10000, "MDNMPC loop (100 Hz flown), at most 10 kHz"]
  risk_hz: [0.1, 10000, "disturbance risk -> v_max loop (100 Hz flown)"]
  supervisor_hz: [1, 10000, "supervisor and telemetry loop (100 Hz flown)"]
  planner_hz: [0.1, 1000, "planner loop (10 Hz flown), at most 1 kHz"]
  mapping_hz: [0.1, 1000, "map update loop (10 Hz flown), at most 1 kHz"]
FaultParams:
  planner_failure_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  planner_failure_duration_s: [0, 1.0e+9, "non-negative; 1e9 s: for the rest of the flight"]
  odometry_nan_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  odometry_nan_duration_s: [0, 1.0e+9, "non-negative; 1e9 s: for the rest of the flight"]
  odometry_jump_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  odometry_jump_m: [-100, 100, "a relocalisation error within the 100 m a mission flies"]
  lidar_blackout_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  lidar_blackout_duration_s: [0, 1.0e+9, "non-negative; 1e9 s: for the rest of the flight"]
  imu_saturation_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  imu_saturation_duration_s: [0, 1.0e+9, "non-negative; 1e9 s: for the rest of the flight"]
  mpc_failure_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  mpc_failure_duration_s: [0, 1.0e+9, "non-negative; 1e9 s: for the rest of the flight"]
  rotor_loss_after_s: [-1.0e+9, 3600, "negative: off; a time within the 3600 s longest mission"]
  rotor_loss_index: [0, 3, "a quadrotor has rotors 0-3"]
  rotor_loss_thrust_ratio: [0, 1, "a fraction of the rotor's thrust (validate())"]
MissionParams:
  start_before_entry_m: [0, 100, "start point before the entry, at most 100 m"]
  goal_beyond_exit_m: [0, 100, "goal beyond the exit, at most 100 m"]
  takeoff_height_m: [0.01, 50, "CoM height at the start, within the 50 m section"]
  takeoff_speed_m_s: [0.01, 20, "mean climb speed, 1 cm/s to 20 m/s"]
  initial_free_half_width_m: [0, 5, "0-5 m declared clear around the take-off (validate())"]
  goal_free_half_width_m: [0, 5, "0-5 m declared clear around the goal beyond the exit (validate())"]
  exit_free_length_m: [0, 100, "0-100 m of the tube before its exit declared clear (validate())"]
  hover_time_s: [0, 3600, "hover at the goal, at most the 3600 s longest mission"]
  level_trim_s: [0, 30, "level-trim hover after the take-off, 0 = off; 30 s: a long ground-calibration-style hold"]
  land_speed_m_s: [0.01, 20, "peak descent speed, 1 cm/s to 20 m/s"]
  touchdown_speed_m_s: [0.01, 20, "floor contact slower than this is the touchdown (ArduPilot's LAND_SPEED is 0.5 m/s)"]
  goal_tolerance_m: [0.001, 100, "the goal is reached within this"]
  settle_tolerance_m: [0.001, 100, "take-off done within this distance, 1 mm to 100 m"]
  hold_timeout_s: [0.01, 3600, "hold longer than this lands; at most the longest mission"]
  max_duration_s: [1, 3600, "1 s to an hour of simulated flight (validate())"]
  geofence_margin_m: [0, 100, "beyond the geofence by more stops the flight"]
  collision_stop_margin_m: [-0.1, 0.2, "-0.1 to 0.2 m around the radius (validate()); the map is 5 cm voxels"]
  brake_decel_m_s2: [0.01, 100, "imminent-collision brake: 10 g at most"]
  no_passage_timeout_s: [0.01, 3600, "no traversable path for this long refuses the passage"]
  no_passage_backoff_m: [0, 1000, "look this far back along the flown path"]
  hold_clearance_m: [0, 10, "a good hold point's clearance beyond the radius"]
  back_off_speed_m_s: [0.01, 20, "peak speed of the back-off, 1 cm/s to 20 m/s"]
  refusal_hold_s: [0, 3600, "hold behind a refused passage, at most the longest mission"]
  crumb_spacing_m: [0.001, 100, "flown-path record; 1 mm over a 1 km flight is 1e6 crumbs"]
  land_target_above_floor_m: [0, 0.5, "0-0.5 m above floor contact (validate())"]
  emergency_duration_s: [0.01, 3600, "emergency descent, at most the longest mission"]
  odometry_timeout_s: [0.0001, 60, "watchdog: at least one sample period of the fastest stream"]
  imu_timeout_s: [0.0001, 60, "watchdog: 0.1 ms (a 10 kHz stream) to a minute"]
  rotor_speed_timeout_s: [0.0001, 60, "watchdog: 0.1 ms (a 10 kHz stream) to a minute"]
  mpc_fail_limit: [1, 100000, "consecutive failed MPC outputs before the fallback"]
  indi_fallback_timeout_s: [0.0001, 3600, "INDI in pass-through this long holds"]
  emergency_recovery_s: [0.001, 60, "healthy streams for 1 ms (one sample) to a minute leave the emergency"]
  odometry_jump_gate_m: [0.001, 100, "larger than the odometry noise (mm), smaller than a site"]
  imu_accel_range_m_s2: [1, 10000, "MEMS accelerometers: ±2 g to ±1000 g full scale"]
  imu_gyro_range_rad_s: [0.1, 1000, "MEMS gyros: ±125 °/s (2.2 rad/s) to ±4000 °/s (70 rad/s), with margin"]
  lidar_timeout_s: [0.001, 3600, "at least a scan period of the fastest LiDAR, at most the longest mission"]
TunnelGeofenceParams:
  approach_length_m: [0.01, 1000, "fenced zone before the entry, 1 cm to 1 km"]
  exit_length_m: [0.01, 1000, "fenced zone beyond the exit, 1 cm to 1 km"]
  zone_half_width_m: [0.01, 100, "half-width of the approach and exit zones, 1 cm to 100 m"]
  zone_height_m: [0.01, 100, "height of the zones above the tunnel floor, 1 cm to 100 m"]
  wall_margin_m: [0, 10, "the fence lies this far outside the walls, at most 10 m"]

# ---- the link ----------------------------------------------------------------------------------
ExternalVehicleParams:
  imu_queue_capacity: [1, 65536, "samples between two steps: 1 to 65536 (validate())"]
  rotor_speed_queue_capacity: [1, 65536, "samples between two steps: 1 to 65536 (validate())"]
  odometry_queue_capacity: [1, 65536, "samples between two steps: 1 to 65536 (validate())"]
  max_scan_points: [1, 1048576, "points of one scan: 1 to 2^20 (validate()); a 128-beam LiDAR gives ~2.6e5"]
  lidar_mount_position_B: [-5, 5, "on the body, within 5 m of the centre of mass"]
  max_future_stamp_s: [0, 10, "0-10 s of clock disagreement (validate())"]
CompanionLinkParams:
  vehicle_host: {chars: 253, why: "a host name is at most 253 characters (RFC 1035)"}
  vehicle_port: [1, 65535, "a UDP port number, 1-65535"]
  bind_host: {chars: 253, why: "a host name is at most 253 characters (RFC 1035)"}
  bind_port: [0, 65535, "a UDP port number (0: any free port)"]
  command_rate_hz: [1, 2000, "1 Hz to 2 kHz of rotor commands (validate()); ESCs update at most ~ 8 kHz"]
  telemetry_timeout_s: [0.001, 10, "1 ms to 10 s of silence before the link is lost (validate())"]
  command_max_telemetry_age_s: [0.001, 10, "1 ms to 10 s of telemetry silence before commands are withheld (validate())"]
  timesync_rate_hz: [0.1, 100, "TIMESYNC 0.1-100 Hz (validate())"]
  heartbeat_rate_hz: [0.1, 50, "MAVLink heartbeat 0.1-50 Hz (validate(); 1 Hz is the protocol's)"]
  attitude_rate_time_constant_s: [0.001, 1, "the FC rate loop's time constant, 1 ms to 1 s (validate())"]
  round_trip_capacity: [16, 4194304, "round trips kept, 16 to 2^22 (validate())"]
  realtime_priority: [0, 99, "the kernel's SCHED_FIFO range (validate())"]
  lidar_host: {chars: 253, why: "a host name is at most 253 characters (RFC 1035)"}
  lidar_port: [0, 65535, "a UDP port number (0: any free port)"]
  lidar_source_host: {chars: 253, why: "a host name is at most 253 characters (RFC 1035)"}
LivoxSdk2Params:
  mount_position_B: [-5, 5, "on the body, within 5 m of its origin (validate())"]
  mount_rpy_deg: [-360, 360, "one turn either way (validate())"]
  frame_rate_hz: [1, 100, "the Mid-360 offers 10-25 Hz frames; 1-100 Hz (validate())"]
  max_frame_points: [1, 1048576, "points of one frame: 1 to 2^20 (validate()); a Mid-360 frame at 10 Hz is 20 000"]
  max_clock_drift: [0, 0.01, "0 to 1 % of clock rate difference (validate()); crystals are ~1e-4"]
  clock_jump_s: [0.001, 3600, "1 ms to an hour of delay change before the mapping restarts (validate())"]
MavlinkSimVehicleParams:
  host: {chars: 253, why: "a host name is at most 253 characters (RFC 1035)"}
  port: [0, 65535, "a UDP port number (0: any free port)"]
  state_file: {chars: 4096, why: "the boot counter's file path, at most Linux's PATH_MAX"}
  livox_data_type: [1, 2, "the SDK2 Cartesian point types, 1 (32 bit) and 2 (16 bit) (validate())"]
  command_timeout_s: [0.001, 10, "DPC_TIMEOUT_MS of the script, 1 ms to 10 s (validate())"]
  touchdown_speed_m_s: [0, 10, "0-10 m/s (validate()); ArduCopter's land detector takes 1 m/s of climb rate"]
  touchdown_tilt_rad: [0, 1.5, "level to ~86° (validate()); ArduCopter's crash check is 30° (0.52 rad)"]
  imu_rate_hz: [1, 1000, "HIGHRES_IMU 1 Hz-1 kHz (validate()), at most the simulated IMU's rate"]
  attitude_rate_hz: [0.1, 100, "ATTITUDE 0.1-100 Hz (validate())"]
  heartbeat_rate_hz: [0.1, 50, "MAVLink heartbeat 0.1-50 Hz (validate(); 1 Hz is the protocol's)"]
  ack_every: [1, 1000, "one acknowledgement per 1-1000 commands (validate())"]
  max_peers: [1, 64, "1-64 peers answered (validate())"]
  peer_timeout_s: [0.1, 3600, "0.1 s to an hour before a silent peer is forgotten (validate())"]
  allow_unsigned_ids: {items: 64, range: [0, 16777215], why: "MAVLink 2 message ids are 24-bit"}
  hold_p_W: [-10000, 10000, "a hold point within the 10 km site"]
  hold_yaw_rad: [-7, 7, "a heading within about one turn either way (+-7 rad)"]
  ground_z_m: [-1000, 1000, "within 1 km of the origin's height"]
  max_catchup_steps: [1, 100000, "1 to 1e5 physics ticks after a stall (validate())"]
  param_list_skip_every: [0, 1000, "0 (none) to one PARAM_VALUE in 1000 left out (validate())"]
  max_body_rate_rad_s: [0.1, 50, "0.1-50 rad/s commanded body rate (validate())"]
  realtime_priority: [0, 99, "the kernel's SCHED_FIFO range (validate())"]
