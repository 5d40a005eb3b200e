//! `slam run --backend`: the back end's summary and loops.txt, and the combinations refused.

mod common;

use common::{scratch, slam};

fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_back_end_reports_and_writes_its_loops_file() {
    let dir = scratch("backend-cli");
    let seq = dir.join("seq");
    let o = slam(&[
        "synth",
        "--preset",
        "room-static",
        "--frames",
        "40",
        "--width",
        "320",
        "--height",
        "240",
        "--seed",
        "2",
        "--out",
        s(&seq),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The default is the full back end.
    let out = dir.join("full");
    let o = slam(&["run", s(&seq), "--out", s(&out)]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("back end          "), "{text}");
    assert!(text.contains("% of their points associated"), "{text}");
    assert!(text.contains("loops             0 closed"), "{text}");
    let loops = std::fs::read_to_string(out.join("loops.txt")).unwrap();
    assert!(loops.starts_with("# loops closed"), "{loops}");
    assert_eq!(loops.lines().count(), 1, "no loop in 40 frames: {loops}");
    // Off: the tracker alone, the same files.
    let out = dir.join("off");
    let o = slam(&["run", s(&seq), "--backend", "off", "--out", s(&out)]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("back end          off"), "{text}");
    assert!(out.join("loops.txt").is_file());
    // The embedded profile has no back end: asking for one is refused, naming the folder.
    let o = slam(&[
        "run",
        s(&seq),
        "--profile",
        "embedded",
        "--backend",
        "local-ba",
        "--out",
        s(&dir.join("emb")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success());
    assert!(
        err.contains("the embedded profile has no back end") && err.contains("seq"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
