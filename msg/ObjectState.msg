# The object on the tray at one instant, assuming it moves with the tray. SI units.
std_msgs/Header header            # stamp; frame_id = the robot base frame
string object_id                  # configured object id
geometry_msgs/Pose pose           # pose of the object's centre of mass (m, unit quaternion)
float64 pressure_center_offset    # m, s: centre of pressure along the tray tangent (positive = towards travel)
float64 pressure_center_limit     # m, r0 of the object
float64 tipping_margin            # m, r0 - |s| (negative = predicted to tip)
float64 friction_use              # |F_t| / (mu F_n): below 1 the object does not slide
float64 normal_force              # N, contact normal force (negative = lift-off)
bool stable                       # F_n > 0 and |s| <= r0 and |F_t| <= mu F_n
float64 pressure_center_x         # m, centre of pressure relative to R in the tray's plane, 2-D (lines and
float64 pressure_center_y         # paths): along the tray's axes Q e_x, Q e_y (Q = the swing of the vertical
                                  # to the tray normal; base x and y when level). |(x, y)| <= r0 = upright
