//! The one way Flakelab writes a file: into a temporary sibling, then a rename over the target.
//! A reader never sees half a file, a failure leaves the previous file as it was and removes the
//! temporary one, and two processes writing the same output never share a temporary file.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A hidden temporary sibling of `path`, unique to this process and call; it keeps the
/// extension of `path` (writers such as EXR's pick nothing by it, but a person reading a folder
/// mid-write sees what it will be).
fn temporary(path: &Path) -> Result<PathBuf> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(Error::Io { path: path.display().to_string(), reason: format!("folder {} does not exist", dir.display()) });
    }
    // At most 64 bytes of the target's name (cut on a character boundary), so that the
    // temporary name stays within the file system's 255 bytes whatever the target's length.
    let ext = path.extension().and_then(|e| e.to_str()).filter(|e| e.len() <= 16).map(|e| format!(".{e}")).unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    Ok(dir.join(format!(".{}.{}-{n}.partial{ext}", stem(path), std::process::id())))
}

/// The cut of the target's name that starts its temporary files' names (at most 64 bytes).
fn stem(path: &Path) -> &str {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let cut = (0..=name.len().min(64)).rev().find(|&i| name.is_char_boundary(i)).unwrap_or(0);
    &name[..cut]
}

/// Removes the temporary files of `path` left by processes that no longer run (a writer killed
/// mid-write cannot remove its own). Only where the process table can be read (/proc); a
/// temporary file of a live process, this one's included, is never touched.
fn remove_stale(path: &Path) {
    let proc_fs = Path::new("/proc/self");
    let Some(dir) = path.parent().map(|d| if d.as_os_str().is_empty() { Path::new(".") } else { d }) else { return };
    if !proc_fs.exists() {
        return;
    }
    let prefix = format!(".{}.", stem(path));
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        let Some(rest) = name.strip_prefix(&prefix) else { continue };
        let Some((pid, tail)) = rest.split_once('-') else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        if !tail.contains(".partial") || pid == std::process::id() || Path::new("/proc").join(pid.to_string()).exists() {
            continue;
        }
        let _ = std::fs::remove_file(e.path());
    }
}

/// Writes `path` by `write(temporary_path)` and a rename; on any failure the temporary file is
/// removed and the error names `path`. Temporary files of this path left by killed writers are
/// removed first.
pub fn write_with(path: &str, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let target = Path::new(path);
    let tmp = temporary(target)?;
    remove_stale(target);
    let result = write(&tmp).and_then(|()| std::fs::rename(&tmp, target).map_err(|e| Error::io(path, &e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically ([`write_with`]).
pub fn write_bytes(path: &str, bytes: &[u8]) -> Result<()> {
    write_with(path, |tmp| std::fs::write(tmp, bytes).map_err(|e| Error::io(path, &e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flakelab-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_write_replaces_the_file_and_leaves_nothing_else() {
        let d = folder("ok");
        let p = d.join("paint.json");
        let ps = p.to_str().unwrap();
        write_bytes(ps, b"first").unwrap();
        write_bytes(ps, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(entries(&d), vec!["paint.json".to_string()]);
    }

    #[test]
    fn a_failed_write_keeps_the_previous_file_and_removes_its_temporary() {
        let d = folder("fail");
        let p = d.join("table.exr");
        let ps = p.to_str().unwrap();
        write_bytes(ps, b"good").unwrap();
        let e = write_with(ps, |tmp| {
            std::fs::write(tmp, b"half").unwrap();
            Err(Error::Io { path: ps.to_string(), reason: "disk full".into() })
        })
        .unwrap_err();
        assert!(e.to_string().contains("table.exr") && e.to_string().contains("disk full"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"good");
        assert_eq!(entries(&d), vec!["table.exr".to_string()]);
        // A target that is a folder: the rename fails, the temporary file goes.
        let sub = d.join("sub");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("x"), b"x").unwrap();
        assert!(write_bytes(sub.to_str().unwrap(), b"y").is_err());
        assert_eq!(entries(&d), vec!["sub".to_string(), "table.exr".to_string()]);
    }

    #[test]
    fn a_name_of_250_bytes_can_still_be_written() {
        let d = folder("long");
        // é straddles the 64-byte cut of the temporary name.
        let name = format!("{}é{}.csv", "x".repeat(63), "x".repeat(181));
        assert_eq!(name.len(), 250);
        let p = d.join(&name);
        write_bytes(p.to_str().unwrap(), b"long").unwrap();
        assert_eq!(entries(&d), vec![name]);
    }

    #[test]
    fn a_killed_writers_temporary_file_goes_with_the_next_write() {
        let d = folder("stale");
        let p = d.join("paint.json");
        // A temporary file of a process that does not run (pid beyond the kernel's maximum),
        // one of this process (a write in flight), and someone else's file.
        let dead = d.join(".paint.json.4294967294-0.partial.json");
        let live = d.join(format!(".paint.json.{}-999.partial.json", std::process::id()));
        let other = d.join(".other.json.4294967294-0.partial.json");
        for f in [&dead, &live, &other] {
            std::fs::write(f, b"half").unwrap();
        }
        write_bytes(p.to_str().unwrap(), b"whole").unwrap();
        assert!(!dead.exists() && live.exists() && other.exists());
        assert_eq!(std::fs::read(&p).unwrap(), b"whole");
    }

    #[test]
    fn a_missing_folder_is_named() {
        let e = write_bytes("/nonexistent-flakelab-folder/p.json", b"x").unwrap_err();
        assert!(e.to_string().contains("/nonexistent-flakelab-folder"), "{e}");
    }
}
