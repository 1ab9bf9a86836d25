//! Path planners (issue #15): the tray carries the object through a list of waypoints.
//!
//! - [`plan_stop_at_waypoints`]: the baseline. Today's straight-line plan (any planner) for
//!   every segment, chained; the tray stops, level, at every waypoint.
//! - [`plan_through_corners`]: corners blended with clothoid pairs
//!   ([`geometry`]), one time law along the arc length for each stretch between stops, and
//!   the tray leaning into the acceleration on both axes:
//!   * along the path, the time law and the lean about the path's horizontal normal are
//!     today's sampling plan (paper Alg. 1) along the arc length, with the cruise speed and
//!     the share of the centre-of-pressure disc it may use chosen below;
//!   * across the path, the lean `l` (a horizontal 2-vector: where the tray normal points)
//!     answers the centripetal acceleration `a_c = kappa N v^2` with the object's centre of
//!     pressure held at R: per horizontal axis the linearised balance is
//!     `I_R l'' = (h/2)(g l - a_c)` minus `g p`, an inverted pendulum, whose bounded
//!     solution with `p = 0` is `a_c / g` seen through the two-sided kernel
//!     `(lambda / 2) exp(-lambda |t|)`, `lambda^2 = g h / (2 I_R)`: the lean starts before the
//!     curve and ends after it. At the two ends of a stretch (at rest, level) a short bump of
//!     centre of pressure is added to start and stop that lean exactly (two conditions, two
//!     amplitudes). Solved on the sample grid as a tridiagonal system.
//!
//!   Then every sample is checked by [`crate::verify_path::verify_path`]; the fastest cruise
//!   speed of a grid whose stretch passes is searched for (`plan_section`), at each speed
//!   first with the full disc for the lean along the path, then with less of it. Straight
//!   stretches are exactly today's plan.
//!
//!   That is the cruise-scan law ([`SpeedLaw::CruiseScan`]); the TOPP-style law
//!   ([`SpeedLaw::Topp`], module `topp`) is planned too and the faster verified plan wins:
//!   one cruise speed per stretch suits short paths, the TOPP law's slowing at each corner
//!   alone long ones (docs/paths.md, "Which law wins").

pub mod geometry;
mod topp;

use nalgebra::{Vector2, Vector3};

use crate::error::Error;
use crate::path::{PathProblem, PathSample, PathTask, PathTrajectory};
use crate::physics::GRAVITY;
use crate::planning::{plan as plan_line, sampling};
use crate::problem::{PlanOptions, PlannerKind, Problem, Task};
use crate::trajectory::TrayTrajectory;
use crate::verify::Violation;
use crate::verify_path::{first_path_violation, verify_path, PathVerificationReport};

use geometry::{sections, Section};

/// A verified path plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PathPlan {
    /// The trajectory.
    pub trajectory: PathTrajectory,
    /// The 3-D verifier's findings (passing).
    pub report: PathVerificationReport,
    /// Wall time spent planning, s.
    pub planning_time: f64,
    /// Cruise speed of each stretch between stops, m/s.
    pub cruise_speeds: Vec<f64>,
    /// True when the path turns through blended corners, false when it stops at every one.
    pub blended: bool,
}

impl PathPlan {
    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.trajectory.duration()
    }
}

fn line_problem(problem: &PathProblem, distance: f64, direction: Vector3<f64>) -> Problem {
    Problem {
        object: problem.object,
        limits: problem.limits,
        task: Task { distance, direction },
        sample_time: problem.sample_time,
        options: PlanOptions::default(),
    }
}

/// The lean axis of travel along `d`: `e_z x d_h`, as a 2-vector (base x, y).
fn lean_axis(d: &Vector3<f64>) -> Vector2<f64> {
    let h = Vector2::new(d.x, d.y).normalize();
    Vector2::new(-h.y, h.x)
}

/// A straight-line plan from `start` along `d` as path samples, times from `t0`.
fn line_samples(tr: &TrayTrajectory, start: Vector3<f64>, d: Vector3<f64>, t0_index: usize, out: &mut Vec<PathSample>) {
    let axis = lean_axis(&d);
    let ts = tr.sample_time;
    let skip = usize::from(!out.is_empty());
    for (i, s) in tr.samples.iter().enumerate().skip(skip) {
        out.push(PathSample {
            t: (t0_index + i) as f64 * ts,
            position: start + d * s.p,
            velocity: d * s.v,
            acceleration: d * s.a,
            tilt: axis * s.theta,
            tilt_rate: axis * s.omega,
            tilt_acceleration: axis * s.alpha,
        });
    }
}

fn checked(
    trajectory: PathTrajectory,
    problem: &PathProblem,
    planner: PlannerKind,
    started: std::time::Instant,
    cruise: Vec<f64>,
    blended: bool,
) -> Result<PathPlan, Error> {
    let report = verify_path(&trajectory, problem);
    if let Some(v) = report.violations.first() {
        return Err(Error::VerificationFailed { planner, violation: v.clone() });
    }
    Ok(PathPlan { trajectory, report, planning_time: started.elapsed().as_secs_f64(), cruise_speeds: cruise, blended })
}

/// Stop at every waypoint: today's straight-line plan of `kind` for every segment, chained.
pub fn plan_stop_at_waypoints(kind: PlannerKind, problem: &PathProblem) -> Result<PathPlan, Error> {
    let started = std::time::Instant::now();
    problem.validate()?;
    let points = problem.path.points();
    let mut samples = Vec::new();
    let mut cruise = Vec::new();
    for (k, w) in points.windows(2).enumerate() {
        let d = w[1] - w[0];
        let len = d.norm();
        let plan = plan_line(kind, &line_problem(problem, len, d / len)).map_err(|e| in_segment(e, k))?;
        cruise.push(plan.trajectory.samples.iter().fold(0.0f64, |m, s| m.max(s.v.abs())));
        let t0 = samples.len().saturating_sub(1);
        line_samples(&plan.trajectory, w[0], d / len, t0, &mut samples);
    }
    checked(PathTrajectory { sample_time: problem.sample_time, samples }, problem, kind, started, cruise, false)
}

fn in_segment(e: Error, k: usize) -> Error {
    match e {
        Error::InvalidInput(f) => Error::InvalidInput(f.within(&format!("waypoints[{k}]"))),
        Error::Infeasible(m) => Error::Infeasible(format!("segment to waypoints[{k}]: {m}")),
        other => other,
    }
}

/// Fractions of the centre-of-pressure radius the lean along the path may use, tried in turn.
const DISC_SHARES: [f64; 7] = [0.97, 0.93, 0.9, 0.85, 0.8, 0.7, 0.6];
/// The grid of cruise speeds: `v_max (1 - k / SPEED_STEPS)`, k = 0, 1, ...
const SPEED_STEPS: usize = 40;
/// At a cruise speed where the first share's plan puts the centre of pressure beyond this
/// share of r0 (through the corners), the other shares are not tried.
const CORNER_EXCESS: f64 = 1.25;
/// The guessed speed puts the corners' centre of pressure at this share of r0.
const CORNER_AIM: f64 = 0.95;
/// Share of `alpha_rm` the lean across the path may use at most (the rest is for the lean
/// along it).
const ACROSS_ALPHA_SHARE: f64 = 0.98;
/// Duration of the centre-of-pressure bump that starts (and ends) the lean across the path, s.
const BUMP_DURATION: f64 = 0.25;

/// Through the corners: blended corners, lean on both axes (see the module docs). Every
/// stretch is verified; the whole trajectory too.
///
/// Every stretch between stops is planned with both speed laws ([`SpeedLaw`]) and the faster
/// verified one is kept: the TOPP-style law first, then the cruise scan, which only looks for
/// stretches shorter than the TOPP law's (it skips speeds whose time law is already as long
/// before their geometry and check). On random paths the cruise scan is the faster on most
/// paths of 2-4 segments, the TOPP-style law on most of 5 and more (docs/paths.md, "Which law
/// wins"). Never slower
/// than stopping: when the chained straight-line plans of the sampling planner
/// ([`plan_stop_at_waypoints`]) are faster (a small blend radius, a slow object), those are
/// returned (`PathPlan::blended` false).
pub fn plan_through_corners(problem: &PathProblem) -> Result<PathPlan, Error> {
    let started = std::time::Instant::now();
    problem.validate()?;
    let stop = plan_stop_at_waypoints(PlannerKind::Sampling, problem)?;
    let sections = sections(&problem.path.points(), problem.path.blend_radius);
    let mut best = match blended(problem, &sections, &[SpeedLaw::Topp, SpeedLaw::CruiseScan]) {
        Ok(p) if p.duration() < stop.duration() => p,
        Ok(_) | Err(Error::Infeasible(_)) => stop,
        Err(e) => return Err(e),
    };
    best.planning_time = started.elapsed().as_secs_f64();
    Ok(best)
}

/// The time law along a stretch through blended corners.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedLaw {
    /// A TOPP-style speed profile (bounds on the path acceleration and the squared path
    /// speed per sample, a backward and a forward pass), smoothed for the jerk and rotation
    /// limits, the lean on both axes answering the whole acceleration (module `topp`).
    Topp,
    /// The first law: today's sampling law along the arc length with one cruise speed per
    /// stretch, the fastest of a grid below `v_max` whose stretch verifies.
    CruiseScan,
}

/// [`plan_through_corners`] with one speed law only (or the stop plan where that is faster
/// or the law finds no verified stretch).
pub fn plan_through_corners_with(law: SpeedLaw, problem: &PathProblem) -> Result<PathPlan, Error> {
    let started = std::time::Instant::now();
    problem.validate()?;
    let stop = plan_stop_at_waypoints(PlannerKind::Sampling, problem)?;
    let through = match blended(problem, &sections(&problem.path.points(), problem.path.blend_radius), &[law]) {
        Ok(p) => p,
        // Any stretch without a verified law through its corners: stop at every corner.
        Err(Error::Infeasible(_)) => return Ok(PathPlan { planning_time: started.elapsed().as_secs_f64(), ..stop }),
        Err(e) => return Err(e),
    };
    let mut best = if through.duration() < stop.duration() { through } else { stop };
    best.planning_time = started.elapsed().as_secs_f64();
    Ok(best)
}

/// The path through blended corners, stretch by stretch (`sections` of the path): each stretch
/// through corners by the fastest verified of `laws`, tried in order; a later law only looks
/// for stretches shorter than the best so far (the cruise scan drops a candidate whose time
/// law is already as long, before its geometry and check).
fn blended(problem: &PathProblem, sections: &[Section], laws: &[SpeedLaw]) -> Result<PathPlan, Error> {
    let started = std::time::Instant::now();
    let mut samples: Vec<PathSample> = Vec::new();
    let mut cruise = Vec::new();
    for (k, section) in sections.iter().enumerate() {
        let t0 = samples.len().saturating_sub(1);
        let start = section.eval(0.0).position;
        let part = if section.is_straight() {
            let d = section.eval(0.0).tangent;
            let plan = plan_line(PlannerKind::Sampling, &line_problem(problem, section.length(), d)).map_err(|e| in_segment(e, k))?;
            cruise.push(plan.trajectory.samples.iter().fold(0.0f64, |m, s| m.max(s.v.abs())));
            let mut part = Vec::new();
            line_samples(&plan.trajectory, start, d, 0, &mut part);
            part
        } else {
            let mut best: Option<(Vec<PathSample>, f64)> = None;
            let mut refusal = None;
            for law in laws {
                let bound = best.as_ref().map_or(usize::MAX, |(s, _)| s.len());
                let found = match law {
                    SpeedLaw::Topp => topp::plan_stretch(problem, section),
                    SpeedLaw::CruiseScan => plan_section(problem, section, bound),
                };
                match found {
                    Ok((part, v)) if part.len() < bound => best = Some((part, v)),
                    Ok(_) => {}
                    Err(Error::Infeasible(m)) => refusal = refusal.or(Some(m)),
                    Err(e) => return Err(e),
                }
            }
            let Some((part, v)) = best else {
                return Err(Error::Infeasible(refusal.unwrap_or_else(|| "no speed law through the blended corners".into())));
            };
            cruise.push(v);
            part
        };
        let skip = usize::from(!samples.is_empty());
        for (i, s) in part.into_iter().enumerate().skip(skip) {
            samples.push(PathSample { t: (t0 + i) as f64 * problem.sample_time, ..s });
        }
    }
    let any_blend = sections.iter().any(|s| !s.is_straight());
    checked(PathTrajectory { sample_time: problem.sample_time, samples }, problem, PlannerKind::Sampling, started, cruise, any_blend)
}

/// The problem one stretch is verified against: from its start to its end, any blend.
fn stretch_problem(problem: &PathProblem, section: &Section) -> PathProblem {
    let (start, end) = (section.eval(0.0).position, section.eval(section.length()).position);
    PathProblem { path: PathTask { start, waypoints: vec![end], blend_radius: f64::INFINITY }, ..problem.clone() }
}

/// The direction of the cruise scan's 1-D problem along the arc length: the steepest straight
/// segment's (the sampling law keeps the object stable on that incline).
fn law_direction(section: &Section) -> Vector3<f64> {
    section
        .line_directions()
        .into_iter()
        .max_by(|a, b| a.z.abs().total_cmp(&b.z.abs()))
        .unwrap_or_else(|| section.eval(0.0).tangent)
}

/// The fastest verified stretch through blended corners, and its cruise speed.
///
/// The cruise speeds are the grid `v_max (1 - k / SPEED_STEPS)`, and at each the shares of
/// the disc `DISC_SHARES` in turn; a speed passes when one of its shares verifies. The
/// search finds the fastest passing speed without planning the whole grid:
/// - **The corners decide the speed, the shares the ends.** Through the corners the centre
///   of pressure grows with the cruise speed (about as its cube, docs/paths.md) and hardly
///   with the share, which changes the start and the stop. So at a speed where the first
///   share's plan puts the centre of pressure beyond `CORNER_EXCESS` r0, no other share is
///   tried.
/// - **A guess, then bisection.** From a failure the cube law guesses the speed at which
///   the corners fit; the grid is walked down from there until a speed passes, then bisected
///   between that and the last failure. Where passing is not monotone in the speed this can
///   land below the fastest passing speed; the unit test
///   `the_search_lands_where_the_whole_scan_does` compares it with the whole grid.
///
/// With a `bound` (samples; `usize::MAX` for none) the stretch is returned only when it is
/// shorter, and speeds whose time law is no shorter are not built nor checked.
fn plan_section(problem: &PathProblem, section: &Section, bound: usize) -> Result<(Vec<PathSample>, f64), Error> {
    let sub = stretch_problem(problem, section);
    let direction = law_direction(section);
    let v_max = problem.limits.velocity_max;
    let r0 = problem.object.pressure_center_offset;
    let speed = |step: usize| v_max * (1.0 - step as f64 / SPEED_STEPS as f64);
    let mut bracket = None;
    let mut last_violation: Option<Violation> = None;
    // At grid speed `step`: the first share that verifies, else the first share's largest
    // distance of the centre of pressure from R (m; 0 if it did not plan), or "too slow" when
    // the first share's time law is no shorter than `bound`: then no share's is (less of the
    // disc never gives a faster law) and no slower speed's, so whether it passes or not the
    // answer, if any, is at a faster speed (the search treats it as a pass that is not kept).
    enum AtSpeed {
        Passes(Vec<PathSample>),
        Fails(f64),
        TooSlow,
    }
    let mut at_speed = |step: usize| -> AtSpeed {
        let mut corner = 0.0;
        for (j, share) in DISC_SHARES.into_iter().enumerate() {
            let limit = if j == 0 { bound } else { usize::MAX };
            let samples = match section_samples(problem, section, direction, share, speed(step), limit, &mut bracket) {
                Ok(Some(s)) => s,
                Ok(None) => return AtSpeed::TooSlow,
                Err(_) => continue,
            };
            let trajectory = PathTrajectory { sample_time: problem.sample_time, samples };
            // The first share's whole report (its corners decide the next speed); the others'
            // first violation.
            let violation = if j == 0 {
                let report = verify_path(&trajectory, &sub);
                corner = report.max_pressure_center_distance;
                report.violations.into_iter().next()
            } else {
                first_path_violation(&trajectory, &sub)
            };
            let Some(v) = violation else {
                return AtSpeed::Passes(trajectory.samples);
            };
            last_violation = Some(v);
            if j == 0 && corner > CORNER_EXCESS * r0 {
                break;
            }
        }
        AtSpeed::Fails(corner)
    };
    // The grid step at which the cube law puts the corners' centre of pressure at
    // `CORNER_AIM` r0, from `corner` at `step`; at least `step + min_advance`.
    let guess = |step: usize, corner: f64, min_advance: usize| -> usize {
        let v = if corner > CORNER_AIM * r0 { speed(step) * (CORNER_AIM * r0 / corner).cbrt() } else { speed(step) };
        let k = ((1.0 - v / v_max) * SPEED_STEPS as f64).ceil() as usize;
        k.max(step + min_advance).min(SPEED_STEPS - 1)
    };
    // Steps up to `failed` fail; `passed` passes (or is too slow), its stretch kept when it is
    // shorter than the bound.
    let keep = |s: Vec<PathSample>| (s.len() < bound).then_some(s);
    let corner = match at_speed(0) {
        AtSpeed::Passes(s) => return keep(s).map(|s| (s, v_max)).ok_or_else(|| Error::Infeasible("no shorter than the bound".into())),
        AtSpeed::TooSlow => return Err(Error::Infeasible("no shorter than the bound at the top speed".into())),
        AtSpeed::Fails(c) => c,
    };
    let (mut failed, mut probe, mut advance) = (0, guess(0, corner, 1), 1);
    let mut passed = None;
    while probe > failed {
        match at_speed(probe) {
            AtSpeed::Passes(s) => {
                passed = Some((probe, keep(s)));
                break;
            }
            AtSpeed::TooSlow => {
                passed = Some((probe, None));
                break;
            }
            AtSpeed::Fails(c) => {
                failed = probe;
                probe = guess(probe, c, advance);
                advance *= 2;
            }
        }
    }
    if let Some((mut pass, mut best)) = passed.take() {
        while pass - failed > 1 {
            let mid = (pass + failed) / 2;
            match at_speed(mid) {
                AtSpeed::Passes(s) => (pass, best) = (mid, keep(s)),
                AtSpeed::TooSlow => (pass, best) = (mid, None),
                AtSpeed::Fails(_) => failed = mid,
            }
        }
        if let Some(best) = best {
            return Ok((best, speed(pass)));
        }
    }
    Err(Error::Infeasible(format!(
        "no verified time law through the blended corners (last check: {})",
        last_violation.map_or_else(|| "the time law along the path".to_string(), |v| v.to_string())
    )))
}

/// The samples of one stretch for a cruise speed `v` and the share of the disc the lean along
/// the path may use, `None` when its time law has `bound` samples or more; `bracket` carries
/// the sampling law's rotation start from call to call (see `sampling::plan_forward_from`).
fn section_samples(
    problem: &PathProblem,
    section: &Section,
    direction: Vector3<f64>,
    share: f64,
    v: f64,
    bound: usize,
    bracket: &mut Option<sampling::ForwardBracket>,
) -> Result<Option<Vec<PathSample>>, Error> {
    let mut line = line_problem(problem, section.length(), direction);
    line.limits.velocity_max = v;
    line.object.pressure_center_offset *= share;
    line.limits.rotation_acceleration_max *= share;
    line.limits.tilt_max *= share;
    let law = sampling::plan_forward_from(&line, bracket)?;
    let ts = problem.sample_time;
    let n = law.samples.len();
    if n >= bound {
        return Ok(None);
    }
    // Along the path: position, velocity, acceleration of R; lean about the horizontal normal.
    let h = 1e-4;
    let mut out = Vec::with_capacity(n);
    let mut centripetal = Vec::with_capacity(n);
    for s in &law.samples {
        let p = section.eval(s.p);
        let u = lean_axis(&p.tangent);
        let (um, up) = (lean_axis(&section.tangent(s.p - h)), lean_axis(&section.tangent(s.p + h)));
        let du = (up - um) / (2.0 * h);
        let ddu = (up - u * 2.0 + um) / (h * h);
        let ac = p.curvature * (s.v * s.v);
        centripetal.push(ac);
        out.push(PathSample {
            t: s.t,
            position: p.position,
            velocity: p.tangent * s.v,
            acceleration: p.tangent * s.a + ac,
            tilt: u * s.theta,
            tilt_rate: u * s.omega + du * (s.theta * s.v),
            tilt_acceleration: u * s.alpha + du * (2.0 * s.omega * s.v + s.theta * s.a) + ddu * (s.theta * s.v * s.v),
        });
    }
    // Across the path: the lean answering the centripetal acceleration (2-D, where the normal
    // points), with the centre of pressure at R, started and stopped by bumps.
    let target: Vec<Vector2<f64>> = centripetal.iter().map(|a| Vector2::new(a.x, a.y) / (GRAVITY + a.z)).collect();
    let lean = pendulum_lean(problem, &target, BUMP_DURATION)?;
    add_lean(&mut out, &lean, ts);
    // Exact ends (the law ends exactly; the geometry's table to within 1e-12 m).
    if let Some(last) = out.last_mut() {
        last.position = section.eval(section.length()).position;
    }
    Ok(Some(out))
}

/// The lean `l` (where the tray normal points, a horizontal 2-vector) that answers the target
/// lean `target` (`a_h / (g + a_z)` of the part to answer) on the sample grid with the centre
/// of pressure held at R: the linearised inverted pendulum `l'' = lambda^2 (l - target)` per
/// horizontal axis (see the module docs), started and stopped at rest, level, by a bump of
/// centre of pressure at each end (`bump_duration` long); the kernel is widened where
/// `alpha_rm` asks for it.
fn pendulum_lean(problem: &PathProblem, target: &[Vector2<f64>], bump_duration: f64) -> Result<Vec<Vector2<f64>>, Error> {
    let object = &problem.object;
    let ts = problem.sample_time;
    let n = target.len();
    let lambda2 = GRAVITY * object.half_height() / object.inertia_about_bottom();
    let bump_len = ((bump_duration / ts).round() as usize).clamp(2, (n / 3).max(2));
    let bump = |k: usize| -> f64 {
        if k >= bump_len {
            return 0.0;
        }
        let x = k as f64 / bump_len as f64;
        16.0 * x * x * (1.0 - x) * (1.0 - x)
    };
    let gain = GRAVITY / object.inertia_about_bottom();
    // l'' = lambda^2 (l - target) - gain * p  on the grid, l_0 = l_{n-1} = 0.
    let rhs_target: Vec<Vector2<f64>> = target.iter().map(|b| -b * (lambda2 * ts * ts)).collect();
    let mut system = Tridiagonal::new(-(2.0 + lambda2 * ts * ts), n);
    let mut l_t = system.solve(&rhs_target, Vector2::zeros());
    // Where centring the pressure asks for more tilt acceleration than ACROSS_ALPHA_SHARE of
    // alpha_rm, a wider kernel (lambda^2 c, c < 1) trades some centre of pressure for it: the
    // peak tilt acceleration of a ramp's answer grows as sqrt(c).
    let peak = (0..n).map(|k| ((l_t[k] - target[k]) * lambda2).norm()).fold(0.0, f64::max);
    let budget = ACROSS_ALPHA_SHARE * problem.limits.rotation_acceleration_max;
    if peak > budget {
        let l2 = lambda2 * (budget / peak).powi(2);
        let rhs: Vec<Vector2<f64>> = target.iter().map(|b| -b * (l2 * ts * ts)).collect();
        system = Tridiagonal::new(-(2.0 + l2 * ts * ts), n);
        l_t = system.solve(&rhs, Vector2::zeros());
    }
    // The bumps' answers: the same on both axes, and the end's the start's mirrored (the
    // system is symmetric end for end).
    let rhs_start: Vec<f64> = (0..n).map(|k| gain * ts * ts * bump(k)).collect();
    let l_s = system.solve(&rhs_start, 0.0);
    let l_e = |k: usize| l_s[n - 1 - k];
    // Amplitudes (per axis) with l_1 = 0 and l_{n-2} = 0: at rest and level at both ends.
    let (a11, a12, a21, a22) = (l_s[1], l_e(1), l_s[n - 2], l_e(n - 2));
    let det = a11 * a22 - a12 * a21;
    if !(det.abs() > 1e-300) {
        return Err(Error::Infeasible("stretch too short to lean across the path".into()));
    }
    let mut c_s = Vector2::zeros();
    let mut c_e = Vector2::zeros();
    for axis in 0..2 {
        let (r1, r2) = (-l_t[1][axis], -l_t[n - 2][axis]);
        c_s[axis] = (r1 * a22 - a12 * r2) / det;
        c_e[axis] = (a11 * r2 - a21 * r1) / det;
    }
    let lean: Vec<Vector2<f64>> = (0..n).map(|k| l_t[k] + c_s * l_s[k] + c_e * l_e(k)).collect();
    Ok(lean)
}

/// Adds the lean `lean` (sampled every `ts`, zero outside) to the tilt of `out`: tilt vector
/// `e_z x l`, its rate and acceleration by central differences.
fn add_lean(out: &mut [PathSample], lean: &[Vector2<f64>], ts: f64) {
    let n = lean.len();
    let at = |k: isize| -> Vector2<f64> {
        if k < 0 || k as usize >= n {
            Vector2::zeros()
        } else {
            lean[k as usize]
        }
    };
    for (k, s) in out.iter_mut().enumerate() {
        let k = k as isize;
        let (l0, lm, lp) = (at(k), at(k - 1), at(k + 1));
        let to_tilt = |l: Vector2<f64>| Vector2::new(-l.y, l.x);
        s.tilt += to_tilt(l0);
        s.tilt_rate += to_tilt((lp - lm) / (2.0 * ts));
        s.tilt_acceleration += to_tilt((lp - l0 * 2.0 + lm) / (ts * ts));
    }
}

/// `x_{k-1} + diag x_k + x_{k+1} = rhs_k` for k = 1..n-2 with `x_0 = x_{n-1} = 0`: the Thomas
/// algorithm's coefficients, computed once for every right-hand side.
struct Tridiagonal {
    /// `c_i` of the forward sweep.
    c: Vec<f64>,
    /// `1 / w_i` of the forward sweep.
    inv_w: Vec<f64>,
}

impl Tridiagonal {
    fn new(diag: f64, n: usize) -> Tridiagonal {
        let m = n.saturating_sub(2);
        let (mut c, mut inv_w) = (Vec::with_capacity(m), Vec::with_capacity(m));
        for i in 0..m {
            let w = if i == 0 { diag } else { diag - c[i - 1] };
            inv_w.push(1.0 / w);
            c.push(1.0 / w);
        }
        Tridiagonal { c, inv_w }
    }

    fn solve<T>(&self, rhs: &[T], zero: T) -> Vec<T>
    where
        T: Copy + std::ops::Sub<Output = T> + std::ops::Mul<f64, Output = T>,
    {
        let n = rhs.len();
        let mut x = vec![zero; n];
        let m = self.c.len();
        if n < 3 || m != n - 2 {
            return x;
        }
        let mut d = Vec::with_capacity(m);
        d.push(rhs[1] * self.inv_w[0]);
        for i in 1..m {
            d.push((rhs[i + 1] - d[i - 1]) * self.inv_w[i]);
        }
        x[m] = d[m - 1];
        for i in (0..m - 1).rev() {
            x[i + 1] = d[i] - x[i + 2] * self.c[i];
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Config, MotionLimits};

    /// The whole scan the search replaces: every grid speed from the top, every share in
    /// turn, the sampling law's rotation start bisected afresh each time; the first stretch
    /// that verifies.
    fn whole_scan(problem: &PathProblem, section: &Section) -> Option<(usize, f64)> {
        let (sub, direction) = (stretch_problem(problem, section), law_direction(section));
        let v_max = problem.limits.velocity_max;
        for step in 0..SPEED_STEPS {
            let v = v_max * (1.0 - step as f64 / SPEED_STEPS as f64);
            for share in DISC_SHARES {
                let Ok(Some(samples)) = section_samples(problem, section, direction, share, v, usize::MAX, &mut None) else { continue };
                if verify_path(&PathTrajectory { sample_time: problem.sample_time, samples: samples.clone() }, &sub).passed() {
                    return Some((samples.len(), v));
                }
            }
        }
        None
    }

    fn problem(id: &str, waypoints: Vec<Vector3<f64>>, blend_radius: f64) -> PathProblem {
        PathProblem {
            object: *Config::default().object(id).unwrap(),
            limits: MotionLimits::default(),
            path: PathTask { start: Vector3::zeros(), waypoints, blend_radius },
            sample_time: 0.001,
        }
    }

    /// The tridiagonal solve meets its equations, and a mirrored right-hand side gives the
    /// mirrored solution (what the pendulum lean's end bump relies on).
    #[test]
    fn the_tridiagonal_solve_meets_its_equations_and_mirrors() {
        let n = 500;
        let diag = -(2.0 + 0.04);
        let system = Tridiagonal::new(diag, n);
        let rhs: Vec<f64> = (0..n).map(|k| ((k * 7919) % 101) as f64 / 101.0 - 0.5).collect();
        let x = system.solve(&rhs, 0.0);
        assert_eq!((x[0], x[n - 1]), (0.0, 0.0));
        for k in 1..n - 1 {
            assert!((x[k - 1] + diag * x[k] + x[k + 1] - rhs[k]).abs() < 1e-12, "at {k}");
        }
        let mirrored: Vec<f64> = rhs.iter().rev().copied().collect();
        let y = system.solve(&mirrored, 0.0);
        for k in 0..n {
            assert!((y[k] - x[n - 1 - k]).abs() < 1e-12, "at {k}");
        }
    }

    /// Random paths in [`the_search_lands_where_the_whole_scan_does`].
    const RANDOM_PATHS: usize = 30;

    /// The search (a guess from the corners, bisection on the speed grid, shares pruned
    /// where the corners alone break the disc) lands on the whole scan's stretch: the same
    /// cruise speed and the same number of samples, with a bound above it too (and none
    /// with the bound at its length), on paths where the speed is set by the
    /// corners (the zigzags), by the ends (the L at full speed for obj3) and in between.
    #[test]
    fn the_search_lands_where_the_whole_scan_does() {
        let v = |pts: &[[f64; 2]]| pts.iter().map(|p| Vector3::new(p[0], p[1], 0.0)).collect::<Vec<_>>();
        let zigzag10: Vec<Vector3<f64>> = (1..=10).map(|k| Vector3::new(0.1 * k as f64, if k % 2 == 1 { 0.05 } else { 0.0 }, 0.0)).collect();
        let arc: Vec<Vector3<f64>> = (1..=6)
            .map(|k| {
                let a = 120f64.to_radians() * k as f64 / 6.0;
                Vector3::new(0.25 * a.sin(), 0.25 * (1.0 - a.cos()), 0.0)
            })
            .collect();
        let mut cases = Vec::new();
        for id in ["obj1", "obj2", "obj3"] {
            cases.push((id, v(&[[0.3, 0.0], [0.3, 0.3]]), 0.15));
            cases.push((id, v(&[[0.3, 0.0], [0.3, 0.15], [0.0, 0.15]]), 0.15));
            cases.push((id, v(&[[0.1, 0.08], [0.2, 0.0], [0.3, 0.08], [0.4, 0.0], [0.5, 0.08]]), 0.15));
            cases.push((id, arc.clone(), 0.15));
            cases.push((id, zigzag10.clone(), 0.05));
        }
        // Random polylines in the plane: 2-5 segments of 0.05-0.4 m, turns of up to 150 deg.
        let mut uniform = crate::testing::uniform(0x2545_f491_4f6c_dd1d);
        for k in 0..RANDOM_PATHS {
            let id = ["obj1", "obj2", "obj3"][k % 3];
            let (mut p, mut heading) = (Vector3::zeros(), 0.0f64);
            let segments = 2 + (uniform() * 4.0) as usize;
            let waypoints = (0..segments)
                .map(|_| {
                    heading += (uniform() - 0.5) * 300f64.to_radians();
                    p += Vector3::new(heading.cos(), heading.sin(), 0.0) * (0.05 + 0.35 * uniform());
                    p
                })
                .collect();
            cases.push((id, waypoints, 0.02 + 0.15 * uniform()));
        }
        for (id, waypoints, blend) in cases {
            let p = problem(id, waypoints, blend);
            for section in sections(&p.path.points(), blend).iter().filter(|s| !s.is_straight()) {
                let found = plan_section(&p, section, usize::MAX).ok().map(|(s, v)| (s.len(), v));
                let scan = whole_scan(&p, section);
                assert_eq!(found, scan, "{id}, {} m stretch", section.length());
                // Bounded (as after the TOPP law): the same stretch when it is shorter than the
                // bound, none when it is not.
                if let Some((n, v)) = found {
                    for bound in [n + 1, n + 500] {
                        assert_eq!(plan_section(&p, section, bound).ok().map(|(s, v)| (s.len(), v)), Some((n, v)), "{id}, bound {bound}");
                    }
                    assert!(plan_section(&p, section, n).is_err(), "{id}, bound {n}");
                }
            }
        }
    }
}
