//! How many starts the slew planner needs: random maneuvers (30 % track-to-track) solved with
//! 2 to 32 starts (4 of them polished), orders 5 and 7, both speed laws, 50 evaluation points
//! (paper's setting); then, Eq. 20, with more of the starts polished. Per variant: how often
//! its `t_f` is more than 1e-4 above the best of the variants in its row.
//!
//! `cargo run --release --example start_study [-- MANEUVERS]` (default 200)
use idvd::attitude::slew::{Feasibility, SlewSettings};
use idvd::campaign::{compare_settings, random_maneuver, SettingsStudy};
use idvd::core::{SpeedLaw, SpeedLawKind};

fn cells(st: &SettingsStudy) -> String {
    let c: Vec<String> = st
        .misses
        .iter()
        .zip(&st.worst)
        .map(|(k, w)| format!("{k} ({:.1} %)", 100.0 * w))
        .collect();
    c.join(" | ")
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200);
    let maneuvers: Vec<_> = (0..n)
        .map(|seed| random_maneuver(seed, 0.3).expect("valid maneuver"))
        .collect();
    let base = |order, speed_law| SlewSettings {
        order,
        points: 50,
        speed_law,
        feasibility: Feasibility::Points,
        ..SlewSettings::default()
    };
    println!("misses of the best branch over {n} random maneuvers (largest excess in brackets)\n");
    let counts = [2, 3, 4, 6, 8, 16, 32];
    let head: Vec<String> = counts.iter().map(|c| format!("{c} starts")).collect();
    println!("| order | speed law | {} |", head.join(" | "));
    println!("|---|---|{}", "---|".repeat(counts.len()));
    for order in [5, 7] {
        for law in [SpeedLawKind::Eq20, SpeedLawKind::Eq36] {
            let variants: Vec<SlewSettings> = counts
                .iter()
                .map(|&starts| SlewSettings {
                    starts,
                    ..base(order, law)
                })
                .collect();
            let st = compare_settings(&maneuvers, &variants);
            println!("| {order} | {} | {} |", law.name(), cells(&st));
        }
    }
    let polish = [(4, 4), (8, 4), (8, 8), (16, 16)];
    let head: Vec<String> = polish
        .iter()
        .map(|(s, p)| format!("{s} starts, {p} polished"))
        .collect();
    println!("\n| order | {} |", head.join(" | "));
    println!("|---|{}", "---|".repeat(polish.len()));
    for order in [5, 7] {
        let variants: Vec<SlewSettings> = polish
            .iter()
            .map(|&(starts, polish)| SlewSettings {
                starts,
                polish,
                ..base(order, SpeedLawKind::Eq20)
            })
            .collect();
        println!(
            "| {order} | {} |",
            cells(&compare_settings(&maneuvers, &variants))
        );
    }
}
