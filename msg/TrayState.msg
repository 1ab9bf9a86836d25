# The tray at one instant, in the robot base frame. SI units and radians.
std_msgs/Header header         # stamp; frame_id = the robot base frame (e.g. fr3_link0)
geometry_msgs/Pose pose        # pose of R, the tray's top-surface centre (m, unit quaternion)
geometry_msgs/Twist twist      # linear velocity of R (m/s) and angular velocity (rad/s)
geometry_msgs/Accel accel      # linear acceleration of R (m/s^2) and angular acceleration (rad/s^2)
float64 tilt                   # rad, angle between the tray normal and the vertical
float64 progress               # m, distance along the planned direction (preview; on a path: arc length travelled), else 0
string source                  # "preview" (planned motion played back) or "joint_states" (FK of measurements)
float64 pressure_center_x      # m, the object's centre of pressure relative to R, 2-D, in the tray's
float64 pressure_center_y      # axes (as tray_transport/msg/ObjectState's pressure_center_x / _y)
