//! How many starts the slew planner needs: random maneuvers (30 % track-to-track) solved with
//! 2 to 32 starts, orders 5 and 7, both speed laws, 50 evaluation points (paper's setting);
//! per start count, how often its `t_f` is more than 1e-4 above the best of all counts.
//!
//! `cargo run --release --example start_study [-- MANEUVERS]` (default 200)
use idvd::attitude::slew::{Feasibility, SlewSettings};
use idvd::campaign::{random_maneuver, start_study};
use idvd::core::{SpeedLaw, SpeedLawKind};

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200);
    let maneuvers: Vec<_> = (0..n)
        .map(|seed| random_maneuver(seed, 0.3).expect("valid maneuver"))
        .collect();
    let counts = [2, 4, 6, 8, 16, 32];
    let head: Vec<String> = counts.iter().map(|c| format!("{c} starts")).collect();
    println!("misses of the best branch over {n} random maneuvers (largest excess in brackets)\n");
    println!("| order | speed law | {} |", head.join(" | "));
    println!("|---|---|{}", "---|".repeat(counts.len()));
    for order in [5, 7] {
        for law in [SpeedLawKind::Eq20, SpeedLawKind::Eq36] {
            let base = SlewSettings {
                order,
                points: 50,
                speed_law: law,
                feasibility: Feasibility::Points,
                ..SlewSettings::default()
            };
            let st = start_study(&maneuvers, &base, &counts);
            let cells: Vec<String> = st
                .misses
                .iter()
                .zip(&st.worst)
                .map(|(k, w)| format!("{k} ({:.1} %)", 100.0 * w))
                .collect();
            println!("| {order} | {} | {} |", law.name(), cells.join(" | "));
        }
    }
}
