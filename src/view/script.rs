//! `volcast view --script FILE`: input events replayed through the viewer's own handler
//! (`ViewState::handle`) with no window, frames rendered by the same backend, then exit. For
//! tests and for reproducing a session.
//!
//! One command a line; `#` starts a comment. Pixel distances are the window's, TF positions
//! the editor's normalised (s, opacity):
//!
//! ```text
//! orbit DX DY            left drag by DX, DY pixels
//! pan DX DY [HEIGHT]     middle / shift drag (HEIGHT: image pixels, default the scene's)
//! dolly STEPS            wheel steps (positive: towards the target)
//! key NAME               r, x, y, z, shift+x, k, shift+k, s, ctrl+s, delete, ctrl+q
//! tf press S A | tf move S A | tf release | tf delete S A | tf delete-selected
//! tf color R G B | tf select INDEX
//! set NAME VALUE         a side-panel setting (mode, skip, step, tile, ambient, iso.0.value, ...)
//! render                 render a frame (prints its statistics)
//! screenshot [PATH]      S with an explicit file
//! save [PATH]            Ctrl+S with an explicit file
//! reload                 look at the scene file's modification time now (the window polls)
//! print-camera           the camera as a [camera] section
//! ```

use super::keys::key_input;
use super::state::{Input, Outcome, ViewState};
use super::tf_editor::{TfInput, DEFAULT_PICK};
use crate::backend::Backend;
use anyhow::{anyhow, bail, Context, Result};
use std::path::{Path, PathBuf};

/// One parsed line.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    Input(Input),
    Set(String, String),
    Render,
    Reload,
    PrintCamera,
}

/// Parses the script; errors name the file and line.
pub fn parse(path: &Path) -> Result<Vec<(usize, Command)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading the script {}", path.display()))?;
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let cmd = parse_line(line).with_context(|| format!("{}:{}: {line:?}", path.display(), i + 1))?;
        out.push((i + 1, cmd));
    }
    Ok(out)
}

fn parse_line(line: &str) -> Result<Command> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let nums = |from: usize, n: usize| -> Result<Vec<f64>> {
        let v: Vec<f64> = words[from..]
            .iter()
            .map(|w| w.parse::<f64>().map_err(|_| anyhow!("{w:?} is not a number")))
            .collect::<Result<_>>()?;
        if v.len() != n {
            bail!("expected {n} numbers, got {}", v.len());
        }
        Ok(v)
    };
    let path = |from: usize| words.get(from).map(PathBuf::from);
    Ok(match words[0] {
        "orbit" => {
            let v = nums(1, 2)?;
            Command::Input(Input::Orbit { dx: v[0], dy: v[1] })
        }
        "pan" => {
            let v = if words.len() == 4 { nums(1, 3)? } else { nums(1, 2)? };
            Command::Input(Input::Pan { dx: v[0], dy: v[1], height: v.get(2).copied().unwrap_or(0.0) })
        }
        "dolly" => Command::Input(Input::Dolly(nums(1, 1)?[0])),
        "key" => {
            let name = words.get(1).ok_or_else(|| anyhow!("key needs a name"))?.to_ascii_lowercase();
            let mut parts: Vec<&str> = name.split('+').collect();
            let key = parts.pop().unwrap_or("");
            let (ctrl, shift) = (parts.contains(&"ctrl"), parts.contains(&"shift"));
            Command::Input(key_input(key, ctrl, shift).ok_or_else(|| anyhow!("no viewer key {name:?} (README: volcast view)"))?)
        }
        "tf" => {
            let what = words.get(1).copied().unwrap_or("");
            let t = match what {
                "press" | "move" | "delete" => {
                    let v = nums(2, 2)?;
                    let (s, a) = (v[0], v[1]);
                    match what {
                        "press" => TfInput::Press { s, a },
                        "move" => TfInput::Move { s, a },
                        _ => TfInput::DeleteAt { s, a },
                    }
                }
                "release" => TfInput::Release,
                "delete-selected" => TfInput::DeleteSelected,
                "color" => {
                    let v = nums(2, 3)?;
                    TfInput::Color([v[0], v[1], v[2]])
                }
                "select" => TfInput::Select(words.get(2).and_then(|w| w.parse().ok()).ok_or_else(|| anyhow!("tf select INDEX"))?),
                other => bail!("tf {other:?}: press, move, release, delete, delete-selected, color or select"),
            };
            Command::Input(Input::Tf(t, DEFAULT_PICK))
        }
        "set" => match words.as_slice() {
            [_, name, value] => Command::Set(name.to_string(), value.to_string()),
            _ => bail!("set NAME VALUE"),
        },
        "render" => Command::Render,
        "screenshot" => Command::Input(Input::Screenshot(path(1))),
        "save" => Command::Input(Input::SaveScene(path(1))),
        "reload" => Command::Reload,
        "print-camera" => Command::PrintCamera,
        other => bail!("unknown command {other:?} (see `volcast view --help`)"),
    })
}

/// Replays `script` on `state`, rendering with `backend`. Every line the state reports an error
/// for prints it as `volcast view: error: ...` (as the window shows it) and goes on.
pub fn run(state: &mut ViewState, backend: &mut dyn Backend, script: &Path) -> Result<()> {
    let commands = parse(script)?;
    for (line, cmd) in commands {
        let before = state.error.clone();
        let outcome = match cmd {
            Command::Input(Input::Pan { dx, dy, height }) => {
                let height = if height > 0.0 { height } else { state.scene.height as f64 };
                state.handle(Input::Pan { dx, dy, height })
            }
            Command::Input(i) => state.handle(i),
            Command::Set(name, value) => {
                let mut s = state.settings();
                s.set(&name, &value).map_err(|e| anyhow!("{}:{line}: {e}", script.display()))?;
                state.handle(Input::Settings(Box::new(s)))
            }
            Command::Render => {
                let f = backend.render(&state.scene).with_context(|| format!("{}:{line}: render", script.display()))?;
                println!(
                    "volcast view: frame {}x{} samples {} terminated {}{}",
                    f.width,
                    f.height,
                    f.counters.samples,
                    f.counters.terminated,
                    f.gpu_time_ms.map(|t| format!(" gpu {t:.3} ms")).unwrap_or_default()
                );
                Outcome::Nothing
            }
            Command::Reload => {
                state.poll_file();
                Outcome::Nothing
            }
            Command::PrintCamera => {
                print!("{}", crate::scene::save::camera_toml(&state.scene.camera));
                Outcome::Nothing
            }
        };
        match outcome {
            Outcome::Screenshot(p) => {
                let f = backend.render(&state.scene).with_context(|| format!("{}:{line}: screenshot", script.display()))?;
                f.save_png(&p)?;
                println!("volcast view: screenshot {}", p.display());
            }
            Outcome::WindowShot(_) => println!("volcast view: {}:{line}: no window to capture in a script", script.display()),
            Outcome::Quit => break,
            Outcome::Nothing | Outcome::Changed => {}
        }
        if state.error != before {
            if let Some(e) = &state.error {
                println!("volcast view: error: {e}");
            }
        }
    }
    Ok(())
}
