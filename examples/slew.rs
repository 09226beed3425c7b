//! Plan the paper's Table 2 slew (Case 1, 180 deg about z, rest to rest) with IDVD.
//!
//! `cargo run --release --example slew -- [order] [points] [starts]`
use idvd::attitude::slew::{solve, Feasibility, Maneuver, SlewSettings};
use idvd::attitude::{RigidBody, TorqueBounds};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let order = args.first().copied().unwrap_or(5);
    let points = args.get(1).copied().unwrap_or(100);
    let starts = args.get(2).copied().unwrap_or(8);
    let m = Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0])?,
        TorqueBounds::symmetric([1.0; 3])?,
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )?;
    for feas in [Feasibility::Points, Feasibility::Continuous] {
        let s = SlewSettings {
            order,
            points,
            starts,
            feasibility: feas,
            ..Default::default()
        };
        let t = Instant::now();
        let sol = solve(&m, &s)?;
        println!(
            "{feas:?}: t_f = {:.4} ({:?}), start {}/{}, {} iterations, {} refinements, dense overshoot {:.2e}, {:.1} ms",
            sol.tf,
            sol.status,
            sol.best_start,
            sol.starts,
            sol.iterations,
            sol.refinements,
            sol.dense_violation,
            t.elapsed().as_secs_f64() * 1e3
        );
    }
    Ok(())
}
