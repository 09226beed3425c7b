//! Closed-loop simulation of a planned slew with receding-horizon replanning: the paper's
//! case for onboard use.
//!
//! The simulated body (the true inertia, which differs from the plan's nominal one, and a
//! disturbance torque) is integrated by Dormand-Prince at a relative tolerance of 1e-11
//! between control instants; the command is held constant over each control period (zero-order
//! hold). At every control instant the attitude and rate are measured with seeded Gaussian
//! noise and the command is
//!
//! `T = sat(T_ff + I (-k_p e - k_d (omega - omega_r)))`, `e = 2 sgn(q_e4) vec(q_e)`,
//! `q_e = q_r^* q`,
//!
//! a quaternion-error PD law about the reference `(q_r, omega_r)` with the plan's feed-forward
//! torque `T_ff` (nominal inertia `I`; `k_p = w_n^2`, `k_d = 2 zeta w_n`), saturated per
//! axis at the actuator bounds. (The reference rate is compared in the body frame without
//! the rotation by `q_e`: the difference is second order in the error.)
//!
//! Every replan period the planner is run again from the *measured* state to the original
//! target, with the start's angular acceleration pinned to the one the current command
//! gives the nominal body (`alpha_0 = I^-1 (T - omega x I omega)`), so that the new plan's
//! feed-forward torque starts where the command is, and warm-started from the previous
//! plan. A replan that needs more than its compute budget (`replan_iterations` SQP
//! iterations over all its starts) or does not converge is discarded, and the previous plan
//! continues. The budget is counted, not timed, so a simulation with a seed gives the same
//! result on any machine under any load; an optional wall-clock `deadline` discards, in
//! addition, the replans that took longer than it on this machine (for timing studies,
//! whose results then depend on the machine). The simulation is paused while the planner
//! runs: a replan takes effect at the instant of its measurement. When the current plan has
//! less than `final_phase` left, replanning stops and the feedback finishes the slew.
//!
//! The run ends `hold` after the current plan's end (replans may move it; never before the
//! first plan's `t_f + hold`, at most [`END_FACTOR`] times that `t_f` plus the hold). A
//! replan that ends later than the current plan by more than [`SLOWER_TOL`] of the first
//! plan's `t_f` has found a slower branch and is discarded. The run reaches its target when, at its
//! end, the attitude is within
//! `attitude_tolerance_deg` and every body rate within `rate_tolerance` of the target
//! ([`ClosedLoopSummary::reached`]). A state that stops being finite ends the run with
//! [`SimulationError::NonFinite`].
//!
//! The plans use a fraction `plan_margin` of the torque bounds, the rest being the
//! feedback's authority: a time-optimal plan at the full bound leaves none, and a body
//! heavier than the plan's cannot follow it on time (on the paper's Table 2 slew with a 10 %
//! inertia error the plan alone ends 8.4 deg off; replanning lands, later than planned;
//! `examples/closed_loop.rs` compares margins). A replan's bounds widen, up to the
//! actuator's, to contain the command it starts from.
//!
//! ```
//! use attitude::closed_loop::{simulate, ClosedLoopSettings, InertiaError};
//! use attitude::slew::{Maneuver, SlewSettings};
//! use attitude::{RigidBody, TorqueBounds};
//!
//! // 90 deg about z, rest to rest, a body 10 % heavier than planned
//! let h = std::f64::consts::FRAC_PI_4;
//! let m = Maneuver::new(
//!     RigidBody::principal([1.0, 1.0, 1.0]).unwrap(),
//!     TorqueBounds::symmetric([1.0; 3]).unwrap(),
//!     [0.0, 0.0, 0.0, 1.0],
//!     [0.0, 0.0, h.sin(), h.cos()],
//!     [0.0; 3],
//!     [0.0; 3],
//! )
//! .unwrap();
//! let plan = SlewSettings { order: 5, points: 25, ..SlewSettings::default() };
//! let sim = ClosedLoopSettings {
//!     inertia_error: InertiaError::PerAxis([0.1; 3]),
//!     ..ClosedLoopSettings::default()
//! };
//! let run = simulate(&m, &plan, &sim).unwrap();
//! assert!(run.summary.reached && run.summary.final_attitude_error_deg < 0.1);
//! assert!(run.summary.max_command_jump < 0.01);
//! ```
mod track;

pub use track::{ReferenceState, Track};

use crate::exp_log::exp;
use crate::slew::{solve, Maneuver, Pin, SlewSettings};
use crate::time_optimal::attitude_error_deg;
use crate::{AttitudeError, Quat, RigidBody, TorqueBounds};
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::rng::SplitMix64;
use serde::Serialize;
use std::time::Instant;

/// Relative margin inside the torque bounds of a replan's pinned start torque.
pub const PIN_MARGIN: f64 = 1e-3;

/// Most control periods a simulation spans (its log holds one step per period).
pub const MAX_STEPS: f64 = 1e7;

/// Most replans a simulation makes (`t_f / replan_period`).
pub const MAX_REPLANS: f64 = 1e4;

/// Largest rate-noise deviation, rad/s (beyond any gyro's).
pub const MAX_NOISE_RATE: f64 = 10.0;

/// Largest damping ratio of the feedback.
pub const MAX_DAMPING: f64 = 10.0;

/// A replan may end later than the current plan by this fraction of the first plan's `t_f`
/// (model errors lengthen the way); a later one is discarded as slower.
pub const SLOWER_TOL: f64 = 0.25;

/// The run ends `hold` after the current plan's end, and at most this many times the first
/// plan's `t_f` plus the hold.
pub const END_FACTOR: f64 = 2.0;

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimulationError {
    /// A setting out of its range; names the setting.
    #[error("{key}: {message}")]
    Invalid {
        /// The setting.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The first plan failed.
    #[error("the first plan failed: {0}")]
    Plan(#[from] AttitudeError),
    /// The first plan did not converge (its status).
    #[error("the first plan did not converge ({0})")]
    NotConverged(String),
    /// The integration of the body failed.
    #[error("integration: {0}")]
    Integration(#[from] flatness_core::CoreError),
    /// The simulated state stopped being finite.
    #[error("the simulated state is not finite at t = {t} s ({what})")]
    NonFinite {
        /// Simulation time, s.
        t: f64,
        /// What turned non-finite.
        what: &'static str,
    },
}

/// The inertia the simulated body has, relative to the plan's nominal one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum InertiaError {
    /// Per-axis relative errors `e`: `I_true = D I D`, `D = diag(sqrt(1 + e_i))` (the
    /// principal moments of a diagonal inertia scaled by `1 + e_i`).
    PerAxis([f64; 3]),
    /// A symmetric matrix `E` relative to the largest diagonal moment:
    /// `I_true = I + E max_i I_ii`.
    Matrix([[f64; 3]; 3]),
}

/// Settings of a closed-loop simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoopSettings {
    /// The simulated body's inertia relative to the nominal.
    pub inertia_error: InertiaError,
    /// Constant disturbance torque, body axes, N m.
    pub disturbance_torque: [f64; 3],
    /// Standard deviation of the attitude noise, per axis, degrees.
    pub noise_attitude_deg: f64,
    /// Standard deviation of the rate noise, per axis, rad/s.
    pub noise_rate: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Control period (zero-order hold), s.
    pub control_period: f64,
    /// Replan period, s (0: no replanning).
    pub replan_period: f64,
    /// Compute budget of a replan: SQP iterations over all its starts. A replan that needs
    /// more is late and discarded; counted, not timed, so results do not depend on the
    /// machine.
    pub replan_iterations: usize,
    /// Optional wall-clock deadline of a replan, s, for timing studies: a replan that took
    /// longer on this machine is discarded too (results then depend on the machine's speed
    /// and load).
    pub deadline: Option<f64>,
    /// Replanning stops when the current plan has less than this left, s.
    pub final_phase: f64,
    /// Natural frequency of the feedback, rad/s.
    pub bandwidth: f64,
    /// Damping ratio of the feedback.
    pub damping: f64,
    /// Simulated time after the first plan's `t_f`, s (the final errors are taken there).
    pub hold: f64,
    /// Fraction of the actuator bounds the plans may use (the rest is the feedback's
    /// authority against model errors and disturbances), in `(0, 1]`.
    pub plan_margin: f64,
    /// The target is reached when the final attitude error is at most this, degrees.
    pub attitude_tolerance_deg: f64,
    /// ... and every final body-rate error at most this, rad/s.
    pub rate_tolerance: f64,
}

impl Default for ClosedLoopSettings {
    fn default() -> Self {
        Self {
            inertia_error: InertiaError::PerAxis([0.0; 3]),
            disturbance_torque: [0.0; 3],
            noise_attitude_deg: 0.0,
            noise_rate: 0.0,
            seed: 1,
            control_period: 0.01,
            replan_period: 0.25,
            replan_iterations: 200,
            deadline: None,
            final_phase: 0.5,
            bandwidth: 10.0,
            damping: 0.9,
            hold: 0.5,
            plan_margin: 0.95,
            attitude_tolerance_deg: 0.1,
            rate_tolerance: 1e-2,
        }
    }
}

/// One control step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Step {
    /// Time, s.
    pub t: f64,
    /// True attitude.
    pub q: [f64; 4],
    /// True body rate, rad/s.
    pub omega: [f64; 3],
    /// Command (feed-forward plus feedback, saturated), N m.
    pub torque: [f64; 3],
    /// The plan's feed-forward torque, N m.
    pub feed_forward: [f64; 3],
    /// Whether a new plan took effect at this step.
    pub replan: bool,
}

/// What a simulation shows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClosedLoopSummary {
    /// `t_f` of the first plan, s.
    pub tf_planned: f64,
    /// Attitude error against the target at the end of the run, `end_time_s` (the first
    /// control instant `hold` after the current plan's end, and not before `tf_planned +
    /// hold`), degrees; for a maneuver that ends moving, against its final state
    /// carried on at the final rate from the last plan's end ([`Track::final_attitude_at`]).
    pub final_attitude_error_deg: f64,
    /// Largest body-rate error against the target there, rad/s.
    pub final_rate_error: f64,
    /// Whether both are within the settings' tolerances.
    pub reached: bool,
    /// From when on the attitude error stays within 0.1 deg to the end of the simulation, s
    /// (absent if it does not).
    pub settle_time_s: Option<f64>,
    /// Replans that took effect.
    pub replans: usize,
    /// Replans discarded for exceeding their compute budget (or the wall-clock deadline).
    pub replans_missed: usize,
    /// Replans discarded for not converging.
    pub replans_failed: usize,
    /// Replans discarded for ending later than the current plan ([`SLOWER_TOL`]).
    pub replans_slower: usize,
    /// When the run ended and the final errors were taken, s.
    pub end_time_s: f64,
    /// Median SQP iterations of the replans (absent without replans).
    pub replan_iterations_median: Option<f64>,
    /// Most SQP iterations of a replan.
    pub replan_iterations_max: Option<usize>,
    /// Median wall-clock time of the replans, s (absent without replans). Machine-dependent:
    /// reported, and used, only with a wall-clock deadline; see [`ClosedLoopRun::replan_times_s`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replan_time_median_s: Option<f64>,
    /// Largest wall-clock time of a replan, s (as above).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replan_time_max_s: Option<f64>,
    /// Time with at least one axis saturated, s.
    pub saturated_time_s: f64,
    /// Largest jump of the command at a replan, relative to the bound (per axis, the
    /// largest).
    pub max_command_jump: f64,
    /// Largest command relative to its bound over the run (at most 1 by construction).
    pub max_command_ratio: f64,
}

/// What became of a replan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum ReplanOutcome {
    /// The new plan took effect.
    Applied,
    /// Converged beyond its compute budget (or after the wall-clock deadline): discarded.
    Missed,
    /// Converged in time, but to a plan that ends later than the current one by more than
    /// [`SLOWER_TOL`] of the first plan's `t_f`: discarded.
    Slower,
    /// Did not converge (the status or error): discarded.
    Failed(String),
}

/// One replan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Replan {
    /// Simulation time of the measurement it starts from, s.
    pub t: f64,
    /// SQP iterations of the solve, over all its starts.
    pub iterations: usize,
    /// Wall-clock time of the solve, s (only with a wall-clock deadline).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solve_time_s: Option<f64>,
    /// The new plan's duration, s (absent when the planner returned none).
    pub tf: Option<f64>,
    /// What became of it.
    pub outcome: ReplanOutcome,
}

/// A simulated run.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopRun {
    /// The summary.
    pub summary: ClosedLoopSummary,
    /// Every control step.
    pub steps: Vec<Step>,
    /// Every replan.
    pub replans: Vec<Replan>,
    /// Wall-clock time of every replan, s, in the order of `replans` (always measured).
    pub replan_times_s: Vec<f64>,
}

impl ClosedLoopSettings {
    /// Check every setting's range.
    pub fn validate(&self) -> Result<(), SimulationError> {
        let bad = |key, message: String| Err(SimulationError::Invalid { key, message });
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !positive(self.control_period) {
            return bad(
                "control_period",
                format!("must be positive, got {}", self.control_period),
            );
        }
        if !nonneg(self.replan_period) {
            return bad(
                "replan_period",
                format!("must be 0 or positive, got {}", self.replan_period),
            );
        }
        if self.replan_period > 0.0 && self.replan_period < self.control_period {
            return bad(
                "replan_period",
                format!(
                    "must be at least the control period ({} s), got {}",
                    self.control_period, self.replan_period
                ),
            );
        }
        if let Some(d) = self.deadline {
            if !positive(d) {
                return bad("deadline", format!("must be positive, got {d}"));
            }
        }
        if self.replan_iterations == 0 {
            return bad("replan_iterations", "must be at least 1, got 0".into());
        }
        for (key, v) in [("bandwidth", self.bandwidth), ("damping", self.damping)] {
            if !positive(v) {
                return bad(key, format!("must be positive, got {v}"));
            }
        }
        if self.damping > MAX_DAMPING {
            return bad(
                "damping",
                format!("must be at most {MAX_DAMPING}, got {}", self.damping),
            );
        }
        // the PD feedback acts through a zero-order hold: sampled at least ~6 times per
        // radian of its natural motion (w_n dt <= 1, 2 zeta w_n dt <= 2), or the discrete
        // loop is no longer the continuous one (and diverges as w_n dt nears 2)
        let wdt = self.bandwidth * self.control_period;
        if wdt > 1.0 {
            // (at or below the default bandwidth the hold is what is too slow)
            let key = if self.bandwidth <= Self::default().bandwidth {
                "control_period"
            } else {
                "bandwidth"
            };
            return bad(
                key,
                format!(
                    "bandwidth x control_period = {wdt:.3e}, at most 1: the feedback cannot be faster than its zero-order hold (lower bandwidth or control_period)"
                ),
            );
        }
        if self.damping * wdt > 1.0 {
            return bad(
                "damping",
                format!(
                    "damping x bandwidth x control_period = {:.3e}, at most 1: the rate feedback would overshoot within one hold",
                    self.damping * wdt
                ),
            );
        }
        for (key, v) in [
            ("attitude_tolerance_deg", self.attitude_tolerance_deg),
            ("rate_tolerance", self.rate_tolerance),
        ] {
            if !positive(v) {
                return bad(key, format!("must be positive, got {v}"));
            }
        }
        for (key, v) in [
            ("final_phase", self.final_phase),
            ("hold", self.hold),
            ("noise_attitude_deg", self.noise_attitude_deg),
            ("noise_rate", self.noise_rate),
        ] {
            if !nonneg(v) {
                return bad(key, format!("must be 0 or positive, got {v}"));
            }
        }
        if self.noise_attitude_deg > 180.0 {
            return bad(
                "noise_attitude_deg",
                format!("must be at most 180, got {}", self.noise_attitude_deg),
            );
        }
        if self.noise_rate > MAX_NOISE_RATE {
            return bad(
                "noise_rate",
                format!(
                    "must be at most {MAX_NOISE_RATE} rad/s, got {}",
                    self.noise_rate
                ),
            );
        }
        if !(self.plan_margin > 0.0 && self.plan_margin <= 1.0) {
            return bad(
                "plan_margin",
                format!("must be in (0, 1], got {}", self.plan_margin),
            );
        }
        if self.disturbance_torque.iter().any(|v| !v.is_finite()) {
            return bad(
                "disturbance_torque",
                format!("must be finite, got {:?}", self.disturbance_torque),
            );
        }
        match self.inertia_error {
            InertiaError::PerAxis(e) if e.iter().any(|v| !(v.is_finite() && *v > -1.0)) => bad(
                "inertia_error",
                format!("relative errors must exceed -1, got {e:?}"),
            ),
            InertiaError::Matrix(m) if m.iter().flatten().any(|v| !v.is_finite()) => {
                bad("inertia_error", format!("must be finite, got {m:?}"))
            }
            InertiaError::Matrix(m) if (0..3).any(|i| (0..3).any(|j| m[i][j] != m[j][i])) => {
                bad("inertia_error", format!("must be symmetric, got {m:?}"))
            }
            _ => Ok(()),
        }
    }

    /// Check every setting against the maneuver `m` too: the simulated body must be a rigid
    /// body, and the disturbance within the actuator's authority on every axis (a larger one
    /// no command can reject).
    pub fn validate_for(&self, m: &Maneuver) -> Result<(), SimulationError> {
        self.validate()?;
        self.true_body(&m.body)?;
        for i in 0..3 {
            let authority = m.bounds.max[i].min(-m.bounds.min[i]);
            let d = self.disturbance_torque[i];
            if d.abs() >= authority {
                return Err(SimulationError::Invalid {
                    key: "disturbance_torque",
                    message: format!(
                        "|{d}| on axis {i} is not below the torque bound there ({authority}): no command can reject it"
                    ),
                });
            }
        }
        Ok(())
    }

    /// The simulated body of the nominal `body`.
    pub fn true_body(&self, body: &RigidBody) -> Result<RigidBody, SimulationError> {
        let i = body.inertia();
        let m = match self.inertia_error {
            InertiaError::PerAxis(e) => {
                let d: Vec<f64> = e.iter().map(|v| (1.0 + v).sqrt()).collect();
                std::array::from_fn(|r| std::array::from_fn(|c| d[r] * i[r][c] * d[c]))
            }
            InertiaError::Matrix(e) => {
                let s = (0..3).map(|k| i[k][k]).fold(0.0, f64::max);
                std::array::from_fn(|r| std::array::from_fn(|c| i[r][c] + e[r][c] * s))
            }
        };
        RigidBody::new(m).map_err(|e| SimulationError::Invalid {
            key: "inertia_error",
            message: format!("the simulated inertia is not admissible: {e}"),
        })
    }
}

/// The current plan as a start for a replan at simulation time `t`: its boundary block and
/// its speed law scaled to end at the same time (every law here is linear in its
/// parameters).
fn warm_start(track: &Track, t: f64) -> Vec<f64> {
    let p = &track.plan;
    let law = p.settings.speed_law;
    let nb = p.decision.len() - p.speed_params.len();
    let remaining = (track.end() - t).max(1e-3 * p.tf);
    let mut x = p.decision[..nb].to_vec();
    x.extend(law.scaled(&p.speed_params, p.tf / remaining));
    x
}

/// The median of `v` (`None` when empty).
pub fn median(v: &[f64]) -> Option<f64> {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    (n > 0).then(|| {
        if n % 2 == 1 {
            s[n / 2]
        } else {
            0.5 * (s[n / 2 - 1] + s[n / 2])
        }
    })
}

/// Fly the slew `m` planned with `plan` in closed loop under `sim` (see the module docs).
pub fn simulate(
    m: &Maneuver,
    plan: &SlewSettings,
    sim: &ClosedLoopSettings,
) -> Result<ClosedLoopRun, SimulationError> {
    sim.validate_for(m)?;
    let body = m.body;
    let truth = sim.true_body(&body)?;
    let bounds = m.bounds;
    let plan_bounds = TorqueBounds::new(
        bounds.min.map(|v| v * sim.plan_margin),
        bounds.max.map(|v| v * sim.plan_margin),
    )?;
    let nominal = Maneuver {
        bounds: plan_bounds,
        ..m.clone()
    };
    let first = solve(&nominal, plan)?;
    if !first.status.is_converged() {
        return Err(SimulationError::NotConverged(format!("{:?}", first.status)));
    }
    let tf_planned = first.tf;
    // (the run may last until a replanned end, at most END_FACTOR t_f, plus the hold)
    let span = (END_FACTOR * tf_planned + sim.hold) / sim.control_period;
    if span > MAX_STEPS {
        return Err(SimulationError::Invalid {
            key: if sim.hold > tf_planned {
                "hold"
            } else {
                "control_period"
            },
            message: format!(
                "{END_FACTOR} t_f + hold = {} s is {span:.3e} control periods, at most {MAX_STEPS:e}",
                END_FACTOR * tf_planned + sim.hold
            ),
        });
    }
    if sim.replan_period > 0.0 && tf_planned / sim.replan_period > MAX_REPLANS {
        return Err(SimulationError::Invalid {
            key: "replan_period",
            message: format!(
                "the plan lasts {tf_planned:.4e} s: {:.3e} replans, at most {MAX_REPLANS:e} (a longer replan_period, or a larger plan_margin for a shorter plan)",
                tf_planned / sim.replan_period
            ),
        });
    }
    let mut track = Track {
        plan: first,
        start: 0.0,
    };
    let dt = sim.control_period;
    // the last control step: `hold` after the current plan's end (never before the first
    // plan's), at most END_FACTOR times the first t_f plus the hold
    let last_step = |track: &Track| {
        let end = (track.end().max(tf_planned) + sim.hold).min(END_FACTOR * tf_planned + sim.hold);
        (end / dt).ceil() as usize
    };
    let steps_n = last_step(&track);
    let (kp, kd) = (
        sim.bandwidth * sim.bandwidth,
        2.0 * sim.damping * sim.bandwidth,
    );
    if !(kp.is_finite() && kd.is_finite()) {
        return Err(SimulationError::NonFinite {
            t: 0.0,
            what: "feedback gains",
        });
    }
    let mut rng = SplitMix64::new(sim.seed);
    let noise_att = sim.noise_attitude_deg.to_radians();
    let mut x: Vec<f64> = m.q0.to_array().to_vec();
    x.extend(m.w0);
    let mut steps = Vec::with_capacity(steps_n + 1);
    let mut log: Vec<Replan> = Vec::new();
    let mut replan_times = Vec::new();
    let mut replan_iterations = Vec::new();
    let mut next_replan = sim.replan_period;
    let mut prev_cmd: Option<[f64; 3]> = None;
    let (mut saturated, mut max_jump, mut max_ratio) = (0.0, 0.0f64, 0.0f64);
    let tol = Tolerances {
        rtol: 1e-11,
        atol: 1e-13,
        max_steps: 1_000_000,
    };
    let (mut final_att, mut final_rate) = (f64::NAN, f64::NAN);
    for k in 0.. {
        let t = k as f64 * dt;
        let q = Quat::new(x[0], x[1], x[2], x[3]);
        let q = q * (1.0 / q.norm_sq().sqrt());
        let w = [x[4], x[5], x[6]];
        // measurement: a small random rotation and rate noise
        let dq = exp([0, 1, 2].map(|_| noise_att * rng.normal()));
        let qm = q * dq;
        let wm = [0, 1, 2].map(|i| w[i] + sim.noise_rate * rng.normal());
        let mut replanned = false;
        if sim.replan_period > 0.0 && t + 1e-12 >= next_replan {
            next_replan += sim.replan_period;
            if track.end() - t > sim.final_phase {
                // the angular acceleration the current command gives the nominal body, so
                // that the new plan's torque starts at the command. The replan's bounds widen
                // (up to the actuator's) to contain that command, and a command at the
                // actuator's bound is pinned a fraction PIN_MARGIN inside it: the torque at
                // the plan's start is fixed by the pin, and a fixed row exactly at its bound
                // leaves the QP no room for round-off.
                let cmd = prev_cmd.unwrap_or([0.0; 3]);
                let inside = 1.0 - PIN_MARGIN;
                let lo: [f64; 3] = std::array::from_fn(|i| {
                    plan_bounds.min[i].min(cmd[i] / inside).max(bounds.min[i])
                });
                let hi: [f64; 3] = std::array::from_fn(|i| {
                    plan_bounds.max[i].max(cmd[i] / inside).min(bounds.max[i])
                });
                let pinned: [f64; 3] =
                    std::array::from_fn(|i| cmd[i].clamp(inside * lo[i], inside * hi[i]));
                let alpha = body.euler(wm, pinned);
                let replan_bounds = TorqueBounds::new(lo, hi)?;
                let started = Instant::now();
                let result = Maneuver::new(
                    body,
                    replan_bounds,
                    qm.to_array(),
                    m.qf.to_array(),
                    wm,
                    m.wf,
                )
                .and_then(|mm| {
                    let mut s = plan.clone();
                    s.pins.retain(|p| p.at_end);
                    s.pins.push(Pin {
                        at_end: false,
                        derivative: 1,
                        value: alpha,
                    });
                    s.warm_starts = vec![warm_start(&track, t)];
                    solve(&mm, &s)
                });
                let elapsed = started.elapsed().as_secs_f64();
                replan_times.push(elapsed);
                let iterations = result.as_ref().map_or(0, |p| p.iterations);
                replan_iterations.push(iterations as f64);
                let in_time = iterations <= sim.replan_iterations
                    && sim.deadline.is_none_or(|d| elapsed <= d);
                let (tf, outcome) = match result {
                    Ok(p) if p.status.is_converged() && p.dense_violation <= 1e-6 => {
                        let tf = p.tf;
                        // a replan that ends later than the current plan by more than
                        // SLOWER_TOL of the first plan's t_f has found a slower branch (on a
                        // near-180 deg slew, the other way round): the current plan goes on
                        let slower = t + tf > track.end() + SLOWER_TOL * tf_planned;
                        if in_time && slower {
                            (Some(tf), ReplanOutcome::Slower)
                        } else if in_time {
                            track = Track { plan: p, start: t };
                            replanned = true;
                            (Some(tf), ReplanOutcome::Applied)
                        } else {
                            (Some(tf), ReplanOutcome::Missed)
                        }
                    }
                    Ok(p) => (Some(p.tf), ReplanOutcome::Failed(format!("{:?}", p.status))),
                    Err(e) => (None, ReplanOutcome::Failed(e.to_string())),
                };
                log.push(Replan {
                    t,
                    iterations,
                    solve_time_s: sim.deadline.map(|_| elapsed),
                    tf,
                    outcome,
                });
            }
        }
        let r = track.at(t);
        let ff = r.torque;
        // quaternion-error PD about the reference, on the measured state
        let mut qe = r.q.conj() * qm;
        if qe.w < 0.0 {
            qe = -qe;
        }
        let e = qe.vec().map(|v| 2.0 * v);
        let fb = body.apply(std::array::from_fn(|i| {
            -kp * e[i] - kd * (wm[i] - r.omega[i])
        }));
        let mut cmd = [0.0; 3];
        let mut sat = false;
        for i in 0..3 {
            let u = ff[i] + fb[i];
            cmd[i] = u.clamp(bounds.min[i], bounds.max[i]);
            sat |= cmd[i] != u;
            let b = if cmd[i] >= 0.0 {
                bounds.max[i]
            } else {
                -bounds.min[i]
            };
            max_ratio = max_ratio.max(cmd[i].abs() / b);
        }
        if replanned {
            if let Some(p) = prev_cmd {
                for i in 0..3 {
                    let b = bounds.max[i].min(-bounds.min[i]);
                    max_jump = max_jump.max((cmd[i] - p[i]).abs() / b);
                }
            }
        }
        steps.push(Step {
            t,
            q: q.to_array(),
            omega: w,
            torque: cmd,
            feed_forward: ff,
            replan: replanned,
        });
        if k >= last_step(&track) {
            final_att = attitude_error_deg(q, track.final_attitude_at(t));
            // (a NaN-propagating max: a non-finite rate must not read as 0)
            final_rate = (0..3)
                .map(|i| (w[i] - m.wf[i]).abs())
                .fold(0.0, |a: f64, b| {
                    if a.is_nan() || b.is_nan() {
                        f64::NAN
                    } else {
                        a.max(b)
                    }
                });
            break;
        }
        if sat {
            saturated += dt;
        }
        prev_cmd = Some(cmd);
        let total: [f64; 3] = std::array::from_fn(|i| cmd[i] + sim.disturbance_torque[i]);
        x = integrate(
            |_, x, dx| truth.state_derivative(x, total, dx),
            t,
            &x,
            t + dt,
            tol,
        )?;
        if x.iter().any(|v| !v.is_finite()) {
            return Err(SimulationError::NonFinite {
                t: t + dt,
                what: "attitude or body rate",
            });
        }
    }
    // settled: the error within 0.1 deg from some step to the end
    let settle_time_s = {
        let mut at = None;
        for s in steps.iter().rev() {
            let q = Quat::new(s.q[0], s.q[1], s.q[2], s.q[3]);
            if attitude_error_deg(q, track.final_attitude_at(s.t)) <= 0.1 {
                at = Some(s.t);
            } else {
                break;
            }
        }
        at
    };
    let count = |f: &dyn Fn(&ReplanOutcome) -> bool| log.iter().filter(|r| f(&r.outcome)).count();
    Ok(ClosedLoopRun {
        summary: ClosedLoopSummary {
            tf_planned,
            final_attitude_error_deg: final_att,
            final_rate_error: final_rate,
            reached: final_att <= sim.attitude_tolerance_deg && final_rate <= sim.rate_tolerance,
            settle_time_s,
            replans: count(&|o| matches!(o, ReplanOutcome::Applied)),
            replans_missed: count(&|o| matches!(o, ReplanOutcome::Missed)),
            replans_failed: count(&|o| matches!(o, ReplanOutcome::Failed(_))),
            replans_slower: count(&|o| matches!(o, ReplanOutcome::Slower)),
            end_time_s: steps.last().map_or(0.0, |s| s.t),
            replan_iterations_median: median(&replan_iterations),
            replan_iterations_max: log.iter().map(|r| r.iterations).max(),
            replan_time_median_s: sim.deadline.and(median(&replan_times)),
            replan_time_max_s: sim
                .deadline
                .and(replan_times.iter().copied().reduce(f64::max)),
            saturated_time_s: saturated,
            max_command_jump: max_jump,
            max_command_ratio: max_ratio,
        },
        steps,
        replans: log,
        replan_times_s: replan_times,
    })
}
