//! The `idvd` command: `idvd solve SPEC.toml`, `idvd reproduce`, `idvd campaign`.
use std::process::ExitCode;

/// The planner's inner loop allocates many small vectors (boundary-matching series, QP
/// data); mimalloc serves them faster than the system allocator (docs/performance.md).
#[cfg(feature = "mimalloc")]
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so a closed stdout (`idvd reproduce | head`) makes `println!`
    // panic; with the default disposition the command ends quietly, as other Unix tools do.
    #[cfg(unix)]
    // SAFETY: `signal` with `SIG_DFL` installs no handler, and no other thread runs yet.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    ExitCode::from(idvd::cli::run(std::env::args_os()))
}
