//! Writing result files safely: a file is replaced by renaming a fresh one over it, or opened
//! with `O_NOFOLLOW`, so a symbolic link planted where a run writes (a run folder shared, a
//! `--out` reused) is replaced or refused, never written through to its target.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: into a fresh file beside it (created exclusively, so
/// never through a link), then renamed over `path`. A reader sees the old file or the whole new
/// one; a symbolic link at `path` is replaced by the file, its target left alone.
pub fn write_atomic(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
    let (path, bytes) = (path.as_ref(), bytes.as_ref());
    let tmp = temp_beside(path);
    let result = (|| {
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o644)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_data()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Creates (or truncates) `path` for writing, refusing a symbolic link there (`ELOOP`, said as
/// "is a symbolic link").
pub fn create_nofollow(path: &Path) -> std::io::Result<File> {
    open_nofollow(path, false)
}

/// Opens `path` for appending (creating it), refusing a symbolic link there.
pub fn append_nofollow(path: &Path) -> std::io::Result<File> {
    open_nofollow(path, true)
}

fn open_nofollow(path: &Path, append: bool) -> std::io::Result<File> {
    let mut o = OpenOptions::new();
    o.create(true).custom_flags(libc::O_NOFOLLOW).mode(0o644);
    if append {
        o.append(true);
    } else {
        o.write(true).truncate(true);
    }
    o.open(path).map_err(|e| {
        if e.raw_os_error() == Some(libc::ELOOP) {
            std::io::Error::other(format!(
                "{} is a symbolic link: refusing to write through it",
                path.display()
            ))
        } else {
            e
        }
    })
}

/// `<dir>/.<name>.tmp-<pid>`.
fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rw-files-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_link_where_a_file_is_written_is_replaced_or_refused_never_followed() {
        let d = dir("link");
        let target = d.join("target");
        std::fs::write(&target, "precious").unwrap();
        let link = d.join("summary.json");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let err = create_nofollow(&link).unwrap_err().to_string();
        assert!(err.contains("is a symbolic link"), "{err}");
        let err = append_nofollow(&link).unwrap_err().to_string();
        assert!(err.contains("is a symbolic link"), "{err}");
        write_atomic(&link, b"{}").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious");
        assert_eq!(std::fs::read_to_string(&link).unwrap(), "{}");
        assert!(!std::fs::symlink_metadata(&link).unwrap().is_symlink());
        let left: Vec<_> = std::fs::read_dir(&d).unwrap().flatten().collect();
        assert_eq!(left.len(), 2, "no temporary file left");
        std::fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn a_write_that_cannot_land_leaves_nothing_and_says_why() {
        let d = dir("dir");
        let busy = d.join("summary.json");
        std::fs::create_dir(&busy).unwrap();
        std::fs::write(busy.join("x"), "x").unwrap();
        assert!(
            write_atomic(&busy, b"{}").is_err(),
            "a folder is not replaced"
        );
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(d).unwrap();
    }
}
