//! Files that are whole or absent: each is written into a temporary file beside it, synced,
//! and renamed over it, so that a kill or a power cut leaves the old file or the new one,
//! never a part; and the digest that ties a metadata file to the weights it describes.

use std::path::{Path, PathBuf};

use crate::error::{ClassifyError, Result};

/// The writes of one save, counted so that a test can stop the save before any one of them,
/// as a kill would.
#[derive(Debug)]
pub(crate) struct Writes {
    done: usize,
    cut: usize,
}

impl Writes {
    /// Every write happens.
    pub(crate) fn all() -> Self {
        Self::cut_before(usize::MAX)
    }

    /// The writes stop before the `cut`-th (from 0).
    pub(crate) fn cut_before(cut: usize) -> Self {
        Self { done: 0, cut }
    }

    /// The writes that happened.
    #[cfg(test)]
    pub(crate) fn done(&self) -> usize {
        self.done
    }

    /// `true` when the next write may happen (and counts it).
    pub(crate) fn next(&mut self) -> bool {
        if self.done >= self.cut {
            return false;
        }
        self.done += 1;
        true
    }
}

/// The temporary file `path` is written to before it is renamed over `path`.
pub(crate) fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.partial"))
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ClassifyError + '_ {
    move |source| ClassifyError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `path` whole or not at all: `write` fills a temporary file beside it, which is
/// synced and renamed over `path`, and the folder is synced. `Ok(false)` when `writes` ran
/// out before the file was in place (a temporary file may be left, as a kill leaves it).
pub(crate) fn write_atomic(
    path: &Path,
    writes: &mut Writes,
    write: impl FnOnce(&Path) -> Result<()>,
) -> Result<bool> {
    let tmp = temporary(path);
    if !writes.next() {
        return Ok(false);
    }
    write(&tmp)?;
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .map_err(io(&tmp))?;
    if !writes.next() {
        return Ok(false);
    }
    std::fs::rename(&tmp, path).map_err(io(path))?;
    // The rename lives in the folder's entry: sync it too where the platform can open a
    // folder (not on Windows, where the rename is durable once it returns).
    if let Some(dir) = path.parent()
        && let Ok(d) = std::fs::File::open(if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        })
    {
        let _ = d.sync_all();
    }
    Ok(true)
}

/// The FNV-1a 64-bit digest of `bytes`, as `fnv1a64:` and 16 hex digits: enough to tell the
/// weights a metadata file was written with from any other (not a defence against forgery).
///
/// # Examples
/// ```
/// assert_eq!(vern_classify::weights_digest(b""), "fnv1a64:cbf29ce484222325");
/// assert_ne!(vern_classify::weights_digest(b"a"), vern_classify::weights_digest(b"b"));
/// ```
pub fn weights_digest(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("fnv1a64:{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_write_leaves_the_old_file_whole() {
        let dir = std::env::temp_dir().join(format!("vern-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.txt");
        std::fs::write(&path, "old").unwrap();
        for cut in 0..2 {
            let mut w = Writes::cut_before(cut);
            let put = |p: &Path| std::fs::write(p, "new").map_err(io(p));
            assert!(!write_atomic(&path, &mut w, put).unwrap());
            assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        }
        let put = |p: &Path| std::fs::write(p, "new").map_err(io(p));
        assert!(write_atomic(&path, &mut Writes::all(), put).unwrap());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert!(!temporary(&path).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
