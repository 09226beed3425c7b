//! Output files of a command, checked before any work and written atomically: each file is
//! written to a temporary file beside its target and renamed over it only when every
//! output of the command has been written, so a failed run leaves no partial set.
use super::CliError;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// One staged output.
struct Staged {
    /// The option that names it (`--csv`), for messages.
    flag: &'static str,
    target: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
}

/// The output files of one command, staged as temporary files.
pub struct Outputs {
    staged: Vec<Staged>,
    committed: bool,
}

/// The path `p` would have once written: absolute, with its directory resolved (the file
/// itself when it exists, so that a link to the input is the input).
fn identity(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Some(c);
    }
    let name = p.file_name()?;
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Some(dir.canonicalize().ok()?.join(name))
}

impl Outputs {
    /// Check the outputs `(flag, path)` against each other and against the `inputs`, and
    /// create their temporary files (which proves the directories writable).
    pub fn stage(inputs: &[&Path], outputs: &[(&'static str, &Path)]) -> Result<Self, CliError> {
        let inputs: Vec<PathBuf> = inputs
            .iter()
            .filter_map(|p| p.canonicalize().ok())
            .collect();
        let mut out = Self {
            staged: Vec::new(),
            committed: false,
        };
        let mut seen: Vec<(&'static str, PathBuf)> = Vec::new();
        for &(flag, path) in outputs {
            let shown = path.display();
            if path.is_dir() {
                return Err(CliError::Usage(format!("{flag} {shown}: is a directory")));
            }
            let Some(id) = identity(path) else {
                let dir = path
                    .parent()
                    .filter(|d| !d.as_os_str().is_empty())
                    .map(|d| d.display().to_string())
                    .unwrap_or_else(|| ".".into());
                return Err(CliError::Usage(format!(
                    "{flag} {shown}: directory {dir} does not exist"
                )));
            };
            if inputs.contains(&id) {
                return Err(CliError::Usage(format!(
                    "{flag} {shown}: is an input of this command; choose another output file"
                )));
            }
            if let Some((other, _)) = seen.iter().find(|(_, p)| *p == id) {
                return Err(CliError::Usage(format!(
                    "{flag} {shown}: the same file as {other}; give each output its own file"
                )));
            }
            seen.push((flag, id.clone()));
            let name = id.file_name().unwrap_or_default().to_string_lossy();
            let tmp = id.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
            let file = File::create(&tmp)
                .map_err(|e| CliError::Usage(format!("{flag} {shown}: cannot write here: {e}")))?;
            out.staged.push(Staged {
                flag,
                target: id,
                tmp,
                writer: Some(BufWriter::new(file)),
            });
        }
        Ok(out)
    }

    /// The writer of the output named by `flag` (`None` when it was not requested).
    pub fn writer(&mut self, flag: &str) -> Option<&mut dyn Write> {
        self.staged
            .iter_mut()
            .find(|s| s.flag == flag)
            .and_then(|s| s.writer.as_mut())
            .map(|w| w as &mut dyn Write)
    }

    /// The writer of the output staged for `path` (for an option that names several files).
    pub fn writer_at(&mut self, path: &Path) -> Option<&mut dyn Write> {
        let id = identity(path)?;
        self.staged
            .iter_mut()
            .find(|s| s.target == id)
            .and_then(|s| s.writer.as_mut())
            .map(|w| w as &mut dyn Write)
    }

    /// Write `text` to the output named by `flag`, if requested.
    pub fn write_text(&mut self, flag: &str, text: &str) -> Result<(), CliError> {
        if let Some(w) = self.writer(flag) {
            w.write_all(text.as_bytes())
                .map_err(|e| CliError::Io(format!("{flag}: {e}")))?;
        }
        Ok(())
    }

    /// Flush every temporary file and rename each over its target.
    pub fn commit(mut self) -> Result<(), CliError> {
        for s in &mut self.staged {
            if let Some(mut w) = s.writer.take() {
                w.flush()
                    .and_then(|_| w.get_ref().sync_all())
                    .map_err(|e| CliError::Io(format!("{} {}: {e}", s.flag, s.target.display())))?;
            }
        }
        for s in &self.staged {
            std::fs::rename(&s.tmp, &s.target)
                .map_err(|e| CliError::Io(format!("{} {}: {e}", s.flag, s.target.display())))?;
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        if !self.committed {
            for s in &mut self.staged {
                s.writer.take();
                let _ = std::fs::remove_file(&s.tmp);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("idvd-out-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn equal_paths_inputs_and_missing_directories_are_refused() {
        let d = dir("refuse");
        let spec = d.join("spec.toml");
        std::fs::write(&spec, "x").unwrap();
        let a = d.join("a.csv");
        let same = d.join(".").join("a.csv");
        let e = Outputs::stage(&[&spec], &[("--csv", &a), ("--json", &same)])
            .err()
            .unwrap();
        assert!(e.to_string().contains("the same file as --csv"), "{e}");
        let e = Outputs::stage(&[&spec], &[("--csv", &spec)]).err().unwrap();
        assert!(e.to_string().contains("is an input"), "{e}");
        let e = Outputs::stage(&[], &[("--json", &d.join("nodir/x.json"))])
            .err()
            .unwrap();
        assert!(e.to_string().contains("does not exist"), "{e}");
        assert_eq!(e.exit_code(), 2);
        // nothing was left behind, and the input is untouched
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("spec.toml")]);
        assert_eq!(std::fs::read_to_string(&spec).unwrap(), "x");
    }

    #[test]
    fn files_appear_only_on_commit() {
        let d = dir("commit");
        let (a, b) = (d.join("a.csv"), d.join("b.json"));
        std::fs::write(&a, "old").unwrap();
        {
            let mut o = Outputs::stage(&[], &[("--csv", &a), ("--json", &b)]).unwrap();
            o.write_text("--csv", "new").unwrap();
            // dropped without commit: the old file stays, no new file, no temporary
        }
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old");
        assert!(!b.exists());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        let mut o = Outputs::stage(&[], &[("--csv", &a), ("--json", &b)]).unwrap();
        o.write_text("--csv", "new").unwrap();
        o.write_text("--json", "{}").unwrap();
        o.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "{}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2);
    }
}
