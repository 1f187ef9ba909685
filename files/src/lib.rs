//! Files that fail safe, for the host's run folders and the car daemon's inputs.
//!
//! - [`read_regular`]: a file the user names (a token, car parameters, a configuration). It
//!   may be a symbolic link, but what it reaches must be a regular file — a FIFO, a device or a
//!   directory is refused without blocking (the file is opened non-blocking and checked on the
//!   open descriptor, so nothing can be swapped in between) — of at most `max` bytes, read
//!   with that bound (never a 2 GB file or `/dev/zero` whole).
//! - [`read_own`], [`write_atomic`], [`open_own`], [`own_dir`]: a folder's own files (a run
//!   folder's). None of them follows a symbolic link in the last component: reading one is
//!   refused, writing replaces the link itself, never the file it points to. An atomic write
//!   goes to a temporary created exclusively under a random name in the same folder, synced,
//!   then renamed over the target (and the folder synced).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Why a file was refused.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is {kind}, not a regular file")]
    NotRegular { path: PathBuf, kind: &'static str },
    #[error("{path} is a symbolic link; a run folder's files must be its own (remove the link)")]
    Symlink { path: PathBuf },
    #[error("{path} is larger than the {max} bytes it may have")]
    TooLarge { path: PathBuf, max: u64 },
    #[error("{path} is not UTF-8 text")]
    NotText { path: PathBuf },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What a file type is, in words.
fn kind(t: std::fs::FileType) -> &'static str {
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

fn open_read(path: &Path, follow: bool) -> Result<File, FileError> {
    let mut flags = libc::O_NONBLOCK | libc::O_NOCTTY;
    if !follow {
        flags |= libc::O_NOFOLLOW;
    }
    let f = OpenOptions::new()
        .read(true)
        .custom_flags(flags)
        .open(path)
        .map_err(|e| {
            if !follow && e.raw_os_error() == Some(libc::ELOOP) {
                FileError::Symlink {
                    path: path.to_path_buf(),
                }
            } else {
                io(path)(e)
            }
        })?;
    let t = f.metadata().map_err(io(path))?.file_type();
    if !t.is_file() {
        return Err(FileError::NotRegular {
            path: path.to_path_buf(),
            kind: kind(t),
        });
    }
    Ok(f)
}

fn read_bounded(mut f: File, path: &Path, max: u64) -> Result<Vec<u8>, FileError> {
    let mut out = Vec::new();
    (&mut f)
        .take(max.saturating_add(1))
        .read_to_end(&mut out)
        .map_err(io(path))?;
    if out.len() as u64 > max {
        return Err(FileError::TooLarge {
            path: path.to_path_buf(),
            max,
        });
    }
    Ok(out)
}

fn text(bytes: Vec<u8>, path: &Path) -> Result<String, FileError> {
    String::from_utf8(bytes).map_err(|_| FileError::NotText {
        path: path.to_path_buf(),
    })
}

/// Largest configuration-like text file (a run's `config.toml` or `run.json`, a case file, a
/// sweep's configuration) the project reads: 16 MiB.
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;

/// A regular file the user named (links followed), at most `max` bytes.
pub fn read_regular(path: &Path, max: u64) -> Result<Vec<u8>, FileError> {
    read_bounded(open_read(path, true)?, path, max)
}

/// [`read_regular`] as UTF-8 text.
pub fn read_regular_text(path: &Path, max: u64) -> Result<String, FileError> {
    text(read_regular(path, max)?, path)
}

/// A folder's own regular file (a symbolic link is refused), at most `max` bytes.
pub fn read_own(path: &Path, max: u64) -> Result<Vec<u8>, FileError> {
    read_bounded(open_read(path, false)?, path, max)
}

/// [`read_own`] as UTF-8 text.
pub fn read_own_text(path: &Path, max: u64) -> Result<String, FileError> {
    text(read_own(path, max)?, path)
}

/// Whether `path` is the folder's own entry: absent (Ok(false)), present and not a link
/// (Ok(true)); a symbolic link is an error.
pub fn exists_own(path: &Path) -> Result<bool, FileError> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => Err(FileError::Symlink {
            path: path.to_path_buf(),
        }),
        Ok(_) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(io(path)(e)),
    }
}

/// Open (creating it if absent, never truncating) the folder's own regular file for reading
/// and writing, e.g. a lock file; a link or anything but a regular file is refused.
pub fn open_own(path: &Path) -> Result<File, FileError> {
    let f = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                FileError::Symlink {
                    path: path.to_path_buf(),
                }
            } else {
                io(path)(e)
            }
        })?;
    let t = f.metadata().map_err(io(path))?.file_type();
    if !t.is_file() {
        return Err(FileError::NotRegular {
            path: path.to_path_buf(),
            kind: kind(t),
        });
    }
    Ok(f)
}

/// Make sure `path` is a real directory (created if absent, with its parents); a symbolic
/// link or a file in its place is refused.
pub fn own_dir(path: &Path) -> Result<(), FileError> {
    let check = |m: std::fs::Metadata| {
        if m.file_type().is_symlink() {
            Err(FileError::Symlink {
                path: path.to_path_buf(),
            })
        } else if m.is_dir() {
            Ok(())
        } else {
            Err(io(path)(std::io::Error::other(format!(
                "is {}, not a directory",
                kind(m.file_type())
            ))))
        }
    };
    match std::fs::symlink_metadata(path) {
        Ok(m) => check(m),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(path).map_err(io(path))?;
            check(std::fs::symlink_metadata(path).map_err(io(path))?)
        }
        Err(e) => Err(io(path)(e)),
    }
}

/// Write `data` to `path` atomically: a temporary created exclusively in the same folder
/// (`.NAME.XXXXXX.tmp`), written, synced, renamed over `path` (a link at `path` is replaced,
/// not followed), the folder synced. A failure leaves `path` as it was. The file gets the mode
/// any new file gets (0666 less the umask), not a temporary's 0600: a run folder is shared
/// and served (`report.html`), and none of these files holds a secret.
pub fn write_atomic(path: &Path, data: &[u8]) -> Result<(), FileError> {
    write_atomic_mode(path, data, 0o666)
}

/// [`write_atomic`] for a file only its owner may read or write (0600): what the host later
/// trusts, such as compiled components it loads as native code.
pub fn write_atomic_private(path: &Path, data: &[u8]) -> Result<(), FileError> {
    write_atomic_mode(path, data, 0o600)
}

fn write_atomic_mode(path: &Path, data: &[u8], mode: u32) -> Result<(), FileError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(mode))
        .tempfile_in(dir)
        .map_err(io(dir))?;
    tmp.write_all(data).map_err(io(tmp.path()))?;
    tmp.as_file().sync_all().map_err(io(path))?;
    tmp.persist(path).map_err(|e| io(path)(e.error))?;
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Whether a file name is one of [`write_atomic`]'s temporaries (left by a killed process).
pub fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// A private folder inside `dir` (created exclusively under a random name) to write files
/// into with any library, then [`Staged::commit`] them into `dir` by renaming: a file's
/// writer never opens a path of `dir` itself, so a link planted there is replaced, not
/// followed, and each file appears whole. Dropped without `commit`, the folder is removed.
pub struct Staged {
    tmp: tempfile::TempDir,
    dir: PathBuf,
}

impl Staged {
    pub fn new(dir: &Path) -> Result<Self, FileError> {
        own_dir(dir)?;
        let tmp = tempfile::Builder::new()
            .prefix(".staged.")
            .suffix(".tmp")
            .tempdir_in(dir)
            .map_err(io(dir))?;
        Ok(Staged {
            tmp,
            dir: dir.to_path_buf(),
        })
    }

    /// Where to write.
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// Move every file written into the folder; returns how many.
    pub fn commit(self) -> Result<usize, FileError> {
        let mut n = 0;
        for e in std::fs::read_dir(self.tmp.path()).map_err(io(self.tmp.path()))? {
            let e = e.map_err(io(self.tmp.path()))?;
            if e.file_type().map_err(io(&e.path()))?.is_file() {
                let to = self.dir.join(e.file_name());
                std::fs::rename(e.path(), &to).map_err(io(&to))?;
                n += 1;
            }
        }
        if let Ok(d) = File::open(&self.dir) {
            let _ = d.sync_all();
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests;
