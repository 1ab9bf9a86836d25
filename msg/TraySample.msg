# One planned sample of the tray motion. Translation is the progress of R (the tray's
# top-surface centre, where the object stands) along the task direction; rotation is the
# lean angle about the horizontal axis through R perpendicular to the direction
# (positive = leading edge down, i.e. leaning into forward acceleration).
float64 time_from_start   # s
float64 position          # m, progress p along the direction
float64 velocity          # m/s
float64 acceleration      # m/s^2
float64 jerk              # m/s^3, over the step starting here
float64 tilt              # rad, theta
float64 tilt_rate         # rad/s, omega
float64 tilt_acceleration # rad/s^2, alpha
float64 rotation_jerk     # rad/s^3, over the step starting here
