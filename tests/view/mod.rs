//! `volcast view` as a user drives it: `--script` (no display) replays gestures through the
//! viewer's handlers and saves the scene, which `volcast render` must reproduce; the watched
//! scene file's invalid edit is an error in the state, not an exit; and the real window under
//! Xvfb on lavapipe, driven by xdotool (window.rs).

mod window;

use super::common::tolerance::{VIEWER_SAVED_SCENE_PNG_LEVELS, VIEWER_SKIP_CHANGE_PNG_FRACTION, VIEWER_SKIP_CHANGE_PNG_LEVELS};
use super::{stderr, volcast};
use std::path::Path;
use volcast::scene::SceneFile;

/// The small scene of the viewer tests: the Shepp-Logan phantom at 32^3, a grey ramp TF whose
/// colour at s is s (so a point added at s has colour s), 48x48.
pub const SCENE: &str = r#"[volume]
phantom = "shepp-logan"
size = 32

[transfer]
points = [[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]

[camera]
eye = [1.2, 0.8, 1.6]
fov = 35.0

[image]
size = [48, 48]

[render]
skip = "ert"
"#;

/// The largest per-channel level difference of two PNGs and the fraction of pixels that differ.
pub fn png_diff(a: &Path, b: &Path) -> (i32, f64) {
    let (a, b) = (image::open(a).unwrap().to_rgba8(), image::open(b).unwrap().to_rgba8());
    assert_eq!(a.dimensions(), b.dimensions(), "the PNGs differ in size");
    let mut worst = 0;
    let mut differ = 0usize;
    for (p, q) in a.pixels().zip(b.pixels()) {
        let d = (0..3).map(|c| (p[c] as i32 - q[c] as i32).abs()).max().unwrap();
        worst = worst.max(d);
        differ += (d > 0) as usize;
    }
    (worst, differ as f64 / a.pixels().len() as f64)
}

/// `volcast render` of `scene` into `out`.
pub fn render(scene: &Path, out: &Path) {
    let o = volcast(&["render", scene.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert!(o.status.success(), "render {}: {}", scene.display(), stderr(&o));
}

fn saved(path: &Path) -> SceneFile {
    toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn view_script_edits_the_tf_and_its_saved_scene_renders_the_viewers_image() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let (shot, saved_path, script) = (d.path().join("shot.png"), d.path().join("saved.toml"), d.path().join("s.script"));
    std::fs::write(
        &script,
        format!(
            "orbit 40 -25\npan 5 3\ndolly 2\n\
             # add a point at s = 0.5 (grey 0.5), drag it, colour it\n\
             tf press 0.5 0.3\ntf move 0.55 0.4\ntf release\ntf color 0.9 0.2 0.1\n\
             # a press on the first point picks it; moving it up changes its opacity\n\
             tf press 0.005 0.01\ntf move 0.0 0.05\ntf release\n\
             # right click on the last point deletes it\n\
             tf delete 0.99 0.99\n\
             key k\nset step 0.75\nset step -1\nrender\n\
             screenshot {}\nsave {}\nprint-camera\n",
            shot.display(),
            saved_path.display()
        ),
    )
    .unwrap();
    let o = volcast(&["view", scene.to_str().unwrap(), "--script", script.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "view --script: {}\n{out}", stderr(&o));
    // The refused setting is reported as the window shows it, and the run went on.
    assert!(out.contains("volcast view: error:") && out.contains("step -1"), "{out}");
    assert!(out.contains("volcast view: frame 48x48"), "{out}");

    let f = saved(&saved_path);
    // The TF editor's rules: the added point took the curve's colour (0.5 grey), was dragged
    // to (0.55, 0.4) and recoloured; the first point's opacity moved to 0.05 (its s stays 0:
    // it cannot pass its left end); the last point was deleted.
    assert_eq!(f.transfer.as_ref().unwrap().points, vec![[0.0, 0.0, 0.0, 0.0, 0.05], [0.55, 0.9, 0.2, 0.1, 0.4]], "saved TF");
    let r = f.render.as_ref().unwrap();
    assert_eq!(r.skip, Some(volcast::scene::SkipMode::Block), "K moves ert to block");
    assert_eq!(r.step, Some(0.75), "the valid step was kept, the invalid one refused");
    // The printed camera is the saved one.
    let printed: toml::Value = toml::from_str(&out[out.find("[camera]").expect("print-camera")..]).unwrap();
    let cam = f.camera.as_ref().unwrap();
    assert_eq!(printed["camera"]["eye"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect::<Vec<_>>(), cam.eye);

    // `volcast render` of the saved scene reproduces the screenshot exactly...
    let rendered = d.path().join("rendered.png");
    render(&saved_path, &rendered);
    let (levels, _) = png_diff(&shot, &rendered);
    assert!(levels <= VIEWER_SAVED_SCENE_PNG_LEVELS, "saved scene renders {levels} levels off the viewer's screenshot");
    // ...and the gestures changed the picture (a saved file ignoring them would fail here).
    let original = d.path().join("original.png");
    render(&scene, &original);
    let (levels, frac) = png_diff(&shot, &original);
    assert!(levels > 10 && frac > 0.1, "the edits left the image as loaded ({levels} levels, {frac})");
}

#[test]
fn view_script_skip_mode_change_leaves_the_image_identical() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let script = d.path().join("s.script");
    let shots: Vec<_> = (0..3).map(|i| d.path().join(format!("k{i}.png"))).collect();
    let body = format!(
        "orbit -30 10\nscreenshot {}\nkey k\nscreenshot {}\nkey k\nkey k\nscreenshot {}\n",
        shots[0].display(),
        shots[1].display(),
        shots[2].display()
    );
    std::fs::write(&script, body).unwrap();
    let o = volcast(&["view", scene.to_str().unwrap(), "--script", script.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for s in &shots[1..] {
        let (levels, frac) = png_diff(&shots[0], s);
        assert!(
            levels <= VIEWER_SKIP_CHANGE_PNG_LEVELS && frac <= VIEWER_SKIP_CHANGE_PNG_FRACTION,
            "{}: {levels} levels at {frac} of the pixels",
            s.display()
        );
    }
}

#[test]
fn view_reloads_a_watched_scene_and_reports_an_invalid_edit_without_closing() {
    use volcast::view::state::ViewState;
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let mut st = ViewState::load(&scene, Default::default(), None, None).unwrap();
    let touch = |text: &str, secs: u64| {
        std::fs::write(&scene, text).unwrap();
        // The watch compares modification times; make each edit's distinct.
        let t = std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_700_000_000 + secs);
        std::fs::File::options().write(true).open(&scene).unwrap().set_modified(t).unwrap();
    };
    assert!(!st.poll_file(), "unchanged file");
    touch(&SCENE.replace("skip = \"ert\"", "skip = \"bogus\""), 1);
    assert!(!st.poll_file());
    let e = st.error.clone().expect("the invalid edit is reported");
    assert!(e.contains("s.toml") && e.contains("bogus"), "{e}");
    assert_eq!(st.scene.skip, volcast::scene::SkipMode::Ert, "the scene stays as it was");
    touch(&SCENE.replace("skip = \"ert\"", "skip = \"nn-omni\""), 2);
    assert!(st.poll_file());
    assert!(st.error.is_none());
    assert_eq!(st.scene.skip, volcast::scene::SkipMode::NnOmni);
}

#[test]
fn view_refuses_a_cpu_backend_and_a_bad_script_line_by_name() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let o = volcast(&["view", scene.to_str().unwrap(), "--backend", "cpu"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--backend wgpu or fragment"), "{}", stderr(&o));
    let script = d.path().join("bad.script");
    std::fs::write(&script, "orbit 1 2\nwiggle 3\n").unwrap();
    let o = volcast(&["view", scene.to_str().unwrap(), "--script", script.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("bad.script:2") && stderr(&o).contains("wiggle"), "{}", stderr(&o));
}
