//! Tray motion limits.

use serde::{Deserialize, Serialize};

/// Limits on the tray's motion (paper Sec. V-A names in brackets). All must be positive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionLimits {
    /// Translational jerk [j_max], m/s^3.
    pub jerk_max: f64,
    /// Translational acceleration [a_max], m/s^2.
    pub acceleration_max: f64,
    /// Translational velocity [v_max], m/s.
    pub velocity_max: f64,
    /// Rotational jerk [j_rm], rad/s^3.
    pub rotation_jerk_max: f64,
    /// Rotational acceleration [alpha_rm], rad/s^2.
    pub rotation_acceleration_max: f64,
    /// Rotational velocity [omega_rm], rad/s.
    pub rotation_velocity_max: f64,
    /// Tilt [theta_max], rad (at most 1.0).
    pub tilt_max: f64,
}

impl Default for MotionLimits {
    /// The paper's experiment (Sec. V-A) with theta_max = 0.2 rad.
    fn default() -> Self {
        MotionLimits {
            jerk_max: 6500.0,
            acceleration_max: 13.0,
            velocity_max: 0.6,
            rotation_jerk_max: 4500.0,
            rotation_acceleration_max: 9.0,
            rotation_velocity_max: 2.5,
            tilt_max: 0.2,
        }
    }
}

/// A limit that is not a positive finite number (or is out of range).
#[derive(Debug, Clone, PartialEq)]
pub struct LimitError {
    /// The field, e.g. `velocity_max`.
    pub field: &'static str,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for LimitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "limit {}: {}", self.field, self.message)
    }
}

impl std::error::Error for LimitError {}

impl MotionLimits {
    /// The limits as (name, value, unit), in declaration order.
    pub fn fields(&self) -> [(&'static str, f64, &'static str); 7] {
        [
            ("jerk_max", self.jerk_max, "m/s^3"),
            ("acceleration_max", self.acceleration_max, "m/s^2"),
            ("velocity_max", self.velocity_max, "m/s"),
            ("rotation_jerk_max", self.rotation_jerk_max, "rad/s^3"),
            ("rotation_acceleration_max", self.rotation_acceleration_max, "rad/s^2"),
            ("rotation_velocity_max", self.rotation_velocity_max, "rad/s"),
            ("tilt_max", self.tilt_max, "rad"),
        ]
    }

    /// Every limit positive and finite; `tilt_max <= 1 rad`.
    pub fn validate(&self) -> Result<(), LimitError> {
        for (field, value, unit) in self.fields() {
            if !(value.is_finite() && value > 0.0) {
                return Err(LimitError { field, message: format!("must be a positive finite number of {unit}, got {value}") });
            }
        }
        if self.tilt_max > 1.0 {
            return Err(LimitError { field: "tilt_max", message: format!("must be at most 1 rad, got {}", self.tilt_max) });
        }
        Ok(())
    }
}

/// Largest accepted sample time, s.
pub const SAMPLE_TIME_MAX: f64 = 0.1;
/// Smallest accepted sample time, s.
pub const SAMPLE_TIME_MIN: f64 = 1e-5;

/// Sample time must lie in `[1e-5 s, 0.1 s]`.
pub fn validate_sample_time(sample_time: f64) -> Result<(), LimitError> {
    if sample_time.is_finite() && (SAMPLE_TIME_MIN..=SAMPLE_TIME_MAX).contains(&sample_time) {
        Ok(())
    } else {
        Err(LimitError {
            field: "sample_time",
            message: format!("must lie in [{SAMPLE_TIME_MIN} s, {SAMPLE_TIME_MAX} s], got {sample_time}"),
        })
    }
}
