//! The viewer's keys, one table for the window and `--script` (README "volcast view").

use super::state::Input;
use super::tf_editor::{TfInput, DEFAULT_PICK};

/// The input a key gives: `key` is the key's lowercase name (`r`, `f12`, `delete`).
pub fn key_input(key: &str, ctrl: bool, shift: bool) -> Option<Input> {
    Some(match (key, ctrl) {
        ("s", true) => Input::SaveScene(None),
        ("q", true) => Input::Quit,
        (_, true) => return None,
        ("r", _) => Input::ResetCamera,
        ("x", _) => Input::AxisView { axis: 0, negative: shift },
        ("y", _) => Input::AxisView { axis: 1, negative: shift },
        ("z", _) => Input::AxisView { axis: 2, negative: shift },
        ("k", _) => Input::CycleSkip { forward: !shift },
        ("s", _) => Input::Screenshot(None),
        ("f12", _) => Input::WindowShot(None),
        ("delete" | "backspace", _) => Input::Tf(TfInput::DeleteSelected, DEFAULT_PICK),
        _ => return None,
    })
}

/// The keys `key_input` knows, for the help text and the side panel.
pub const KEY_HELP: &[(&str, &str)] = &[
    ("left drag", "orbit about the target"),
    ("middle / shift drag", "pan"),
    ("wheel", "dolly (into the volume too)"),
    ("R", "reset the camera to the scene file's"),
    ("X / Y / Z", "view along +x / +y / +z (shift: from the negative side)"),
    ("K / shift+K", "next / previous skip mode"),
    ("S", "screenshot PNG at full resolution"),
    ("Ctrl+S", "save the settings as a scene file"),
    ("F12", "PNG of the whole window"),
    ("Delete", "delete the selected TF point"),
    ("Ctrl+Q", "quit"),
];
