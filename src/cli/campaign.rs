//! `idvd campaign`: the robustness campaign of [`crate::campaign`] from the command line.
use super::output::Outputs;
use super::CliError;
use crate::campaign::{run, table, CampaignOptions, MAX_RESIDENT_MB};
use std::io::Write;
use std::path::Path;

/// The `campaign` subcommand: 0 unless a case panicked, a success failed its check, or the
/// verified fraction is below `min_verified`.
pub fn command(
    o: &CampaignOptions,
    json: Option<&Path>,
    min_verified: f64,
) -> Result<u8, CliError> {
    let requested: Vec<(&'static str, &Path)> = json.map(|p| ("--json", p)).into_iter().collect();
    let mut outputs = Outputs::stage(&[], &requested)?;
    let r = run(o);
    let _ = write!(outputs.report(), "{}", table(&r));
    let text = serde_json::to_string_pretty(&r).map_err(|e| CliError::Failed(e.to_string()))?;
    outputs.write_text("--json", &text)?;
    outputs.commit()?;
    if r.panics > 0 || r.unverified > 0 {
        eprintln!(
            "error: {} panics and {} converged cases that failed their check",
            r.panics, r.unverified
        );
        return Ok(1);
    }
    if let Some(mb) = r.max_resident_mb.filter(|&mb| mb > MAX_RESIDENT_MB) {
        eprintln!("error: peak resident memory {mb:.0} MB, above {MAX_RESIDENT_MB} MB");
        return Ok(1);
    }
    if r.verified_fraction < min_verified {
        eprintln!(
            "error: {:.3} % converged and verified, below the required {:.3} %",
            100.0 * r.verified_fraction,
            100.0 * min_verified
        );
        return Ok(1);
    }
    Ok(0)
}
