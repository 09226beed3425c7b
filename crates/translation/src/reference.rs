//! The true minimum-time transfer as an optimal control problem, solved by the Gauss
//! pseudospectral method (`solvers::Pseudospectral`): the reference the IDVD transfer is
//! measured against. States `[r, v]`, controls the force `F` (N) within its per-axis
//! bounds; the force-norm bound and the keep-out sphere are path constraints at the nodes.
use crate::plan::TransferSolution;
use crate::transfer::{Transfer, TransferError};
use flatness_core::Scalar;
use nalgebra::Vector3;
use solvers::argmin_sqp::SqpObservers;
use solvers::NodeTrajectory;
use solvers::{Collocation, OptimalControlProblem, Pseudospectral, SparseSqpSettings, SqpStatus};
use std::time::Instant;

/// The transfer as an optimal control problem.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferOcp {
    transfer: Transfer,
    tf_max: f64,
}

impl TransferOcp {
    /// The problem with final times up to `tf_max`.
    pub fn new(transfer: &Transfer, tf_max: f64) -> Result<Self, TransferError> {
        transfer.validate()?;
        if !(tf_max.is_finite() && tf_max > 0.0) {
            return Err(TransferError::Invalid(format!(
                "tf_max must be positive, got {tf_max}"
            )));
        }
        Ok(Self {
            transfer: transfer.clone(),
            tf_max,
        })
    }
}

impl OptimalControlProblem for TransferOcp {
    fn state_dim(&self) -> usize {
        6
    }
    fn control_dim(&self) -> usize {
        3
    }
    fn dynamics<T: Scalar>(&self, x: &[T], u: &[T], dx: &mut [T]) {
        let r = Vector3::new(x[0], x[1], x[2]);
        let v = Vector3::new(x[3], x[4], x[5]);
        let a = self.transfer.dynamics.drift(&r, &v);
        let m = T::cst(1.0 / self.transfer.mass);
        for i in 0..3 {
            dx[i] = x[3 + i];
            dx[3 + i] = a[i] + u[i] * m;
        }
    }
    fn control_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let f = self.transfer.force_max;
        (f.iter().map(|v| -v).collect(), f.to_vec())
    }
    fn initial_state(&self) -> Vec<f64> {
        let t = &self.transfer;
        t.r0.iter().chain(&t.v0).copied().collect()
    }
    fn final_state(&self) -> Vec<f64> {
        let t = &self.transfer;
        t.rf.iter().chain(&t.vf).copied().collect()
    }
    fn final_time_bounds(&self) -> (f64, f64) {
        (1e-6 * self.tf_max, self.tf_max)
    }
    fn path_dim(&self) -> usize {
        usize::from(self.transfer.force_norm_max.is_some())
            + usize::from(self.transfer.keep_out.is_some())
    }
    fn path<T: Scalar>(&self, x: &[T], u: &[T], g: &mut [T]) {
        let t = &self.transfer;
        let mut k = 0;
        if let Some(n) = t.force_norm_max {
            g[k] = T::one() - (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) * T::cst(1.0 / (n * n));
            k += 1;
        }
        if let Some(s) = &t.keep_out {
            let d: [T; 3] = std::array::from_fn(|i| x[i] - T::cst(s.center[i]));
            g[k] = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * T::cst(1.0 / (s.radius * s.radius))
                - T::one();
        }
    }
    fn state_names(&self) -> Vec<String> {
        ["x", "y", "z", "vx", "vy", "vz"].map(String::from).to_vec()
    }
    fn control_names(&self) -> Vec<String> {
        ["Fx", "Fy", "Fz"].map(String::from).to_vec()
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
            nodes: 50,
            coarse_nodes: Some(25),
            sqp: SparseSqpSettings::default().max_iter(150),
            tf_max_factor: 3.0,
        }
    }
}

/// A pseudospectral transfer.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceTransfer {
    /// SQP status.
    pub status: SqpStatus,
    /// Final time.
    pub tf: f64,
    /// Node values and interpolants.
    pub trajectory: NodeTrajectory,
    /// SQP iterations (coarse and fine).
    pub iterations: usize,
    /// Wall-clock seconds of the solve.
    pub solve_time_s: f64,
}

/// Solve the minimum-time transfer by the pseudospectral method, from an IDVD solution of
/// the same transfer as the initial guess.
pub fn solve_reference(
    guess: &TransferSolution,
    s: &ReferenceSettings,
) -> Result<ReferenceTransfer, TransferError> {
    let start = Instant::now();
    let t = guess.problem.transfer();
    let tf0 = guess.tf;
    let problem = TransferOcp::new(t, s.tf_max_factor * tf0)?;
    let samples = guess.trajectory(Some(401));
    let at = |time: f64| {
        let n = samples.len();
        let j = samples.t.partition_point(|&v| v <= time).clamp(1, n - 1);
        let w = ((time - samples.t[j - 1]) / (samples.t[j] - samples.t[j - 1]).max(1e-300))
            .clamp(0.0, 1.0);
        let lerp = |a: &[f64], b: &[f64]| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + w * (y - x)).collect()
        };
        (
            lerp(&samples.states[j - 1][..6], &samples.states[j][..6]),
            lerp(&samples.controls[j - 1], &samples.controls[j]),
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
    let r = ps
        .solve_continued(
            &problem,
            tf0,
            &state,
            &control,
            s.coarse_nodes,
            &SqpObservers::new(),
        )
        .map_err(invalid)?;
    Ok(ReferenceTransfer {
        status: r.status,
        tf: r.tf,
        trajectory: r.trajectory,
        iterations: r.iterations,
        solve_time_s: start.elapsed().as_secs_f64(),
    })
}

/// How a pseudospectral transfer's controls fly: the Lagrange polynomial of the node
/// forces (the method's own interpolant) integrated forward from `(r0, v0)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ReferenceCheck {
    /// Largest `|F_i| / bound_i - 1` of the Lagrange forces on a dense grid (positive:
    /// overshoot between the nodes; reported, not judged: it is the method's).
    pub lagrange_overshoot: f64,
    /// `|r(t_f) - r_f|` flying the Lagrange forces, m.
    pub position_error: f64,
    /// `|v(t_f) - v_f|`, m/s.
    pub velocity_error: f64,
    /// Smallest distance from the keep-out centre on the state polynomial (dense grid), m.
    pub min_keep_out_distance: Option<f64>,
    /// Whether the flight ends within 1e-3 of the transfer's length and speed scales.
    pub passed: bool,
}

/// Check a pseudospectral transfer by forward integration of its Lagrange forces.
pub fn verify_reference(
    t: &Transfer,
    r: &ReferenceTransfer,
) -> Result<ReferenceCheck, TransferError> {
    let tr = &r.trajectory;
    let dense = 2001;
    let (mut over, mut min_d, mut speed) = (f64::NEG_INFINITY, f64::INFINITY, 0.0f64);
    for i in 0..dense {
        let time = r.tf * i as f64 / (dense - 1) as f64;
        let u = tr.control_lagrange(time);
        for k in 0..3 {
            over = over.max(u[k].abs() / t.force_max[k] - 1.0);
        }
        let x = tr.state(time);
        speed = speed.max((x[3] * x[3] + x[4] * x[4] + x[5] * x[5]).sqrt());
        if let Some(s) = &t.keep_out {
            let d = ((x[0] - s.center[0]).powi(2)
                + (x[1] - s.center[1]).powi(2)
                + (x[2] - s.center[2]).powi(2))
            .sqrt();
            min_d = min_d.min(d);
        }
    }
    let mut x0 = t.r0.to_vec();
    x0.extend(t.v0);
    let x = flatness_core::integrate::integrate(
        |time, x, dx| {
            let u = tr.control_lagrange(time);
            let rr = Vector3::new(x[0], x[1], x[2]);
            let vv = Vector3::new(x[3], x[4], x[5]);
            let a = t.dynamics.drift(&rr, &vv);
            for i in 0..3 {
                dx[i] = x[3 + i];
                dx[3 + i] = a[i] + u[i] / t.mass;
            }
        },
        0.0,
        &x0,
        r.tf,
        flatness_core::integrate::Tolerances {
            rtol: 1e-11,
            atol: 1e-12,
            max_steps: 1_000_000,
        },
    )?;
    let norm = |a: &[f64], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let (pe, ve) = (norm(&x[..3], t.rf), norm(&x[3..], t.vf));
    let length = norm(&t.r0, t.rf).max(1.0);
    Ok(ReferenceCheck {
        lagrange_overshoot: over,
        position_error: pe,
        velocity_error: ve,
        min_keep_out_distance: t.keep_out.map(|_| min_d),
        passed: pe <= 1e-3 * length && ve <= 1e-3 * speed.max(length / r.tf),
    })
}

impl ReferenceTransfer {
    /// `t = 0`, the nodes and `t_f`: the rows of a table at its own points.
    pub fn node_times(&self) -> Vec<f64> {
        let mut t = vec![0.0];
        t.extend(&self.trajectory.node_t);
        if t.last().is_some_and(|&l| l < self.tf) {
            t.push(self.tf);
        }
        t
    }

    /// The trajectory at the times `times`: columns `x..vz` (the node values at the nodes,
    /// the state polynomial between them, the final state at `t_f`), `ax..az` and the
    /// Lagrange forces `Fx..Fz` (the node values at the nodes).
    pub fn table(&self, t: &Transfer, times: &[f64]) -> flatness_core::Trajectory {
        let tr = &self.trajectory;
        let mut out = flatness_core::Trajectory {
            t: vec![],
            tau: vec![],
            lambda: vec![],
            state_names: ["x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]
                .map(String::from)
                .to_vec(),
            states: vec![],
            control_names: ["Fx", "Fy", "Fz"].map(String::from).to_vec(),
            controls: vec![],
        };
        for &time in times {
            let node = tr.node_t.iter().position(|&n| n == time);
            let (x, u) = match node {
                Some(k) => (tr.node_states[k].clone(), tr.node_controls[k].clone()),
                None if time >= self.tf => (tr.final_state.clone(), tr.control_lagrange(time)),
                None => (tr.state(time), tr.control_lagrange(time)),
            };
            let rr = Vector3::new(x[0], x[1], x[2]);
            let vv = Vector3::new(x[3], x[4], x[5]);
            let a = t.dynamics.drift(&rr, &vv);
            let mut row = x[..6].to_vec();
            row.extend((0..3).map(|i| a[i] + u[i] / t.mass));
            out.t.push(time);
            out.tau.push(time / self.tf);
            out.lambda.push(1.0 / self.tf);
            out.states.push(row);
            out.controls.push(u[..3].to_vec());
        }
        out
    }
}
