//! The DP grid: what the user asks for ([`DpGrid`]) and the exact lattice the solver runs on
//! ([`Lattice`]).

use serde::{Deserialize, Serialize};

use crate::planning::{MotionLimits, PlanError, Problem};

/// Largest number of velocity nodes of the lattice (grid parts x subdivisions).
pub const VELOCITY_BINS_MAX: usize = 10_000_000;
/// Largest accepted `velocity_subdivisions`.
pub const VELOCITY_SUBDIVISIONS_MAX: usize = 1024;
/// Largest number of (tilt x tilt-rate) cells of the solver's lattice (memory guard).
pub const CELLS_MAX: usize = 20_000_000;
/// Largest accepted `max_steps`.
pub const MAX_STEPS_LIMIT: usize = 1_000_000;

/// Resolution of the dynamic-programming planner (paper Sec. V-A: v in [0, v_max] in 4000
/// parts, theta in [0, theta_max] in 750 parts, omega in [-omega_max, omega_max] in 150 parts).
/// The ranges come from the problem's [`crate::planning::MotionLimits`].
///
/// The grid is what the user asks for; the solver runs on the exact lattice it implies
/// ([`Lattice`]): tilt 4x finer than `tilt_bins` on the paper's grid (forced by the dynamics)
/// and velocity `velocity_subdivisions` times finer than `velocity_bins` (fixed-point
/// velocity, see that field). Every node of the grid is a node of the lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpGrid {
    /// Parts of [0, v_max] (grid velocity spacing `v_max / velocity_bins`).
    pub velocity_bins: usize,
    /// Lattice velocity nodes per grid velocity part: the solver holds velocity in fixed point
    /// with spacing `v_max / (velocity_bins * velocity_subdivisions)`. Each DP step's velocity
    /// change is rounded *inwards* to a whole number of lattice nodes (safe side), which costs
    /// up to one lattice node per step, i.e. up to `d_v / tau` of acceleration: with the paper's
    /// 4000 parts and 4 ms steps that is 0.0375 m/s^2 (6 % of obj2's level-tray bound
    /// `g r0 / h_c`) at 1 and 0.0094 m/s^2 at the default 4. 1 = the literal grid (the Fig. 4
    /// phase then takes one 4 ms step more, +2.8 %); the cost of more is small, since the
    /// solver stores runs of velocity nodes, not nodes.
    pub velocity_subdivisions: usize,
    /// Extra velocity nodes below 0 (same spacing), allowing the brief backward motion that
    /// starting to tilt wants under the corrected physics (the sampling planner uses it too).
    /// 0 = the paper's axis `[0, v_max]`; the default 400 adds `[-0.1 v_max, 0)`. In grid parts
    /// (each holds `velocity_subdivisions` lattice nodes).
    /// Ignored (treated as 0) when the problem forbids backward motion.
    pub backward_bins: usize,
    /// Parts of [0, theta_max]: the *coarsest* tilt spacing accepted. The solver's tilt axis
    /// is the exact lattice the dynamics generate (see [`Lattice`]), which must be at least
    /// this fine; for the paper's grid it is 4x finer (the paper's nodes are every 4th).
    pub tilt_bins: usize,
    /// Parts of [-omega_max, omega_max]; even, so that omega = 0 is a node.
    pub tilt_rate_bins: usize,
    /// Bound on DP time steps: an unreachable target is reported after at most this many.
    pub max_steps: usize,
    /// Worker threads; 0 = all available cores.
    pub threads: usize,
}

impl Default for DpGrid {
    fn default() -> Self {
        DpGrid {
            velocity_bins: 4000,
            velocity_subdivisions: 4,
            backward_bins: 400,
            tilt_bins: 750,
            tilt_rate_bins: 150,
            max_steps: 5000,
            threads: 0,
        }
    }
}

fn invalid(field: &str, message: String) -> PlanError {
    PlanError::InvalidInput { field: format!("dp.{field}"), message }
}

impl DpGrid {
    /// Checks the fields on their own (ranges that do not depend on the problem).
    pub fn validate(&self) -> Result<(), PlanError> {
        if !(1..=VELOCITY_BINS_MAX).contains(&self.velocity_bins) {
            return Err(invalid(
                "velocity_bins",
                format!("must lie in [1, {VELOCITY_BINS_MAX}], got {}", self.velocity_bins),
            ));
        }
        if !(1..=VELOCITY_SUBDIVISIONS_MAX).contains(&self.velocity_subdivisions) {
            return Err(invalid(
                "velocity_subdivisions",
                format!("must lie in [1, {VELOCITY_SUBDIVISIONS_MAX}], got {}", self.velocity_subdivisions),
            ));
        }
        if self.backward_bins > self.velocity_bins {
            return Err(invalid(
                "backward_bins",
                format!("must be at most velocity_bins = {}, got {}", self.velocity_bins, self.backward_bins),
            ));
        }
        let lattice_nodes = (self.velocity_bins + self.backward_bins) * self.velocity_subdivisions;
        if lattice_nodes > VELOCITY_BINS_MAX {
            return Err(invalid(
                "velocity_bins",
                format!(
                    "(velocity_bins + backward_bins) x velocity_subdivisions must be at most {VELOCITY_BINS_MAX}, got {lattice_nodes}"
                ),
            ));
        }
        if self.tilt_bins == 0 {
            return Err(invalid("tilt_bins", "must be at least 1, got 0".into()));
        }
        if self.tilt_rate_bins < 2 || self.tilt_rate_bins % 2 != 0 {
            return Err(invalid(
                "tilt_rate_bins",
                format!("must be even and at least 2 (omega = 0 must be a node), got {}", self.tilt_rate_bins),
            ));
        }
        if !(1..=MAX_STEPS_LIMIT).contains(&self.max_steps) {
            return Err(invalid("max_steps", format!("must lie in [1, {MAX_STEPS_LIMIT}], got {}", self.max_steps)));
        }
        if self.threads > 256 {
            return Err(invalid("threads", format!("must be at most 256 (0 = all cores), got {}", self.threads)));
        }
        Ok(())
    }

    /// Worker threads to use.
    pub fn thread_count(&self) -> usize {
        if self.threads > 0 {
            self.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        }
    }
}

/// The lattice the solver runs on, derived from a [`DpGrid`] and a [`Problem`].
///
/// - omega nodes `m * d_omega`, `|m| <= omega_half`, `d_omega = 2 omega_max / tilt_rate_bins`;
/// - DP step `tau = n_sub * t_s`, the shortest multiple of the sample time over which
///   `alpha_max * tau >= d_omega` (one step can move omega by at least one node);
/// - controls: constant `alpha = dm * d_omega / tau` over a step, `|dm| <= m_max`,
///   `m_max = floor(alpha_max tau / d_omega)`, so omega lands exactly on a node;
/// - tilt nodes `j * d_theta`, `d_theta = tau d_omega / 2`: a step from `(j, m)` with `dm`
///   ends exactly at `j' = j + 2m + dm` (`theta' = theta + tau (omega + omega') / 2`);
/// - velocity nodes `(i - v_zero) * d_v`, `d_v = v_max / (velocity_bins velocity_subdivisions)`,
///   `i in 0..=v_nodes` (every `velocity_subdivisions`-th node is a grid node).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// Velocity node spacing, m/s.
    pub dv: f64,
    /// Highest velocity node index (= (backward_bins + velocity_bins) velocity_subdivisions).
    pub v_nodes: usize,
    /// Index of the velocity node v = 0 (= backward_bins velocity_subdivisions).
    pub v_zero: usize,
    /// Tilt node spacing, rad.
    pub d_theta: f64,
    /// Highest tilt node index.
    pub theta_nodes: usize,
    /// Tilt-rate node spacing, rad/s.
    pub d_omega: f64,
    /// Tilt-rate nodes are `-omega_half ..= omega_half`.
    pub omega_half: usize,
    /// Largest |dm| per step.
    pub m_max: usize,
    /// Output samples per DP step.
    pub n_sub: usize,
    /// DP step, s.
    pub tau: f64,
    /// Output sample time, s.
    pub sample_time: f64,
}

impl Lattice {
    /// Derives the lattice; errors name the grid field to change.
    pub fn new(grid: &DpGrid, problem: &Problem) -> Result<Lattice, PlanError> {
        let mut lat = Lattice::from_limits(grid, &problem.limits, problem.sample_time)?;
        if problem.options.forbid_backward_motion {
            lat.v_nodes -= lat.v_zero;
            lat.v_zero = 0;
        }
        Ok(lat)
    }

    /// Derives the lattice from the limits and the sample time alone.
    pub fn from_limits(grid: &DpGrid, l: &MotionLimits, ts: f64) -> Result<Lattice, PlanError> {
        grid.validate()?;
        let d_omega = 2.0 * l.rotation_velocity_max / grid.tilt_rate_bins as f64;
        let n_sub = ((d_omega / (l.rotation_acceleration_max * ts)) * (1.0 - 1e-12)).ceil().max(1.0) as usize;
        if n_sub > 1000 {
            return Err(invalid(
                "tilt_rate_bins",
                format!(
                    "{} parts give omega nodes {d_omega:.3e} rad/s apart: one DP step would last {n_sub} samples; use more parts",
                    grid.tilt_rate_bins
                ),
            ));
        }
        let tau = n_sub as f64 * ts;
        let m_max = ((l.rotation_acceleration_max * tau / d_omega) * (1.0 + 1e-12)).floor() as usize;
        let d_theta = tau * d_omega / 2.0;
        let requested = l.tilt_max / grid.tilt_bins as f64;
        if d_theta > requested * (1.0 + 1e-9) {
            return Err(invalid(
                "tilt_bins",
                format!(
                    "the exact tilt lattice for {} tilt-rate parts is {d_theta:.3e} rad, coarser than the requested \
                     theta_max / {} = {requested:.3e} rad; use fewer tilt parts or more tilt-rate parts",
                    grid.tilt_rate_bins, grid.tilt_bins
                ),
            ));
        }
        let theta_nodes = (l.tilt_max / d_theta * (1.0 + 1e-12)).floor() as usize;
        let omega_half = grid.tilt_rate_bins / 2;
        let cells = (theta_nodes + 1) * (2 * omega_half + 1);
        if cells > CELLS_MAX {
            return Err(invalid(
                "tilt_rate_bins",
                format!("the lattice would have {cells} tilt x tilt-rate cells (at most {CELLS_MAX})"),
            ));
        }
        Ok(Lattice {
            dv: l.velocity_max / (grid.velocity_bins * grid.velocity_subdivisions) as f64,
            v_nodes: (grid.velocity_bins + grid.backward_bins) * grid.velocity_subdivisions,
            v_zero: grid.backward_bins * grid.velocity_subdivisions,
            d_theta,
            theta_nodes,
            d_omega,
            omega_half,
            m_max,
            n_sub,
            tau,
            sample_time: ts,
        })
    }

    /// Number of omega nodes.
    pub fn omega_count(&self) -> usize {
        2 * self.omega_half + 1
    }

    /// Number of (theta, omega) cells.
    pub fn cells(&self) -> usize {
        (self.theta_nodes + 1) * self.omega_count()
    }

    /// Controls per cell (`2 m_max + 1`).
    pub fn controls(&self) -> usize {
        2 * self.m_max + 1
    }

    /// Cell id of tilt node `j` and signed tilt-rate node `m`.
    pub fn cell(&self, j: usize, m: i64) -> usize {
        j * self.omega_count() + (m + self.omega_half as i64) as usize
    }

    /// `(j, m)` of a cell id.
    pub fn cell_coords(&self, cell: usize) -> (usize, i64) {
        let w = self.omega_count();
        (cell / w, (cell % w) as i64 - self.omega_half as i64)
    }

    /// The cell reached from `(j, m)` with control `dm`, if on the lattice.
    pub fn successor(&self, j: usize, m: i64, dm: i64) -> Option<(usize, i64)> {
        let m2 = m + dm;
        let j2 = j as i64 + m + m2;
        (m2.unsigned_abs() as usize <= self.omega_half && j2 >= 0 && j2 as usize <= self.theta_nodes)
            .then_some((j2 as usize, m2))
    }

    /// The cell from which control `dm` leads to `(j2, m2)`, if on the lattice.
    pub fn predecessor(&self, j2: usize, m2: i64, dm: i64) -> Option<(usize, i64)> {
        let m = m2 - dm;
        let j = j2 as i64 - m - m2;
        (m.unsigned_abs() as usize <= self.omega_half && j >= 0 && j as usize <= self.theta_nodes)
            .then_some((j as usize, m))
    }

    /// Tilt of node `j`, rad.
    pub fn theta(&self, j: usize) -> f64 {
        j as f64 * self.d_theta
    }

    /// Tilt rate of node `m`, rad/s.
    pub fn omega(&self, m: i64) -> f64 {
        m as f64 * self.d_omega
    }

    /// Tilt acceleration of control `dm`, rad/s^2.
    pub fn alpha(&self, dm: i64) -> f64 {
        dm as f64 * self.d_omega / self.tau
    }

    /// Velocity of node `i`, m/s.
    pub fn velocity(&self, i: usize) -> f64 {
        (i as f64 - self.v_zero as f64) * self.dv
    }
}
