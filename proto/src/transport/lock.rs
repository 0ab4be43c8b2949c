//! A launcher's hold on a domain: an exclusive `flock` on a file named after the domain, taken
//! before any iceoryx2 resource is created and released when the holder exits, however it
//! exits. Two launchers started at the same instant with the same `--domain` can therefore
//! never both run in it (checking for live nodes first left a window: both saw none).

use super::Domain;
use std::io::{Seek, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;

/// Why a domain could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it.
    #[error("--domain {domain}: in use by another robowire launcher (pid {holder}); pick another domain")]
    Held {
        /// The domain.
        domain: String,
        /// The holder's pid as it wrote it (`unknown` if unreadable).
        holder: String,
    },
    /// The lock file could not be opened or locked.
    #[error("--domain {domain}: cannot lock {path}: {source}")]
    Io {
        /// The domain.
        domain: String,
        /// The lock file.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
}

/// The lock; dropping it removes the file and releases it (the process ending releases it too,
/// leaving the file for the next holder to take over).
#[derive(Debug)]
pub struct DomainLock {
    _file: std::fs::File,
    path: PathBuf,
}

impl Drop for DomainLock {
    fn drop(&mut self) {
        // Removed while still locked: whoever opened it meanwhile finds, once it has the lock,
        // that the path no longer names its file, and starts over (see `Domain::lock`).
        let _ = std::fs::remove_file(&self.path);
    }
}

impl Domain {
    /// Where the lock of this domain lives: `<temp>/robowire-domains/<name>.lock`.
    pub fn lock_path(&self) -> PathBuf {
        std::env::temp_dir()
            .join("robowire-domains")
            .join(format!("{}.lock", self.name()))
    }

    /// Takes the domain for this process, or says who holds it.
    pub fn lock(&self) -> Result<DomainLock, LockError> {
        let path = self.lock_path();
        let io = |source| LockError::Io {
            domain: self.name().to_string(),
            path: path.clone(),
            source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        loop {
            let Some(mut file) = try_lock(&path).map_err(io)? else {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                let holder = holder.trim();
                return Err(LockError::Held {
                    domain: self.name().to_string(),
                    holder: if holder.is_empty() {
                        "unknown".into()
                    } else {
                        holder.to_string()
                    },
                });
            };
            // The lock counts only if the path still names the file locked: an earlier holder
            // may have removed it between our open and our lock.
            use std::os::unix::fs::MetadataExt;
            let same = match (file.metadata(), std::fs::metadata(&path)) {
                (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
                _ => false,
            };
            if !same {
                continue;
            }
            file.set_len(0).map_err(io)?;
            file.rewind().map_err(io)?;
            write!(file, "{}", std::process::id()).map_err(io)?;
            return Ok(DomainLock { _file: file, path });
        }
    }
}

/// Opens the lock file at `path` and tries to lock it: `None` when another process holds it.
fn try_lock(path: &std::path::Path) -> std::io::Result<Option<std::fs::File>> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)?;
    // SAFETY: flock(2) on a descriptor this function owns.
    if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
        return Ok(Some(file));
    }
    let e = std::io::Error::last_os_error();
    if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
        Ok(None)
    } else {
        Err(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_domain_is_held_by_one_lock_at_a_time_and_the_holder_is_named() {
        let d = Domain::new(&Domain::unique_name("lock")).unwrap();
        let first = d.lock().expect("a free domain");
        match d.lock() {
            Err(LockError::Held { holder, .. }) => {
                assert_eq!(holder, std::process::id().to_string())
            }
            other => panic!("a second lock was {other:?}"),
        }
        drop(first);
        let again = d.lock().expect("free again once released");
        drop(again);
        assert!(
            !d.lock_path().exists(),
            "a released lock leaves no file behind"
        );
    }
}
