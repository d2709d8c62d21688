//! `--out` never costs the user a file: every refused path exits 2 with the user's files
//! byte-for-byte as they were, a results directory kestrel wrote is replaced whole, a failed
//! write (read-only parent, full disk) leaves the previous results intact and no staging
//! directory behind, and the state a crash leaves is recovered by the next run.
//!
//! The read-only and full-disk cases mount a small tmpfs where the test may (as root, as CI
//! runs); elsewhere the read-only case uses permissions and the full-disk case says it did
//! not run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A scenario that runs in a fraction of a second: 2 runs of 10 s over one trajectory.
const TINY: &str = "[run]\nruns = 2\nduration = 10.0\nwindows = [[0.0, 10.0]]\n\n[[trajectory]]\npreset = \"paper-1\"\n";

fn kestrel(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .current_dir(cwd)
        .args(args)
        .output()
        .unwrap()
}

/// A fresh scratch directory holding `s.toml` (the tiny scenario).
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kestrel-out-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("s.toml"), TINY).unwrap();
    d.canonicalize().unwrap()
}

/// Every file under `dir` (relative path → bytes; symbolic links as their target).
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().display().to_string();
            let m = std::fs::symlink_metadata(&p).unwrap();
            if m.file_type().is_symlink() {
                let t = std::fs::read_link(&p).unwrap();
                out.insert(rel, format!("-> {}", t.display()).into_bytes());
            } else if m.is_dir() {
                out.insert(format!("{rel}/"), Vec::new());
                stack.push(p);
            } else {
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// A user's project: a few files and a nested directory.
fn user_files(dir: &Path) {
    std::fs::write(dir.join("thesis.tex"), "\\chapter{One}\n").unwrap();
    std::fs::create_dir_all(dir.join("data")).unwrap();
    std::fs::write(dir.join("data/flight.csv"), "t,h\n0,1000\n").unwrap();
}

fn assert_refused(o: &Output, what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{what}: {err}");
    assert!(err.contains("refused"), "{what}: {err}");
    assert!(!err.contains("panicked"), "{what}: {err}");
}

#[test]
fn directories_that_are_not_a_results_name_are_refused_and_untouched() {
    let root = scratch("names");
    user_files(&root);
    let sub = root.join("work");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::write(sub.join("notes.txt"), "keep me").unwrap();
    let before = snapshot(&root);
    let cwd_abs = sub.display().to_string();
    let root_abs = root.display().to_string();
    for out in [".", "..", "./", "../..", "x/..", "/", &cwd_abs, &root_abs] {
        for cmd in [
            vec!["run", "../s.toml", "--out", out, "--no-plots"],
            vec!["run", "../s.toml", "--out", out, "--no-plots", "--force"],
            vec!["observability", "--out", out],
        ] {
            let o = kestrel(&sub, &cmd);
            assert_refused(&o, &format!("{cmd:?}"));
            assert_eq!(snapshot(&root), before, "{cmd:?} touched a file");
        }
    }
    // The home directory, wherever it is.
    let home = root.join("home");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::write(home.join(".profile"), "export X=1\n").unwrap();
    let before = snapshot(&root);
    let o = Command::new(env!("CARGO_BIN_EXE_kestrel"))
        .current_dir(&root)
        .env("HOME", &home)
        .args(["run", "s.toml", "--no-plots", "--force", "--out"])
        .arg(&home)
        .output()
        .unwrap();
    assert_refused(&o, "home");
    assert_eq!(snapshot(&root), before);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_file_a_symlink_and_a_foreign_directory_are_never_replaced() {
    let root = scratch("foreign");
    std::fs::write(root.join("report.pdf"), b"%PDF-1.4 precious").unwrap();
    std::fs::create_dir_all(root.join("mydocs/chapter")).unwrap();
    std::fs::write(root.join("mydocs/chapter/a.md"), "# A\n").unwrap();
    std::os::unix::fs::symlink(root.join("mydocs"), root.join("link")).unwrap();
    std::fs::write(
        root.join(".kestrel-staging.x.1.0"),
        "a user's file in our namespace",
    )
    .unwrap();
    let before = snapshot(&root);
    for (out, force) in [
        ("report.pdf", false),
        ("report.pdf", true),
        ("link", false),
        ("link", true),
        ("mydocs", false),
        (".kestrel-staging.x.1.0", true),
    ] {
        let mut args = vec!["run", "s.toml", "--no-plots", "--out", out];
        if force {
            args.push("--force");
        }
        let o = kestrel(&root, &args);
        assert_refused(&o, out);
        assert_eq!(
            snapshot(&root),
            before,
            "{out} (force {force}) touched a file"
        );
    }
    // Refused before the simulation: the message names the path and says how to proceed.
    let o = kestrel(&root, &["run", "s.toml", "--out", "mydocs"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("mydocs") && err.contains("--force"), "{err}");
    // With --force a foreign directory is replaced, and only it.
    let o = kestrel(
        &root,
        &["run", "s.toml", "--no-plots", "--out", "mydocs", "--force"],
    );
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(root.join("mydocs/.kestrel-results").is_file());
    assert!(!root.join("mydocs/chapter").exists());
    assert_eq!(
        std::fs::read(root.join("report.pdf")).unwrap(),
        b"%PDF-1.4 precious"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn kestrels_own_results_are_replaced_whole_with_nothing_left_beside_them() {
    let root = scratch("replace");
    user_files(&root);
    // An empty directory is taken; so is a name with a dot in it, twice in a row.
    std::fs::create_dir_all(root.join("empty")).unwrap();
    for out in ["empty", "res.old-results", "res.old-results", "deep/er/res"] {
        let o = kestrel(&root, &["run", "s.toml", "--no-plots", "--out", out]);
        assert_eq!(o.status.code(), Some(0), "{out}: {o:?}");
        let dir = root.join(out);
        assert!(dir.join(".kestrel-results").is_file(), "{out}");
        assert!(dir.join("summary.md").is_file(), "{out}");
    }
    // A second run with another seed replaces the first whole: a stray file is gone.
    std::fs::write(root.join("empty/stray.txt"), "old").unwrap();
    let o = kestrel(
        &root,
        &[
            "run",
            "s.toml",
            "--no-plots",
            "--out",
            "empty",
            "--seed",
            "7",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(!root.join("empty/stray.txt").exists());
    let mut names: Vec<String> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "data",
            "deep",
            "empty",
            "res.old-results",
            "s.toml",
            "thesis.tex"
        ],
        "staging directories left behind"
    );
    assert_eq!(
        std::fs::read(root.join("thesis.tex")).unwrap(),
        b"\\chapter{One}\n"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// What a process killed between the fallback's two renames leaves (the old results under
/// kestrel's name, a staging directory, no target) is put right by the next run into the same
/// parent, whatever that run's own target.
#[test]
fn the_state_a_killed_run_leaves_is_recovered_by_the_next_run() {
    let root = scratch("killed");
    let o = kestrel(&root, &["run", "s.toml", "--no-plots", "--out", "res"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let previous = snapshot(&root.join("res"));
    // u32::MAX is never a process id on Linux: the owner is dead.
    let dead = u32::MAX;
    std::fs::rename(
        root.join("res"),
        root.join(format!(".kestrel-old.res.{dead}.0")),
    )
    .unwrap();
    let staging = root.join(format!(".kestrel-staging.res.{dead}.0"));
    std::fs::create_dir_all(&staging).unwrap();
    std::fs::write(staging.join(".kestrel-results"), "kestrel").unwrap();
    std::fs::write(staging.join("summary.md"), "half written").unwrap();
    let o = kestrel(&root, &["observability", "--out", "obs"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert_eq!(
        snapshot(&root.join("res")),
        previous,
        "old results not restored"
    );
    assert!(!staging.exists(), "dead staging directory not removed");
    // A live process's staging directory is left alone (this test's own pid is alive).
    let live = root.join(format!(".kestrel-staging.res.{}.0", std::process::id()));
    std::fs::create_dir_all(&live).unwrap();
    std::fs::write(live.join(".kestrel-results"), "kestrel").unwrap();
    let o = kestrel(&root, &["observability", "--out", "obs"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    assert!(live.exists(), "a live run's staging directory was removed");
    std::fs::remove_dir_all(&root).unwrap();
}

/// A tmpfs mounted for the duration of a test (unmounted on drop).
struct Mount(PathBuf);

impl Mount {
    fn tmpfs(dir: &Path, options: &str) -> Option<Self> {
        std::fs::create_dir_all(dir).unwrap();
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output()
            .is_ok_and(|o| o.status.success());
        ok.then(|| Mount(dir.to_path_buf()))
    }
    fn remount(&self, options: &str) -> bool {
        Command::new("mount")
            .args(["-o", &format!("remount,{options}")])
            .arg(&self.0)
            .output()
            .is_ok_and(|o| o.status.success())
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).output();
    }
}

#[test]
fn a_read_only_parent_is_an_error_that_changes_nothing() {
    let root = scratch("readonly");
    let parent = root.join("ro");
    let mount = Mount::tmpfs(&parent, "size=4m");
    std::fs::create_dir_all(&parent).unwrap();
    let o = kestrel(&root, &["run", "s.toml", "--no-plots", "--out", "ro/res"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let before = snapshot(&parent);
    let read_only = match &mount {
        Some(m) => m.remount("ro"),
        None => {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&parent, std::fs::Permissions::from_mode(0o555)).unwrap();
            // Root ignores permissions: then this case cannot be made here.
            std::fs::write(parent.join("probe"), "x").is_err()
        }
    };
    if read_only {
        let o = kestrel(&root, &["run", "s.toml", "--no-plots", "--out", "ro/res"]);
        assert_eq!(o.status.code(), Some(1), "{o:?}");
        assert!(!String::from_utf8_lossy(&o.stderr).contains("panicked"));
        assert_eq!(snapshot(&parent), before);
    } else {
        eprintln!("read-only parent: could not make one here (not run)");
    }
    if let Some(m) = &mount {
        m.remount("rw");
    } else {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&parent, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    drop(mount);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_full_disk_leaves_the_previous_results_and_no_staging_directory() {
    let root = scratch("full");
    let disk = root.join("disk");
    // Big enough for one results directory without figures, not for two.
    let Some(mount) = Mount::tmpfs(&disk, "size=160k") else {
        eprintln!("full disk: cannot mount a tmpfs here (not run)");
        return;
    };
    let o = kestrel(&root, &["run", "s.toml", "--no-plots", "--out", "disk/res"]);
    assert_eq!(o.status.code(), Some(0), "{o:?}");
    let before = snapshot(&disk);
    // Fill most of what is left, then write again.
    let filler = vec![0u8; 1024];
    let mut n: usize = 0;
    while std::fs::write(disk.join(format!("fill{n}")), &filler).is_ok() && n < 1000 {
        n += 1;
    }
    let _ = std::fs::remove_file(disk.join(format!("fill{}", n.saturating_sub(1))));
    let _ = std::fs::remove_file(disk.join(format!("fill{}", n.saturating_sub(2))));
    let with_filler = snapshot(&disk);
    let o = kestrel(
        &root,
        &[
            "run",
            "s.toml",
            "--no-plots",
            "--out",
            "disk/res",
            "--seed",
            "9",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        snapshot(&disk),
        with_filler,
        "a full disk changed the results"
    );
    for (k, v) in &before {
        assert_eq!(with_filler.get(k), Some(v), "{k}");
    }
    drop(mount);
    let _ = std::fs::remove_dir_all(&root);
}

/// `--replicates K` runs K replicates of the study and writes how often each verdict came out,
/// inside the same atomically replaced results directory: every claim's counts add up to K.
#[test]
fn replicates_tally_every_claim_over_k_studies() {
    let d = scratch("replicates");
    let o = kestrel(
        &d,
        &[
            "run",
            "s.toml",
            "--out",
            "res",
            "--no-plots",
            "--replicates",
            "3",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(d.join("res/replicates.md")).unwrap();
    assert!(md.contains("over 3 replicates"), "{md}");
    let claims = md.matches("\n## (").count();
    assert_eq!(claims, 5, "{md}");
    // Each claim's table rows end in "| n of 3 |"; their n add up to 3 per claim.
    let total: usize = md
        .lines()
        .filter_map(|l| l.strip_suffix(" of 3 |"))
        .filter_map(|l| l.rsplit("| ").next())
        .map(|n| n.trim().parse::<usize>().unwrap())
        .sum();
    assert_eq!(total, 3 * claims, "{md}");
    assert_eq!(String::from_utf8_lossy(&o.stdout), md);
    let _ = std::fs::remove_dir_all(&d);
}
