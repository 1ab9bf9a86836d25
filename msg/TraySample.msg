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
# The same sample in 3-D, base frame (lines and paths alike). On a path the scalar fields above
# are: position = arc length travelled along the path, velocity = speed, acceleration = its rate
# (tangential acceleration), jerk = the rate of that over the step starting here; tilt, tilt_rate,
# tilt_acceleration, rotation_jerk = the norms of the tilt vector and of its 1st, 2nd and 3rd
# time derivatives (what the tray limits bound on a path). On a line they are as described above.
geometry_msgs/Point center_position            # m, position of R
geometry_msgs/Vector3 center_velocity          # m/s, velocity of R
geometry_msgs/Vector3 center_acceleration      # m/s^2, acceleration of R
geometry_msgs/Vector3 tilt_vector              # rad, tilt vector phi = (phi_x, phi_y, 0): the tray's
                                               # orientation is exp([phi]x) times its (level) start
                                               # orientation; |phi| = angle of the tray normal from vertical
geometry_msgs/Vector3 tilt_vector_rate         # rad/s, d phi / dt (not the angular velocity when the axis turns)
geometry_msgs/Vector3 tilt_vector_acceleration # rad/s^2, d2 phi / dt2
