//! The `idvd` command: `idvd solve SPEC.toml` and `idvd reproduce`.
use clap::{Parser, Subcommand};
use idvd::run::{run, RunError};
use idvd::spec::Spec;
use std::path::PathBuf;
use std::process::ExitCode;

/// The planner's inner loop allocates many small vectors (boundary-matching series, QP
/// data); mimalloc serves them faster than the system allocator (README, Performance).
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
        /// Write the trajectory as CSV.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Write a JSON summary.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Sample the trajectory at M equally spaced tau instead of the evaluation points
        /// (pseudospectral: M equally spaced times instead of the nodes).
        #[arg(long)]
        samples: Option<usize>,
        /// Repeat the solve N times and report the median time.
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// Print nothing but errors (no pseudospectral progress on stderr either).
        #[arg(long)]
        quiet: bool,
    },
    /// Re-solve the eigenaxis and IDVD rows of the paper's Tables 2-6.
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
    },
}

fn write(path: &PathBuf, text: &str) -> Result<(), ExitCode> {
    std::fs::write(path, text).map_err(|e| {
        eprintln!("error: cannot write {}: {e}", path.display());
        ExitCode::from(2)
    })
}

fn solve_cmd(
    spec: PathBuf,
    csv: Option<PathBuf>,
    json: Option<PathBuf>,
    samples: Option<usize>,
    repeat: usize,
    quiet: bool,
) -> Result<ExitCode, ExitCode> {
    let text = std::fs::read_to_string(&spec).map_err(|e| {
        eprintln!("error: cannot read {}: {e}", spec.display());
        ExitCode::from(2)
    })?;
    let spec = Spec::parse(&text).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })?;
    if samples.is_some_and(|m| m < 2) {
        eprintln!("error: --samples needs at least 2");
        return Err(ExitCode::from(2));
    }
    let out = match run(&spec, samples, repeat, !quiet) {
        Ok(o) => o,
        Err(RunError::Spec(e)) => {
            eprintln!("error: {e}");
            return Err(ExitCode::from(2));
        }
        Err(e) => {
            eprintln!("error: {e}");
            return Err(ExitCode::from(1));
        }
    };
    if let Some(p) = csv {
        write(&p, &out.trajectory.to_csv())?;
    }
    if let Some(p) = json {
        write(
            &p,
            &serde_json::to_string_pretty(&out.summary).unwrap_or_default(),
        )?;
    }
    let s = &out.summary;
    if !quiet {
        println!(
            "{} t_f = {:.4} s  status {}  time {:.3} ms (median of {})  max|T| nodes {:?}  dense {:?}",
            s.method,
            s.tf,
            s.status,
            s.solve_time_s * 1e3,
            s.solve_times_s.len(),
            s.max_abs_torque_nodes.map(|v| (v * 1e4).round() / 1e4),
            s.max_abs_torque_dense.map(|v| (v * 1e4).round() / 1e4),
        );
    }
    if !s.converged {
        eprintln!(
            "error: solver did not converge: status {}, best iterate t_f = {:.6}, decision {:?}",
            s.status, s.tf, s.decision
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Solve {
            spec,
            csv,
            json,
            samples,
            repeat,
            quiet,
        } => solve_cmd(spec, csv, json, samples, repeat, quiet),
        Command::Reproduce {
            json,
            markdown,
            quick,
            check,
        } => idvd::reproduce::command(json, markdown, quick, check),
    };
    r.unwrap_or_else(|code| code)
}
