//! The tray's rotation as a jerk-limited S-curve (paper Eq. 11-17).
