//! Franka kinematics: robot models, forward kinematics, analytical inverse kinematics and the
//! tray trajectory -> joint trajectory conversion. (Being written; see issue 4.)
