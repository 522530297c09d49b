//! Input files are regular files, read no further than their size: a FIFO would block forever,
//! `/dev/zero` never ends and a folder is no file, so they are refused before any byte is read,
//! with an error that says what the path is.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Opens `path` for reading after checking (without opening it) that it is a regular file, and
/// returns the file and its size. A FIFO, socket, device or folder gives
/// [`io::ErrorKind::InvalidInput`] naming what it is.
pub fn open_regular(path: &Path) -> io::Result<(File, u64)> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let what = if meta.is_dir() { "a folder" } else { "not a regular file (a FIFO, socket or device?)" };
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("{what}; a regular file is expected")));
    }
    let file = File::open(path)?;
    Ok((file, meta.len()))
}

/// Reads the whole regular file `path` ([`open_regular`]), never more than the size it had
/// when opened; the buffer is reserved with `try_reserve`, so a file too big for memory is an
/// error, not an abort.
pub fn read_regular(path: &Path) -> io::Result<Vec<u8>> {
    let (file, len) = open_regular(path)?;
    let mut bytes = Vec::new();
    let want = usize::try_from(len).map_err(|_| io::Error::new(io::ErrorKind::OutOfMemory, "the file is larger than the address space"))?;
    bytes.try_reserve_exact(want).map_err(|_| io::Error::new(io::ErrorKind::OutOfMemory, format!("cannot allocate {len} bytes to read it")))?;
    file.take(len).read_to_end(&mut bytes)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_and_devices_are_refused_before_reading() {
        let e = read_regular(&std::env::temp_dir()).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        assert!(e.to_string().contains("folder"));
        #[cfg(unix)]
        {
            let e = read_regular(Path::new("/dev/zero")).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
        }
    }
}
