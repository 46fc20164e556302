//! Writing files so that a reader finds either the old file or the whole new one, never a part of it.
//!
//! Every file raylit writes goes through here: the contents go to a hidden temporary file beside the
//! target (`.NAME.HOST-PID.tmp`, HOST a hash of the machine's name, in the same folder so that the
//! rename stays on one file system), the file
//! is synced to disk, renamed over the target, and the folder is synced so that the rename itself is
//! durable (on unix; elsewhere the platform offers no folder sync). On any failure before the rename
//! the temporary file is removed and the target is left as it was.
//!
//! A process killed before its rename (SIGKILL, a power cut) leaves its temporary file behind;
//! [`remove_stale`] removes those of processes of this machine that are gone.
//!
//! [`write`] and [`write_with`] write one file; [`Staged`] writes several and renames them only once
//! all of them have been written (a bake's EXRs, previews and manifest: all or nothing; a commit that
//! fails halfway puts back the files it was replacing).
//!
//! ```
//! # let dir = std::env::temp_dir().join(format!("raylit-atomic-doc-{}", std::process::id()));
//! # std::fs::create_dir_all(&dir).unwrap();
//! use std::io::Write;
//! use raylit::output::atomic;
//! atomic::write(&dir.join("a.txt"), b"one file").unwrap();
//! let mut staged = atomic::Staged::new();
//! staged.write(&dir.join("b.txt"), |w| w.write_all(b"two"))?;
//! staged.write(&dir.join("c.txt"), |w| w.write_all(b"files"))?;
//! let written = staged.commit().map_err(|e| e.source)?;
//! assert_eq!(written.len(), 2);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! # Ok::<(), std::io::Error>(())
//! ```

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The longest file name most file systems accept, in bytes.
const MAX_NAME_BYTES: usize = 255;

/// Writes `bytes` to `path` atomically (see the module doc).
pub fn write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Writes `path` atomically with `write`, which is handed the temporary file (buffered; it can seek,
/// as image encoders need). An error from `write` is returned as it is, after the temporary file has
/// been removed.
pub fn write_with<E: From<io::Error>>(path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> Result<(), E>) -> Result<(), E> {
    let mut staged = Staged::new();
    staged.write(path, write)?;
    staged.commit().map(drop).map_err(|e| E::from(e.source))
}

/// Several files written under temporary names, renamed into place together by [`Staged::commit`].
/// Dropped without a commit (an error on the way, a cancelled job), it removes its temporary files
/// and no target is touched.
#[derive(Debug, Default)]
pub struct Staged {
    /// (temporary file, target), in the order they were written.
    files: Vec<(PathBuf, PathBuf)>,
}

/// Why [`Staged::commit`] failed: renaming (or syncing) `path` did not work. The files renamed
/// before it have been removed again, and every temporary file too.
#[derive(Debug, thiserror::Error)]
#[error("{path}: could not write: {source}")]
pub struct CommitError {
    pub path: PathBuf,
    pub source: io::Error,
}

impl Staged {
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes the file that will become `path`: creates its temporary file, runs `write` on it,
    /// flushes and syncs it. On failure the temporary file is removed at once (the files staged
    /// before stay staged). Staging the same path twice is refused.
    pub fn write<E: From<io::Error>>(&mut self, path: &Path, write: impl FnOnce(&mut BufWriter<File>) -> Result<(), E>) -> Result<(), E> {
        if self.files.iter().any(|(_, target)| target == path) {
            return Err(E::from(io::Error::new(io::ErrorKind::AlreadyExists, format!("{} is already staged", path.display()))));
        }
        let temp = temp_path(path)?;
        let result = (|| {
            let mut w = BufWriter::new(File::create(&temp)?);
            write(&mut w)?;
            let file = w.into_inner().map_err(io::IntoInnerError::into_error)?;
            file.sync_all()?;
            Ok(())
        })();
        match result {
            Ok(()) => {
                self.files.push((temp, path.to_path_buf()));
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&temp);
                Err(e)
            }
        }
    }

    /// The targets staged so far, in order.
    pub fn targets(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|(_, target)| target.as_path())
    }

    /// Renames every temporary file over its target, in the order they were written, then syncs
    /// their folders. Returns the targets. A target that already exists is first moved aside
    /// (`.NAME.HOST-PID.old`) and removed only once every rename has worked. If a rename fails, the
    /// commit is undone: the targets renamed so far are removed and the files they replaced are put
    /// back, and the temporary files left are removed; the folder is as it was before.
    pub fn commit(mut self) -> Result<Vec<PathBuf>, CommitError> {
        let files = std::mem::take(&mut self.files);
        // (target, the previous file moved aside) for each rename done.
        let mut done: Vec<(&Path, Option<PathBuf>)> = Vec::with_capacity(files.len());
        for (i, (temp, target)) in files.iter().enumerate() {
            let step = (|| {
                let previous = match std::fs::symlink_metadata(target) {
                    Ok(m) if m.is_file() => {
                        let aside = temp.with_extension("old");
                        std::fs::rename(target, &aside)?;
                        Some(aside)
                    }
                    _ => None,
                };
                if let Err(e) = std::fs::rename(temp, target) {
                    if let Some(aside) = &previous {
                        let _ = std::fs::rename(aside, target);
                    }
                    return Err(e);
                }
                Ok(previous)
            })();
            match step {
                Ok(previous) => done.push((target, previous)),
                Err(source) => {
                    for (renamed, previous) in done.iter().rev() {
                        let _ = std::fs::remove_file(renamed);
                        if let Some(aside) = previous {
                            let _ = std::fs::rename(aside, renamed);
                        }
                    }
                    for (rest, _) in &files[i..] {
                        let _ = std::fs::remove_file(rest);
                    }
                    return Err(CommitError { path: target.clone(), source });
                }
            }
        }
        for (_, previous) in &done {
            if let Some(aside) = previous {
                let _ = std::fs::remove_file(aside);
            }
        }
        let mut folders: Vec<&Path> = files.iter().map(|(_, target)| folder(target)).collect();
        folders.sort();
        folders.dedup();
        for dir in folders {
            sync_folder(dir).map_err(|source| CommitError { path: dir.to_path_buf(), source })?;
        }
        Ok(files.into_iter().map(|(_, target)| target).collect())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (temp, _) in &self.files {
            let _ = std::fs::remove_file(temp);
        }
    }
}

/// The folder `path` is in (`.` for a bare file name).
fn folder(path: &Path) -> &Path {
    path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Makes the renames in `dir` durable. Platforms and file systems that cannot sync a folder (or
/// open one as a file) are let be.
fn sync_folder(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        let ignorable = |e: &io::Error| matches!(e.kind(), io::ErrorKind::InvalidInput | io::ErrorKind::Unsupported | io::ErrorKind::PermissionDenied);
        match File::open(dir).and_then(|d| d.sync_all()) {
            Err(e) if !ignorable(&e) => return Err(e),
            _ => {}
        }
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// `.NAME.HOST-PID.tmp` beside `path`. A name that would make it longer than [`MAX_NAME_BYTES`]
/// keeps its start and gets a hash of the whole name in place of the rest, so that distinct targets
/// keep distinct temporary files.
pub fn temp_path(path: &Path) -> io::Result<PathBuf> {
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, format!("{}: not a file name", path.display())))?;
    let suffix = format!(".{}.tmp", owner_tag(std::process::id()));
    let mut temp = OsString::from(".");
    if 1 + name_bytes(name) + suffix.len() <= MAX_NAME_BYTES {
        temp.push(name);
    } else {
        let lossy = name.to_string_lossy();
        let hash = format!("~{:016x}", fnv1a(lossy.as_bytes()));
        let room = MAX_NAME_BYTES - 1 - suffix.len() - hash.len();
        let mut cut = room.min(lossy.len());
        while !lossy.is_char_boundary(cut) {
            cut -= 1;
        }
        temp.push(&lossy[..cut]);
        temp.push(hash);
    }
    temp.push(suffix);
    Ok(path.with_file_name(temp))
}

/// `HOST-PID`: which process of which machine owns a temporary file. HOST is 8 hex digits of a hash
/// of the machine's name, so that folders shared by a farm's machines tell their processes apart.
fn owner_tag(pid: u32) -> String {
    format!("{:08x}-{pid}", host_hash())
}

fn host_hash() -> u32 {
    let h = fnv1a(host_name().as_bytes());
    (h ^ (h >> 32)) as u32
}

#[cfg(unix)]
fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is writable for its whole length; gethostname writes at most that much.
    let r = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if r != 0 {
        return String::new();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

#[cfg(not(unix))]
fn host_name() -> String {
    std::env::var("COMPUTERNAME").unwrap_or_default()
}

/// The owner (HOST hash, PID) of a temporary file's name, `None` for a name not made by [`temp_path`].
fn temp_owner(name: &str) -> Option<(u32, u32)> {
    let rest = name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (_, tag) = rest.rsplit_once('.')?;
    let (host, pid) = tag.split_once('-')?;
    if host.len() != 8 || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some((u32::from_str_radix(host, 16).ok()?, pid.parse().ok()?))
}

/// Whether process `pid` of this machine exists. Where that cannot be told, it is taken to exist.
fn process_exists(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else { return true };
        // SAFETY: signal 0 only checks that the process exists and may be signalled.
        if unsafe { libc::kill(pid, 0) } == 0 {
            return true;
        }
        io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes from `dir` the temporary files of processes of this machine that no longer run (killed
/// before their rename); returns their names. Files of other machines (a shared folder), of running
/// processes, of this process, and every name [`temp_path`] would not make are left alone. A folder
/// that cannot be read yields nothing.
pub fn remove_stale(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let (host, me) = (host_hash(), std::process::id());
    let mut removed = Vec::new();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some((h, pid)) = name.to_str().and_then(temp_owner) else { continue };
        if h != host || pid == me || process_exists(pid) || !e.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        if std::fs::remove_file(e.path()).is_ok() {
            removed.push(e.path());
        }
    }
    removed.sort();
    removed
}

#[cfg(unix)]
fn name_bytes(name: &std::ffi::OsStr) -> usize {
    use std::os::unix::ffi::OsStrExt;
    name.as_bytes().len()
}

#[cfg(not(unix))]
fn name_bytes(name: &std::ffi::OsStr) -> usize {
    name.len()
}

/// FNV-1a, 64 bits: a short, stable digest of a long file name.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh, empty folder for one test.
    fn scratch(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("raylit-atomic-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_write_replaces_the_target_and_leaves_no_temporary_file() {
        let dir = scratch("replace");
        let target = dir.join("x.bin");
        write(&target, b"old").unwrap();
        write(&target, b"new contents").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new contents");
        assert_eq!(names(&dir), ["x.bin"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failing_writer_leaves_the_target_as_it_was_and_no_temporary_file() {
        let dir = scratch("closure-error");
        let target = dir.join("keep.txt");
        write(&target, b"before").unwrap();
        let result = write_with(&target, |w| {
            w.write_all(b"half of the new")?;
            Err(io::Error::other("encoder gave up"))
        });
        assert_eq!(result.unwrap_err().to_string(), "encoder gave up");
        assert_eq!(std::fs::read(&target).unwrap(), b"before");
        assert_eq!(names(&dir), ["keep.txt"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_write_into_a_missing_folder_fails_and_creates_nothing() {
        let dir = scratch("missing");
        let target = dir.join("missing-subdir").join("x.png");
        assert!(write(&target, b"abc").is_err());
        assert!(!target.exists());
        assert!(names(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_rename_removes_the_temporary_file_and_keeps_the_target() {
        // The target is a non-empty folder: the temporary file is written, the rename over it fails.
        let dir = scratch("rename");
        let target = dir.join("occupied");
        std::fs::create_dir_all(target.join("inside")).unwrap();
        assert!(write(&target, b"abc").is_err());
        assert!(target.join("inside").is_dir());
        assert_eq!(names(&dir), ["occupied"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn long_names_get_a_shortened_temporary_name_that_still_tells_them_apart() {
        let dir = scratch("long");
        let a = format!("{}a.png", "n".repeat(245));
        let b = format!("{}b.png", "n".repeat(245));
        assert_eq!(a.len(), 250, "a name the file system takes, too long with the dot and suffix around it");
        let (ta, tb) = (temp_path(&dir.join(&a)).unwrap(), temp_path(&dir.join(&b)).unwrap());
        for t in [&ta, &tb] {
            let name = t.file_name().unwrap().to_str().unwrap();
            assert!(name.len() <= MAX_NAME_BYTES, "{} bytes", name.len());
            assert!(name.starts_with(".nnnn") && name.ends_with(&format!(".{}.tmp", owner_tag(std::process::id()))), "{name}");
            assert_eq!(t.parent(), Some(dir.as_path()));
        }
        assert_ne!(ta, tb);
        // Multi-byte characters are not cut in half.
        let wide = format!("{}.png", "é".repeat(125));
        let t = temp_path(&dir.join(&wide)).unwrap();
        assert!(t.file_name().unwrap().to_str().unwrap().len() <= MAX_NAME_BYTES);
        // And the files themselves can be written.
        let mut staged = Staged::new();
        staged.write(&dir.join(&a), |w| w.write_all(b"a")).unwrap();
        staged.write(&dir.join(&b), |w| w.write_all(b"b")).unwrap();
        staged.commit().unwrap();
        assert_eq!(std::fs::read(dir.join(&a)).unwrap(), b"a");
        assert_eq!(std::fs::read(dir.join(&b)).unwrap(), b"b");
        assert_eq!(names(&dir), [a, b]);
        // Short names are kept whole.
        let short = temp_path(Path::new("out/x.png")).unwrap();
        assert_eq!(short, Path::new(&format!("out/.x.png.{}.tmp", owner_tag(std::process::id()))));
        assert_eq!(temp_owner(short.file_name().unwrap().to_str().unwrap()), Some((host_hash(), std::process::id())));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn staged_files_appear_only_on_commit_and_vanish_when_dropped() {
        let dir = scratch("staged");
        let (a, b) = (dir.join("a.exr"), dir.join("manifest.json"));
        let mut staged = Staged::new();
        staged.write(&a, |w| w.write_all(b"A")).unwrap();
        staged.write(&b, |w| w.write_all(b"B")).unwrap();
        assert!(!a.exists() && !b.exists(), "nothing in place before the commit");
        assert_eq!(names(&dir).len(), 2, "two temporary files");
        assert!(staged.write(&a, |w| w.write_all(b"again")).is_err(), "a path staged twice is refused");
        assert_eq!(staged.targets().collect::<Vec<_>>(), [a.as_path(), b.as_path()]);
        assert_eq!(staged.commit().unwrap(), [a.clone(), b.clone()]);
        assert_eq!(names(&dir), ["a.exr", "manifest.json"]);

        // A failure part-way: the staging is dropped, its temporary files go, the old files stay.
        let mut staged = Staged::new();
        staged.write(&a, |w| w.write_all(b"A2")).unwrap();
        let failed: io::Result<()> = staged.write(&b, |_| Err(io::Error::other("no")));
        assert!(failed.is_err());
        drop(staged);
        assert_eq!(std::fs::read(&a).unwrap(), b"A");
        assert_eq!(std::fs::read(&b).unwrap(), b"B");
        assert_eq!(names(&dir), ["a.exr", "manifest.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_commit_removes_what_it_renamed_and_every_temporary_file() {
        let dir = scratch("commit");
        let (a, blocked, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
        let mut staged = Staged::new();
        staged.write(&a, |w| w.write_all(b"a")).unwrap();
        staged.write(&blocked, |w| w.write_all(b"b")).unwrap();
        staged.write(&c, |w| w.write_all(b"c")).unwrap();
        // `b` turns into a non-empty folder before the commit: its rename fails.
        std::fs::create_dir_all(blocked.join("inside")).unwrap();
        let err = staged.commit().unwrap_err();
        assert_eq!(err.path, blocked);
        assert_eq!(names(&dir), ["b"], "a removed again, c's temporary file removed");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_commit_puts_back_the_files_it_was_replacing() {
        let dir = scratch("restore");
        let targets = [dir.join("a"), dir.join("b"), dir.join("c")];
        for t in &targets {
            std::fs::write(t, b"previous").unwrap();
        }
        let mut staged = Staged::new();
        for t in &targets {
            staged.write(t, |w| w.write_all(b"new")).unwrap();
        }
        // c's temporary file disappears before the commit: a and b are renamed, then c fails.
        std::fs::remove_file(&staged.files[2].0).unwrap();
        let err = staged.commit().unwrap_err();
        assert_eq!(err.path, targets[2]);
        assert_eq!(names(&dir), ["a", "b", "c"], "no temporary or set-aside file is left");
        for t in &targets {
            assert_eq!(std::fs::read(t).unwrap(), b"previous", "{}", t.display());
        }
        // And a commit that works replaces them all, leaving nothing aside.
        let mut staged = Staged::new();
        for t in &targets {
            staged.write(t, |w| w.write_all(b"new")).unwrap();
        }
        staged.commit().unwrap();
        assert_eq!(names(&dir), ["a", "b", "c"]);
        for t in &targets {
            assert_eq!(std::fs::read(t).unwrap(), b"new");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn stale_temporary_files_of_gone_processes_of_this_machine_are_removed_and_nothing_else() {
        let dir = scratch("stale");
        // A process that has exited (its PID is free until the system hands it out again, which
        // takes a wrap of the PID space) and one that is running.
        let mut gone = std::process::Command::new("true").spawn().unwrap();
        gone.wait().unwrap();
        let mut running = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        let other_host = format!("{:08x}", host_hash().wrapping_add(1));
        let files = [
            (format!(".frame_0001.png.{}.tmp", owner_tag(gone.id())), true),
            (format!(".bake.exr.{}.tmp", owner_tag(gone.id())), true),
            (format!(".frame_0002.png.{}.tmp", owner_tag(running.id())), false),
            (format!(".frame_0003.png.{}.tmp", owner_tag(std::process::id())), false),
            (format!(".frame_0004.png.{other_host}-{}.tmp", gone.id()), false),
            (".notes.tmp".to_string(), false),
            (format!("frame_0005.png.{}.tmp", owner_tag(gone.id())), false),
            (format!(".frame_0006.png.{}.tmp", gone.id()), false),
            ("frame_0001.png".to_string(), false),
        ];
        for (name, _) in &files {
            std::fs::write(dir.join(name), b"x").unwrap();
        }
        let removed = remove_stale(&dir);
        running.kill().unwrap();
        running.wait().unwrap();
        let mut want: Vec<PathBuf> = files.iter().filter(|f| f.1).map(|f| dir.join(&f.0)).collect();
        want.sort();
        assert_eq!(removed, want);
        let mut kept: Vec<String> = files.iter().filter(|f| !f.1).map(|f| f.0.clone()).collect();
        kept.sort();
        assert_eq!(names(&dir), kept);
        assert!(remove_stale(&dir.join("missing")).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
