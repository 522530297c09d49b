//! What produced an output: the crate version, the command line, the options and, for each
//! input file, its size and SHA-256 — so a result can be traced to the exact bytes it came from
//! and a rerun checked against it.

use serde::Serialize;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;

/// One input file: its path as given, its size in bytes and the SHA-256 of its contents
/// (lower-case hex).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct InputRecord {
    /// The path as given on the command line.
    pub path: String,
    /// Size of the file in bytes.
    pub bytes: u64,
    /// SHA-256 of the contents, lower-case hex.
    pub sha256: String,
}

impl InputRecord {
    /// Reads `path` once, in 1 MiB blocks, to size and hash it.
    pub fn of_file(path: &Path) -> std::io::Result<Self> {
        let mut file = std::fs::File::open(path)?;
        let mut hasher = Sha256::new();
        let mut buffer = vec![0u8; 1 << 20];
        let mut bytes = 0u64;
        loop {
            let n = file.read(&mut buffer)?;
            if n == 0 {
                break;
            }
            hasher.update(&buffer[..n]);
            bytes += n as u64;
        }
        let sha256 = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect();
        Ok(InputRecord { path: path.display().to_string(), bytes, sha256 })
    }
}

/// The `"provenance"` object of the JSON outputs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Provenance {
    /// `mechatlas` version (`CARGO_PKG_VERSION`).
    pub version: String,
    /// The program's arguments, the program name first.
    pub command_line: Vec<String>,
    /// Every option in force, defaults included.
    pub options: serde_json::Value,
    /// Every input file read, in the order read.
    pub inputs: Vec<InputRecord>,
}

impl Provenance {
    /// The provenance of this process's run with `options` over `inputs`.
    pub fn of_run(options: serde_json::Value, inputs: Vec<InputRecord>) -> Self {
        Provenance {
            version: env!("CARGO_PKG_VERSION").to_string(),
            command_line: std::env::args_os().map(|a| a.to_string_lossy().into_owned()).collect(),
            options,
            inputs,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hash_of_a_known_text() {
        let path = std::env::temp_dir().join(format!("mechatlas-provenance-{}.txt", std::process::id()));
        std::fs::write(&path, b"abc").unwrap();
        let r = InputRecord::of_file(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        // FIPS 180-2, appendix B.1: SHA-256("abc").
        assert_eq!(r.sha256, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert_eq!(r.bytes, 3);
    }
}
