//! The real window: `volcast view` under Xvfb (lavapipe presents through X11), driven by
//! xdotool's XTEST input as a person would: a drag, a wheel step, S, K (the next skip mode), S,
//! F12, Ctrl+S, Ctrl+Q. The screenshots must equal `volcast render` of the saved scene, the
//! skip-mode change must leave the image as it was, and closing must exit 0.
//!
//! Needs Xvfb and xdotool (.ci/run installs them): under CI their absence fails the test, else
//! it is skipped with a message. `VOLCAST_README_SHOT=1` copies the F12 window PNG to
//! docs/images/viewer.png (the README's screenshot).

use super::super::common::tolerance::{
    VIEWER_SAVED_SCENE_PNG_LEVELS, VIEWER_SKIP_CHANGE_PNG_FRACTION, VIEWER_SKIP_CHANGE_PNG_LEVELS,
};
use super::{png_diff, render};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// Longest wait for one step of the window (the first frame includes lavapipe's pipeline
/// builds); not a timing assertion, only a bound on a hung run.
const STEP_TIMEOUT: Duration = Duration::from_secs(120);

fn have(tool: &str) -> bool {
    Command::new("sh").args(["-c", &format!("command -v {tool}")]).output().is_ok_and(|o| o.status.success())
}

/// Kills the child on drop (a failed assertion must not leave Xvfb or the viewer behind).
struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let o = Command::new("xdotool").args(args).env("DISPLAY", display).output().expect("run xdotool");
    assert!(o.status.success(), "xdotool {args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

/// Waits for a stdout line containing `what`; returns it.
fn wait_line(lines: &Receiver<String>, what: &str, log: &mut Vec<String>) -> String {
    let end = Instant::now() + STEP_TIMEOUT;
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match lines.recv_timeout(left) {
            Ok(l) => {
                log.push(l.clone());
                if l.contains(what) {
                    return l;
                }
            }
            Err(_) => break,
        }
    }
    panic!("no {what:?} from the viewer; it said:\n{}", log.join("\n"));
}

/// A free X display number (no lock file).
fn free_display() -> u32 {
    (90..190).find(|n| !Path::new(&format!("/tmp/.X{n}-lock")).exists()).expect("a free X display number")
}

#[test]
fn view_window_under_xvfb_drag_wheel_skip_key_and_screenshots_match_render() {
    if !(have("Xvfb") && have("xdotool")) {
        if std::env::var_os("CI").is_some() {
            panic!("CI is set but Xvfb or xdotool is missing (.ci/run installs xvfb and xdotool)");
        }
        eprintln!("skipping: Xvfb and xdotool are needed for the window test (apt-get install xvfb xdotool)");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("viewer.toml");
    std::fs::write(&scene, super::SCENE.replace("size = [48, 48]", "size = [128, 128]")).unwrap();
    let n = free_display();
    let display = format!(":{n}");
    let _xvfb = Kill(
        Command::new("Xvfb")
            .args([display.as_str(), "-screen", "0", "1024x768x24", "-nolisten", "tcp"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start Xvfb"),
    );
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let end = Instant::now() + Duration::from_secs(20);
    while !socket.exists() {
        assert!(Instant::now() < end, "Xvfb did not start on {display}");
        std::thread::sleep(Duration::from_millis(50));
    }
    let shots = d.path().join("shots");
    let saved = d.path().join("saved.toml");
    let mut viewer = Kill(
        Command::new(env!("CARGO_BIN_EXE_volcast"))
            .args(["view", scene.to_str().unwrap(), "--shots", shots.to_str().unwrap(), "--save-scene", saved.to_str().unwrap()])
            .arg("--print-camera")
            .env("DISPLAY", &display)
            .env_remove("WAYLAND_DISPLAY")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start volcast view"),
    );
    let (tx, lines) = channel();
    let out = viewer.0.stdout.take().unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    let err = viewer.0.stderr.take().unwrap();
    let err_log = std::thread::spawn(move || std::io::read_to_string(err).unwrap_or_default());
    let mut log = Vec::new();
    let first = wait_line(&lines, "first frame", &mut log);
    // "image at X,Y size WxH (window pixels)"
    let at = first.split("image at ").nth(1).unwrap();
    let nums: Vec<f64> = at
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|s| !s.is_empty())
        .take(4)
        .map(|s| s.parse().unwrap())
        .collect();
    let (cx, cy) = ((nums[0] + nums[2] / 2.0) as i64, (nums[1] + nums[3] / 2.0) as i64);
    let win = xdotool(&display, &["search", "--sync", "--name", "volcast view"]);
    let win = win.lines().next().unwrap().to_string();
    let x = |v: &[&str]| xdotool(&display, v);
    let pause = || std::thread::sleep(Duration::from_millis(300));
    x(&["windowfocus", "--sync", &win]);
    // A drag over the image (orbit), then a wheel step (dolly).
    x(&["mousemove", "--window", &win, &cx.to_string(), &cy.to_string()]);
    pause();
    x(&["mousedown", "1"]);
    pause();
    x(&["mousemove", "--window", &win, &(cx + 20).to_string(), &(cy + 8).to_string()]);
    pause();
    x(&["mousemove", "--window", &win, &(cx + 40).to_string(), &(cy + 12).to_string()]);
    pause();
    x(&["mouseup", "1"]);
    pause();
    x(&["click", "4"]);
    pause();
    x(&["key", "s"]);
    let shot0 = wait_line(&lines, "screenshot", &mut log);
    x(&["key", "k"]);
    pause();
    x(&["key", "s"]);
    let shot1 = wait_line(&lines, "screenshot", &mut log);
    // Wait until the window shows the full-resolution frame after the skip change, for the
    // README's picture.
    std::thread::sleep(Duration::from_secs(2));
    x(&["key", "F12"]);
    let window_png = wait_line(&lines, "volcast view: window", &mut log);
    x(&["key", "ctrl+s"]);
    wait_line(&lines, "scene saved", &mut log);
    x(&["key", "ctrl+q"]);
    let end = Instant::now() + STEP_TIMEOUT;
    let status = loop {
        if let Some(s) = viewer.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "the viewer did not exit after Ctrl+Q");
        std::thread::sleep(Duration::from_millis(50));
    };
    // The rest of stdout (the printed camera): the reader ends at the pipe's end.
    while let Ok(l) = lines.recv_timeout(STEP_TIMEOUT) {
        log.push(l);
    }
    let stderr = err_log.join().unwrap();
    assert!(status.success(), "the viewer exited with {status}: {stderr}\n{}", log.join("\n"));

    let path_of = |line: &str| PathBuf::from(line.rsplit(' ').next().unwrap());
    let (shot0, shot1, window_png) = (path_of(&shot0), path_of(&shot1), path_of(&window_png));
    // The skip-mode change (K) left the image as it was.
    let (levels, frac) = png_diff(&shot0, &shot1);
    assert!(
        levels <= VIEWER_SKIP_CHANGE_PNG_LEVELS && frac <= VIEWER_SKIP_CHANGE_PNG_FRACTION,
        "K changed the image: {levels} levels at {frac} of the pixels"
    );
    let file: volcast::scene::SceneFile = toml::from_str(&std::fs::read_to_string(&saved).unwrap()).unwrap();
    assert_eq!(file.render.as_ref().unwrap().skip, Some(volcast::scene::SkipMode::Block), "K moved ert to block");
    // The camera the viewer printed on exit is the saved one, and the drag and wheel moved it.
    let all = log.join("\n");
    let printed: toml::Value = toml::from_str(&all[all.find("[camera]").expect("--print-camera output")..]).unwrap();
    let eye: Vec<f64> = printed["camera"]["eye"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    assert_eq!(eye, file.camera.as_ref().unwrap().eye);
    assert_ne!(eye, vec![1.2, 0.8, 1.6], "the drag and the wheel left the camera where it was");
    // The screenshot is what `volcast render` makes of the saved scene.
    let rendered = d.path().join("rendered.png");
    render(&saved, &rendered);
    let (levels, _) = png_diff(&shot1, &rendered);
    assert!(levels <= VIEWER_SAVED_SCENE_PNG_LEVELS, "render of the saved scene is {levels} levels off the screenshot");
    let w = image::open(&window_png).unwrap().to_rgba8();
    assert!(w.width() >= 128 + 300 && w.height() >= 128, "window PNG {}x{}", w.width(), w.height());
    if std::env::var_os("VOLCAST_README_SHOT").is_some() {
        let dest = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("docs/images/viewer.png");
        std::fs::copy(&window_png, &dest).unwrap();
        eprintln!("README screenshot written to {}", dest.display());
    }
}
