//! Atomic file writes and the shared I/O error type of the `io` module.
//!
//! Every output file of a run (VTU frames, the PVD index, plots, CSV, checkpoints) is
//! written to a temporary file in the destination's directory, flushed, `fsync`ed and
//! then renamed over the destination. A reader (ParaView, a resumed run, a crash) sees
//! either the old file or the complete new one, never a half-written one.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Errors of the output/input layer. Every variant names the file it is about.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An operating-system I/O error while reading, writing, syncing or renaming `path`.
    #[error("I/O error on {}: {source}", path.display())]
    Io {
        /// The file (or temporary file) the operation was on.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The data handed to a writer is inconsistent (wrong lengths, bad indices, ...).
    #[error("invalid data for {}: {msg}", path.display())]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// An input file could not be parsed.
    #[error("cannot parse {}: {msg}", path.display())]
    Parse {
        /// The file being read.
        path: PathBuf,
        /// What is wrong, with a line number where known.
        msg: String,
    },
    /// The plotting library failed to render or encode an image.
    #[error("plotting failed for {}: {msg}", path.display())]
    Plot {
        /// The image that was to be written.
        path: PathBuf,
        /// The plotting library's message.
        msg: String,
    },
}

impl IoError {
    /// Wraps an [`io::Error`] with the path it happened on.
    pub fn io(path: &Path, source: io::Error) -> Self {
        IoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// An [`IoError::Invalid`] for `path` with message `msg`.
    pub fn invalid(path: &Path, msg: impl Into<String>) -> Self {
        IoError::Invalid {
            path: path.to_path_buf(),
            msg: msg.into(),
        }
    }

    /// An [`IoError::Parse`] for `path` with message `msg`.
    pub fn parse(path: &Path, msg: impl Into<String>) -> Self {
        IoError::Parse {
            path: path.to_path_buf(),
            msg: msg.into(),
        }
    }
}

/// Distinguishes temporary files created by this process at the same time.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary file next to a destination; removed on drop unless [`TempFile::commit`]
/// renamed it into place.
pub(crate) struct TempFile {
    tmp: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl TempFile {
    /// Chooses a fresh temporary path in `dest`'s directory. The temporary name keeps
    /// `dest`'s extension (the PNG encoder picks the format from it) and starts with a
    /// dot so that directory listings and globs such as `*.vtu` skip it.
    pub(crate) fn new(dest: &Path) -> Result<Self, IoError> {
        let file_name = dest
            .file_name()
            .ok_or_else(|| IoError::invalid(dest, "destination has no file name"))?
            .to_string_lossy()
            .into_owned();
        let (stem, ext) = match dest.extension() {
            Some(ext) => {
                let ext = ext.to_string_lossy();
                let stem_len = file_name.len() - ext.len() - 1;
                (file_name[..stem_len].to_string(), format!(".{ext}"))
            }
            None => (file_name.clone(), String::new()),
        };
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp_name = format!(".{stem}.tmp-{}-{n}{ext}", std::process::id());
        Ok(TempFile {
            tmp: parent_dir(dest).join(tmp_name),
            dest: dest.to_path_buf(),
            committed: false,
        })
    }

    /// The temporary path (not created yet).
    pub(crate) fn path(&self) -> &Path {
        &self.tmp
    }

    /// `fsync`s the finished temporary file, renames it onto the destination and
    /// `fsync`s the directory.
    pub(crate) fn commit(mut self) -> Result<(), IoError> {
        let f = File::open(&self.tmp).map_err(|e| IoError::io(&self.tmp, e))?;
        f.sync_all().map_err(|e| IoError::io(&self.tmp, e))?;
        drop(f);
        self.rename_into_place()
    }

    /// Renames the (already synced) temporary file onto the destination.
    fn rename_into_place(&mut self) -> Result<(), IoError> {
        fs::rename(&self.tmp, &self.dest).map_err(|e| IoError::io(&self.dest, e))?;
        self.committed = true;
        sync_dir(&self.dest);
        Ok(())
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.committed {
            // Best effort: the file may never have been created.
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// The directory a path lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `fsync`s the directory of `path` so the rename itself is durable. Best effort: some
/// file systems refuse to sync directories, and the file content is already synced.
fn sync_dir(path: &Path) {
    #[cfg(unix)]
    {
        if let Ok(d) = File::open(parent_dir(path)) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    {
        let _ = path;
    }
}

/// Writes `bytes` to `path` atomically: temporary file in the same directory, `fsync`,
/// rename. On error `path` is untouched and the temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Streaming variant of [`write_atomic`]: `write` gets a buffered writer on the
/// temporary file; when it returns `Ok` the file is flushed, `fsync`ed and renamed onto
/// `path`. If `write` (or any later step) fails, `path` is untouched, the temporary file
/// is removed and the error names the path.
pub fn write_atomic_with<F>(path: &Path, write: F) -> Result<(), IoError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let mut tmp = TempFile::new(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp.path())
        .map_err(|e| IoError::io(tmp.path(), e))?;
    let mut w = BufWriter::new(file);
    write(&mut w).map_err(|e| IoError::io(path, e))?;
    let file = w
        .into_inner()
        .map_err(|e| IoError::io(path, e.into_error()))?;
    file.sync_all().map_err(|e| IoError::io(tmp.path(), e))?;
    drop(file);
    tmp.rename_into_place()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces() -> Result<(), IoError> {
        let dir = std::env::temp_dir().join(format!("fds-atomic-{}", std::process::id()));
        fs::create_dir_all(&dir).map_err(|e| IoError::io(&dir, e))?;
        let p = dir.join("a.txt");
        write_atomic(&p, b"one")?;
        write_atomic(&p, b"two")?;
        assert_eq!(fs::read(&p).map_err(|e| IoError::io(&p, e))?, b"two");
        // A failing writer leaves the old content and no temporary file behind.
        let r = write_atomic_with(&p, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        });
        assert!(matches!(r, Err(IoError::Io { .. })));
        assert!(r.is_err_and(|e| e.to_string().contains("a.txt")));
        assert_eq!(fs::read(&p).map_err(|e| IoError::io(&p, e))?, b"two");
        let names: Vec<_> = fs::read_dir(&dir)
            .map_err(|e| IoError::io(&dir, e))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names.len(), 1, "left-over files: {names:?}");
        let _ = fs::remove_dir_all(&dir);
        Ok(())
    }

    #[test]
    fn temp_name_keeps_extension() -> Result<(), IoError> {
        let t = TempFile::new(Path::new("out/energies.png"))?;
        let name = t
            .path()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        let name = name.unwrap_or_default();
        assert!(
            name.starts_with(".energies.tmp-") && name.ends_with(".png"),
            "{name}"
        );
        assert_eq!(t.path().parent(), Some(Path::new("out")));
        Ok(())
    }
}
