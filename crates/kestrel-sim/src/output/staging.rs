//! Results directories that never cost the user a file.
//!
//! A run writes into a *staging* directory next to its target and, only when every file is
//! written, puts it in the target's place. Three rules decide what may be replaced, checked
//! before anything is written ([`check_target`]) and again just before the swap:
//!
//! 1. The target's last component is a real name: `.`, `..`, `/`, the current directory, any
//!    ancestor of it and the home directory are refused ([`Refusal::NotADirectoryName`],
//!    [`Refusal::ContainsWorkingDirectory`], [`Refusal::HomeDirectory`]).
//! 2. An existing target is replaced only if it is an empty directory or a directory kestrel
//!    wrote, which it recognises by the marker file [`MARKER`] that it writes into every
//!    results directory. Anything else needs [`Replace::Force`]; an existing file or symbolic
//!    link is never replaced, moved or touched ([`Refusal::NotADirectory`],
//!    [`Refusal::SymbolicLink`]).
//! 3. Staging names live in kestrel's own namespace (`.kestrel-staging.NAME.PID.K`,
//!    `.kestrel-old.NAME.PID.K`), are created with `mkdir` (which fails rather than reuse an
//!    existing path) and a target in that namespace is refused ([`Refusal::ReservedName`]), so
//!    a staging name can never be a user's path.
//!
//! ## The swap
//!
//! On Linux an existing target is exchanged with the staging directory in one atomic
//! `renameat2(RENAME_EXCHANGE)` (through `rustix`), and the previous results, now under the
//! staging name, are then deleted: at every instant the target holds either the old or the
//! new results. Where the exchange is not available (another OS, or a file system without
//! it) the fallback is two renames, `target → .kestrel-old.…` then `staging → target`; a
//! crash between them leaves no target, and the next run into the same parent directory
//! renames the old results back ([`recover`]). Staging and old directories of processes that
//! no longer exist are removed by the next run (only those that carry the marker, or are
//! empty: nothing else is deleted).

use std::ffi::OsString;
use std::fs;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

use super::{OutputError, io};

/// The marker file kestrel writes into every results directory it creates.
pub const MARKER: &str = ".kestrel-results";

const STAGING_PREFIX: &str = ".kestrel-staging.";
const OLD_PREFIX: &str = ".kestrel-old.";

/// What may be replaced at the target path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Replace {
    /// Only an empty directory or a directory kestrel wrote (it carries [`MARKER`]).
    #[default]
    IfKestrels,
    /// Any directory (the user said so explicitly, e.g. `--force`). Files, symbolic links and
    /// the directories of rule 1 are still refused.
    Force,
}

/// Why a target path was refused. Nothing was written or touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Refusal {
    /// The last component is `.`, `..` or a root: it names no directory of its own.
    NotADirectoryName,
    /// The target is the current directory or one of its ancestors.
    ContainsWorkingDirectory,
    /// The target is the home directory.
    HomeDirectory,
    /// The target exists and is not a directory (a file, a device…).
    NotADirectory,
    /// The target is a symbolic link.
    SymbolicLink,
    /// The target is a non-empty directory kestrel did not write.
    NotKestrels,
    /// The name is in kestrel's staging namespace.
    ReservedName,
}

impl Refusal {
    /// A sentence saying what is wrong and how to proceed.
    pub fn explain(self) -> &'static str {
        match self {
            Refusal::NotADirectoryName => {
                "name a results directory of its own (for example results/), not '.', '..' or '/'"
            }
            Refusal::ContainsWorkingDirectory => {
                "it is the current directory or contains it; name a new directory instead"
            }
            Refusal::HomeDirectory => "it is the home directory; name a new directory instead",
            Refusal::NotADirectory => {
                "it exists and is not a directory; it was left untouched: choose another path"
            }
            Refusal::SymbolicLink => {
                "it is a symbolic link; it was left untouched: name a real directory"
            }
            Refusal::NotKestrels => {
                "it is a non-empty directory that kestrel did not write (no .kestrel-results \
                 marker); choose another path, or pass --force to replace it"
            }
            Refusal::ReservedName => "names starting with .kestrel- are kestrel's own",
        }
    }
}

impl std::fmt::Display for Refusal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.explain())
    }
}

/// A target that passed the rules: its parent (as given and canonical) and its name.
#[derive(Debug, Clone)]
struct Target {
    given: PathBuf,
    parent: PathBuf,
    name: OsString,
}

impl Target {
    fn path(&self) -> PathBuf {
        self.parent.join(&self.name)
    }
}

fn refuse(path: &Path, reason: Refusal) -> OutputError {
    OutputError::Refused {
        path: path.to_path_buf(),
        reason,
    }
}

/// The canonical form of `p`, which need not exist: its nearest existing ancestor
/// canonicalised, with the remaining components appended (they contain no `.` or `..`
/// once the target's own checks have passed; an existing symbolic link is resolved by
/// `canonicalize`).
fn canonical_prefix(p: &Path) -> std::io::Result<PathBuf> {
    let mut rest = Vec::new();
    let mut cur = p.to_path_buf();
    loop {
        match cur.canonicalize() {
            Ok(c) => {
                let mut out = c;
                for part in rest.iter().rev() {
                    out.push(part);
                }
                return Ok(out);
            }
            Err(e) => {
                let Some(name) = cur.file_name().map(|n| n.to_os_string()) else {
                    return Err(e);
                };
                rest.push(name);
                if !cur.pop() || cur.as_os_str().is_empty() {
                    cur = PathBuf::from(".");
                }
            }
        }
    }
}

/// Whether `dir` is empty or carries kestrel's marker.
fn is_kestrels_or_empty(dir: &Path) -> Result<bool, OutputError> {
    let mut entries = fs::read_dir(dir).map_err(io(dir))?;
    if entries.next().is_none() {
        return Ok(true);
    }
    let marker = dir.join(MARKER);
    Ok(fs::symlink_metadata(&marker).is_ok_and(|m| m.is_file()))
}

/// Applies the three rules to `path`; touches nothing.
fn resolve(path: &Path, replace: Replace) -> Result<Target, OutputError> {
    let name = match path.components().next_back() {
        Some(Component::Normal(n)) => n.to_os_string(),
        _ => return Err(refuse(path, Refusal::NotADirectoryName)),
    };
    let name_str = name.to_string_lossy();
    if name_str.starts_with(STAGING_PREFIX) || name_str.starts_with(OLD_PREFIX) {
        return Err(refuse(path, Refusal::ReservedName));
    }
    let given_parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let parent = canonical_prefix(&given_parent).map_err(io(&given_parent))?;
    let abs = parent.join(&name);
    if let Ok(cwd) = std::env::current_dir().and_then(|c| c.canonicalize())
        && cwd.starts_with(&abs)
    {
        return Err(refuse(path, Refusal::ContainsWorkingDirectory));
    }
    if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty())
        && let Ok(home) = Path::new(&home).canonicalize()
        && home == abs
    {
        return Err(refuse(path, Refusal::HomeDirectory));
    }
    match fs::symlink_metadata(&abs) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(&abs)(e)),
        Ok(m) if m.file_type().is_symlink() => return Err(refuse(path, Refusal::SymbolicLink)),
        Ok(m) if !m.is_dir() => return Err(refuse(path, Refusal::NotADirectory)),
        Ok(_) => {
            if replace == Replace::IfKestrels && !is_kestrels_or_empty(&abs)? {
                return Err(refuse(path, Refusal::NotKestrels));
            }
        }
    }
    Ok(Target {
        given: path.to_path_buf(),
        parent,
        name,
    })
}

/// Checks, without touching anything, that a run may write its results to `path`: the
/// rules of the module documentation. Call it before a long computation so that a refusal
/// costs nothing; [`Staging::begin`] and [`Staging::commit`] check again.
///
/// # Errors
///
/// [`OutputError::Refused`] naming the path and the rule, or [`OutputError::Io`] if the
/// path cannot be inspected.
pub fn check_target(path: &Path, replace: Replace) -> Result<(), OutputError> {
    resolve(path, replace).map(|_| ())
}

/// Whether process `pid` exists (a process we may not signal exists too).
fn alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(raw) = i32::try_from(pid) else {
            return false;
        };
        match rustix::process::Pid::from_raw(raw) {
            None => false,
            Some(p) => !matches!(
                rustix::process::test_kill_process(p),
                Err(rustix::io::Errno::SRCH)
            ),
        }
    }
    #[cfg(not(unix))]
    {
        // Without a way to ask, every owner is taken to be alive: nothing is cleaned up.
        let _ = pid;
        true
    }
}

/// A name in kestrel's namespace: `PREFIX NAME . PID . K`; returns `(NAME, PID)`.
fn parse_reserved<'a>(file: &'a str, prefix: &str) -> Option<(&'a str, u32)> {
    let rest = file.strip_prefix(prefix)?;
    let mut it = rest.rsplitn(3, '.');
    let _k: u64 = it.next()?.parse().ok()?;
    let pid: u32 = it.next()?.parse().ok()?;
    Some((it.next()?, pid))
}

/// Cleans up after processes that died in `parent`: their staging directories are removed,
/// and an old results directory left by a crash between the two renames of the fallback
/// swap is renamed back to its name if that name is free (otherwise removed if it is
/// kestrel's or empty). Only directories that carry the marker or are empty are deleted.
/// Errors are ignored: recovery is best effort and never blocks a run.
pub fn recover(parent: &Path) {
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(file) = file.to_str() else { continue };
        let path = entry.path();
        let is_dir = fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir());
        if !is_dir {
            continue;
        }
        if let Some((_, pid)) = parse_reserved(file, STAGING_PREFIX) {
            if pid != std::process::id()
                && !alive(pid)
                && is_kestrels_or_empty(&path).unwrap_or(false)
            {
                let _ = fs::remove_dir_all(&path);
            }
        } else if let Some((name, pid)) = parse_reserved(file, OLD_PREFIX)
            && pid != std::process::id()
            && !alive(pid)
        {
            let original = parent.join(name);
            if fs::symlink_metadata(&original).is_err() {
                let _ = fs::rename(&path, &original);
            } else if is_kestrels_or_empty(&path).unwrap_or(false) {
                let _ = fs::remove_dir_all(&path);
            }
        }
    }
}

/// The names `parent/PREFIX NAME . PID . K` of this process, for `K = 0, 1, …`.
fn reserved_names<'a>(
    parent: &'a Path,
    prefix: &'a str,
    name: &'a OsString,
) -> impl Iterator<Item = PathBuf> + 'a {
    let pid = std::process::id();
    (0u32..).map(move |k| {
        let mut file = OsString::from(prefix);
        file.push(name);
        file.push(format!(".{pid}.{k}"));
        parent.join(file)
    })
}

/// Creates a fresh directory at the first free reserved name (`mkdir` fails rather than reuse
/// an existing path).
fn fresh_dir(parent: &Path, prefix: &str, name: &OsString) -> Result<PathBuf, OutputError> {
    for dir in reserved_names(parent, prefix, name) {
        match fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io(&dir)(e)),
        }
    }
    unreachable!("u32 staging counter exhausted")
}

/// The first free reserved name (nothing is created).
fn free_name(parent: &Path, prefix: &str, name: &OsString) -> PathBuf {
    reserved_names(parent, prefix, name)
        .find(|p| fs::symlink_metadata(p).is_err())
        .unwrap_or_else(|| unreachable!("u32 name counter exhausted"))
}

/// Where the fallback swap may stop, for the tests that simulate a crash there (a simulated
/// crash also takes the fallback where the exchange is available).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Crash {
    Never,
    /// The fallback swap, completed.
    #[cfg(test)]
    Fallback,
    /// The fallback swap, stopped after its first rename.
    #[cfg(test)]
    BetweenRenames,
}

/// A results directory being written; [`Staging::commit`] puts it in the target's place,
/// and dropping it uncommitted deletes it (and only it).
#[derive(Debug)]
pub struct Staging {
    dir: PathBuf,
    target: Target,
    replace: Replace,
    committed: bool,
}

impl Staging {
    /// Starts writing the results directory `target`: checks the rules, cleans up after
    /// dead runs in the same parent directory, creates the parent if needed and a fresh
    /// staging directory in it, and writes the marker.
    ///
    /// # Errors
    ///
    /// [`OutputError::Refused`] if `target` may not be replaced (nothing is touched), or
    /// [`OutputError::Io`] if the parent or the staging directory cannot be created.
    pub fn begin(target: &Path, replace: Replace) -> Result<Self, OutputError> {
        let t = resolve(target, replace)?;
        fs::create_dir_all(&t.parent).map_err(io(&t.parent))?;
        recover(&t.parent);
        let dir = fresh_dir(&t.parent, STAGING_PREFIX, &t.name)?;
        let staging = Self {
            dir,
            target: t,
            replace,
            committed: false,
        };
        staging.write(
            MARKER,
            concat!(
                "This directory was written by kestrel ",
                env!("CARGO_PKG_VERSION"),
                "; a later run may replace it.\n"
            )
            .as_bytes(),
        )?;
        Ok(staging)
    }

    /// The staging directory (write files here).
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Writes a whole file into the staging directory.
    ///
    /// # Errors
    ///
    /// [`OutputError::Io`] naming the file.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
        let p = self.dir.join(name);
        if let Some(parent) = p.parent() {
            fs::create_dir_all(parent).map_err(io(parent))?;
        }
        let mut f = fs::File::create(&p).map_err(io(&p))?;
        f.write_all(bytes).map_err(io(&p))?;
        f.sync_all().map_err(io(&p))
    }

    /// Puts the staging directory in the target's place (module documentation) and returns
    /// the target path as given.
    ///
    /// # Errors
    ///
    /// [`OutputError::Refused`] if the target changed since [`Staging::begin`] so that it may
    /// no longer be replaced, [`OutputError::Io`] if a rename fails. On error the target is
    /// as it was and the staging directory is deleted.
    pub fn commit(self) -> Result<PathBuf, OutputError> {
        self.commit_with(Crash::Never)
    }

    fn commit_with(mut self, crash: Crash) -> Result<PathBuf, OutputError> {
        // Again: the target may have changed while the results were computed.
        let t = resolve(&self.target.given, self.replace)?;
        let target = t.path();
        if fs::symlink_metadata(&target).is_err() {
            fs::rename(&self.dir, &target).map_err(io(&target))?;
        } else if crash == Crash::Never && exchange(&self.dir, &target)? {
            // The staging name now holds the previous results.
            let _ = fs::remove_dir_all(&self.dir);
        } else {
            // Fallback: two renames, recovered by the next run if interrupted between them.
            let old = free_name(&t.parent, OLD_PREFIX, &t.name);
            fs::rename(&target, &old).map_err(io(&target))?;
            #[cfg(test)]
            if crash == Crash::BetweenRenames {
                // As a killed process would: the staging and old directories stay.
                self.committed = true;
                return Ok(self.target.given.clone());
            }
            if let Err(e) = fs::rename(&self.dir, &target) {
                let _ = fs::rename(&old, &target);
                return Err(io(&target)(e));
            }
            let _ = fs::remove_dir_all(&old);
        }
        self.committed = true;
        Ok(self.target.given.clone())
    }
}

/// Exchanges two existing paths atomically; `Ok(false)` if the OS or file system cannot.
fn exchange(a: &Path, b: &Path) -> Result<bool, OutputError> {
    #[cfg(any(target_os = "linux", target_os = "android"))]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE) {
            Ok(()) => Ok(true),
            Err(rustix::io::Errno::INVAL | rustix::io::Errno::NOSYS) => Ok(false),
            Err(e) => Err(io(b)(e.into())),
        }
    }
    #[cfg(not(any(target_os = "linux", target_os = "android")))]
    {
        let _ = (a, b);
        Ok(false)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "kestrel-staging-unit-{}-{name}",
            std::process::id()
        ));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// The fallback swap, where the exchange is unavailable, replaces the results whole and
    /// leaves nothing beside them.
    #[test]
    fn the_fallback_swap_replaces_the_results() {
        let root = scratch("fallback");
        let target = root.join("res");
        for (text, crash) in [(&b"one"[..], Crash::Never), (b"two", Crash::Fallback)] {
            let s = Staging::begin(&target, Replace::IfKestrels).unwrap();
            s.write("a.txt", text).unwrap();
            s.commit_with(crash).unwrap();
        }
        assert_eq!(fs::read(target.join("a.txt")).unwrap(), b"two");
        assert_eq!(listing(&root), vec!["res".to_string()]);
        fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn reserved_names_parse_from_the_right() {
        assert_eq!(
            parse_reserved(".kestrel-staging.my.results.42.7", STAGING_PREFIX),
            Some(("my.results", 42))
        );
        assert_eq!(parse_reserved(".kestrel-staging.x.y", STAGING_PREFIX), None);
        assert_eq!(parse_reserved("results", STAGING_PREFIX), None);
    }

    /// A crash between the fallback's two renames leaves no target; the next run into the
    /// same parent restores the old results before it does anything else. (The crashed
    /// "process" is this one, so its names are rewritten to a pid that cannot exist.)
    #[test]
    fn a_crash_between_the_fallback_renames_is_recovered_by_the_next_run() {
        let root = scratch("crash");
        let target = root.join("res");
        let s = Staging::begin(&target, Replace::IfKestrels).unwrap();
        s.write("a.txt", b"first").unwrap();
        s.commit().unwrap();
        let s = Staging::begin(&target, Replace::IfKestrels).unwrap();
        s.write("a.txt", b"second").unwrap();
        s.commit_with(Crash::BetweenRenames).unwrap();
        assert!(!target.exists(), "the crash window leaves no target");
        // Rename what the crashed run left to a dead pid (u32::MAX is never a pid on Linux).
        for f in listing(&root) {
            let dead = f.replace(
                &format!(".{}.", std::process::id()),
                &format!(".{}.", u32::MAX),
            );
            fs::rename(root.join(&f), root.join(dead)).unwrap();
        }
        recover(&root);
        assert_eq!(fs::read(target.join("a.txt")).unwrap(), b"first");
        assert_eq!(
            listing(&root),
            vec!["res".to_string()],
            "staging left behind"
        );
        fs::remove_dir_all(&root).unwrap();
    }
}
