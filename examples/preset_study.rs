//! `preset = "near-optimal"` (the cubic B-spline law on 8 pieces at order 9) against the
//! fast defaults (order 5, Eq. 20) on the paper's Tables 2-6 in both feasibility modes, with
//! the gap to the 100-node Gauss pseudospectral optimum of the same maneuver (started from
//! the near-optimal plan), the eigenaxis time of the rest-to-rest ones, and whether each plan
//! flies to its target (forward integration).
//!
//! `cargo run --release --example preset_study`
use idvd::attitude::slew::{solve, Feasibility, SlewSettings};
use idvd::attitude::time_optimal::{self, Guess, ReferenceSettings};
use idvd::attitude::EigenaxisSlew;
use idvd::core::SpeedLawKind;
use idvd::paper::PAPER;
use idvd::solvers::argmin_sqp::SqpObservers;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("| table | feasibility | fast t_f | near-optimal t_f | optimum (100 nodes) | fast gap | near-optimal gap | near-optimal solve (ms) | below eigenaxis | flies |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for case in &PAPER {
        let m = case.maneuver();
        for feasibility in [Feasibility::Continuous, Feasibility::Points] {
            let fast = solve(
                &m,
                &SlewSettings {
                    feasibility,
                    ..SlewSettings::default()
                },
            )?;
            let near_settings = SlewSettings {
                order: 9,
                speed_law: SpeedLawKind::BSpline {
                    degree: 3,
                    pieces: 8,
                },
                feasibility,
                ..SlewSettings::default()
            };
            let t = Instant::now();
            let near = solve(&m, &near_settings)?;
            let ms = 1e3 * t.elapsed().as_secs_f64();
            let flies = near.status.is_converged() && near.verify()?.passed;
            let guess = Guess::idvd(&near, 400)?;
            let reference = time_optimal::solve(
                &m,
                &guess,
                &ReferenceSettings {
                    nodes: 100,
                    ..ReferenceSettings::default()
                },
                &SqpObservers::new(),
            )?;
            let eigen = if m.rest_to_rest() {
                let e = EigenaxisSlew::rest_to_rest(&m.body, &m.bounds, m.q0, m.qf)?.tf;
                if near.tf <= e { "yes" } else { "no" }.to_string()
            } else {
                "-".to_string()
            };
            let opt = reference.tf;
            println!(
                "| {} | {:?} | {:.4} | {:.4} | {:.4}{} | {:+.2} % | {:+.2} % | {:.0} | {} | {} |",
                case.table,
                feasibility,
                fast.tf,
                near.tf,
                opt,
                if reference.status.is_success() {
                    ""
                } else {
                    " (not converged)"
                },
                100.0 * (fast.tf / opt - 1.0),
                100.0 * (near.tf / opt - 1.0),
                ms,
                eigen,
                if flies { "yes" } else { "no" }
            );
        }
    }
    Ok(())
}
