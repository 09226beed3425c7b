//! Plan the docking of a chaser with a tumbling target (the case of Boyarko, Yakimenko &
//! Romano 2011, `examples/docking.toml`) with IDVD in both modes, orders 5 and 7, with and
//! without the CW frame's rotation in the attitude dynamics, and check every plan by flying
//! chaser and target forward; with `reference`, also the pseudospectral optimum (seconds).
//!
//! `cargo run --release --example docking -- [points] [reference]`
use idvd::attitude::Quat;
use idvd::solvers::idvd::PlanSettings;
use idvd::translation::docking::reference::{solve_reference, verify_reference, ReferenceSettings};
use idvd::translation::docking::{default_plan, solve, Docking, DockingMode, DockingSettings};
use std::time::Instant;

fn case(mode: DockingMode, frame_rotation: bool) -> Docking {
    Docking {
        frame_rotation,
        ..Docking::literature(mode)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let points = args.iter().find_map(|a| a.parse().ok()).unwrap_or(50);
    let reference = args.iter().any(|a| a == "reference");
    let q_dock = Quat::new(0.0, 0.0, 1.0, 0.0);
    println!("| mode | frame rotation | order | t_f (s) | status | time (ms) | ports apart (m) | verified |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, mode) in [
        ("full", DockingMode::Full { q_dock }),
        ("port", DockingMode::Port { q_dock }),
    ] {
        for frame_rotation in [false, true] {
            for order in [5, 7] {
                let d = case(mode, frame_rotation);
                let s = DockingSettings {
                    order,
                    plan: PlanSettings {
                        points,
                        ..default_plan()
                    },
                    ..DockingSettings::default()
                };
                let t = Instant::now();
                let sol = solve(&d, &s)?;
                let ms = 1e3 * t.elapsed().as_secs_f64();
                let c = sol.verify()?;
                println!(
                    "| {name} | {frame_rotation} | {order} | {:.3} | {:?} | {ms:.0} | {:.1e} | {} |",
                    sol.tf, sol.status, c.port_position_error_m, c.passed
                );
                if reference && order == 5 && !frame_rotation {
                    let t = Instant::now();
                    let r = solve_reference(&sol, &ReferenceSettings::default())?;
                    let v = verify_reference(&d, &r)?;
                    println!(
                        "| {name} (pseudospectral, {} nodes) | false | - | {:.3} | {:?} | {:.0} | {:.1e} | {} |",
                        ReferenceSettings::default().nodes,
                        r.tf,
                        r.status,
                        1e3 * t.elapsed().as_secs_f64(),
                        v.port_position_error_m,
                        v.passed
                    );
                }
            }
        }
    }
    Ok(())
}
