//! The sampling planner (paper Sec. IV-A, Alg. 1, cases A-D), on the corrected physics.
//!
//! 1. **Rotation first.** The tray's tilt follows a rest-to-rest jerk-limited S-curve ramp
//!    (`RotationRamp`): tilt forward into the motion, brake the rotation, hold the peak tilt.
//! 2. **Translation from the model.** At every sample of the ramp the translational
//!    acceleration is the largest the object tolerates in that rotation state
//!    ([`acceleration_bounds`]'s upper end: centre of pressure at the r0 edge), within a_max
//!    and j_max. Because the same ramp is later played backwards and point-mirrored for the
//!    deceleration, the bound used is the intersection of the bounds of all four uses
//!    (identical for a horizontal direction).
//! 3. **Cases.** Ramps are tried by increasing peak tilt (the order of Alg. 1) until one of
//!    the paper's stop conditions holds:
//!    - Case A: `4 t_a v_ta >= p_t` (the distance is covered without constant phases);
//!    - Case C: `2 v_ta + dip >= v_max` (top speed reached; `dip` is the backward velocity of
//!      the start, which the mirrored ramp turns into an overshoot above the top speed);
//!    - Case B / D: `a_ta >= a_max`, or the tilt limit theta_max (or omega_rm) ends the ramp
//!      family: a constant-acceleration phase at the peak tilt follows, without (B) or with
//!      (D) a cruise at the top speed. The paper names only a_max here; with its limits
//!      (a_max = 13 m/s^2) it is theta_max that ends the ramps, which the paper's Table I shows.
//! 4. **Exact end.** Phase lengths are whole samples, so the distance is met exactly by
//!    easing the ramp's acceleration towards zero by a factor `lambda` in `[0, 1]`
//!    (`a = a_hi + lambda (a_0 - a_hi)`, `a_0` the feasible acceleration closest to zero):
//!    every such acceleration is inside the stable interval, and the distance decreases
//!    monotonically in `lambda`, so a root solve lands on `p_t` to rounding.
//!
//! The whole trajectory is then accel phase (ramp, constant phase, ramp backwards), cruise,
//! and the point mirror of the accel phase, so it ends exactly at `p_t` at rest and level.
//!
//! **Backward start.** Starting to tilt forward needs a brief *backward* acceleration (the
//! tilt acceleration's inertia term pushes the centre of pressure back), so the tray first
//! moves back by a few millimetres and, mirrored, overshoots the target by as much before
//! settling. [`PlanOptions::forbid_backward_motion`](crate::PlanOptions::forbid_backward_motion) softens the rotation
//! start (a smaller alpha_rm) until no backward motion is needed.

use super::rotation_profile::{RampFamily, RotationRamp, RotationState};
use super::Case;
use crate::error::Error;
use crate::problem::{MotionLimits, Problem};
use crate::physics::acceleration_bounds;
use crate::trajectory::{fill_jerks, TraySample, TrayTrajectory};

/// Plans the point-to-point tray trajectory; returns it with the case taken (not verified:
/// [`crate::planning::plan`] verifies).
pub fn plan(problem: &Problem) -> Result<(TrayTrajectory, Case), Error> {
    problem.validate()?;
    plan_valid(problem)
}

/// [`plan`] for a problem already validated.
pub(crate) fn plan_valid(problem: &Problem) -> Result<(TrayTrajectory, Case), Error> {
    if problem.options.forbid_backward_motion {
        return forward_only(problem, |l| plan_with_limits(problem, l), |(t, _)| never_backward(&t.samples));
    }
    plan_with_limits(problem, &problem.limits)
}

/// Bisects the rotation acceleration limit for the fastest result with no backward motion:
/// `run` plans with the given limits, `forward` tells whether the result never moves back.
fn forward_only<T>(
    problem: &Problem,
    run: impl Fn(&MotionLimits) -> Result<T, Error>,
    forward: impl Fn(&T) -> bool,
) -> Result<T, Error> {
    forward_only_from(problem, run, forward, &mut None)
}

/// The cells of [`forward_only`]'s bisection: it halves `[0, 1]` (shares of the rotation
/// acceleration limit) until the interval is narrower than 1e-3, so it ends in one of
/// `FORWARD_CELLS` dyadic cells `[k, k + 1] / FORWARD_CELLS`, at its lower end.
const FORWARD_CELLS: u32 = 1024;

/// Where an earlier [`forward_only`] ended: the cell `k` (see `FORWARD_CELLS`), a start for
/// the next search of a run of similar problems.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ForwardBracket(u32);

/// [`forward_only`], searching from where an earlier one ended (`bracket`, updated). The
/// bisection ends in the cell `k` with `k` planned forward and `k + 1` not (the change from
/// forward to backward; the limit itself is cell `FORWARD_CELLS`), and that cell is unique
/// when forwardness falls monotonically with the limit, which the bisection assumes too. So
/// from an earlier cell the search gallops up or down to a change and bisects between: two
/// plans when the cell is the same, a few more when it moved, instead of about eleven.
fn forward_only_from<T>(
    problem: &Problem,
    run: impl Fn(&MotionLimits) -> Result<T, Error>,
    forward: impl Fn(&T) -> bool,
    bracket: &mut Option<ForwardBracket>,
) -> Result<T, Error> {
    let alpha_rm = problem.limits.rotation_acceleration_max;
    let with = |share: f64| MotionLimits { rotation_acceleration_max: share * alpha_rm, ..problem.limits };
    if let Some(ForwardBracket(k0)) = *bracket {
        // Some(plan) when cell k plans forward (the limit itself at FORWARD_CELLS).
        let at = |k: u32| run(&with(f64::from(k) / f64::from(FORWARD_CELLS))).ok().filter(|p| forward(p));
        let k0 = k0.clamp(1, FORWARD_CELLS - 1);
        // (t, plan at t): forward; u: not forward (or past the limit); t < u.
        let (mut t, mut best, mut u) = match at(k0) {
            Some(p) => {
                let (mut t, mut best, mut step) = (k0, p, 1);
                loop {
                    let k = (t + step).min(FORWARD_CELLS);
                    match at(k) {
                        Some(p) if k == FORWARD_CELLS => return Ok(p),
                        Some(p) => (t, best) = (k, p),
                        None => break (t, best, k),
                    }
                    step *= 2;
                }
            }
            None => {
                let (mut u, mut step) = (k0, 1);
                loop {
                    if u == 1 {
                        return Err(Error::Infeasible("no rotation start avoids backward motion".into()));
                    }
                    let k = u.saturating_sub(step).max(1);
                    match at(k) {
                        Some(p) => break (k, p, u),
                        None => u = k,
                    }
                    step *= 2;
                }
            }
        };
        while u - t > 1 {
            let m = (t + u) / 2;
            match at(m) {
                Some(p) => (t, best) = (m, p),
                None => u = m,
            }
        }
        *bracket = Some(ForwardBracket(t));
        return Ok(best);
    }
    let full = run(&problem.limits)?;
    if forward(&full) {
        return Ok(full);
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut best = None;
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        match run(&with(mid)) {
            Ok(p) if forward(&p) => {
                lo = mid;
                best = Some(p);
            }
            _ => hi = mid,
        }
        if hi - lo < 1e-3 {
            break;
        }
    }
    if best.is_some() {
        *bracket = Some(ForwardBracket((lo * f64::from(FORWARD_CELLS)) as u32));
    }
    best.ok_or_else(|| Error::Infeasible("no rotation start avoids backward motion".into()))
}

/// [`plan_valid`] with backward motion forbidden (whatever the problem's option), reusing and
/// updating `bracket` (see [`forward_only_from`]): for a run of plans that differ only in
/// `v_max` or the distance.
pub(crate) fn plan_forward_from(problem: &Problem, bracket: &mut Option<ForwardBracket>) -> Result<TrayTrajectory, Error> {
    problem.validate()?;
    forward_only_from(problem, |l| plan_with_limits(problem, l), |(t, _)| never_backward(&t.samples), bracket).map(|(t, _)| t)
}

fn never_backward(samples: &[TraySample]) -> bool {
    samples.iter().all(|s| s.v >= -1e-12)
}

/// The acceleration bounds along one rotation ramp.
struct RampBounds {
    rotation: Vec<RotationState>,
    /// Largest allowed acceleration at each sample (all four uses of the ramp), m/s^2.
    upper: Vec<f64>,
    /// Smallest allowed acceleration, m/s^2.
    lower: Vec<f64>,
}

/// What the translation along one ramp reaches for one easing factor.
#[derive(Debug, Clone, Copy)]
struct RampMotion {
    /// Velocity at the ramp end, v_ta, m/s.
    v_end: f64,
    /// Acceleration at the ramp end, a_ta, m/s^2.
    a_end: f64,
    /// Largest backward velocity during the ramp (>= 0), m/s.
    dip: f64,
}

struct Planner<'a> {
    problem: &'a Problem,
    limits: MotionLimits,
    ts: f64,
}

impl Planner<'_> {
    fn bounds(&self, ramp: &RotationRamp) -> Option<RampBounds> {
        let object = &self.problem.object;
        let phi = self.problem.task.elevation();
        let rotation = ramp.samples();
        let mut upper = Vec::with_capacity(rotation.len());
        let mut lower = Vec::with_capacity(rotation.len());
        for r in &rotation {
            let b = acceleration_bounds(object, phi, r.theta, r.omega, r.alpha)?;
            let (mut lo, mut hi) = (b.lower, b.upper);
            if phi != 0.0 {
                // Mirrored use in the deceleration: state (-a, -theta, omega, -alpha).
                let m = acceleration_bounds(object, phi, -r.theta, r.omega, -r.alpha)?;
                lo = lo.max(-m.upper);
                hi = hi.min(-m.lower);
            }
            let a_max = self.limits.acceleration_max;
            lo = lo.max(-a_max);
            hi = hi.min(a_max);
            if lo > hi {
                return None;
            }
            upper.push(hi);
            lower.push(lo);
        }
        // Backward pass: narrow each interval to what the jerk limit can still follow into the
        // next one, so the forward pass never runs into a bound it cannot reach (and the
        // acceleration does not spike where the bound moves faster than j_max allows).
        let dj = self.limits.jerk_max * self.ts;
        for i in (0..upper.len() - 1).rev() {
            upper[i] = upper[i].min(upper[i + 1] + dj);
            lower[i] = lower[i].max(lower[i + 1] - dj);
            if lower[i] > upper[i] {
                return None;
            }
        }
        // The ramp starts at rest: a = 0 must be allowed at the first sample.
        if lower[0] > 0.0 || upper[0] < 0.0 {
            return None;
        }
        Some(RampBounds { rotation, upper, lower })
    }

    /// The ramp's accelerations for easing factor `lambda`, written into `out`.
    /// `None` when the jerk limit cannot follow the stability bounds.
    fn motion(&self, b: &RampBounds, lambda: f64, out: &mut Vec<f64>) -> Option<RampMotion> {
        let ts = self.ts;
        let dj = self.limits.jerk_max * ts;
        out.clear();
        out.push(0.0);
        let (mut a_prev, mut v, mut v_min) = (0.0f64, 0.0f64, 0.0f64);
        for i in 1..b.upper.len() {
            let (lo, hi) = (b.lower[i], b.upper[i]);
            let zero = 0.0f64.clamp(lo, hi);
            let a = (hi + lambda * (zero - hi)).clamp(a_prev - dj, a_prev + dj);
            if a > hi + 1e-12 || a < lo - 1e-12 {
                return None;
            }
            v += 0.5 * (a_prev + a) * ts;
            v_min = v_min.min(v);
            out.push(a);
            a_prev = a;
        }
        Some(RampMotion { v_end: v, a_end: a_prev, dip: -v_min })
    }
}

/// The shape of the whole trajectory around one ramp.
#[derive(Debug, Clone, Copy)]
struct Shape {
    /// Steps of the ramp, m.
    ramp_steps: usize,
    /// Steps of constant acceleration.
    constant_steps: usize,
    /// Steps of cruise.
    cruise_steps: usize,
}

impl Shape {
    fn top_speed(&self, m: &RampMotion, ts: f64) -> f64 {
        2.0 * m.v_end + m.a_end * self.constant_steps as f64 * ts
    }
    fn distance(&self, m: &RampMotion, ts: f64) -> f64 {
        let steps = 2 * self.ramp_steps + self.constant_steps + self.cruise_steps;
        self.top_speed(m, ts) * steps as f64 * ts
    }
}

/// Finds `lambda` in [0, 1] with `f(lambda) = 0` for a decreasing `f` with `f(0) >= 0`
/// (Illinois false position, falling back to bisection).
fn solve_decreasing(mut f: impl FnMut(f64) -> Option<f64>, f0: f64) -> Option<f64> {
    if f0 <= 0.0 {
        return Some(0.0);
    }
    let (mut a, mut fa) = (0.0, f0);
    let (mut b, mut fb) = (1.0, f(1.0)?);
    if fb > 0.0 {
        return None;
    }
    let mut side = 0;
    for _ in 0..200 {
        let mut c = (a * fb - b * fa) / (fb - fa);
        if !(c > a && c < b) {
            c = 0.5 * (a + b);
        }
        let fc = f(c)?;
        if fc == 0.0 || (b - a) < 1e-16 {
            return Some(c);
        }
        if fc > 0.0 {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        } else {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        }
        if fa.abs() < 1e-15 {
            return Some(a);
        }
        if fb.abs() < 1e-15 && fb <= 0.0 {
            return Some(b);
        }
    }
    Some(b)
}

/// What the search stops at: covering the task distance (a full plan), or reaching a speed
/// (only the acceleration phase, for comparison with the DP planner, paper Fig. 4).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Objective {
    Distance,
    Speed(f64),
}

/// The acceleration phase alone: from rest, level, to a top speed, level, no rotation.
#[derive(Debug, Clone, PartialEq)]
pub struct AccelerationPhase {
    /// Samples at `t = i t_s`, the last one at the top speed with `a = theta = omega = 0`.
    pub samples: Vec<TraySample>,
    /// Speed at the end of the phase, m/s (= `v_target`).
    pub end_speed: f64,
    /// Largest speed during the phase, m/s: `v_target` plus the backward dip of the start,
    /// which the ramp played backwards turns into an overshoot (see the module docs).
    pub peak_speed: f64,
    /// The shape: [`Case::C`] (ramp only) or [`Case::D`] (with a constant-acceleration phase).
    pub case: Case,
}

impl AccelerationPhase {
    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.samples.last().map_or(0.0, |s| s.t)
    }
}

/// The sampling planner's fastest acceleration phase from rest to the speed `v_target` (m/s),
/// level at both ends, within all limits (v_max included).
pub fn acceleration_phase(problem: &Problem, v_target: f64) -> Result<AccelerationPhase, Error> {
    problem.validate()?;
    if !(v_target.is_finite() && v_target > 0.0 && v_target <= problem.limits.velocity_max) {
        return Err(Error::input("v_target", format!("must lie in (0, velocity_max = {} m/s], got {v_target}", problem.limits.velocity_max)));
    }
    let run = |limits: &MotionLimits| search(problem, limits, Objective::Speed(v_target));
    let found = if problem.options.forbid_backward_motion {
        forward_only(problem, run, |f| never_backward(&f.phase))?
    } else {
        run(&problem.limits)?
    };
    let end_speed = found.phase.last().map_or(0.0, |s| s.v);
    Ok(AccelerationPhase { samples: found.phase, end_speed, peak_speed: found.peak, case: found.case })
}

fn plan_with_limits(problem: &Problem, limits: &MotionLimits) -> Result<(TrayTrajectory, Case), Error> {
    let found = search(problem, limits, Objective::Distance)?;
    Ok((assemble(problem, found.phase, found.cruise_steps), found.case))
}

/// What [`search`] finds.
struct Found {
    /// The acceleration phase, p and v integrated.
    phase: Vec<TraySample>,
    /// Cruise samples between the acceleration phase and its mirror.
    cruise_steps: usize,
    case: Case,
    /// Largest speed, m/s.
    peak: f64,
}

/// Finds the ramp and shape for the objective.
fn search(problem: &Problem, limits: &MotionLimits, objective: Objective) -> Result<Found, Error> {
    let ts = problem.sample_time;
    let p_t = match objective {
        Objective::Distance => problem.task.distance,
        Objective::Speed(_) => f64::INFINITY,
    };
    let v_max = limits.velocity_max;
    let planner = Planner { problem, limits: *limits, ts };
    let family = RampFamily::new(limits, ts);
    let ramps = family.ramps();
    if ramps.is_empty() {
        return Err(Error::Infeasible(format!(
            "no rotation ramp fits the limits at sample_time {ts} s (rotation limits too small for one step)"
        )));
    }
    let mut buf = Vec::new();
    // Evaluate ramp k at lambda = 0: None = infeasible (bounds empty or jerk cannot follow).
    let evaluate = |k: usize, buf: &mut Vec<f64>| -> Option<(RampBounds, RampMotion)> {
        let b = planner.bounds(&ramps[k])?;
        let m = planner.motion(&b, 0.0, buf)?;
        Some((b, m))
    };
    // Top speed reached (Case C): the peak speed hits v_max, or, when only an acceleration
    // phase to an end speed is wanted, the end speed reaches it.
    let speed_reached = |m: &RampMotion| {
        2.0 * m.v_end + m.dip >= v_max || matches!(objective, Objective::Speed(vt) if 2.0 * m.v_end >= vt)
    };
    let triggers = |k: usize, m: &RampMotion| {
        let t_a = ramps[k].steps() as f64 * ts;
        4.0 * t_a * m.v_end >= p_t || speed_reached(m) || m.a_end >= limits.acceleration_max * (1.0 - 1e-12)
    };
    // Alg. 1 visits ramps in order until a stop condition holds; the conditions grow with the
    // peak tilt, so the first ramp that stops is found by bisection.
    let last = ramps.len() - 1;
    let (mut lo, mut hi) = (0usize, last);
    while lo < hi {
        let mid = (lo + hi) / 2;
        match evaluate(mid, &mut buf) {
            Some((_, m)) if !triggers(mid, &m) => lo = mid + 1,
            _ => hi = mid,
        }
    }
    let mut k = lo;
    let (bounds, m0) = loop {
        match evaluate(k, &mut buf) {
            Some(x) => break x,
            None if k == 0 => {
                return Err(Error::Infeasible(format!(
                    "the object cannot stay stable even on the gentlest rotation start (jerk_max {} m/s^3, acceleration_max {} m/s^2)",
                    limits.jerk_max, limits.acceleration_max
                )))
            }
            None => k -= 1,
        }
    };
    let ramp = ramps[k];
    let m = ramp.steps();
    let t_a = m as f64 * ts;
    let motion_at = |lambda: f64, buf: &mut Vec<f64>| planner.motion(&bounds, lambda, buf);
    let within_speed = |shape: &Shape, mo: &RampMotion| shape.top_speed(mo, ts) + mo.dip <= v_max * (1.0 + 1e-12);
    // Solve lambda so that the shape covers exactly p_t.
    let solve = |shape: Shape, buf: &mut Vec<f64>| -> Option<(f64, RampMotion)> {
        let f0 = shape.distance(&m0, ts) - p_t;
        let lambda = solve_decreasing(|l| motion_at(l, &mut Vec::with_capacity(m + 1)).map(|mo| shape.distance(&mo, ts) - p_t), f0)?;
        let mo = motion_at(lambda, buf)?;
        Some((lambda, mo))
    };
    let ceil_steps = |x: f64| (x / ts - 1e-9).ceil().max(0.0) as usize;
    let base = Shape { ramp_steps: m, constant_steps: 0, cruise_steps: 0 };
    let case_a = 4.0 * t_a * m0.v_end >= p_t;
    let case_c = speed_reached(&m0);
    if !case_a && !case_c && m0.a_end <= 0.0 {
        return Err(Error::Infeasible(format!(
            "at the largest tilt the limits allow ({:.4} rad) the object tolerates no forward acceleration",
            ramp.theta_peak()
        )));
    }
    if let Objective::Speed(v_target) = objective {
        // End exactly at v_target: ramp only (C), or with whole constant steps (D).
        let shape = if case_c {
            base
        } else {
            let a_c = m0.a_end;
            let k = ((v_target - 2.0 * m0.v_end) / (a_c * ts) - 1e-9).ceil().max(0.0) as usize;
            Shape { constant_steps: k, ..base }
        };
        let err = |mo: &RampMotion| shape.top_speed(mo, ts) - v_target;
        let lambda = solve_decreasing(|l| motion_at(l, &mut Vec::with_capacity(m + 1)).map(|mo| err(&mo)), err(&m0))
            .ok_or_else(|| Error::Infeasible(format!("cannot reach v_target = {v_target} m/s")))?;
        let mo = motion_at(lambda, &mut buf).ok_or_else(|| Error::Infeasible("jerk limit".into()))?;
        if !within_speed(&shape, &mo) {
            return Err(Error::input("v_target", format!(
                    "v_target = {v_target} m/s plus the backward start ({:.4} m/s, mirrored as an overshoot) exceeds velocity_max = {v_max} m/s",
                    mo.dip
                )));
        }
        let case = if shape.constant_steps > 0 { Case::D } else { Case::C };
        let phase = acceleration_samples(problem, &bounds.rotation, &buf, shape, mo);
        let peak = phase.iter().fold(0.0f64, |m, s| m.max(s.v));
        return Ok(Found { phase, cruise_steps: 0, case, peak });
    }
    let mut candidates: Vec<(Case, Shape)> = Vec::new();
    if case_a {
        candidates.push((Case::A, base));
    }
    if case_a || case_c {
        // Cruise at the top speed the ramp allows.
        let peak = |l: f64| motion_at(l, &mut Vec::new()).map(|mo| 2.0 * mo.v_end + mo.dip - v_max);
        if let Some(lv) = solve_decreasing(peak, 2.0 * m0.v_end + m0.dip - v_max) {
            if let Some(mv) = motion_at(lv, &mut Vec::new()) {
                let cruise = p_t / (2.0 * mv.v_end) - 2.0 * t_a;
                let mut shape = Shape { cruise_steps: ceil_steps(cruise), ..base };
                for _ in 0..3 {
                    candidates.push((Case::C, shape));
                    shape.cruise_steps += 1;
                }
            }
        }
    } else {
        // Constant acceleration at the ramp's end state (a_max, or theta_max reached).
        let a_c = m0.a_end;
        let (b, c) = (2.0 * (m0.v_end + a_c * t_a), 4.0 * m0.v_end * t_a - p_t);
        let x = (-b + (b * b - 4.0 * a_c * c).sqrt()) / (2.0 * a_c);
        candidates.push((Case::B, Shape { constant_steps: ceil_steps(x), ..base }));
        let k_ca = (((v_max - m0.dip - 2.0 * m0.v_end) / (a_c * ts)).floor()).max(0.0) as usize;
        let shape = Shape { constant_steps: k_ca, ..base };
        let v_top = shape.top_speed(&m0, ts);
        let cruise = p_t / v_top - (2 * m + k_ca) as f64 * ts;
        let mut shape = Shape { cruise_steps: ceil_steps(cruise), ..shape };
        for _ in 0..3 {
            candidates.push((Case::D, shape));
            shape.cruise_steps += 1;
        }
    }
    for (case, shape) in candidates {
        if shape.distance(&m0, ts) < p_t * (1.0 - 1e-12) {
            continue;
        }
        if let Some((_, mo)) = solve(shape, &mut buf) {
            if within_speed(&shape, &mo) && (shape.distance(&mo, ts) - p_t).abs() <= 1e-9 * p_t.max(1.0) {
                let case = if shape.cruise_steps > 0 && case == Case::B { Case::D } else { case };
                let phase = acceleration_samples(problem, &bounds.rotation, &buf, shape, mo);
                let peak = phase.iter().fold(0.0f64, |m, s| m.max(s.v));
                return Ok(Found { phase, cruise_steps: shape.cruise_steps, case, peak });
            }
        }
    }
    Err(Error::Infeasible(format!(
        "no exact point-to-point trajectory found for distance {p_t} m with velocity_max {v_max} m/s"
    )))
}

/// The acceleration phase: ramp, constant acceleration at the peak tilt, ramp played backwards;
/// translation integrated with piecewise-linear acceleration (Eq. 11).
fn acceleration_samples(problem: &Problem, rotation: &[RotationState], accel: &[f64], shape: Shape, motion: RampMotion) -> Vec<TraySample> {
    let ts = problem.sample_time;
    let m = shape.ramp_steps;
    let mut phase: Vec<TraySample> = Vec::with_capacity(2 * m + shape.constant_steps + 1);
    let push = |phase: &mut Vec<TraySample>, a: f64, r: RotationState, omega_sign: f64| {
        phase.push(TraySample { a, theta: r.theta, omega: omega_sign * r.omega, alpha: r.alpha, ..Default::default() })
    };
    for i in 0..=m {
        push(&mut phase, accel[i], rotation[i], 1.0);
    }
    let peak = RotationState { theta: rotation[m].theta, ..Default::default() };
    for _ in 0..shape.constant_steps {
        push(&mut phase, motion.a_end, peak, 1.0);
    }
    for i in (0..m).rev() {
        push(&mut phase, accel[i], rotation[i], -1.0);
    }
    for i in 1..phase.len() {
        let (prev, a) = (phase[i - 1], phase[i].a);
        phase[i].v = prev.v + 0.5 * (prev.a + a) * ts;
        phase[i].p = prev.p + prev.v * ts + (2.0 * prev.a + a) * ts * ts / 6.0;
    }
    finish_samples(&mut phase, ts);
    phase
}

/// Times on the grid and jerks from consecutive samples.
fn finish_samples(samples: &mut [TraySample], ts: f64) {
    for (i, s) in samples.iter_mut().enumerate() {
        s.t = i as f64 * ts;
    }
    fill_jerks(samples, ts);
}

/// The whole trajectory: acceleration phase and cruise, then the point mirror of the
/// acceleration phase (`p -> p_t - p`, `a, theta, alpha -> -a, -theta, -alpha`).
fn assemble(problem: &Problem, phase: Vec<TraySample>, cruise_steps: usize) -> TrayTrajectory {
    let ts = problem.sample_time;
    let p_t = problem.task.distance;
    let n_acc = phase.len() - 1;
    let end = phase[n_acc];
    let mut samples = phase;
    for k in 1..=cruise_steps {
        samples.push(TraySample { p: end.p + end.v * k as f64 * ts, v: end.v, ..Default::default() });
    }
    for i in (0..n_acc).rev() {
        let s = samples[i];
        samples.push(TraySample { p: p_t - s.p, v: s.v, a: -s.a, theta: -s.theta, omega: s.omega, alpha: -s.alpha, ..Default::default() });
    }
    finish_samples(&mut samples, ts);
    TrayTrajectory { sample_time: ts, direction: problem.task.unit_direction(), samples }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::ObjectModel;

    /// The galloping search from an earlier cell lands where the bisection does, for every
    /// change point (limits that plan forward up to a threshold) and start cell, the limit
    /// itself when it plans forward, and both refuse below the first cell.
    #[test]
    fn the_search_from_an_earlier_cell_ends_where_the_bisection_does() {
        let problem = Problem::paper(ObjectModel { height: 0.18, radius: 0.01, mass: 0.1527, friction: 0.5, pressure_center_offset: 0.006 });
        let alpha_rm = problem.limits.rotation_acceleration_max;
        for threshold in [0.0004, 0.0011, 0.3, 0.49999, 0.5, 0.73, 0.9990, 0.99951, 1.0, 1.5] {
            let run = |l: &MotionLimits| -> Result<f64, Error> { Ok(l.rotation_acceleration_max) };
            let forward = |a: &f64| *a <= threshold * alpha_rm;
            let plain = forward_only_from(&problem, run, forward, &mut None).ok();
            assert_eq!(plain.is_none(), threshold < 1.0 / 1024.0, "threshold {threshold}");
            for start in [1, 2, 300, 511, 512, 766, 1022, 1023, 1024, 5000] {
                let mut bracket = Some(ForwardBracket(start));
                let from = forward_only_from(&problem, run, forward, &mut bracket).ok();
                assert_eq!(from, plain, "threshold {threshold}, start cell {start}");
                if plain.is_some_and(|a| a < alpha_rm) {
                    assert_eq!(bracket.map(|b| f64::from(b.0) / 1024.0 * alpha_rm), plain, "threshold {threshold}, start {start}");
                }
            }
        }
    }
}
