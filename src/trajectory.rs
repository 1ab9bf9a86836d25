//! The tray trajectory: what every planner returns and what kinematics and the verifier read.

use nalgebra::{Unit, Vector3};
use serde::Serialize;

/// One sample of the tray's motion. Translation is the scalar progress `p` of R along the
/// task direction; rotation is the lean angle `theta` about the horizontal axis through R
/// perpendicular to the direction (positive = leading edge down).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TraySample {
    /// Time from start, s.
    pub t: f64,
    /// Progress along the direction, m.
    pub p: f64,
    /// Velocity along the direction, m/s.
    pub v: f64,
    /// Acceleration along the direction, m/s^2.
    pub a: f64,
    /// Translational jerk over the step that starts here, m/s^3.
    pub jerk: f64,
    /// Lean angle, rad.
    pub theta: f64,
    /// Lean rate, rad/s.
    pub omega: f64,
    /// Lean acceleration, rad/s^2.
    pub alpha: f64,
    /// Rotational jerk over the step that starts here, rad/s^3.
    pub rotation_jerk: f64,
}

/// A sampled tray trajectory along a straight line.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrayTrajectory {
    /// Sample period, s. Samples are at `t = i * sample_time`.
    pub sample_time: f64,
    /// Unit direction of travel in the robot base frame.
    pub direction: Unit<Vector3<f64>>,
    /// The samples, first at rest at `p = 0`, last at rest at the target.
    pub samples: Vec<TraySample>,
}

impl TrayTrajectory {
    /// Duration, s (time of the last sample).
    pub fn duration(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t)
    }

    /// Elevation of the direction above the horizontal, rad.
    pub fn elevation(&self) -> f64 {
        elevation_of(&self.direction)
    }

    /// Largest |theta|, rad.
    pub fn max_tilt(&self) -> f64 {
        self.samples.iter().fold(0.0, |m, s| m.max(s.theta.abs()))
    }

    /// Horizontal unit vector along the direction of travel (`x` of the transport plane).
    pub fn horizontal_direction(&self) -> Unit<Vector3<f64>> {
        horizontal_of(&self.direction)
    }

    /// The tilt axis in the base frame: horizontal, perpendicular to the direction,
    /// `z x d_h`. A positive rotation by theta about it tips the normal towards travel.
    pub fn tilt_axis(&self) -> Unit<Vector3<f64>> {
        Unit::new_normalize(Vector3::z().cross(&self.horizontal_direction()))
    }
}

/// Elevation of a direction above the horizontal plane, rad.
pub fn elevation_of(direction: &Unit<Vector3<f64>>) -> f64 {
    direction.z.clamp(-1.0, 1.0).asin()
}

/// The horizontal part of a direction, normalised. Directions within the planner's
/// elevation limit always have one.
pub fn horizontal_of(direction: &Unit<Vector3<f64>>) -> Unit<Vector3<f64>> {
    Unit::new_normalize(Vector3::new(direction.x, direction.y, 0.0))
}

/// Sets each sample's translational and rotational jerk from the next sample (0 at the last):
/// the jerks of piecewise-linear acceleration between samples.
pub fn fill_jerks(samples: &mut [TraySample], sample_time: f64) {
    let n = samples.len();
    for i in 0..n {
        let (jerk, rotation_jerk) = match samples.get(i + 1) {
            Some(next) => ((next.a - samples[i].a) / sample_time, (next.alpha - samples[i].alpha) / sample_time),
            None => (0.0, 0.0),
        };
        samples[i].jerk = jerk;
        samples[i].rotation_jerk = rotation_jerk;
    }
}
