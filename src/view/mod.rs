//! `volcast view`: an interactive window on the compute ray caster (or the fragment path) with
//! an egui side panel: camera gestures, render settings, a TF editor over the volume's
//! histogram, lighting and iso controls, and live GPU statistics. README "volcast view" has the
//! controls and the rules (the preview rule, the watch, what Ctrl+S writes).
//!
//! The window (app.rs, ui.rs) and `--script` (script.rs) feed one handler, `ViewState::handle`
//! (state.rs), so a script exercises what a user's input does, with no display.

pub mod app;
pub mod camera_control;
pub mod keys;
pub mod script;
pub mod settings;
pub mod state;
pub mod stats;
pub mod tf_editor;
pub mod ui;
pub mod worker;
