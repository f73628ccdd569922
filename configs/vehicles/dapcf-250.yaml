# The paper's vehicle (Table I) with the defaults of DESIGN §2 for what the paper leaves open.
# Field names are those of dapcf::VehicleParams; missing fields keep their defaults.
mass_kg: 1.05
inertia_kg_m2: [4.77e-3, 5.26e-3, 5.44e-3]
yaw_torque_coeff_m: 0.015          # k_t
motor_time_constant_s: 0.035       # sigma, first-order thrust lag
arm_length_m: 0.25                 # l of M_t (motor-to-motor diagonal)
thrust_coeff_N_per_rpm2: 1.51e-8   # k_n, T = k_n * rpm^2
rotor_drag_kg_s: [0.48, 0.50, 0.65]
rotor_thrust_min_N: 0.1
rotor_thrust_max_N: 8.0
yaw_rate_max_rad_s: 2.0
propeller_radius_m: 0.0635         # 5-inch propellers
rotor_plane_offset_m: 0.02
collision_radius_m: 0.195          # 0.39 m overall width
collision_height_m: 0.12
gravity_m_s2: 9.81
motor_model: thrust_lag            # or speed_lag (ESC-like, as RotorPy)
