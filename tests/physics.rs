//! The closed-form acceleration bounds against the vector model, over random objects and states.

mod support;

use support::rng::Lcg;
use tray_transport::physics::{acceleration_bounds, contact_state, ObjectModel, TrayMotion};

fn obj(h: f64, r: f64, r0: f64, mu: f64) -> ObjectModel {
    ObjectModel { height: h, radius: r, mass: 0.1, friction: mu, pressure_center_offset: r0 }
}

#[test]
fn closed_form_matches_the_vector_model_at_and_beyond_the_bounds() {
    let mut rng = Lcg(7);
    for _ in 0..20_000 {
        let h = rng.range(0.05, 0.4);
        let r = rng.range(0.005, 0.05);
        let o = obj(h, r, rng.range(0.1, 1.0) * r, rng.range(0.05, 1.0));
        let phi = rng.range(-0.8, 0.8);
        let (th, w, al) = (rng.range(-0.3, 0.3), rng.range(-2.5, 2.5), rng.range(-9.0, 9.0));
        let state = |a: f64| contact_state(&o, &TrayMotion::along(phi, a, th, w, al));
        match acceleration_bounds(&o, phi, th, w, al) {
            Some(b) => {
                // A bound can be infinite when pushing along a steep direction presses the
                // object into the tray; then check a large finite value instead.
                let lo = if b.lower.is_finite() { b.lower } else { b.upper.min(0.0) - 100.0 };
                let hi = if b.upper.is_finite() { b.upper } else { b.lower.max(0.0) + 100.0 };
                for a in [lo, hi, 0.5 * (lo + hi)] {
                    assert!(state(a).is_stable(&o, 1e-9), "a={a} inside {b:?} must be stable");
                }
                let eps = 1e-6 * (1.0 + hi.abs().max(lo.abs()));
                if b.upper.is_finite() {
                    assert!(!state(b.upper + eps).is_stable(&o, 0.0), "just above the upper bound is unstable");
                }
                if b.lower.is_finite() {
                    assert!(!state(b.lower - eps).is_stable(&o, 0.0), "just below the lower bound is unstable");
                }
            }
            None => {
                for i in -200..=200 {
                    assert!(!state(i as f64 * 0.25).is_stable(&o, 0.0));
                }
            }
        }
    }
}

