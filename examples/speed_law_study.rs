//! The speed-law families against the best known optima: a double integrator (where the
//! whole gap of the quadratic law is its timing), the paper's Table 2 slew and the docking
//! case of `docs/docking.md` in both modes, each under the free quadratic (Eq. 36), a
//! Bernstein polynomial and uniform B-splines; `t_f`, the gap, whether the plan flies to
//! its target (forward integration) and the median of three solve times.
//!
//! `cargo run --release --example speed_law_study`
use idvd::attitude::slew::{solve as solve_slew, SlewSettings};
use idvd::attitude::Quat;
use idvd::core::{SpeedLaw, SpeedLawKind};
use idvd::paper::PAPER;
use idvd::solvers::idvd::PlanSettings;
use idvd::translation::docking::{self, default_plan, Docking, DockingMode, DockingSettings};
use idvd::translation::{solve as solve_transfer, Dynamics, Transfer, TransferSettings};
use std::time::Instant;

type Run = Box<dyn Fn(SpeedLawKind) -> Result<(f64, bool), Box<dyn std::error::Error>>>;

fn laws() -> Vec<SpeedLawKind> {
    vec![
        SpeedLawKind::Eq36,
        SpeedLawKind::Bernstein { degree: 6 },
        SpeedLawKind::BSpline {
            degree: 2,
            pieces: 8,
        },
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 4,
        },
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 8,
        },
        SpeedLawKind::BSpline {
            degree: 3,
            pieces: 16,
        },
    ]
}

fn label(law: SpeedLawKind) -> String {
    match law {
        SpeedLawKind::Bernstein { degree } => format!("bernstein, degree {degree}"),
        SpeedLawKind::BSpline { degree, pieces } => {
            format!("bspline, degree {degree}, {pieces} pieces")
        }
        other => other.name().to_string(),
    }
}

fn table(title: &str, optimum: f64, run: Run) -> Result<(), Box<dyn std::error::Error>> {
    println!("{title} (best known optimum {optimum} s):\n");
    println!("| speed law | t_f (s) | gap | flies to the target | solve (ms, median of 3) |");
    println!("|---|---|---|---|---|");
    for law in laws() {
        let mut times = vec![];
        let mut out = (f64::NAN, false);
        for _ in 0..3 {
            let t = Instant::now();
            out = run(law)?;
            times.push(1e3 * t.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        println!(
            "| {} | {:.4} | {:+.2} % | {} | {:.1} |",
            label(law),
            out.0,
            100.0 * (out.0 / optimum - 1.0),
            if out.1 { "yes" } else { "no" },
            times[1]
        );
    }
    println!();
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let line = Transfer {
        mass: 100.0,
        force_max: [0.1; 3],
        force_norm_max: None,
        dynamics: Dynamics::DoubleIntegrator,
        r0: [0.0; 3],
        v0: [0.0; 3],
        rf: [10.0, 0.0, 0.0],
        vf: [0.0; 3],
        keep_out: None,
    };
    table(
        "Double integrator, 10 m rest to rest, 100 kg, |F_i| <= 0.1 N, order 5, continuous",
        200.0,
        Box::new(move |law| {
            let s = TransferSettings {
                order: 5,
                plan: PlanSettings {
                    speed_law: law,
                    ..PlanSettings::default()
                },
            };
            let r = solve_transfer(&line, &s)?;
            Ok((r.tf, r.status.is_converged() && r.verify()?.passed))
        }),
    )?;
    // Table 2 of the paper
    let slew = PAPER[0].maneuver();
    for order in [5, 7, 9] {
        let m = slew.clone();
        table(
            &format!("Table 2 (180 deg, unit inertia), order {order}, 100 points, continuous"),
            3.2430,
            Box::new(move |law| {
                let s = SlewSettings {
                    order,
                    speed_law: law,
                    ..SlewSettings::default()
                };
                let r = solve_slew(&m, &s)?;
                Ok((r.tf, r.status.is_converged() && r.verify()?.passed))
            }),
        )?;
    }
    let q_dock = Quat::new(0.0, 0.0, 1.0, 0.0);
    for (name, mode, optimum) in [
        ("full", DockingMode::Full { q_dock }, 192.56),
        ("port", DockingMode::Port { q_dock }, 171.88),
    ] {
        let d = Docking::literature(mode);
        table(
            &format!("Docking ({name} mode, docs/docking.md), order 5, 50 points, continuous"),
            optimum,
            Box::new(move |law| {
                let s = DockingSettings {
                    order: 5,
                    plan: PlanSettings {
                        points: 50,
                        speed_law: law,
                        ..default_plan()
                    },
                    ..DockingSettings::default()
                };
                let r = docking::solve(&d, &s)?;
                Ok((r.tf, r.status.is_converged() && r.verify()?.passed))
            }),
        )?;
    }
    Ok(())
}
