//! The `idvd` command: `idvd solve SPEC.toml`, `idvd reproduce`, `idvd campaign`.
use std::process::ExitCode;

/// The planner's inner loop allocates many small vectors (boundary-matching series, QP
/// data); mimalloc serves them faster than the system allocator (docs/performance.md).
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    ExitCode::from(idvd::cli::run(std::env::args_os()))
}
