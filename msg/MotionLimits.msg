# Tray motion limits (paper Sec. V-A names in brackets). All must be positive.
float64 jerk_max                    # m/s^3, translational jerk [j_max]
float64 acceleration_max            # m/s^2, translational acceleration [a_max]
float64 velocity_max                # m/s, translational velocity [v_max]
float64 rotation_jerk_max           # rad/s^3, rotational jerk [j_rm]
float64 rotation_acceleration_max   # rad/s^2, rotational acceleration [alpha_rm]
float64 rotation_velocity_max       # rad/s, rotational velocity [omega_rm]
float64 tilt_max                    # rad, tray tilt [theta_max], at most 1
