//! The docking as an optimal control problem, solved by the Gauss pseudospectral method
//! (`solvers::Pseudospectral`): the true minimum-time docking the IDVD plan is measured
//! against.
//!
//! The end conditions depend on `t_f` through the target's attitude; the transcription's
//! problems are autonomous with end conditions on the final state alone, so the target's
//! attitude `p` and body rate `omega_t` are states too (torque-free Euler equations), and,
//! with the frame's rotation, so is the clock. States `[r, v, q, omega, p, omega_t (, t)]`,
//! controls the body force `F_b` (N) and the torque `T` (N m) within their per-axis bounds;
//! the keep-out sphere is a path constraint at the nodes. The transcription is solved in
//! scaled units ([`solvers::ScaledOcp`]).
use super::plan::DockingSolution;
use super::{Docking, DockingMode};
use crate::transfer::TransferError;
use attitude::time_optimal::attitude_error_deg;
use attitude::Quat;
use flatness_core::integrate::{integrate, Tolerances};
use flatness_core::{Scalar, Trajectory};
use nalgebra::Vector3;
use serde::Serialize;
use solvers::argmin_sqp::SqpObservers;
use solvers::NodeTrajectory;
use solvers::{
    Collocation, OcpScaling, OptimalControlProblem, Pseudospectral, ScaledOcp, SparseSqpSettings,
    SqpStatus,
};
use std::time::Instant;

/// The docking as an optimal control problem.
#[derive(Debug, Clone, PartialEq)]
pub struct DockingOcp {
    docking: Docking,
    tf_max: f64,
}

fn cross<T: Scalar>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn quat<T: Scalar>(x: &[T]) -> Quat<T> {
    Quat::new(x[0], x[1], x[2], x[3])
}

/// The CW frame's attitude relative to inertial space at `t` (about z at the mean motion).
fn frame<T: Scalar>(n: f64, t: T) -> Quat<T> {
    let h = t * T::cst(0.5 * n);
    Quat::new(T::zero(), T::zero(), h.sin(), h.cos())
}

impl DockingOcp {
    /// The problem with final times up to `tf_max`.
    pub fn new(docking: &Docking, tf_max: f64) -> Result<Self, TransferError> {
        docking.validate()?;
        if !(tf_max.is_finite() && tf_max > 0.0) {
            return Err(TransferError::Invalid(format!(
                "tf_max must be positive, got {tf_max}"
            )));
        }
        Ok(Self {
            docking: docking.clone(),
            tf_max,
        })
    }

    /// The CW-frame force of the body force `f_b` at attitude `q` and time `t`.
    fn cw_force<T: Scalar>(&self, q: Quat<T>, f_b: [T; 3], t: T) -> [T; 3] {
        let f = q.rotate(f_b);
        if self.docking.frame_rotation {
            frame(self.docking.mean_motion, t).conj().rotate(f)
        } else {
            f
        }
    }

    /// The port mismatch `(position, velocity)` in the CW frame, chaser minus target, of a
    /// state.
    pub(super) fn port_mismatch<T: Scalar>(&self, x: &[T]) -> ([T; 3], [T; 3]) {
        let d = &self.docking;
        let v3 = |a: [f64; 3]| a.map(T::cst);
        let (q, p) = (quat(&x[6..10]), quat(&x[13..17]));
        let wc = q.rotate([x[10], x[11], x[12]]);
        let wt = p.rotate([x[17], x[18], x[19]]);
        let (pc, pt) = (q.rotate(v3(d.chaser_port)), p.rotate(v3(d.target_port)));
        let (mut oc, mut vc, mut ot, mut vt) = (pc, cross(wc, pc), pt, cross(wt, pt));
        if d.frame_rotation {
            // inertial offsets and their rates into the CW frame, which turns at n about z
            let f = frame(d.mean_motion, x[20]).conj();
            let nz = [T::zero(), T::zero(), T::cst(d.mean_motion)];
            for (o, v) in [(&mut oc, &mut vc), (&mut ot, &mut vt)] {
                *o = f.rotate(*o);
                let vr = f.rotate(*v);
                let c = cross(nz, *o);
                *v = std::array::from_fn(|i| vr[i] - c[i]);
            }
        }
        (
            std::array::from_fn(|i| x[i] + oc[i] - ot[i]),
            std::array::from_fn(|i| x[3 + i] + vc[i] - vt[i]),
        )
    }
}

impl OptimalControlProblem for DockingOcp {
    fn state_dim(&self) -> usize {
        20 + usize::from(self.docking.frame_rotation)
    }
    fn control_dim(&self) -> usize {
        6
    }
    /// Clohessy-Wiltshire with the body force turned into the CW frame, the chaser's
    /// kinematics and Euler equations, the target's torque-free ones, and `t' = 1`.
    fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
        let d = &self.docking;
        let r = Vector3::new(x[0], x[1], x[2]);
        let v = Vector3::new(x[3], x[4], x[5]);
        let drift = d.dynamics().drift(&r, &v);
        let q = quat(&x[6..10]);
        let t = if d.frame_rotation { x[20] } else { T::zero() };
        let f = self.cw_force(q, [u[0], u[1], u[2]], t);
        let m = T::cst(1.0 / d.mass);
        for i in 0..3 {
            dx[i] = x[3 + i];
            dx[3 + i] = drift[i] + f[i] * m;
        }
        let w = [x[10], x[11], x[12]];
        dx[6..10].copy_from_slice(&(q * Quat::pure(w) * T::cst(0.5)).to_array());
        dx[10..13].copy_from_slice(&d.chaser_body.euler(w, [u[3], u[4], u[5]]));
        let p = quat(&x[13..17]);
        let wt = [x[17], x[18], x[19]];
        dx[13..17].copy_from_slice(&(p * Quat::pure(wt) * T::cst(0.5)).to_array());
        dx[17..20].copy_from_slice(&d.target_body.euler(wt, [T::zero(); 3]));
        if d.frame_rotation {
            dx[20] = T::one();
        }
    }
    fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let d = &self.docking;
        let mut lo: Vec<f64> = d.force_max.iter().map(|f| -f).collect();
        lo.extend(d.torque_bounds.min);
        let mut hi = d.force_max.to_vec();
        hi.extend(d.torque_bounds.max);
        (lo, hi)
    }
    fn initial_state(&self) -> Vec<f64> {
        let d = &self.docking;
        let mut x: Vec<f64> = d.r0.iter().chain(&d.v0).copied().collect();
        x.extend(d.q0.to_array());
        x.extend(d.w0);
        x.extend(d.target_q0.to_array());
        x.extend(d.target_w0);
        if d.frame_rotation {
            x.push(0.0);
        }
        x
    }
    /// Not a fixed state (the end depends on the target's): the initial state, as the
    /// reference of guesses only.
    fn final_state(&self) -> Vec<f64> {
        self.initial_state()
    }
    /// The ports coincide with equal velocities (6); in the full mode also the vector part
    /// of `(p q_dock)^* q` (3: both signs are the same attitude, and the kinematics conserve
    /// `|q|`) and the relative angular velocity `R(q) omega - R(p) omega_t` (3).
    fn final_dim(&self) -> usize {
        match self.docking.mode {
            DockingMode::Full { .. } => 12,
            DockingMode::Port { .. } => 6,
        }
    }
    fn final_residual<T: Scalar>(&self, x: &[T], r: &mut [T]) {
        let (dp, dv) = self.port_mismatch(x);
        r[..3].copy_from_slice(&dp);
        r[3..6].copy_from_slice(&dv);
        if let DockingMode::Full { q_dock } = self.docking.mode {
            let (q, p) = (quat(&x[6..10]), quat(&x[13..17]));
            let e = (p * Quat::from_f64(q_dock)).conj() * q;
            r[6..9].copy_from_slice(&e.vec());
            let wc = q.rotate([x[10], x[11], x[12]]);
            let wt = p.rotate([x[17], x[18], x[19]]);
            for i in 0..3 {
                r[9 + i] = wc[i] - wt[i];
            }
        }
    }
    fn path_dim(&self) -> usize {
        usize::from(self.docking.keep_out_radius.is_some())
    }
    fn path<T: Scalar>(&self, x: &[T], _u: &[T], g: &mut [T]) {
        if let Some(rk) = self.docking.keep_out_radius {
            g[0] = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]) * T::cst(1.0 / (rk * rk)) - T::one();
        }
    }
    fn final_time_bounds(&self) -> (f64, f64) {
        (1e-3 * self.tf_max, self.tf_max)
    }
    fn state_names(&self) -> Vec<String> {
        let mut n: Vec<String> = [
            "x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "q4", "wx", "wy", "wz", "tq1",
            "tq2", "tq3", "tq4", "twx", "twy", "twz",
        ]
        .map(String::from)
        .to_vec();
        if self.docking.frame_rotation {
            n.push("t".into());
        }
        n
    }
    fn control_names(&self) -> Vec<String> {
        ["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]
            .map(String::from)
            .to_vec()
    }
}

/// Settings of [`solve_reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSettings {
    /// Collocation points.
    pub collocation: Collocation,
    /// Collocation nodes.
    pub nodes: usize,
    /// Solve first on this many nodes and start the fine solve from it (states, controls
    /// and costates).
    pub coarse_nodes: Option<usize>,
    /// The sparse SQP's settings.
    pub sqp: SparseSqpSettings,
    /// Upper bound on `t_f` as a multiple of the guess's.
    pub tf_max_factor: f64,
}

impl Default for ReferenceSettings {
    fn default() -> Self {
        Self {
            collocation: Collocation::Gauss,
            nodes: 40,
            coarse_nodes: Some(20),
            sqp: SparseSqpSettings::default().max_iter(300),
            tf_max_factor: 3.0,
        }
    }
}

/// A pseudospectral docking.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceDocking {
    /// SQP status.
    pub status: SqpStatus,
    /// Final time, s.
    pub tf: f64,
    /// Node values and interpolants (states of [`DockingOcp`]).
    pub trajectory: NodeTrajectory,
    /// SQP iterations (coarse and fine).
    pub iterations: usize,
    /// Wall-clock seconds of the solve.
    pub solve_time_s: f64,
}

/// The units the docking's transcription is solved in: each group of states (position,
/// velocity, chaser attitude, chaser rate, target attitude, target rate, clock) scaled by
/// its largest magnitude on the guess `rows` (the attitudes by 1; the velocity and rates at
/// least the mean speed and rate of the maneuver, so that a rest-to-rest guess still has a
/// scale), the controls by their bounds, the time by the guess's `t_f`, and each final
/// condition by the states it compares.
fn scaling(problem: &DockingOcp, rows: &[(Vec<f64>, Vec<f64>)], tf: f64) -> OcpScaling {
    let largest = |range: std::ops::Range<usize>| {
        rows.iter()
            .flat_map(|r| r.0[range.clone()].iter())
            .fold(0.0f64, |m, v| m.max(v.abs()))
    };
    let d = &problem.docking;
    let length = largest(0..3)
        .max(d.keep_out_radius.unwrap_or(0.0))
        .max(1e-3);
    let speed = largest(3..6).max(length / tf);
    let rate = largest(10..13).max(largest(17..20)).max(1.0 / tf);
    let mut state = [[length; 3], [speed; 3]].concat();
    state.extend([1.0; 4]);
    state.extend([rate; 3]);
    state.extend([1.0; 4]);
    state.extend([rate; 3]);
    if d.frame_rotation {
        state.push(tf);
    }
    let (lo, hi) = problem.control_bounds();
    let control = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| l.abs().max(h.abs()))
        .collect();
    let mut final_conditions = [[length; 3], [speed; 3]].concat();
    if let DockingMode::Full { .. } = d.mode {
        final_conditions.extend([1.0; 3]);
        final_conditions.extend([rate; 3]);
    }
    OcpScaling {
        state,
        control,
        time: tf,
        final_conditions,
    }
}

/// Solve the minimum-time docking by the pseudospectral method, from an IDVD plan of the
/// same docking as the initial guess, in the units of the plan's own magnitudes
/// (`solvers::ScaledOcp`: metres, seconds and radians mix states from 1e-2 to 10, whose
/// multipliers otherwise leave the last iterations at round-off).
pub fn solve_reference(
    guess: &DockingSolution,
    s: &ReferenceSettings,
) -> Result<ReferenceDocking, TransferError> {
    let start = Instant::now();
    let d = guess.problem.docking();
    let tf0 = guess.tf;
    let problem = DockingOcp::new(d, s.tf_max_factor * tf0)?;
    // the IDVD plan's states and controls, with the target's state appended
    let samples = guess.trajectory(Some(401));
    let rows: Vec<(Vec<f64>, Vec<f64>)> = (0..samples.len())
        .map(|k| {
            let mut x = samples.states[k].clone();
            x.extend(&samples.controls[k][6..13]);
            if d.frame_rotation {
                x.push(samples.t[k]);
            }
            (x, samples.controls[k][..6].to_vec())
        })
        .collect();
    let at = |time: f64| {
        let n = samples.len();
        let j = samples.t.partition_point(|&v| v <= time).clamp(1, n - 1);
        let w = ((time - samples.t[j - 1]) / (samples.t[j] - samples.t[j - 1]).max(1e-300))
            .clamp(0.0, 1.0);
        let lerp = |a: &[f64], b: &[f64]| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect()
        };
        (
            lerp(&rows[j - 1].0, &rows[j].0),
            lerp(&rows[j - 1].1, &rows[j].1),
        )
    };
    let state = |time: f64| at(time).0;
    let control = |time: f64| at(time).1;
    let ps = Pseudospectral {
        collocation: s.collocation,
        nodes: s.nodes,
        sqp: s.sqp.clone(),
    };
    let invalid = |e: solvers::SolverError| TransferError::Invalid(e.to_string());
    let scaled = ScaledOcp::new(&problem, scaling(&problem, &rows, tf0)).map_err(invalid)?;
    let r = scaled
        .solve(
            &ps,
            tf0,
            &state,
            &control,
            s.coarse_nodes,
            &SqpObservers::new(),
        )
        .map_err(invalid)?;
    Ok(ReferenceDocking {
        status: r.status,
        tf: r.tf,
        trajectory: r.trajectory,
        iterations: r.iterations,
        solve_time_s: start.elapsed().as_secs_f64(),
    })
}

/// How a pseudospectral docking's controls fly: the Lagrange polynomials of the node forces
/// and torques (the method's own interpolant) integrated forward with the target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReferenceCheck {
    /// Largest relative excess of the Lagrange controls over their bounds on a dense grid
    /// (positive: overshoot between the nodes; reported, not judged: it is the method's).
    pub lagrange_overshoot: f64,
    /// Distance between the ports at `t_f`, flying the Lagrange controls, m.
    pub port_position_error_m: f64,
    /// Difference of the ports' velocities, m/s.
    pub port_velocity_error_mps: f64,
    /// Full mode: the angle between the chaser's attitude and the docked one, degrees.
    pub attitude_error_deg: Option<f64>,
    /// Full mode: the relative angular velocity, deg/s.
    pub rate_error_degps: Option<f64>,
    /// Smallest distance from the target centre on the state polynomial (dense grid), m.
    pub min_keep_out_distance_m: f64,
    /// Whether the flight docks within 1e-3 of the start distance and of the speed scale,
    /// 0.1 deg and 1e-3 of the target's rate.
    pub passed: bool,
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Check a pseudospectral docking by forward integration of its Lagrange controls.
pub fn verify_reference(
    d: &Docking,
    r: &ReferenceDocking,
) -> Result<ReferenceCheck, TransferError> {
    let problem = DockingOcp::new(d, r.tf.max(1e-9))?;
    let tr = &r.trajectory;
    let (lo, hi) = problem.control_bounds();
    let dense = 2001;
    let (mut over, mut min_d, mut speed) = (f64::NEG_INFINITY, f64::INFINITY, 0.0f64);
    for i in 0..dense {
        let time = r.tf * i as f64 / (dense - 1) as f64;
        let u = tr.control_lagrange(time);
        for k in 0..6 {
            over = over.max(u[k] / hi[k] - 1.0).max(u[k] / lo[k] - 1.0);
        }
        let x = tr.state(time);
        speed = speed.max(norm([x[3], x[4], x[5]]));
        min_d = min_d.min(norm([x[0], x[1], x[2]]));
    }
    let x = integrate(
        |time, x, dx| problem.dynamics(x, &tr.control_lagrange(time), dx),
        0.0,
        &problem.initial_state(),
        r.tf,
        Tolerances {
            rtol: 1e-11,
            atol: 1e-12,
            max_steps: 2_000_000,
        },
    )?;
    let (dp, dv) = problem.port_mismatch(&x);
    let (pe, ve) = (norm(dp), norm(dv));
    let (q, p) = (quat(&x[6..10]), quat(&x[13..17]));
    let (att, rate) = match d.mode {
        DockingMode::Full { q_dock } => {
            let wc = q.rotate([x[10], x[11], x[12]]);
            let wt = p.rotate([x[17], x[18], x[19]]);
            (
                Some(attitude_error_deg(q, p * q_dock)),
                Some(norm(std::array::from_fn(|i| wc[i] - wt[i])).to_degrees()),
            )
        }
        DockingMode::Port { .. } => (None, None),
    };
    let length = norm(d.r0).max(1.0);
    let rate_scale = norm(d.target_w0).max(1e-6);
    let passed = pe <= 1e-3 * length
        && ve <= 1e-3 * speed.max(length / r.tf)
        && att.is_none_or(|a| a <= 0.1)
        && rate.is_none_or(|w| w.to_radians() <= 1e-3 * rate_scale);
    Ok(ReferenceCheck {
        lagrange_overshoot: over,
        port_position_error_m: pe,
        port_velocity_error_mps: ve,
        attitude_error_deg: att,
        rate_error_degps: rate,
        min_keep_out_distance_m: min_d,
        passed,
    })
}

impl ReferenceDocking {
    /// `t = 0`, the nodes and `t_f`: the rows of a table at its own points.
    pub fn node_times(&self) -> Vec<f64> {
        let mut t = vec![0.0];
        t.extend(&self.trajectory.node_t);
        if t.last().is_some_and(|&l| l < self.tf) {
            t.push(self.tf);
        }
        t
    }

    /// The trajectory at `times` in the columns of the IDVD docking's table: the chaser's
    /// position, velocity, attitude and body rate (the node values at the nodes, the state
    /// polynomial between them), the Lagrange force and torque, the target's attitude and
    /// body rate.
    pub fn table(&self, times: &[f64]) -> Trajectory {
        let tr = &self.trajectory;
        let mut out = Trajectory {
            t: vec![],
            tau: vec![],
            lambda: vec![],
            state_names: [
                "x", "y", "z", "vx", "vy", "vz", "q1", "q2", "q3", "q4", "wx", "wy", "wz",
            ]
            .map(String::from)
            .to_vec(),
            states: vec![],
            control_names: [
                "Fx", "Fy", "Fz", "Tx", "Ty", "Tz", "tq1", "tq2", "tq3", "tq4", "twx", "twy", "twz",
            ]
            .map(String::from)
            .to_vec(),
            controls: vec![],
        };
        for &time in times {
            let node = tr.node_t.iter().position(|&n| n == time);
            let (x, u) = match node {
                Some(k) => (tr.node_states[k].clone(), tr.node_controls[k].clone()),
                None if time >= self.tf => (tr.final_state.clone(), tr.control_lagrange(time)),
                None => (tr.state(time), tr.control_lagrange(time)),
            };
            out.t.push(time);
            out.tau.push(time / self.tf);
            out.lambda.push(1.0 / self.tf);
            out.states.push(x[..13].to_vec());
            let mut c = u[..6].to_vec();
            c.extend(&x[13..20]);
            out.controls.push(c);
        }
        out
    }
}
