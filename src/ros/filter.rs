//! Velocity and acceleration of the tray from measured poses: a Savitzky-Golay filter
//! (least-squares quadratic over a sliding window), on the samples' own time stamps so jitter
//! and dropped `/joint_states` messages do not bias it.
//!
//! Each estimate fits `y(tau) = a + b tau + c tau^2` to the window's positions and rotation
//! vectors (relative to the centre sample's pose, so rotations stay small) and is evaluated at
//! the **centre** of the window, where the quadratic SG filter is unbiased for motions with
//! constant jerk up to the cubic term. Hence:
//!
//! - **delay**: half the window, `(N - 1) / 2` samples: 10 ms for the default N = 21 at 1 kHz
//!   (2.5 ms at 250 Hz with N = 21 would be 40 ms: pick N for the rate, see the config).
//! - **noise** (uniform spacing h, white position noise sigma): velocity
//!   `sigma * sqrt(12 / (N (N^2 - 1))) / h`, acceleration
//!   `sigma * sqrt(720 / (N (N^2 - 1) (N^2 - 4))) / h^2`; N = 21, h = 1 ms: 36 sigma /s and
//!   1.3e4 sigma /s^2, i.e. 0.013 m/s^2 for sigma = 1 um (FR3 encoders, ~0.8 m lever).
//!   A plain second difference at 1 kHz would give 2.4e6 sigma /s^2 = 2.4 m/s^2.
//! - **bias**: a quadratic fit flattens acceleration peaks shorter than the window; with the
//!   planner's jerk limits (6500 m/s^3) the acceleration changes by at most ~0.07 m/s^2 per ms,
//!   so N = 21 follows the planned profile within a few percent outside the jerk phases.

use std::collections::VecDeque;

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// The filtered motion at the window centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Time of the estimate (the centre sample's stamp), s.
    pub time: f64,
    /// Latest sample time minus `time`, s.
    pub delay: f64,
    /// Pose at the centre (as measured).
    pub pose: Isometry3<f64>,
    /// Linear velocity, m/s.
    pub linear_velocity: Vector3<f64>,
    /// Angular velocity (base frame), rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Linear acceleration, m/s^2.
    pub linear_acceleration: Vector3<f64>,
    /// Angular acceleration, rad/s^2.
    pub angular_acceleration: Vector3<f64>,
}

/// A sliding-window Savitzky-Golay (quadratic) estimator of pose derivatives.
#[derive(Debug, Clone)]
pub struct PoseFilter {
    window: usize,
    max_gap: f64,
    samples: VecDeque<(f64, Isometry3<f64>)>,
}

impl PoseFilter {
    /// A filter over `window` samples (odd, >= 5) spanning at most `max_gap` s; a gap over
    /// `max_gap` s restarts it.
    pub fn new(window: usize, max_gap: f64) -> PoseFilter {
        let window = window.max(5) | 1;
        PoseFilter { window, max_gap, samples: VecDeque::with_capacity(window + 1) }
    }

    /// Samples in the window.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// True before the first sample.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Adds a sample at time `t` (s). Out-of-order samples and gaps restart the window.
    pub fn push(&mut self, t: f64, pose: Isometry3<f64>) {
        if let Some(&(last, _)) = self.samples.back() {
            if t.is_nan() || t <= last || t - last > self.max_gap {
                self.samples.clear();
            }
        }
        self.samples.push_back((t, pose));
        // At most `window` samples, spanning at most `max_gap` (a slow publisher must not make
        // the estimate lag by `window` of its periods).
        while self.samples.len() > self.window || self.samples.front().is_some_and(|&(t0, _)| t - t0 > self.max_gap) {
            self.samples.pop_front();
        }
    }

    /// The estimate at the window centre; derivatives are zero until 3 samples (velocity only
    /// until 5, so a fresh window does not report a noisy acceleration).
    pub fn estimate(&self) -> Option<Estimate> {
        let n = self.samples.len();
        let &(t_last, _) = self.samples.back()?;
        let c = n / 2;
        let (tc, pc) = self.samples[c];
        let mut est = Estimate {
            time: tc,
            delay: t_last - tc,
            pose: pc,
            linear_velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            linear_acceleration: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
        };
        if n < 3 {
            return Some(est);
        }
        // Normal equations of the quadratic fit, shared by the six components.
        let mut m = Matrix3::zeros();
        let mut rhs = [Vector3::zeros(); 6];
        let rc_inv = pc.rotation.inverse();
        for &(t, pose) in &self.samples {
            let tau = t - tc;
            let basis = Vector3::new(1.0, tau, tau * tau);
            m += basis * basis.transpose();
            let dp = pose.translation.vector - pc.translation.vector;
            let dr = (pose.rotation * rc_inv).scaled_axis();
            for k in 0..3 {
                rhs[k] += basis * dp[k];
                rhs[3 + k] += basis * dr[k];
            }
        }
        let Some(inv) = m.try_inverse() else { return Some(est) };
        let coef: Vec<Vector3<f64>> = rhs.iter().map(|r| inv * r).collect();
        let d1 = |k: usize| coef[k][1];
        let d2 = |k: usize| 2.0 * coef[k][2];
        est.linear_velocity = Vector3::new(d1(0), d1(1), d1(2));
        est.angular_velocity = Vector3::new(d1(3), d1(4), d1(5));
        if n >= 5 {
            est.linear_acceleration = Vector3::new(d2(0), d2(1), d2(2));
            est.angular_acceleration = Vector3::new(d2(3), d2(4), d2(5));
        }
        // The fitted value at the centre smooths the pose too.
        let offset = Vector3::new(coef[0][0], coef[1][0], coef[2][0]);
        let rot = UnitQuaternion::from_scaled_axis(Vector3::new(coef[3][0], coef[4][0], coef[5][0]));
        est.pose = Isometry3::from_parts(Translation3::from(pc.translation.vector + offset), rot * pc.rotation);
        Some(est)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose_at(t: f64) -> Isometry3<f64> {
        // x = 0.5 t^2 * 2 (a = 2 m/s^2), tilt about y: 0.3 t^2 (alpha = 0.6 rad/s^2).
        Isometry3::from_parts(
            Translation3::new(t * t, 0.1 * t, 0.4),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3 * t * t),
        )
    }

    #[test]
    fn recovers_velocity_and_acceleration_of_a_quadratic_motion() {
        let mut f = PoseFilter::new(21, 0.1);
        for i in 0..40 {
            f.push(i as f64 * 1e-3, pose_at(i as f64 * 1e-3));
        }
        let e = f.estimate().unwrap();
        assert!((e.delay - 0.010).abs() < 1e-9, "delay {}", e.delay);
        let t = e.time;
        assert!((e.linear_velocity - Vector3::new(2.0 * t, 0.1, 0.0)).norm() < 1e-6, "{:?}", e.linear_velocity);
        assert!((e.linear_acceleration - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-4, "{:?}", e.linear_acceleration);
        assert!((e.angular_velocity.y - 0.6 * t).abs() < 1e-6);
        assert!((e.angular_acceleration.y - 0.6).abs() < 1e-3, "{:?}", e.angular_acceleration);
    }

    #[test]
    fn noise_is_attenuated_as_documented() {
        // Deterministic pseudo-noise of +-1 um on x at rest.
        let mut f = PoseFilter::new(21, 0.1);
        let mut worst: f64 = 0.0;
        let mut state: u64 = 12345;
        for i in 0..500 {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let noise = ((state >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 2e-6;
            f.push(i as f64 * 1e-3, Isometry3::translation(0.5 + noise, 0.0, 0.4));
            if f.len() == 21 {
                worst = worst.max(f.estimate().unwrap().linear_acceleration.norm());
            }
        }
        assert!(worst < 0.1, "worst acceleration from 1 um noise: {worst}");
    }

    #[test]
    fn gaps_and_reordering_restart_the_window() {
        let mut f = PoseFilter::new(5, 0.05);
        for i in 0..5 {
            f.push(i as f64 * 1e-3, pose_at(0.0));
        }
        f.push(1.0, pose_at(0.0));
        assert_eq!(f.len(), 1);
        f.push(0.5, pose_at(0.0));
        assert_eq!(f.len(), 1);
        // A slow publisher (every 40 ms): the window spans at most 50 ms.
        for i in 1..10 {
            f.push(0.5 + i as f64 * 0.04, pose_at(0.0));
        }
        assert_eq!(f.len(), 2);
        let e = f.estimate().unwrap();
        assert_eq!(e.linear_velocity, Vector3::zeros());
    }
}
