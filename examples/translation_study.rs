//! Translation planned by IDVD against its limits: a double integrator rest to rest along
//! one axis against the bang-bang time, and a Clohessy-Wiltshire transfer with a keep-out
//! sphere against the pseudospectral optimum of the same problem.
//!
//! `cargo run --release --example translation_study`
use idvd::core::SpeedLawKind;
use idvd::solvers::idvd::PlanSettings;
use idvd::translation::reference::{solve_reference, verify_reference, ReferenceSettings};
use idvd::translation::{solve, Dynamics, KeepOut, Transfer, TransferSettings};
use std::time::Instant;

fn settings(order: usize, law: SpeedLawKind) -> TransferSettings {
    TransferSettings {
        order,
        plan: PlanSettings {
            speed_law: law,
            ..PlanSettings::default()
        },
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 10 m along x, 100 kg, |F_i| <= 0.1 N: bang-bang t_f = 2 sqrt(d m / F) = 200 s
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
    let bang = 2.0 * (10.0f64 * 100.0 / 0.1).sqrt();
    println!(
        "Double integrator, rest to rest over 10 m (bang-bang {bang:.1} s), continuous bounds:\n"
    );
    println!("| order | speed law | t_f (s) | above bang-bang | status | solve (ms) |");
    println!("|---|---|---|---|---|---|");
    for order in [3, 5, 7, 9] {
        for law in [SpeedLawKind::Eq20, SpeedLawKind::Eq36] {
            let t = Instant::now();
            let r = solve(&line, &settings(order, law))?;
            println!(
                "| {order} | {} | {:.2} | {:+.2} % | {:?} | {:.1} |",
                idvd::core::SpeedLaw::name(&law),
                r.tf,
                100.0 * (r.tf / bang - 1.0),
                r.status,
                1e3 * t.elapsed().as_secs_f64()
            );
        }
    }
    // along-track past the target, around a 2 m keep-out sphere at its centre
    let cw = Transfer {
        dynamics: Dynamics::ClohessyWiltshire {
            mean_motion: 0.0010618,
        },
        r0: [0.0, -10.0, 0.0],
        rf: [0.0, 10.0, 0.0],
        keep_out: Some(KeepOut {
            center: [0.0; 3],
            radius: 2.0,
        }),
        ..line
    };
    println!(
        "\nClohessy-Wiltshire, (0, -10, 0) to (0, 10, 0) m at rest, keep-out radius 2 m, Eq. 36:\n"
    );
    println!("| method | t_f (s) | gap to the optimum | solve (ms) |");
    println!("|---|---|---|---|");
    let mut rows = Vec::new();
    for order in [5, 7] {
        let t = Instant::now();
        let r = solve(&cw, &settings(order, SpeedLawKind::Eq36))?;
        rows.push((
            format!("IDVD order {order}"),
            r.tf,
            1e3 * t.elapsed().as_secs_f64(),
        ));
        if order == 7 {
            for nodes in [25, 50, 100] {
                let p = solve_reference(
                    &r,
                    &ReferenceSettings {
                        nodes,
                        coarse_nodes: (nodes > 25).then_some(25),
                        ..ReferenceSettings::default()
                    },
                )?;
                let c = verify_reference(&cw, &p)?;
                assert!(c.passed, "{c:?}");
                rows.push((
                    format!("pseudospectral, {nodes} nodes ({:?})", p.status),
                    p.tf,
                    1e3 * p.solve_time_s,
                ));
            }
        }
    }
    let best = rows.last().map(|r| r.1).unwrap_or(f64::NAN);
    for (name, tf, ms) in rows {
        println!(
            "| {name} | {tf:.2} | {:+.2} % | {ms:.1} |",
            100.0 * (tf / best - 1.0)
        );
    }
    Ok(())
}
