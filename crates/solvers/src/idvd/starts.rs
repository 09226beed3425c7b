//! Deterministic starting points: the constant-speed guess, the same scaled to the control
//! bounds, and seeded symmetry-breaking boundary variables.
use super::layout::Layout;
use super::nlp::DecisionCurves;
use super::PlanError;
use flatness_core::problem::{FlatProblem, Hints};
use flatness_core::rng::SplitMix64;
use flatness_core::trajectory::linspace;

/// Largest ratio of a control to its bound over a coarse grid, from the slacks of the
/// control series (`1 - slack` is that ratio for a bound normalised as
/// `(u_max - u) / u_max`).
fn control_ratio<M: FlatProblem>(
    model: &M,
    layout: &Layout,
    full: &[f64],
) -> Result<f64, PlanError> {
    let profile = DecisionCurves::new(model, layout, full).map_err(PlanError::Model)?;
    let nc = model.n_control_series();
    let mut s = vec![0.0; model.n_series()];
    let mut r = 0.0f64;
    for tau in linspace(41) {
        profile.slacks(tau, &mut s);
        for v in &s[..nc] {
            r = r.max(1.0 - v);
        }
    }
    Ok(r)
}

/// `count` starting points (NLP variables) for the model.
///
/// * Unless the constant-speed start is a symmetric KKT point ([`Hints::symmetric_start`],
///   which `paper_guess` overrides): first that start (`lambda` = [`Hints::speed`], the
///   free boundary variables zero), then the same shape with the speed scaled so that the
///   largest control meets its bound.
/// * Then seeded random boundary variables ([`FlatProblem::random_boundary`]) with the
///   scaled speed.
pub fn starts<M: FlatProblem>(
    model: &M,
    layout: &Layout,
    count: usize,
    seed: u64,
    paper_guess: bool,
) -> Result<Vec<Vec<f64>>, PlanError> {
    let hints: Hints = model.hints();
    let nb = layout.boundary_len();
    let mut paper = layout.template().to_vec();
    let p0 = layout.law().constant(hints.speed);
    paper[nb..].copy_from_slice(&p0);
    // scale the speed: a control grows like lambda^2 from rest; iterate for nonzero rates
    let mut scaled = paper.clone();
    // (a scaled start the model cannot evaluate, e.g. beyond a span it is known on, stops
    // the scaling at the last one it could; only the constant-speed start, the first
    // iterate, must evaluate)
    for i in 0..6 {
        let r = match control_ratio(model, layout, &scaled) {
            Ok(r) => r,
            Err(e) if i == 0 => return Err(e),
            Err(_) => break,
        };
        if !r.is_finite() || r <= 0.0 {
            break;
        }
        let f = 1.0 / r.sqrt();
        let p = layout.law().scaled(&scaled[nb..], f);
        scaled[nb..].copy_from_slice(&p);
        if (f - 1.0).abs() < 1e-3 {
            break;
        }
    }
    let mut out = Vec::new();
    if paper_guess || !hints.symmetric_start {
        out.push(layout.reduce(&paper));
        if count > 1 {
            out.push(layout.reduce(&scaled));
        }
    }
    let free: Vec<bool> = (0..nb).map(|i| layout.free().contains(&i)).collect();
    let mut rng = SplitMix64::new(seed);
    while out.len() < count {
        let mut x = scaled.clone();
        model.random_boundary(&mut rng, &free, &mut x[..nb]);
        out.push(layout.reduce(&x));
    }
    Ok(out)
}
