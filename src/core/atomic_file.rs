//! Output files that are either complete or absent: every writer of the crate (meshes, atlases,
//! TIFF and NPY images, PNG pictures, JSON, CSV) writes into a temporary file in the destination
//! folder and renames it over the destination only when the last byte is written and flushed. An
//! interrupted or failed run leaves the previous file (or none) in place, never a truncated one
//! that another reader would take for complete.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes temporary files of concurrent writers within one process.
static NEXT_TEMPORARY: AtomicU64 = AtomicU64::new(0);

/// The temporary sibling of `path`: `.<file name>.<pid>-<n>.tmp` in the same folder, so the final
/// rename stays within one file system (and is therefore atomic).
fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    let n = NEXT_TEMPORARY.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()))
}

/// Writes `path` through `write`, atomically: `write` fills a buffered temporary file beside
/// `path`; on success the file is flushed, synced and renamed to `path`; on any error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomically<T>(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> io::Result<T>) -> io::Result<T> {
    let temporary = temporary_sibling(path);
    let result = (|| {
        let mut out = BufWriter::new(File::create_new(&temporary)?);
        let value = write(&mut out)?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&temporary, path)?;
        Ok(value)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    result
}

/// [`write_atomically`] of a byte buffer.
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomically(path, |out| out.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("mechatlas-atomic-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = scratch("fail");
        let path = dir.join("out.json");
        std::fs::write(&path, b"old").unwrap();
        let r = write_atomically(&path, |out| {
            out.write_all(b"half of the new")?;
            Err::<(), _>(io::Error::other("interrupted"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "the temporary file was left behind");
        write_bytes_atomically(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_missing_folder_is_an_error_not_a_file() {
        let dir = scratch("nodir");
        let r = write_bytes_atomically(&dir.join("nodir").join("x.vtp"), b"x");
        assert_eq!(r.unwrap_err().kind(), io::ErrorKind::NotFound);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
