//! Output files of a command, checked before any work and written atomically.
//!
//! A regular file (or a path that does not exist yet) is written to a temporary file beside
//! its target and renamed over it only when every output of the command has been written,
//! so a failed run leaves no partial set. A symbolic link is followed: the file it names is
//! replaced and the link kept. A target that exists and is not a regular file (a character
//! device such as `/dev/null`, a named pipe) is never renamed over: its bytes are held in
//! memory and written through it when the command commits. `-` is standard output (one
//! output at most); the command's report then goes to standard error.
//!
//! The temporary files are made when the command writes its outputs, after its work, so a
//! command stopped during its work leaves none behind. Every existing regular target is opened for writing when it is staged and again before
//! anything is committed, so a target that cannot be replaced (read-only, immutable) fails
//! the command with exit 2 before any output changes.
use super::CliError;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A temporary file created on its first write, so that a long command killed before it
/// writes its outputs leaves none behind.
struct Tmp {
    path: PathBuf,
    file: Option<BufWriter<File>>,
}

impl Tmp {
    fn file(&mut self) -> std::io::Result<&mut BufWriter<File>> {
        if self.file.is_none() {
            self.file = Some(BufWriter::new(File::create(&self.path)?));
        }
        Ok(self.file.as_mut().expect("created above"))
    }
}

impl Write for Tmp {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file()?.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file()?.flush()
    }
}

/// Where a staged output goes.
enum Sink {
    /// A regular file, through a temporary file renamed over it on commit.
    Replace {
        tmp: PathBuf,
        writer: Option<Tmp>,
        /// Whether the target existed when staged (then it must stay writable).
        existed: bool,
    },
    /// A device or pipe at the target, written through on commit.
    Through(Vec<u8>),
    /// Standard output, written on commit.
    Stdout(Vec<u8>),
}

/// One staged output.
struct Staged {
    /// The option that names it (`--csv`), for messages.
    flag: &'static str,
    /// The path as given, for messages.
    shown: String,
    /// The file written (the link's target for a link); empty for standard output.
    target: PathBuf,
    sink: Sink,
}

/// The output files of one command, staged.
pub struct Outputs {
    staged: Vec<Staged>,
    committed: bool,
}

/// Whether `p` names standard output.
pub fn is_stdout(p: &Path) -> bool {
    p.as_os_str() == "-"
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

/// Open an existing regular file for writing without changing it: the proof that it can be
/// replaced (an immutable or read-only file refuses).
fn writable(p: &Path) -> std::io::Result<()> {
    OpenOptions::new().write(true).open(p).map(drop)
}

impl Outputs {
    /// Check the outputs `(flag, path)` against each other and against the `inputs`, and
    /// stage them (a temporary file for each regular target, which proves its directory
    /// writable).
    pub fn stage(inputs: &[&Path], outputs: &[(&'static str, &Path)]) -> Result<Self, CliError> {
        let inputs: Vec<PathBuf> = inputs
            .iter()
            .filter_map(|p| p.canonicalize().ok())
            .collect();
        let mut out = Self {
            staged: Vec::new(),
            committed: false,
        };
        for &(flag, path) in outputs {
            let staged = Self::stage_one(&inputs, flag, path, &out.staged)?;
            out.staged.push(staged);
        }
        Ok(out)
    }

    /// Stage one output, checked against the inputs and the outputs staged before it.
    fn stage_one(
        inputs: &[PathBuf],
        flag: &'static str,
        path: &Path,
        before: &[Staged],
    ) -> Result<Staged, CliError> {
        let shown = path.display().to_string();
        let usage = |m: String| CliError::Usage(format!("{flag} {shown}: {m}"));
        if is_stdout(path) {
            if let Some(other) = before.iter().find(|s| matches!(s.sink, Sink::Stdout(_))) {
                return Err(usage(format!(
                    "standard output is already {}; give each output its own file",
                    other.flag
                )));
            }
            return Ok(Staged {
                flag,
                shown,
                target: PathBuf::new(),
                sink: Sink::Stdout(Vec::new()),
            });
        }
        let link = std::fs::symlink_metadata(path).ok();
        let meta = std::fs::metadata(path).ok();
        if link.as_ref().is_some_and(|m| m.file_type().is_symlink()) && meta.is_none() {
            return Err(usage(
                "is a symbolic link to a missing file; name the file itself".into(),
            ));
        }
        if meta.as_ref().is_some_and(|m| m.is_dir()) {
            return Err(usage("is a directory".into()));
        }
        let Some(id) = identity(path) else {
            let dir = path
                .parent()
                .filter(|d| !d.as_os_str().is_empty())
                .map(|d| d.display().to_string())
                .unwrap_or_else(|| ".".into());
            return Err(usage(format!("directory {dir} does not exist")));
        };
        if inputs.contains(&id) {
            return Err(usage(
                "is an input of this command; choose another output file".into(),
            ));
        }
        if let Some(other) = before.iter().find(|s| s.target == id) {
            return Err(usage(format!(
                "the same file as {}; give each output its own file",
                other.flag
            )));
        }
        let sink = match &meta {
            Some(m) if !m.is_file() => Sink::Through(Vec::new()),
            _ => {
                let existed = meta.is_some();
                if existed {
                    writable(&id).map_err(|e| usage(format!("cannot be replaced: {e}")))?;
                }
                let name = id.file_name().unwrap_or_default().to_string_lossy();
                let tmp = id.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
                // the directory proves writable now; the temporary is made on the first write
                File::create(&tmp)
                    .and_then(|_| std::fs::remove_file(&tmp))
                    .map_err(|e| usage(format!("cannot write here: {e}")))?;
                Sink::Replace {
                    writer: Some(Tmp {
                        path: tmp.clone(),
                        file: None,
                    }),
                    tmp,
                    existed,
                }
            }
        };
        Ok(Staged {
            flag,
            shown,
            target: id,
            sink,
        })
    }

    /// Whether an output goes to standard output (the command's report then goes to
    /// standard error).
    pub fn uses_stdout(&self) -> bool {
        self.staged
            .iter()
            .any(|s| matches!(s.sink, Sink::Stdout(_)))
    }

    /// Where the command's human-readable report goes: standard error when an output is
    /// standard output, else standard output.
    pub fn report(&self) -> Box<dyn Write> {
        if self.uses_stdout() {
            Box::new(std::io::stderr())
        } else {
            Box::new(std::io::stdout())
        }
    }

    fn sink_writer(s: &mut Staged) -> Option<&mut dyn Write> {
        match &mut s.sink {
            Sink::Replace { writer, .. } => writer.as_mut().map(|w| w as &mut dyn Write),
            Sink::Through(b) | Sink::Stdout(b) => Some(b as &mut dyn Write),
        }
    }

    /// The writer of the output named by `flag` (`None` when it was not requested).
    pub fn writer(&mut self, flag: &str) -> Option<&mut dyn Write> {
        self.staged
            .iter_mut()
            .find(|s| s.flag == flag)
            .and_then(Self::sink_writer)
    }

    /// The writer of the output staged for `path` (for an option that names several files).
    pub fn writer_at(&mut self, path: &Path) -> Option<&mut dyn Write> {
        let id = identity(path)?;
        self.staged
            .iter_mut()
            .find(|s| s.target == id)
            .and_then(Self::sink_writer)
    }

    /// Write `text` to the output named by `flag`, if requested.
    pub fn write_text(&mut self, flag: &str, text: &str) -> Result<(), CliError> {
        if let Some(w) = self.writer(flag) {
            w.write_all(text.as_bytes())
                .map_err(|e| CliError::Io(format!("{flag}: {e}")))?;
        }
        Ok(())
    }

    /// Commit every output: flush the temporary files and check that every target can still
    /// be replaced (nothing has changed yet if either fails), write through devices, pipes
    /// and standard output, then rename each temporary file over its target.
    pub fn commit(mut self) -> Result<(), CliError> {
        let io =
            |s: &Staged, e: std::io::Error| CliError::Io(format!("{} {}: {e}", s.flag, s.shown));
        for s in &mut self.staged {
            if let Sink::Replace {
                writer, existed, ..
            } = &mut s.sink
            {
                let existed = *existed;
                if let Some(mut w) = writer.take() {
                    let r = w
                        .file()
                        .and_then(|f| f.flush().and_then(|_| f.get_ref().sync_all()));
                    drop(w);
                    r.map_err(|e| io(s, e))?;
                }
                if existed {
                    writable(&s.target).map_err(|e| {
                        CliError::Usage(format!("{} {}: cannot be replaced: {e}", s.flag, s.shown))
                    })?;
                }
            }
        }
        for s in &self.staged {
            match &s.sink {
                Sink::Through(bytes) => OpenOptions::new()
                    .write(true)
                    .open(&s.target)
                    .and_then(|mut f| f.write_all(bytes).and_then(|_| f.flush()))
                    .map_err(|e| io(s, e))?,
                Sink::Stdout(bytes) => {
                    let mut o = std::io::stdout().lock();
                    o.write_all(bytes)
                        .and_then(|_| o.flush())
                        .map_err(|e| io(s, e))?
                }
                Sink::Replace { .. } => {}
            }
        }
        for s in &self.staged {
            if let Sink::Replace { tmp, .. } = &s.sink {
                std::fs::rename(tmp, &s.target).map_err(|e| io(s, e))?;
            }
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        for s in &mut self.staged {
            if let Sink::Replace { tmp, writer, .. } = &mut s.sink {
                writer.take();
                if !self.committed {
                    let _ = std::fs::remove_file(tmp);
                }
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

    /// A character device node like `/dev/null` (1, 3), made inside `d` (root only; `None`
    /// where the system refuses).
    #[cfg(unix)]
    fn null_device(d: &Path) -> Option<PathBuf> {
        use std::os::unix::ffi::OsStrExt;
        let p = d.join("null");
        let c = std::ffi::CString::new(p.as_os_str().as_bytes()).ok()?;
        // SAFETY: a valid NUL-terminated path; mknod only creates a node
        let r = unsafe { libc::mknod(c.as_ptr(), libc::S_IFCHR | 0o666, libc::makedev(1, 3)) };
        (r == 0).then_some(p)
    }

    #[cfg(unix)]
    #[test]
    fn devices_and_links_are_written_through_never_replaced() {
        use std::os::unix::fs::{symlink, FileTypeExt};
        let d = dir("devices");
        let file = d.join("real.csv");
        std::fs::write(&file, "old").unwrap();
        let to_file = d.join("link.csv");
        symlink(&file, &to_file).unwrap();
        let dangling = d.join("dangling.json");
        symlink(d.join("missing"), &dangling).unwrap();
        // a link to a regular file: the file is replaced, the link kept
        let mut o = Outputs::stage(&[], &[("--csv", &to_file)]).unwrap();
        o.write_text("--csv", "new").unwrap();
        o.commit().unwrap();
        assert!(std::fs::symlink_metadata(&to_file)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "new");
        // a dangling link is refused, naming the option
        let e = Outputs::stage(&[], &[("--json", &dangling)]).err().unwrap();
        assert!(e.to_string().contains("--json") && e.to_string().contains("missing file"));
        assert_eq!(e.exit_code(), 2);
        // a device node and a link to it stay what they are
        if let Some(dev) = null_device(&d) {
            let to_dev = d.join("to-null.json");
            symlink(&dev, &to_dev).unwrap();
            let mut o = Outputs::stage(&[], &[("--csv", &dev), ("--json", &to_dev)]);
            // both name the same device: refused as one file
            assert!(o
                .as_ref()
                .err()
                .unwrap()
                .to_string()
                .contains("the same file"));
            o = Outputs::stage(&[], &[("--csv", &dev)]);
            let mut o = o.unwrap();
            o.write_text("--csv", "bytes").unwrap();
            o.commit().unwrap();
            let mut o = Outputs::stage(&[], &[("--json", &to_dev)]).unwrap();
            o.write_text("--json", "{}").unwrap();
            o.commit().unwrap();
            assert!(std::fs::metadata(&dev)
                .unwrap()
                .file_type()
                .is_char_device());
            assert!(std::fs::symlink_metadata(&to_dev)
                .unwrap()
                .file_type()
                .is_symlink());
        } else {
            eprintln!("mknod refused: the device-node half of this test did not run");
        }
        // no temporary left behind
        assert!(std::fs::read_dir(&d).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp")));
    }

    #[cfg(unix)]
    #[test]
    fn a_named_pipe_is_written_through() {
        use std::os::unix::ffi::OsStrExt;
        let d = dir("fifo");
        let p = d.join("pipe.csv");
        let c = std::ffi::CString::new(p.as_os_str().as_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        let reader = {
            let p = p.clone();
            std::thread::spawn(move || std::fs::read_to_string(p).unwrap())
        };
        let mut o = Outputs::stage(&[], &[("--csv", &p)]).unwrap();
        o.write_text("--csv", "a,b\n1,2\n").unwrap();
        o.commit().unwrap();
        assert_eq!(reader.join().unwrap(), "a,b\n1,2\n");
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata(&p).unwrap().file_type().is_fifo());
    }

    #[test]
    fn standard_output_is_one_output_at_most() {
        let dash = Path::new("-");
        let o = Outputs::stage(&[], &[("--csv", dash)]).unwrap();
        assert!(o.uses_stdout());
        let e = Outputs::stage(&[], &[("--csv", dash), ("--json", dash)])
            .err()
            .unwrap();
        assert!(e
            .to_string()
            .starts_with("--json -: standard output is already --csv"));
    }

    /// A target that can no longer be replaced when the command commits: nothing changes,
    /// the other target keeps its old bytes and no temporary is left.
    #[test]
    fn no_target_changes_unless_every_target_can_be_replaced() {
        let d = dir("all-or-none");
        let (a, b) = (d.join("out.csv"), d.join("out.json"));
        std::fs::write(&a, "old csv").unwrap();
        std::fs::write(&b, "old json").unwrap();
        let mut o = Outputs::stage(&[], &[("--csv", &a), ("--json", &b)]).unwrap();
        o.write_text("--csv", "new csv").unwrap();
        o.write_text("--json", "new json").unwrap();
        // the JSON target turns into something that cannot be opened for writing
        std::fs::remove_file(&b).unwrap();
        std::fs::create_dir(&b).unwrap();
        let e = o.commit().err().unwrap();
        assert!(e.to_string().starts_with("--json"), "{e}");
        assert_eq!(e.exit_code(), 2);
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old csv");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2);
    }

    /// An immutable target (`chattr +i`, where the file system and the user allow it) is
    /// refused when staged, before any work.
    #[cfg(target_os = "linux")]
    #[test]
    fn an_immutable_target_is_refused_before_any_work() {
        let d = dir("immutable");
        let (a, b) = (d.join("out.csv"), d.join("out.json"));
        std::fs::write(&b, "old json").unwrap();
        let set = |flag: &str| {
            std::process::Command::new("chattr")
                .arg(flag)
                .arg(&b)
                .status()
                .is_ok_and(|s| s.success())
        };
        if !set("+i") {
            eprintln!("chattr +i refused: this test did not run");
            return;
        }
        let r = Outputs::stage(&[], &[("--csv", &a), ("--json", &b)]);
        set("-i");
        let e = r.err().unwrap();
        assert!(e.to_string().contains("--json") && e.to_string().contains("cannot be replaced"));
        assert!(!a.exists());
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "old json");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    }
}
