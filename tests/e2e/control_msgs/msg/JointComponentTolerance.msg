# Tolerance on one component of a multi-DOF joint (control_msgs, Jazzy/Kilted layout).
uint16 X_AXIS=1
uint16 Y_AXIS=2
uint16 Z_AXIS=3
uint16 TRANSLATION=4
uint16 ROTATION=5

string joint_name
uint16 component      # one of the constants above
float64 position      # m or rad
float64 velocity      # m/s or rad/s
float64 acceleration  # m/s^2 or rad/s^2
