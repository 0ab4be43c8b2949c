//! A launcher's hold on a domain: an exclusive `flock` on a file named after the domain, taken
//! before any iceoryx2 resource is created and released when the holder exits, however it
//! exits. Two launchers started at the same instant with the same `--domain` can therefore
//! never both run in it (checking for live nodes first left a window: both saw none).

use super::Domain;
use std::io::{Seek, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;

/// Why a domain, or a process's place in it, could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it.
    #[error("--domain {domain}: {what} (pid {holder}); {hint}")]
    Held {
        /// The domain.
        domain: String,
        /// What is held: "in use by another robowire launcher", "`agent-3` already runs".
        what: String,
        /// The holder's pid as it wrote it (`unknown` if unreadable).
        holder: String,
        /// What to do about it.
        hint: &'static str,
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
        // that the path no longer names its file, and starts over (see `take`).
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The folder of every domain's lock files: `<temp>/robowire-domains`.
pub fn lock_dir() -> PathBuf {
    std::env::temp_dir().join("robowire-domains")
}

impl Domain {
    /// Where the lock of this domain lives: `<temp>/robowire-domains/<name>.lock`.
    pub fn lock_path(&self) -> PathBuf {
        lock_dir().join(format!("{}.lock", self.name()))
    }

    /// Where the claim of node `node` lives: `<temp>/robowire-domains/<name>.<node>.lock`.
    pub fn claim_path(&self, node: &str) -> PathBuf {
        lock_dir().join(format!("{}.{node}.lock", self.name()))
    }

    /// The domain's lock files that no process holds (a killed holder leaves its file; the
    /// next holder takes it over, `robowire clean` removes it).
    pub fn stale_locks(&self) -> Vec<PathBuf> {
        self.lock_files()
            .into_iter()
            .filter(|p| matches!(try_lock(p), Ok(Some(_))))
            .collect()
    }

    /// Whether any process holds a lock of the domain (its launcher's, or the claim of one of
    /// its nodes): then it is in use, whatever its nodes' records say.
    pub fn held(&self) -> bool {
        self.lock_files()
            .iter()
            .any(|p| !matches!(try_lock(p), Ok(Some(_))))
    }

    /// Every lock file of the domain, held or not (`<name>.lock`, `<name>.<node>.lock`), sorted.
    pub fn lock_files(&self) -> Vec<PathBuf> {
        let prefix = format!("{}.", self.name());
        let mut found: Vec<PathBuf> = std::fs::read_dir(lock_dir())
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| {
                let n = e.file_name().to_string_lossy().to_string();
                n.starts_with(&prefix) && n.ends_with(".lock")
            })
            .map(|e| e.path())
            .collect();
        found.sort();
        found
    }

    /// Takes the domain for this process (a launcher), or says who holds it.
    pub fn lock(&self) -> Result<DomainLock, LockError> {
        take(
            self,
            self.lock_path(),
            "in use by another robowire launcher".into(),
            "pick another domain",
        )
    }

    /// Claims node name `node` (`world`, `broker`, `agent-3`) in the domain for this process,
    /// or says who has it: two processes can never run as one node (two agents with one
    /// `--id` would both read its observations and both step).
    pub fn claim(&self, node: &str) -> Result<DomainLock, LockError> {
        take(
            self,
            self.claim_path(node),
            format!("`{node}` already runs"),
            "every process of a domain needs its own role and --id",
        )
    }
}

/// Takes the lock at `path`, or says who holds it.
fn take(
    d: &Domain,
    path: PathBuf,
    what: String,
    hint: &'static str,
) -> Result<DomainLock, LockError> {
    let io = |source| LockError::Io {
        domain: d.name().to_string(),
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
                domain: d.name().to_string(),
                what,
                holder: if holder.is_empty() {
                    "unknown".into()
                } else {
                    holder.to_string()
                },
                hint,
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

    #[test]
    fn a_node_name_is_claimed_once_and_a_dead_claim_is_stale() {
        let d = Domain::new(&Domain::unique_name("claim")).unwrap();
        let launcher = d.lock().expect("a free domain");
        let first = d.claim("agent-0").expect("free");
        let other = d.claim("agent-1").expect("another name is free");
        let err = d.claim("agent-0").expect_err("taken");
        let text = err.to_string();
        assert!(text.contains("`agent-0` already runs"), "{text}");
        assert!(text.contains(&std::process::id().to_string()), "{text}");
        assert!(d.stale_locks().is_empty(), "every lock is held");
        drop((first, other, launcher));
        // A holder killed leaves its file, unheld: stale.
        let path = d.claim_path("agent-5");
        std::fs::write(&path, "123").unwrap();
        assert_eq!(d.stale_locks(), vec![path.clone()]);
        std::fs::remove_file(path).unwrap();
    }
}
