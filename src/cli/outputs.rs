//! The outputs of one command, checked before any work: every destination's folder exists and
//! is writable, and no output is an input or another output — compared as canonical paths
//! (symlinks and `..` resolved), and on Unix also by device and inode, so one file reached
//! through two spellings, a symlink or a hard link is caught. The files themselves are written
//! atomically by the library writers ([`mechatlas::core::atomic_file`]); [`write_text`] is the
//! same for the CLI's own JSON and CSV.

use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// One file a command reads or writes, named by its role (`"--json"`, `"the input mesh"`).
struct Entry {
    role: String,
    path: PathBuf,
    /// Inside a folder of [`OutputPlan::folder`], which may not exist before the check.
    in_planned_folder: bool,
}

/// The inputs and outputs of one command; [`OutputPlan::check`] refuses conflicts.
#[derive(Default)]
pub struct OutputPlan {
    inputs: Vec<Entry>,
    outputs: Vec<Entry>,
    /// Output folders that the command creates when missing (`--csv DIR`, `--out DIR`).
    folders: Vec<Entry>,
}

/// The identity of a path for comparison: its canonical form (the parent canonicalised when the
/// file does not exist yet) and, for an existing file on Unix, its (device, inode).
fn identity(path: &Path) -> (PathBuf, Option<(u64, u64)>) {
    let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| {
        let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        match (std::fs::canonicalize(parent), path.file_name()) {
            (Ok(p), Some(name)) => p.join(name),
            _ => path.to_path_buf(),
        }
    });
    #[cfg(unix)]
    let inode = {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
    };
    #[cfg(not(unix))]
    let inode = None;
    (canonical, inode)
}

fn same_file(a: &Path, b: &Path) -> bool {
    let (ca, ia) = identity(a);
    let (cb, ib) = identity(b);
    ca == cb || (ia.is_some() && ia == ib)
}

/// The folder `path` is written into (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Checks that `dir` is an existing folder that accepts a new file (by creating and removing an
/// empty probe file: permission bits alone miss read-only mounts and ACLs).
fn check_writable_folder(dir: &Path, role: &str, output: &Path) -> Result<()> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => bail!("{role} {}: {} is not a folder", output.display(), dir.display()),
        Err(_) => bail!("{role} {}: the folder {} does not exist; create it first", output.display(), dir.display()),
    }
    let probe = dir.join(format!(".mechatlas-write-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => bail!("{role} {}: cannot create a file in {} ({e})", output.display(), dir.display()),
    }
}

impl OutputPlan {
    pub fn new() -> Self {
        Self::default()
    }
    /// A file the command reads.
    pub fn input(mut self, role: &str, path: &Path) -> Self {
        self.inputs.push(Entry { role: role.into(), path: path.into(), in_planned_folder: false });
        self
    }
    /// A file the command writes.
    pub fn output(mut self, role: &str, path: &Path) -> Self {
        self.outputs.push(Entry { role: role.into(), path: path.into(), in_planned_folder: false });
        self
    }
    /// [`OutputPlan::output`] when given.
    pub fn output_opt(self, role: &str, path: Option<&Path>) -> Self {
        match path {
            Some(p) => self.output(role, p),
            None => self,
        }
    }
    /// A folder the command creates if missing and writes `files` into.
    pub fn folder(mut self, role: &str, dir: &Path, files: &[&str]) -> Self {
        self.folders.push(Entry { role: role.into(), path: dir.into(), in_planned_folder: false });
        for f in files {
            self.outputs.push(Entry { role: format!("{role} ({f})"), path: dir.join(f), in_planned_folder: true });
        }
        self
    }

    /// Refuses, before any work: an output equal to an input or to another output, an output
    /// that is an existing folder, a destination folder that is missing or not writable. Output
    /// folders of [`OutputPlan::folder`] are created here, last, once everything else passed.
    pub fn check(&self) -> Result<()> {
        for (k, out) in self.outputs.iter().enumerate() {
            for input in &self.inputs {
                if same_file(&out.path, &input.path) {
                    bail!(
                        "{} {} is the same file as {} {}: refusing to overwrite an input; choose another output name",
                        out.role,
                        out.path.display(),
                        input.role,
                        input.path.display()
                    );
                }
            }
            for other in &self.outputs[..k] {
                if same_file(&out.path, &other.path) {
                    bail!(
                        "{} {} and {} {} are the same file: each output needs its own name",
                        other.role,
                        other.path.display(),
                        out.role,
                        out.path.display()
                    );
                }
            }
            if out.path.is_dir() {
                bail!("{} {} is a folder; give a file name", out.role, out.path.display());
            }
        }
        for dir in &self.folders {
            if dir.path.exists() && !dir.path.is_dir() {
                bail!("{} {}: exists and is not a folder", dir.role, dir.path.display());
            }
        }
        for out in self.outputs.iter().filter(|o| !o.in_planned_folder) {
            check_writable_folder(folder_of(&out.path), &out.role, &out.path)?;
        }
        for dir in &self.folders {
            std::fs::create_dir_all(&dir.path).with_context(|| format!("{} {}: cannot create the folder", dir.role, dir.path.display()))?;
        }
        for out in self.outputs.iter().filter(|o| o.in_planned_folder) {
            check_writable_folder(folder_of(&out.path), &out.role, &out.path)?;
        }
        Ok(())
    }
}

/// Writes `text` to `path` atomically (a temporary file beside it, renamed when complete).
pub fn write_text(path: &Path, text: &str) -> Result<()> {
    mechatlas::core::atomic_file::write_bytes_atomically(path, text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}
