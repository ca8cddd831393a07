//! The viewer in a real window under Xvfb (installed by `.ci/run`): it opens on the demo
//! scene, relights, saves a screenshot once the full-quality view shows, and exits 0.

use std::process::Command;

#[test]
fn opens_a_window_under_xvfb_and_saves_a_screenshot() {
    if Command::new("xvfb-run").arg("--help").output().is_err() {
        eprintln!("xvfb-run is not installed: skipped (`.ci/run` installs it)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("skyviewer-window-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("window.png");
    let _ = std::fs::remove_file(&shot);
    let out = Command::new("timeout")
        .args(["300", "xvfb-run", "-a", "-s", "-screen 0 1280x800x24"])
        .arg(env!("CARGO_BIN_EXE_skyviewer"))
        .args([
            "--width",
            "96",
            "--height",
            "80",
            "--codebook",
            "300",
            "--cache",
        ])
        .arg(&dir)
        .arg("--screenshot")
        .arg(&shot)
        .env("XDG_RUNTIME_DIR", &dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "skyviewer under Xvfb: {:?}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(&shot).expect("a PNG screenshot").to_rgb8();
    assert!(
        img.width() >= 1000 && img.height() >= 600,
        "{}x{}",
        img.width(),
        img.height()
    );
    // The picture area (right of the controls) is not one flat colour.
    let mut seen = std::collections::HashSet::new();
    for y in (100..img.height() - 50).step_by(7) {
        for x in (500..img.width() - 50).step_by(7) {
            seen.insert(img.get_pixel(x, y).0);
        }
    }
    assert!(
        seen.len() > 50,
        "{} distinct colours in the picture area",
        seen.len()
    );
}
