//! From a transport request to a checked joint trajectory: the one call the ROS node and the
//! CLI share. (Being written.)
