# Per-joint tolerance of a trajectory (control_msgs, Jazzy/Kilted layout: no effort field).
# 0 = use the controller's default; -1 = no limit for this joint.
string name
float64 position      # rad (revolute) or m (prismatic)
float64 velocity      # rad/s or m/s
float64 acceleration  # rad/s^2 or m/s^2
