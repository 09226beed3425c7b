//! Accuracy of the Gauss pseudospectral reference against the number of nodes, on Table 2's
//! maneuver (Case 1, 180 deg about z): `t_f`, the overshoot of the global Lagrange control
//! polynomial, and the final attitude and rate errors of a tight-tolerance forward
//! integration of each control interpolant (Lagrange; clipped piecewise linear).
//!
//! `cargo run --release --example node_study [-- 25 50 100 200]`
use idvd::attitude::time_optimal::{self, Guess, ReferenceSettings};
use idvd::solvers::argmin_sqp::SqpObservers;
use idvd::{cli::reproduce::COARSE_NODES, paper::PAPER};

fn main() {
    let nodes: Vec<usize> = {
        let v: Vec<usize> = std::env::args()
            .skip(1)
            .filter_map(|a| a.parse().ok())
            .collect();
        if v.is_empty() {
            vec![25, 50, 100, 200]
        } else {
            v
        }
    };
    let m = PAPER[0].maneuver();
    let guess = Guess::idvd_default(&m).expect("IDVD warm start");
    println!("| nodes | t_f | status | SQP iterations | solve (s) | Lagrange overshoot | error Lagrange (deg) | rate error Lagrange (rad/s) | error clipped linear (deg) | rate error clipped linear (rad/s) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for n in nodes {
        let s = ReferenceSettings {
            nodes: n,
            coarse_nodes: (n > COARSE_NODES).then_some(COARSE_NODES),
            ..ReferenceSettings::default()
        };
        match time_optimal::solve(&m, &guess, &s, &SqpObservers::new()) {
            Ok(r) => {
                let v = time_optimal::verify(&m, &r, 20 * n).expect("forward integration");
                println!(
                    "| {n} | {:.5} | {:?} | {} | {:.2} | {:+.1}% | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
                    r.tf,
                    r.status,
                    r.iterations,
                    r.solve_time_s,
                    100.0 * v.lagrange_overshoot,
                    v.lagrange_attitude_error_deg,
                    v.lagrange_rate_error,
                    v.linear_attitude_error_deg,
                    v.linear_rate_error
                );
            }
            Err(e) => println!("| {n} | error: {e} |"),
        }
    }
}
