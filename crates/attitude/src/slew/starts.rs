//! Deterministic starting points: the paper's guess, a torque-scaled guess, and seeded
//! symmetry-breaking boundary accelerations.
use super::problem::{curve_of, torque_with_basis, Layout};
use super::Maneuver;
use crate::bernstein::cumulative;
use crate::AttitudeError;
use flatness_core::rng::SplitMix64;
use flatness_core::trajectory::linspace;

/// Largest torque/bound ratio of a full vector on a coarse grid.
fn torque_ratio(m: &Maneuver, layout: &Layout, full: &[f64]) -> Result<f64, AttitudeError> {
    let curve = curve_of(m, layout, full)?;
    let p = layout.law_params(full);
    let mut r = 0.0f64;
    for tau in linspace(41) {
        let t = torque_with_basis(
            m,
            layout.law,
            p,
            &curve,
            tau,
            &cumulative(layout.order, tau),
        );
        for i in 0..3 {
            r = r.max(t[i] / m.bounds.max[i]).max(t[i] / m.bounds.min[i]);
        }
    }
    Ok(r)
}

/// `count` starting points (NLP variables) for the maneuver.
///
/// * For maneuvers with a nonzero boundary rate: first the paper's guess, `a = 1 / (2 phi)`
///   with all boundary derivatives and other speed-law parameters zero, then the same shape
///   with the speed scaled so that the largest torque meets the bound.
/// * For rest-to-rest maneuvers both are eigenaxis slews and, by symmetry, KKT points of the
///   NLP (the "trap" of the errata): they are left out unless `paper_guess` is set.
/// * Then seeded random boundary accelerations of up to half the bound over the inertia
///   (jerks smaller), with the scaled speed law.
pub fn starts(
    m: &Maneuver,
    layout: &Layout,
    count: usize,
    seed: u64,
    paper_guess: bool,
) -> Result<Vec<Vec<f64>>, AttitudeError> {
    let phi = m.angle().max(1e-3);
    let per_end = layout.orders_per_end();
    let nb = 6 * per_end;
    let mut paper = layout.template.clone();
    let p0 = layout.law.constant(1.0 / (2.0 * phi));
    paper[nb..].copy_from_slice(&p0);
    // scale the speed: torque ~ lambda^2 for rest-to-rest; iterate for nonzero rates
    let mut scaled = paper.clone();
    for _ in 0..6 {
        let r = torque_ratio(m, layout, &scaled)?;
        if !r.is_finite() || r <= 0.0 {
            break;
        }
        let f = 1.0 / r.sqrt();
        let p = layout.law.scaled(&scaled[nb..], f);
        scaled[nb..].copy_from_slice(&p);
        if (f - 1.0).abs() < 1e-3 {
            break;
        }
    }
    let mut out = Vec::new();
    if paper_guess || !m.rest_to_rest() {
        out.push(layout.reduce(&paper));
        if count > 1 {
            out.push(layout.reduce(&scaled));
        }
    }
    let inertia = m.body.inertia();
    let mut rng = SplitMix64::new(seed);
    while out.len() < count {
        let mut x = scaled.clone();
        for end in 0..2 {
            for j in 0..per_end {
                let amp = if j == 0 { 0.5 } else { 0.5 / (1.0 + j as f64) };
                for i in 0..3 {
                    let idx = 3 * per_end * end + 3 * j + i;
                    if layout.free.contains(&idx) {
                        x[idx] = amp * rng.symmetric() * m.bounds.max[i] / inertia[i][i];
                    }
                }
            }
        }
        out.push(layout.reduce(&x));
    }
    Ok(out)
}
