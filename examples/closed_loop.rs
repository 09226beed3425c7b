//! Fly the paper's Table 2 slew (Case 1, 180 deg about z, rest to rest, order 5, 25 points)
//! in closed loop with a 10 % inertia error on every axis and a constant disturbance torque
//! of 0.02 N m about body x, with and without replanning, and print the comparison.
//!
//! `cargo run --release --example closed_loop -- [plan_margin] [log]`; with
//! `monte-carlo N`, N seeds of sensor noise (0.005 deg and 1e-4 rad/s, 1 sigma), disturbance
//! direction (0.02 N m) and inertia-error signs (+-10 % per axis), with and without
//! replanning: the median and 95th percentile of the final attitude error.
use idvd::attitude::closed_loop::{simulate, ClosedLoopSettings, InertiaError};
use idvd::attitude::slew::{Maneuver, SlewSettings};
use idvd::attitude::{RigidBody, TorqueBounds};
use idvd::core::rng::SplitMix64;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let m = Maneuver::new(
        RigidBody::principal([1.0, 1.0, 1.0])?,
        TorqueBounds::symmetric([1.0; 3])?,
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0; 3],
        [0.0; 3],
    )?;
    let plan = SlewSettings {
        order: 5,
        points: 25,
        ..SlewSettings::default()
    };
    let sim = ClosedLoopSettings {
        inertia_error: InertiaError::PerAxis([0.1; 3]),
        disturbance_torque: [0.02, 0.0, 0.0],
        plan_margin: std::env::args()
            .skip(1)
            .find_map(|a| a.parse().ok().filter(|v: &f64| *v <= 1.0))
            .unwrap_or(ClosedLoopSettings::default().plan_margin),
        ..ClosedLoopSettings::default()
    };
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "monte-carlo") {
        let n: u64 = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(100);
        return monte_carlo(&m, &plan, &sim, n);
    }
    println!("| replanning | final error (deg) | final rate error (rad/s) | settle (s) | replans (missed, failed) | replan median / max (ms) | max command jump | saturated (s) |");
    println!("|---|---|---|---|---|---|---|---|");
    for replan_period in [0.0, sim.replan_period] {
        let run = simulate(
            &m,
            &plan,
            &ClosedLoopSettings {
                replan_period,
                ..sim.clone()
            },
        )?;
        let s = &run.summary;
        let ms = |v: Option<f64>| v.map_or("-".into(), |x| format!("{:.2}", 1e3 * x));
        println!(
            "| {} | {:.4} | {:.2e} | {} | {} ({}, {}) | {} / {} | {:.2e} | {:.2} |",
            if replan_period > 0.0 {
                format!("every {replan_period} s")
            } else {
                "none".into()
            },
            s.final_attitude_error_deg,
            s.final_rate_error,
            s.settle_time_s.map_or("-".into(), |v| format!("{v:.2}")),
            s.replans,
            s.replans_missed,
            s.replans_failed,
            ms(idvd::attitude::closed_loop::median(&run.replan_times_s)),
            ms(run.replan_times_s.iter().copied().reduce(f64::max)),
            s.max_command_jump,
            s.saturated_time_s,
        );
        if std::env::args().any(|a| a == "log") {
            for (r, time) in run.replans.iter().zip(&run.replan_times_s) {
                eprintln!(
                    "  t {:.2}: {:.2} ms, {} iterations, t_f {:?}, {:?}",
                    r.t,
                    1e3 * time,
                    r.iterations,
                    r.tf,
                    r.outcome
                );
            }
        }
    }
    Ok(())
}

/// The `q`-quantile of `v` (nearest rank).
fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1]
}

fn monte_carlo(
    m: &Maneuver,
    plan: &SlewSettings,
    sim: &ClosedLoopSettings,
    n: u64,
) -> Result<(), Box<dyn std::error::Error>> {
    let (mut with, mut without) = (vec![], vec![]);
    let (mut missed, mut replans, mut times) = (0, 0, vec![]);
    for seed in 1..=n {
        let mut r = SplitMix64::new(seed);
        let dir = {
            let z = r.range(-1.0, 1.0);
            let phi = r.range(0.0, std::f64::consts::TAU);
            let s = (1.0 - z * z).sqrt();
            [s * phi.cos(), s * phi.sin(), z]
        };
        let signs = [0, 1, 2].map(|_| if r.uniform() < 0.5 { -0.1 } else { 0.1 });
        let s = ClosedLoopSettings {
            inertia_error: InertiaError::PerAxis(signs),
            disturbance_torque: dir.map(|d| 0.02 * d),
            noise_attitude_deg: 0.005,
            noise_rate: 1e-4,
            seed,
            ..sim.clone()
        };
        let a = simulate(m, plan, &s)?;
        let b = simulate(
            m,
            plan,
            &ClosedLoopSettings {
                replan_period: 0.0,
                ..s
            },
        )?;
        with.push(a.summary.final_attitude_error_deg);
        without.push(b.summary.final_attitude_error_deg);
        missed += a.summary.replans_missed + a.summary.replans_failed;
        replans += a.replans.len();
        times.extend(a.replan_times_s.iter().copied());
    }
    println!(
        "{n} seeds: final attitude error {} s after the last plan's end (deg)",
        sim.hold
    );
    println!("| replanning | median | 95th percentile | max |");
    println!("|---|---|---|---|");
    for (name, v) in [("every 0.25 s", &with), ("none", &without)] {
        println!(
            "| {name} | {:.4} | {:.4} | {:.4} |",
            quantile(v, 0.5),
            quantile(v, 0.95),
            quantile(v, 1.0)
        );
    }
    println!(
        "{replans} replans, {missed} discarded (budget {} SQP iterations); solve time median {:.2} ms, 95th percentile {:.2} ms, max {:.2} ms",
        sim.replan_iterations,
        1e3 * quantile(&times, 0.5),
        1e3 * quantile(&times, 0.95),
        1e3 * quantile(&times, 1.0)
    );
    Ok(())
}
