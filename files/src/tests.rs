use super::*;
use std::os::unix::fs::symlink;

/// A scratch folder of a test, removed when the test ends (also when it fails).
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("pilco-files-{name}-"))
        .tempdir()
        .unwrap()
}

fn mkfifo(p: &Path) {
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

#[test]
fn a_fifo_is_refused_at_once() {
    let tmp = scratch("fifo");
    let d = tmp.path();
    let p = d.join("token");
    mkfifo(&p);
    let t0 = std::time::Instant::now();
    let e = read_regular(&p, 1024).unwrap_err();
    assert!(matches!(e, FileError::NotRegular { .. }), "{e}");
    assert!(e.to_string().contains("FIFO"), "{e}");
    assert!(t0.elapsed() < std::time::Duration::from_secs(1));
    // a link to it too
    let l = d.join("link");
    symlink(&p, &l).unwrap();
    assert!(matches!(
        read_regular(&l, 1024),
        Err(FileError::NotRegular { .. })
    ));
    assert!(matches!(open_own(&p), Err(FileError::NotRegular { .. })));
}

#[test]
fn devices_and_directories_are_refused() {
    for p in ["/dev/zero", "/dev/null", "/tmp"] {
        let e = read_regular(Path::new(p), 1 << 20).unwrap_err();
        assert!(matches!(e, FileError::NotRegular { .. }), "{p}: {e}");
    }
}

#[test]
fn reads_are_bounded() {
    let tmp = scratch("bounded");
    let d = tmp.path();
    let p = d.join("f");
    std::fs::write(&p, vec![b'a'; 1001]).unwrap();
    assert!(matches!(
        read_regular(&p, 1000),
        Err(FileError::TooLarge { max: 1000, .. })
    ));
    assert_eq!(read_regular(&p, 1001).unwrap().len(), 1001);
    std::fs::write(&p, [0xff, 0xfe]).unwrap();
    assert!(matches!(
        read_regular_text(&p, 10),
        Err(FileError::NotText { .. })
    ));
}

#[test]
fn own_files_are_never_reached_through_a_link() {
    let tmp = scratch("own");
    let d = tmp.path();
    let outside = d.join("outside.txt");
    std::fs::write(&outside, "precious").unwrap();
    let run = d.join("run");
    std::fs::create_dir(&run).unwrap();
    let link = run.join("summary.json");
    symlink(&outside, &link).unwrap();
    assert!(matches!(
        read_own(&link, 100),
        Err(FileError::Symlink { .. })
    ));
    assert!(matches!(exists_own(&link), Err(FileError::Symlink { .. })));
    assert!(matches!(open_own(&link), Err(FileError::Symlink { .. })));
    // a write replaces the link, not the file behind it
    write_atomic(&link, b"new").unwrap();
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "precious");
    assert_eq!(read_own_text(&link, 100).unwrap(), "new");
    // a link where a temporary of the old naming scheme would go is left alone
    let old_tmp = run.join(".run.json.tmp");
    symlink(&outside, &old_tmp).unwrap();
    write_atomic(&run.join("run.json"), b"{}").unwrap();
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "precious");
    // no temporary is left behind
    let left: Vec<_> = std::fs::read_dir(&run)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| is_temporary(n) && n != ".run.json.tmp")
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn own_dirs_are_real_directories() {
    let tmp = scratch("dirs");
    let d = tmp.path();
    own_dir(&d.join("a/b")).unwrap();
    assert!(d.join("a/b").is_dir());
    let elsewhere = d.join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    symlink(&elsewhere, d.join("episodes")).unwrap();
    assert!(matches!(
        own_dir(&d.join("episodes")),
        Err(FileError::Symlink { .. })
    ));
    std::fs::write(d.join("plain"), "x").unwrap();
    let e = own_dir(&d.join("plain")).unwrap_err();
    assert!(e.to_string().contains("not a directory"), "{e}");
}

#[test]
fn a_lock_file_is_created_and_kept() {
    let tmp = scratch("lock");
    let d = tmp.path();
    let p = d.join("run.lock");
    let mut f = open_own(&p).unwrap();
    f.write_all(b"pid 1").unwrap();
    drop(f);
    let _f = open_own(&p).unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "pid 1");
}

#[test]
fn staged_files_replace_links_and_leave_nothing_behind() {
    let tmp = scratch("staged");
    let d = tmp.path();
    let outside = d.join("outside.svg");
    std::fs::write(&outside, "precious").unwrap();
    let figs = d.join("figures");
    std::fs::create_dir(&figs).unwrap();
    symlink(&outside, figs.join("cost.svg")).unwrap();
    let st = Staged::new(&figs).unwrap();
    std::fs::write(st.path().join("cost.svg"), "<svg/>").unwrap();
    std::fs::write(st.path().join("states.svg"), "<svg/>").unwrap();
    assert_eq!(st.commit().unwrap(), 2);
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "precious");
    assert_eq!(
        read_own_text(&figs.join("cost.svg"), 100).unwrap(),
        "<svg/>"
    );
    let names: Vec<_> = std::fs::read_dir(&figs)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    // dropped without commit: nothing written, nothing left
    let st = Staged::new(&figs).unwrap();
    std::fs::write(st.path().join("x.svg"), "x").unwrap();
    drop(st);
    assert_eq!(std::fs::read_dir(&figs).unwrap().count(), 2);
}

#[test]
fn a_written_file_gets_the_mode_of_any_new_file() {
    use std::os::unix::fs::PermissionsExt;
    let tmp = scratch("mode");
    let plain = tmp.path().join("plain");
    std::fs::write(&plain, b"x").unwrap();
    let atomic = tmp.path().join("report.html");
    write_atomic(&atomic, b"x").unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    // std::fs::write creates with 0666 less the umask, whatever the umask is
    // (under the usual umask 022: 0644, where a temporary has 0600)
    assert_eq!(mode(&atomic), mode(&plain));
    let private = tmp.path().join("cache");
    write_atomic_private(&private, b"x").unwrap();
    assert_eq!(mode(&private), 0o600);
}
