//! Sampled trajectories: what a planner returns and what the checks verify.
use crate::time_map::virtual_to_time;
use crate::{Components, CoreError, FlatOutput, InverseDynamics, SpeedLaw};
use serde::{Deserialize, Serialize};
use std::io::Write;

/// States and controls sampled along a trajectory, with the virtual argument and the
/// speed law at each sample. Row `i` of `states` belongs to `t[i]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Time of each sample, from 0 to `t_f`.
    pub t: Vec<f64>,
    /// Virtual argument of each sample.
    pub tau: Vec<f64>,
    /// Speed law `lambda = dtau/dt` at each sample.
    pub lambda: Vec<f64>,
    /// Names of the state columns.
    pub state_names: Vec<String>,
    /// States, one row per sample.
    pub states: Vec<Vec<f64>>,
    /// Names of the control columns.
    pub control_names: Vec<String>,
    /// Controls, one row per sample.
    pub controls: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Final time `t_f` (last sample).
    pub fn final_time(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// CSV text with a header `t,tau,lambda,<states>,<controls>`.
    pub fn to_csv(&self) -> String {
        let mut out = Vec::new();
        // (writing to a Vec cannot fail)
        let _ = self.write_csv_header(&mut out);
        let _ = self.write_csv_rows(&mut out);
        String::from_utf8(out).unwrap_or_default()
    }

    /// The CSV header line `t,tau,lambda,<states>,<controls>`.
    pub fn write_csv_header(&self, w: &mut dyn Write) -> std::io::Result<()> {
        w.write_all(b"t,tau,lambda")?;
        for n in self.state_names.iter().chain(&self.control_names) {
            write!(w, ",{n}")?;
        }
        w.write_all(b"\n")
    }

    /// The CSV rows, one per sample, every number with 17 significant digits.
    pub fn write_csv_rows(&self, w: &mut dyn Write) -> std::io::Result<()> {
        for i in 0..self.t.len() {
            write!(
                w,
                "{:.17e},{:.17e},{:.17e}",
                self.t[i], self.tau[i], self.lambda[i]
            )?;
            for v in self.states[i].iter().chain(&self.controls[i]) {
                write!(w, ",{v:.17e}")?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// True when every time, `tau`, `lambda`, state and control is finite.
    pub fn is_finite(&self) -> bool {
        self.t
            .iter()
            .chain(&self.tau)
            .chain(&self.lambda)
            .chain(self.states.iter().flatten())
            .chain(self.controls.iter().flatten())
            .all(|v| v.is_finite())
    }

    /// Largest `|control|` component over all samples.
    pub fn max_abs_control(&self) -> Vec<f64> {
        let m = self.control_names.len();
        let mut out = vec![0.0f64; m];
        for row in &self.controls {
            for (o, v) in out.iter_mut().zip(row) {
                *o = o.max(v.abs());
            }
        }
        out
    }
}

/// `n` equally spaced virtual arguments `linspace(0, 1, n)`.
pub fn linspace(n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![0.0],
        _ => (0..n).map(|i| i as f64 / (n - 1) as f64).collect(),
    }
}

/// Sample a flat output, mapped to time by a speed law and inverted by a model, at the
/// virtual arguments `taus` (sorted, in `[0, 1]`, at least two).
pub fn sample<F, S, D>(
    curve: &F,
    law: &S,
    params: &[f64],
    model: &D,
    taus: &[f64],
) -> Result<Trajectory, CoreError>
where
    F: FlatOutput<f64>,
    S: SpeedLaw,
    D: InverseDynamics<f64, Flat = F::Value>,
{
    law.check(params)?;
    if taus.len() < 2
        || taus
            .windows(2)
            .any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
    {
        return Err(CoreError::BadGrid(
            "need at least two strictly increasing tau".into(),
        ));
    }
    let order = model.required_order();
    let mut tr = Trajectory {
        t: Vec::with_capacity(taus.len()),
        tau: taus.to_vec(),
        lambda: Vec::with_capacity(taus.len()),
        state_names: model.state_names(),
        states: Vec::with_capacity(taus.len()),
        control_names: model.control_names(),
        controls: Vec::with_capacity(taus.len()),
    };
    for &tau in taus {
        let lam = law.lambda(params, tau);
        let y = curve.eval(tau, order)?;
        let yt = virtual_to_time(&y, lam);
        let (x, u) = model.inverse_dynamics(&yt)?;
        let mut xs = Vec::new();
        x.write(&mut xs);
        let mut us = Vec::new();
        u.write(&mut us);
        tr.t.push(law.time(params, tau));
        tr.lambda.push(lam[0]);
        tr.states.push(xs);
        tr.controls.push(us);
    }
    Ok(tr)
}
