//! The geometry of a blended polyline, by arc length: straight segments joined at each corner
//! by a pair of mirrored clothoids (curvature rising linearly from 0 to its peak at the
//! corner's bisector, then back to 0). Why clothoids and not circular arcs: the curvature is
//! continuous, so the centripetal acceleration (and with it the tray's lean) changes at a
//! finite rate at the junctions; a circular arc would ask for a jump in lean.
//!
//! At a corner with turn angle `delta` the blend leaves the incoming segment at distance `d`
//! before the waypoint and joins the outgoing one `d` after it; `d` is the blend radius (less
//! where a segment is shorter than `2 d`), so the path stays within `d` of the waypoint.

use nalgebra::Vector3;

/// Sub-steps of the tabulated clothoid pair (positions between them by a local quadratic).
const BLEND_TABLE: usize = 4000;
/// Share of each half of a blend that is a clothoid (the rest, around the bisector, is a
/// circular arc): 1 = a clothoid pair (lowest curvature rate), smaller = lower peak curvature.
const CLOTHOID_SHARE: f64 = 0.5;
/// Corners turning by more than this are not blended (the path stops there), rad.
pub const TURN_MAX: f64 = 170.0 * std::f64::consts::PI / 180.0;
/// Corners turning by less than this are passed straight (no blend needed), rad.
const TURN_MIN: f64 = 1e-6;

#[derive(Debug, Clone)]
enum Piece {
    Line { start: Vector3<f64>, direction: Vector3<f64>, length: f64 },
    Blend(Blend),
}

/// A symmetric clothoid pair from `start` (tangent `t1`) turning by `delta` towards `e2`.
#[derive(Debug, Clone)]
struct Blend {
    t1: Vector3<f64>,
    e2: Vector3<f64>,
    delta: f64,
    /// Length of each clothoid, m.
    half_length: f64,
    /// Positions at `BLEND_TABLE + 1` equally spaced arc lengths.
    table: Vec<Vector3<f64>>,
}

impl Blend {
    fn new(start: Vector3<f64>, t1: Vector3<f64>, e2: Vector3<f64>, delta: f64, half_length: f64) -> Blend {
        let mut b = Blend { t1, e2, delta, half_length, table: Vec::with_capacity(BLEND_TABLE + 1) };
        let h = 2.0 * half_length / BLEND_TABLE as f64;
        let mut p = start;
        b.table.push(p);
        for j in 0..BLEND_TABLE {
            // Simpson on each sub-step.
            let s0 = j as f64 * h;
            let (t0, tm, t1) = (b.tangent(s0), b.tangent(s0 + 0.5 * h), b.tangent(s0 + h));
            p += (t0 + tm * 4.0 + t1) * (h / 6.0);
            b.table.push(p);
        }
        b
    }

    fn length(&self) -> f64 {
        2.0 * self.half_length
    }

    /// Heading angle turned after arc length `s`, and curvature there.
    fn heading(&self, s: f64) -> (f64, f64) {
        heading(s, self.half_length, self.delta)
    }

    fn tangent(&self, s: f64) -> Vector3<f64> {
        let (th, _) = self.heading(s);
        self.t1 * th.cos() + self.e2 * th.sin()
    }

    /// The unit tangent of [`Blend::eval`] alone (the same arithmetic).
    fn eval_tangent(&self, s: f64) -> Vector3<f64> {
        let s = s.clamp(0.0, self.length());
        let (sn, cs) = self.heading(s).0.sin_cos();
        self.t1 * cs + self.e2 * sn
    }

    fn eval(&self, s: f64) -> Point {
        let s = s.clamp(0.0, self.length());
        let (th, k) = self.heading(s);
        let (sn, cs) = th.sin_cos();
        let tangent = self.t1 * cs + self.e2 * sn;
        let normal = self.e2 * cs - self.t1 * sn;
        let h = self.length() / BLEND_TABLE as f64;
        let j = ((s / h).floor() as usize).min(BLEND_TABLE - 1);
        let ds = s - j as f64 * h;
        let s0 = j as f64 * h;
        let (th0, k0) = self.heading(s0);
        let t0 = self.t1 * th0.cos() + self.e2 * th0.sin();
        let n0 = self.e2 * th0.cos() - self.t1 * th0.sin();
        let position = self.table[j] + t0 * ds + n0 * (0.5 * k0 * ds * ds);
        Point { position, tangent, curvature: normal * k }
    }
}

/// Position, unit tangent and curvature vector `dT/ds` at one arc length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// m.
    pub position: Vector3<f64>,
    /// Unit tangent.
    pub tangent: Vector3<f64>,
    /// Curvature vector (`kappa N`), 1/m.
    pub curvature: Vector3<f64>,
}

/// One section of a path between two stops: lines and blends, by arc length.
#[derive(Debug, Clone)]
pub struct Section {
    pieces: Vec<(f64, Piece)>,
    length: f64,
}

impl Section {
    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// True when the section is one straight line.
    pub fn is_straight(&self) -> bool {
        self.pieces.iter().all(|(_, p)| matches!(p, Piece::Line { .. }))
    }

    /// Largest curvature, 1/m.
    pub fn max_curvature(&self) -> f64 {
        self.pieces
            .iter()
            .map(|(_, p)| match p {
                Piece::Line { .. } => 0.0,
                Piece::Blend(b) => b.heading(b.half_length).1,
            })
            .fold(0.0, f64::max)
    }

    /// The straight segments' directions.
    pub fn line_directions(&self) -> Vec<Vector3<f64>> {
        self.pieces
            .iter()
            .filter_map(|(_, p)| match p {
                Piece::Line { direction, .. } => Some(*direction),
                Piece::Blend(_) => None,
            })
            .collect()
    }

    /// The unit tangent at arc length `s`: `eval(s).tangent`, without the position.
    pub fn tangent(&self, s: f64) -> Vector3<f64> {
        let s = s.clamp(0.0, self.length);
        let i = self.pieces.partition_point(|(start, _)| *start <= s).saturating_sub(1);
        match &self.pieces[i].1 {
            Piece::Line { direction, .. } => *direction,
            Piece::Blend(b) => b.eval_tangent(s - self.pieces[i].0),
        }
    }

    /// The path at arc length `s` (clamped to the section).
    pub fn eval(&self, s: f64) -> Point {
        let s = s.clamp(0.0, self.length);
        let i = self.pieces.partition_point(|(start, _)| *start <= s).saturating_sub(1);
        let (start, piece) = &self.pieces[i];
        let u = s - start;
        match piece {
            Piece::Line { start, direction, length } => {
                let u = u.min(*length);
                Point { position: start + direction * u, tangent: *direction, curvature: Vector3::zeros() }
            }
            Piece::Blend(b) => b.eval(u),
        }
    }
}

/// Heading turned and curvature after arc length `s` of a blend of half length `l` turning by
/// `delta`: a clothoid over the first [`CLOTHOID_SHARE`] of each half, a circular arc between.
fn heading(s: f64, l: f64, delta: f64) -> (f64, f64) {
    let l1 = CLOTHOID_SHARE * l;
    let k = delta / (l * (2.0 - CLOTHOID_SHARE)); // peak curvature: each half turns delta / 2
    let half = |u: f64| if u <= l1 { (k * u * u / (2.0 * l1), k * u / l1) } else { (k * l1 / 2.0 + k * (u - l1), k) };
    if s <= l {
        half(s)
    } else {
        let (th, kk) = half(2.0 * l - s);
        (delta - th, kk)
    }
}

/// `X1 + Y1 tan(delta / 2)` for a clothoid pair of unit half length turning by `delta`: the
/// distance from the blend's start to the corner per metre of half length.
fn corner_distance_per_half_length(delta: f64) -> f64 {
    let n = 400;
    let (mut x, mut y) = (0.0, 0.0);
    let h = 1.0 / n as f64;
    let f = |s: f64| heading(s, 1.0, delta).0;
    for j in 0..n {
        let s0 = j as f64 * h;
        let (a, m, b) = (f(s0), f(s0 + 0.5 * h), f(s0 + h));
        x += (a.cos() + 4.0 * m.cos() + b.cos()) * h / 6.0;
        y += (a.sin() + 4.0 * m.sin() + b.sin()) * h / 6.0;
    }
    x + y * (delta / 2.0).tan()
}

/// Splits the polyline `points` into sections that end at rest: at every corner that cannot
/// be blended (blend radius 0, a turn sharper than [`TURN_MAX`]) and at the goal. Each
/// section has its corners blended within `blend_radius`.
pub fn sections(points: &[Vector3<f64>], blend_radius: f64) -> Vec<Section> {
    let n = points.len();
    let dirs: Vec<Vector3<f64>> = points.windows(2).map(|w| (w[1] - w[0]).normalize()).collect();
    let lens: Vec<f64> = points.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    // Corner k is at points[k] (1..n-1): its blend distance, 0 = stop there, None = straight through.
    let mut blend = vec![Some(0.0); n];
    for k in 1..n - 1 {
        let (a, b) = (dirs[k - 1], dirs[k]);
        let delta = a.dot(&b).clamp(-1.0, 1.0).acos();
        blend[k] = if delta < TURN_MIN {
            None
        } else if blend_radius <= 0.0 || delta > TURN_MAX {
            Some(0.0)
        } else {
            Some(blend_radius.min(0.5 * lens[k - 1]).min(0.5 * lens[k]))
        };
    }
    let mut out = Vec::new();
    let mut pieces: Vec<(f64, Piece)> = Vec::new();
    let mut s = 0.0;
    // Current segment's start after the previous blend.
    let mut seg_start = points[0];
    for k in 0..n - 1 {
        let end_cut = match blend.get(k + 1) {
            Some(Some(d)) if k + 1 < n - 1 => *d,
            _ => 0.0,
        };
        let line_end = points[k + 1] - dirs[k] * end_cut;
        let length = (line_end - seg_start).norm();
        if length > 0.0 {
            pieces.push((s, Piece::Line { start: seg_start, direction: dirs[k], length }));
            s += length;
        }
        let last = k + 1 == n - 1;
        match blend.get(k + 1).copied().flatten() {
            _ if last => {}
            None => {
                seg_start = line_end;
                continue;
            }
            Some(d) if d > 0.0 => {
                let (t1, t2) = (dirs[k], dirs[k + 1]);
                let delta = t1.dot(&t2).clamp(-1.0, 1.0).acos();
                let e2 = (t2 - t1 * t1.dot(&t2)).normalize();
                let half_length = d / corner_distance_per_half_length(delta);
                let b = Blend::new(line_end, t1, e2, delta, half_length);
                let l = b.length();
                pieces.push((s, Piece::Blend(b)));
                s += l;
                seg_start = points[k + 1] + t2 * d;
                continue;
            }
            Some(_) => {}
        }
        // A stop (or the goal): close the section.
        out.push(Section { pieces: std::mem::take(&mut pieces), length: s });
        s = 0.0;
        seg_start = points[k + 1];
    }
    if !pieces.is_empty() {
        out.push(Section { pieces, length: s });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tangent_alone_is_the_evaluations_tangent() {
        let pts = [Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.3, 0.2, 0.05), Vector3::new(0.0, 0.3, 0.05)];
        let section = &sections(&pts, 0.1)[0];
        assert!(!section.is_straight());
        for k in 0..=3000 {
            let s = section.length() * (k as f64 / 3000.0) - 1e-3 + 2e-3 * (k % 2) as f64;
            assert_eq!(section.tangent(s), section.eval(s).tangent, "at {s}");
        }
    }

    #[test]
    fn the_blend_leaves_and_rejoins_the_segments_tangentially_at_d() {
        let pts = [Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), Vector3::new(0.3, 0.3, 0.0)];
        let secs = sections(&pts, 0.1);
        assert_eq!(secs.len(), 1);
        let s = &secs[0];
        // Start, end and the junctions.
        assert!((s.eval(0.0).position - pts[0]).norm() < 1e-12);
        let end = s.eval(s.length());
        assert!((end.position - pts[2]).norm() < 1e-9, "{:?}", end.position);
        assert!((end.tangent - Vector3::y()).norm() < 1e-12);
        // The blend starts at x = 0.2 with zero curvature; the mid-point lies on the bisector
        // and within d of the corner.
        let at = s.eval(0.2 + 1e-9);
        assert!(at.curvature.norm() < 1e-6);
        let mid = s.eval(0.2 + (s.length() - 0.4) / 2.0);
        assert!((mid.position.x - 0.3 + mid.position.y).abs() < 1e-6, "{:?}", mid.position);
        assert!((mid.position - pts[1]).norm() < 0.1);
        // Arc length is arc length: finite differences of position give the unit tangent.
        for &u in &[0.05, 0.21, 0.27, 0.33, 0.45] {
            let h = 1e-5;
            let d = (s.eval(u + h).position - s.eval(u - h).position) / (2.0 * h);
            assert!((d - s.eval(u).tangent).norm() < 1e-6, "at {u}");
            let k = (s.eval(u + h).tangent - s.eval(u - h).tangent) / (2.0 * h);
            assert!((k - s.eval(u).curvature).norm() < 1e-4, "at {u}");
        }
    }

    #[test]
    fn stops_split_sections_and_collinear_points_do_not() {
        let pts = [Vector3::zeros(), Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.2, 0.0, 0.0), Vector3::new(0.2, 0.1, 0.0)];
        assert_eq!(sections(&pts, 0.0).len(), 2);
        let blended = sections(&pts, 0.05);
        assert_eq!(blended.len(), 1);
        assert!(!blended[0].is_straight());
        let straight = sections(&pts[..3], 0.05);
        assert_eq!(straight.len(), 1);
        assert!(straight[0].is_straight());
        assert!((straight[0].length() - 0.2).abs() < 1e-15);
        // A reversal is not blended.
        let back = [Vector3::zeros(), Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.0)];
        assert_eq!(sections(&back, 0.05).len(), 2);
    }
}
