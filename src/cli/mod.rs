//! The `idvd` command line: `solve`, `simulate`, `reproduce` and `campaign`.
//!
//! Public so that tests and tools can drive the command in-process ([`run`]); the library
//! API proper is in the member crates. Exit codes: 0 success; 1 a solver that did not
//! converge, a result that failed its check, or a failed `--check`; 2 bad input (a spec
//! error names its key, e.g. `boundary.q0: quaternion q0 has norm 2, expected 1`), a bad
//! option or an output that cannot be written. Outputs are checked before any work and
//! written atomically: a failed run leaves no partial set of files.
// The command's parts: public for the integration tests, fuzzing and benches, which drive
// them in-process; not a library API (the entry point is `run`).
#[doc(hidden)]
pub mod campaign;
#[doc(hidden)]
pub mod docking;
#[doc(hidden)]
pub mod output;
#[doc(hidden)]
pub mod plot;
#[doc(hidden)]
pub mod reader;
#[doc(hidden)]
pub mod reproduce;
#[doc(hidden)]
pub mod simulate;
#[doc(hidden)]
pub mod solve;
#[doc(hidden)]
pub mod spec;

use clap::{Parser, Subcommand};
use output::Outputs;
use reader::short_list;
use solve::{SolveOptions, MAX_SAMPLES};
use spec::Spec;
use std::ffi::OsString;
use std::io::Write;
use std::path::PathBuf;

/// Why a command failed.
#[derive(Debug, Clone, PartialEq)]
pub enum CliError {
    /// A bad option or output path (exit 2).
    Usage(String),
    /// A bad spec (exit 2).
    Spec(reader::SpecError),
    /// An input or output that could not be read or written (exit 2).
    Io(String),
    /// A planner that failed, or a result that failed its check (exit 1).
    Failed(String),
}

impl CliError {
    /// The exit code of the error.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Failed(_) => 1,
            _ => 2,
        }
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Usage(m) | CliError::Io(m) => write!(f, "{m}"),
            CliError::Spec(e) => write!(f, "{e}"),
            CliError::Failed(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for CliError {}

#[derive(Parser)]
#[command(
    name = "idvd",
    version,
    about = "Time-optimal slews by Inverse Dynamics in the Virtual Domain"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Solve one maneuver given by a TOML spec.
    Solve {
        /// The spec file (see README).
        spec: PathBuf,
        /// Write the trajectory as CSV (- for standard output).
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write a JSON summary (- for standard output).
        #[arg(long)]
        json: Option<PathBuf>,
        /// Draw the trajectory's time histories (states, controls against their bounds,
        /// lambda(tau)) as SVG (the file must end in .svg), sampled at --samples (default
        /// 1001, at most 4001 for the figure) equally spaced tau.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Sample the trajectory at M equally spaced tau instead of the evaluation points
        /// (pseudospectral: M equally spaced times instead of the nodes); 2..=1000000.
        #[arg(long, value_parser = clap::value_parser!(u64).range(2..=MAX_SAMPLES as u64))]
        samples: Option<u64>,
        /// Repeat the solve N times and report the median time.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=10_000))]
        repeat: u64,
        /// Print nothing but errors (no pseudospectral progress on stderr either).
        #[arg(long)]
        quiet: bool,
    },
    /// Fly an attitude spec's plan in closed loop (model errors, disturbance, noise) with
    /// replanning from the measured state; the spec needs a [simulation] table.
    Simulate {
        /// The spec file: [body], [boundary], [method] (IDVD) and [simulation].
        spec: PathBuf,
        /// Write every control step as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write a JSON summary.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Print nothing but errors.
        #[arg(long)]
        quiet: bool,
    },
    /// Re-solve the eigenaxis, IDVD and pseudospectral rows of the paper's Tables 2-6.
    Reproduce {
        /// Write the rows as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Write the tables as Markdown.
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Only the 25-point rows (a quick check).
        #[arg(long)]
        quick: bool,
        /// Exit 1 unless every IDVD row converged within 0.5 % of the paper's t_f and every
        /// eigenaxis row matches the closed form.
        #[arg(long)]
        check: bool,
        /// Draw, for each table, the torque and rate histories of the eigenaxis slew, IDVD
        /// orders 5 and 7 and the pseudospectral optimum as DIR/tableK.svg (DIR must exist).
        #[arg(long, value_name = "DIR")]
        figures: Option<PathBuf>,
    },
    /// Plan and verify random maneuvers; report what converged and verified.
    Campaign {
        /// What to plan: attitude (slews), translation (point-mass transfers), docking
        /// (chasers and tumbling targets) or simulate (slews flown in closed loop).
        #[arg(long, default_value = "attitude", value_parser = ["attitude", "translation", "docking", "simulate"])]
        model: String,
        /// Number of random maneuvers.
        #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
        count: u64,
        /// Seed of the maneuvers.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Bezier orders, comma separated (each odd, 3..=17).
        #[arg(long, value_delimiter = ',', default_value = "5,7")]
        order: Vec<usize>,
        /// Feasibility modes, comma separated: points, continuous.
        #[arg(long, value_delimiter = ',', default_value = "points,continuous")]
        feasibility: Vec<String>,
        /// Evaluation points.
        #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u64).range(2..=10_000))]
        points: u64,
        /// Maneuvers solved at a time (0: one per core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Exit 1 when fewer than this fraction of the cases converge and verify.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        min_verified: f64,
        /// Write the report as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Print every failed case on stderr.
        #[arg(long)]
        verbose: bool,
    },
}

/// `idvd solve`.
#[allow(clippy::too_many_arguments)]
fn solve_cmd(
    spec_path: PathBuf,
    csv: Option<PathBuf>,
    json: Option<PathBuf>,
    plot: Option<PathBuf>,
    samples: Option<usize>,
    repeat: usize,
    quiet: bool,
) -> Result<u8, CliError> {
    let text = std::fs::read_to_string(&spec_path)
        .map_err(|e| CliError::Io(format!("cannot read {}: {e}", spec_path.display())))?;
    let spec = Spec::parse(&text).map_err(CliError::Spec)?;
    let mut requested: Vec<(&'static str, &std::path::Path)> = Vec::new();
    if let Some(p) = &csv {
        requested.push(("--csv", p));
    }
    if let Some(p) = &json {
        requested.push(("--json", p));
    }
    if let Some(p) = &plot {
        plot::check_svg_path("--plot", p)?;
        requested.push(("--plot", p));
    }
    let mut outputs = Outputs::stage(&[&spec_path], &requested)?;
    let out = solve::run(
        &spec,
        &SolveOptions {
            samples,
            repeat,
            progress: !quiet,
        },
    )?;
    let s = &out.summary;
    if !s.is_finite() {
        return Err(CliError::Failed(format!(
            "the result has a non-finite value (t_f = {}); nothing was written",
            s.tf
        )));
    }
    if let Some(w) = outputs.writer("--csv") {
        out.write_csv(w, samples)?;
    }
    let text = serde_json::to_string_pretty(s).map_err(|e| CliError::Failed(e.to_string()))?;
    outputs.write_text("--json", &text)?;
    if plot.is_some() {
        // (the figure is drawn from at most plot::MAX_SAMPLES of the samples)
        let n = samples.unwrap_or(plot::SAMPLES).min(plot::MAX_SAMPLES);
        let t = out.trajectory(Some(n))?;
        let title = format!(
            "idvd solve {}: {} t_f = {:.4} s, {}",
            spec_path.display(),
            s.method,
            s.tf,
            s.status
        );
        let svg = plot::time_histories(&t, &plot::control_bounds(&spec), &title)?;
        outputs.write_text("--plot", &svg)?;
    }
    let mut report = outputs.report();
    outputs.commit()?;
    if !quiet {
        let (what, nodes, dense) = match (s.max_abs_torque_nodes, s.max_abs_force_nodes) {
            (Some(n), _) => ("T", n, s.max_abs_torque_dense.unwrap_or(n)),
            (None, Some(n)) => ("F", n, s.max_abs_force_dense.unwrap_or(n)),
            _ => ("u", [f64::NAN; 3], [f64::NAN; 3]),
        };
        let round = |v: [f64; 3]| v.map(|x| (x * 1e4).round() / 1e4);
        let _ = writeln!(
            report,
            "{} t_f = {:.4} s  status {}  time {:.3} ms (median of {})  max|{what}| nodes {}  dense {}",
            s.method,
            s.tf,
            s.status,
            s.solve_time_s * 1e3,
            s.solve_times_s.len(),
            short_list(&round(nodes)),
            short_list(&round(dense)),
        );
        if let (Some(d), Some(f)) = (&s.docking, s.max_abs_force_dense) {
            let _ = writeln!(
                report,
                "  docked in the forward flight: ports {:.1e} m, {:.1e} m/s apart{}; max|F| dense {}; closest approach {:.4} m",
                d.port_position_error_m,
                d.port_velocity_error_mps,
                match (d.attitude_error_deg, d.rate_error_degps) {
                    (Some(a), Some(w)) => format!("; attitude {a:.1e} deg, rate {w:.1e} deg/s off"),
                    _ => String::new(),
                },
                short_list(&round(f)),
                d.min_keep_out_distance_m,
            );
        }
    }
    if !s.converged {
        let check = serde_json::to_string(&s.verification).unwrap_or_default();
        if s.solver_status != s.status {
            eprintln!(
                "error: the solver converged ({}) but the result failed its check: {check}",
                s.solver_status
            );
        } else {
            eprintln!(
                "error: solver did not converge: status {}, best iterate t_f = {}, decision {}",
                s.status,
                s.tf,
                short_list(&s.decision)
            );
            if let Spec::Docking(d) = &spec {
                if let Some(note) = docking::reach_note(d, s.tf) {
                    eprintln!("note: {note}");
                }
            }
        }
        return Ok(1);
    }
    Ok(0)
}

/// Parse the feasibility list of `idvd campaign`.
fn feasibilities(v: &[String]) -> Result<Vec<attitude::slew::Feasibility>, CliError> {
    v.iter()
        .map(|f| match f.as_str() {
            "points" => Ok(attitude::slew::Feasibility::Points),
            "continuous" => Ok(attitude::slew::Feasibility::Continuous),
            other => Err(CliError::Usage(format!(
                "--feasibility: unknown mode {other:?} (points, continuous)"
            ))),
        })
        .collect()
}

/// Run the command with arguments `args` (the program name first); the exit code.
pub fn run<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    let r = match cli.command {
        Command::Solve {
            spec,
            csv,
            json,
            plot,
            samples,
            repeat,
            quiet,
        } => solve_cmd(
            spec,
            csv,
            json,
            plot,
            samples.map(|s| s as usize),
            repeat as usize,
            quiet,
        ),
        Command::Simulate {
            spec,
            csv,
            json,
            quiet,
        } => simulate::command(&spec, csv.as_deref(), json.as_deref(), quiet),
        Command::Reproduce {
            json,
            markdown,
            quick,
            check,
            figures,
        } => reproduce::command(&reproduce::ReproduceOptions {
            json: json.as_deref(),
            markdown: markdown.as_deref(),
            quick,
            check,
            figures: figures.as_deref(),
        }),
        Command::Campaign {
            model,
            count,
            seed,
            order,
            feasibility,
            points,
            threads,
            min_verified,
            json,
            verbose,
        } => (|| {
            if let Some(o) = order
                .iter()
                .find(|&&o| o < 3 || o % 2 == 0 || o > attitude::slew::MAX_ORDER)
            {
                return Err(CliError::Usage(format!(
                    "--order: each order must be odd, 3..={}, got {o}",
                    attitude::slew::MAX_ORDER
                )));
            }
            if !(0.0..=1.0).contains(&min_verified) {
                return Err(CliError::Usage(format!(
                    "--min-verified: a fraction in 0..=1, got {min_verified}"
                )));
            }
            let o = crate::campaign::CampaignOptions {
                model: match model.as_str() {
                    "translation" => crate::campaign::CampaignModel::Translation,
                    "docking" => crate::campaign::CampaignModel::Docking,
                    "simulate" => crate::campaign::CampaignModel::Simulate,
                    _ => crate::campaign::CampaignModel::Attitude,
                },
                count: count as usize,
                seed,
                orders: order,
                feasibilities: feasibilities(&feasibility)?,
                points: points as usize,
                threads,
                verbose,
                progress: true,
            };
            campaign::command(&o, json.as_deref(), min_verified)
        })(),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
