//! `volcast study`: what accuracy costs in time (docs/ACCURACY.md). The accuracy settings of a
//! scene (`Settings`), the axes that sweep them around the scene's own (`Axis`), and the plan
//! of configurations to measure: one axis varied at a time, plus the grids step x integration
//! and step x filter, deduplicated, each checked by `Scene::validate` (an option a scene cannot
//! take is skipped with the reason).
//!
//! The parts: `reference` (the fine CPU reference and its disk cache), `metrics` (error against
//! it), `pareto` (the front of time against RMSE), `run` (timing and error on a GPU backend).
//! The command line and its printing are `cli::study`.

pub mod metrics;
pub mod pareto;
pub mod reference;
pub mod run;

use crate::error::{Error, Result};
use crate::scene::{Filter, Gradient, Integration, Jitter, Mode, Precision, Scene, SceneFile};
use crate::volume::{Volume, Window};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

/// The steps the `step` axis sweeps, as factors of the scene's own step.
pub const STEP_FACTORS: [f64; 5] = [0.25, 0.5, 1.0, 2.0, 4.0];
/// The early-termination thresholds the `termination` axis sweeps.
pub const TERMINATIONS: [f64; 5] = [0.9, 0.95, 0.99, 0.999, 0.9999];
/// The TF table sizes the `tf_table` axis sweeps (crate::transfer::TF_TABLE_SIZES bounds them).
pub const TF_TABLES: [usize; 4] = [256, 1024, 4096, 16384];
/// The bisection steps per bracket the `refine` axis sweeps (iso scenes).
pub const REFINES: [u32; 5] = [2, 4, 8, 12, 20];
/// The default reference step, voxels: 10x finer than the default step.
pub const DEFAULT_REFERENCE_STEP: f64 = 0.05;

/// One axis of the study: which setting it sweeps, and over which values.
// Plain comments on the variants would not reach --help; doc comments do (clap lists them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Axis {
    /// [render] step: 0.25, 0.5, 1, 2 and 4 x the scene's step.
    Step,
    /// [render] filter: hardware (the texture unit's trilinear filter) and exact (eight loads in f32).
    Filter,
    /// [render] precision: the volume stored as native, u8, u16, f16 and f32.
    Precision,
    /// [render] integration: midpoint and preintegrated (composite scenes without geometry or lighting).
    Integration,
    /// [render] jitter: off and on (the scene's jitter_seed).
    Jitter,
    /// [render] termination: 0.9, 0.95, 0.99, 0.999 (the default) and 0.9999 (composite and iso scenes).
    Termination,
    /// [render] tf_table: 256, 1024, 4096 and 16384 entries (not iso scenes: they show no TF).
    #[value(name = "tf_table", alias = "tf-table")]
    TfTable,
    /// [shading] gradient: central and precomputed (lit scenes only).
    Gradient,
    /// [render] iso_refine: 2, 4, 8, 12 and 20 bisection steps (iso scenes only).
    Refine,
}

impl Axis {
    pub const ALL: [Axis; 9] = [
        Axis::Step,
        Axis::Filter,
        Axis::Precision,
        Axis::Integration,
        Axis::Jitter,
        Axis::Termination,
        Axis::TfTable,
        Axis::Gradient,
        Axis::Refine,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Axis::Step => "step",
            Axis::Filter => "filter",
            Axis::Precision => "precision",
            Axis::Integration => "integration",
            Axis::Jitter => "jitter",
            Axis::Termination => "termination",
            Axis::TfTable => "tf_table",
            Axis::Gradient => "gradient",
            Axis::Refine => "refine",
        }
    }

    /// The settings this axis sweeps around `base`, or why it does not apply to `scene`.
    pub fn variants(self, base: &Settings, scene: &Scene) -> std::result::Result<Vec<Settings>, String> {
        let with = |f: &dyn Fn(&mut Settings)| {
            let mut s = *base;
            f(&mut s);
            s
        };
        Ok(match self {
            Axis::Step => STEP_FACTORS.iter().map(|k| with(&|s| s.step = base.step * k)).collect(),
            Axis::Filter => [Filter::Hardware, Filter::Exact].iter().map(|&f| with(&|s| s.filter = f)).collect(),
            Axis::Precision => Precision::ALL.iter().map(|&p| with(&|s| s.precision = p)).collect(),
            Axis::Integration => Integration::ALL.iter().map(|&i| with(&|s| s.integration = i)).collect(),
            Axis::Jitter => [false, true].iter().map(|&on| with(&|s| s.jitter.on = on)).collect(),
            Axis::Termination => {
                if matches!(scene.mode, Mode::Mip | Mode::Xray) {
                    return Err(format!("mode {} has no early termination", scene.mode.name()));
                }
                TERMINATIONS.iter().map(|&t| with(&|s| s.termination = t)).collect()
            }
            Axis::TfTable => {
                if scene.mode == Mode::Iso {
                    return Err("an iso scene's colours come from its [[iso]] surfaces, not the TF table".into());
                }
                TF_TABLES.iter().map(|&n| with(&|s| s.tf_table = n)).collect()
            }
            Axis::Gradient => {
                if base.gradient.is_none() {
                    return Err("the scene is unlit (no [shading]): it takes no gradient".into());
                }
                [Gradient::Central, Gradient::Precomputed].iter().map(|&g| with(&|s| s.gradient = Some(g))).collect()
            }
            Axis::Refine => {
                if scene.mode != Mode::Iso {
                    return Err(format!("iso refinement needs mode = \"iso\" (mode is {})", scene.mode.name()));
                }
                REFINES.iter().map(|&n| with(&|s| s.iso_refine = Some(n))).collect()
            }
        })
    }
}

/// The accuracy settings of one configuration: what the study varies, each as `[render]` (or
/// `[shading]`) names it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    pub step: f64,
    pub filter: Filter,
    pub precision: Precision,
    pub integration: Integration,
    pub jitter: Jitter,
    pub termination: f64,
    pub tf_table: usize,
    /// None: the scene is unlit.
    pub gradient: Option<Gradient>,
    /// Iso scenes: bisection steps per bracket (None: the backends' default).
    pub iso_refine: Option<u32>,
}

impl Settings {
    /// The settings `scene` renders with, its volume stored at `precision` (the scene file's
    /// `[render] precision`, which `load_native` holds apart from the volume).
    pub fn of(scene: &Scene, precision: Precision) -> Settings {
        Settings {
            step: scene.step,
            filter: scene.filter,
            precision,
            integration: scene.integration,
            jitter: scene.jitter,
            termination: scene.termination,
            tf_table: scene.transfer.table_size(),
            gradient: scene.shading_in_force().map(|s| s.gradient),
            iso_refine: scene.iso_refine,
        }
    }

    /// `base` (the scene at native precision) with these settings, validated.
    pub fn apply(&self, base: &Scene, stored: &mut StoredVolumes) -> Result<Scene> {
        let mut s = base.clone();
        let (volume, window) = stored.get(base, self.precision)?;
        s.volume = volume;
        s.window = window;
        s.precision = self.precision;
        s.step = self.step;
        s.filter = self.filter;
        s.integration = self.integration;
        s.jitter = self.jitter;
        s.termination = self.termination;
        s.transfer = s.transfer.clone().with_table_size(self.tf_table)?;
        if let Some(g) = self.gradient {
            let mut sh = s.shading_in_force().unwrap_or_default();
            sh.gradient = g;
            s.shading = Some(sh);
        }
        s.iso_refine = self.iso_refine;
        s.validate()?;
        Ok(s)
    }

    /// `name=value` for every setting, in a fixed order (the CSV's columns hold them apart).
    pub fn fields(&self) -> Vec<(&'static str, String)> {
        let mut v = vec![
            ("step", fmt_num(self.step)),
            ("filter", filter_name(self.filter).to_string()),
            ("precision", self.precision.name().to_string()),
            ("integration", self.integration.name().to_string()),
            ("jitter", if self.jitter.on { format!("on(seed {})", self.jitter.seed) } else { "off".into() }),
            ("termination", fmt_num(self.termination)),
            ("tf_table", self.tf_table.to_string()),
        ];
        if let Some(g) = self.gradient {
            v.push(("gradient", g.name().to_string()));
        }
        v.push(("refine", self.iso_refine.map_or("default".into(), |n| n.to_string())));
        v
    }

    /// What differs from `default`, e.g. `step=0.25 integration=preintegrated`; `default` for it.
    pub fn label_against(&self, default: &Settings) -> String {
        let (a, b) = (self.fields(), default.fields());
        let diffs: Vec<String> = a.iter().zip(&b).filter(|(x, y)| x.1 != y.1).map(|(x, _)| format!("{}={}", x.0, x.1)).collect();
        if diffs.is_empty() {
            "default".into()
        } else {
            diffs.join(" ")
        }
    }
}

pub fn filter_name(f: Filter) -> &'static str {
    match f {
        Filter::Hardware => "hardware",
        Filter::Exact => "exact",
    }
}

/// A number as short as it reads exactly: 0.5, 0.125, 2.
pub fn fmt_num(v: f64) -> String {
    format!("{v}")
}

/// The volume of a scene at each precision, converted once from the native volume (never from
/// an already converted one) and shared by every configuration that stores it so: the GPU
/// backends keep an upload while the `Arc` is the same.
#[derive(Default)]
pub struct StoredVolumes {
    by_precision: HashMap<Precision, (Arc<Volume>, Window)>,
}

impl StoredVolumes {
    /// The volume and window of `base` (native) stored at `p`.
    pub fn get(&mut self, base: &Scene, p: Precision) -> Result<(Arc<Volume>, Window)> {
        if let Some(v) = self.by_precision.get(&p) {
            return Ok(v.clone());
        }
        let converted = base.clone().with_precision(p)?;
        let v = (converted.volume, converted.window);
        self.by_precision.insert(p, v.clone());
        Ok(v)
    }
}

/// A configuration to measure: its settings, the sweep that asked for it, whether it is the
/// scene's own.
#[derive(Debug, Clone)]
pub struct Planned {
    pub settings: Settings,
    /// `default`, an axis name, or a grid (`step x integration`).
    pub origin: String,
    pub is_default: bool,
    pub label: String,
}

/// The configurations to measure for `scene` (native) with defaults `default`, over `axes`:
/// the default first, each axis's values, then the grids step x integration and step x filter
/// (where both axes are asked for); duplicates are dropped (the first sweep to ask keeps the
/// row). Returns them with the notes on what was skipped and why.
pub fn plan(scene: &Scene, default: &Settings, axes: &[Axis], stored: &mut StoredVolumes) -> (Vec<Planned>, Vec<String>) {
    let mut want: Vec<(Settings, String)> = vec![(*default, "default".into())];
    let mut notes = Vec::new();
    for &axis in axes {
        match axis.variants(default, scene) {
            Ok(v) => want.extend(v.into_iter().map(|s| (s, axis.name().to_string()))),
            Err(why) => notes.push(format!("axis {} skipped: {why}", axis.name())),
        }
    }
    for (a, b) in [(Axis::Step, Axis::Integration), (Axis::Step, Axis::Filter)] {
        if !(axes.contains(&a) && axes.contains(&b)) {
            continue;
        }
        if let (Ok(steps), Ok(others)) = (a.variants(default, scene), b.variants(default, scene)) {
            for s in &steps {
                for o in &others {
                    let mut c = *o;
                    c.step = s.step;
                    want.push((c, format!("{} x {}", a.name(), b.name())));
                }
            }
        }
    }
    let mut out: Vec<Planned> = Vec::new();
    for (settings, origin) in want {
        if out.iter().any(|p| p.settings == settings) {
            continue;
        }
        let label = settings.label_against(default);
        match settings.apply(scene, stored) {
            Ok(_) => out.push(Planned { settings, is_default: origin == "default", origin, label }),
            Err(e) => notes.push(format!("{label} skipped: {}", crate::error::chain(&e))),
        }
    }
    (out, notes)
}

/// Loads a scene file as `Scene::from_file` does, but with the volume as loaded: the file's
/// `[render] precision` is returned apart (every configuration converts the native volume
/// itself, and the reference renders it native). Errors name the file as `from_file`'s do.
pub fn load_native(
    path: &Path,
    size: Option<(u32, u32)>,
    preset: Option<crate::scene::auto::Preset>,
) -> Result<(Scene, Precision)> {
    if !crate::scene::input::is_scene_path(path) {
        // A volume: its automatic scene sets no precision.
        let opts = crate::scene::input::InputOptions { preset, size: size.map(|(w, h)| [w, h]) };
        return Ok((crate::scene::input::load(path, &opts)?.scene, Precision::Native));
    }
    if preset.is_some() {
        return Err(Error::format(
            path,
            "--preset is for volume files and folders (an automatic scene); a scene file gives its own [transfer]",
        ));
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut file: SceneFile = toml::from_str(&text).map_err(|e| Error::format(path, format!("scene file: {e}")))?;
    let precision = file.render.as_mut().and_then(|r| r.precision.take()).unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut scene = file.resolve(dir).map_err(|e| crate::scene::in_scene(path, e))?;
    if let Some((w, h)) = size {
        scene.width = w;
        scene.height = h;
        scene.validate().map_err(|e| Error::InScene { scene: path.to_path_buf(), source: Box::new(e) })?;
    }
    Ok((scene, precision))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere() -> Scene {
        let mut s = Scene::new(crate::volume::procedural::phantom("sphere", [8; 3]).unwrap());
        s.width = 8;
        s.height = 8;
        s
    }

    #[test]
    fn plan_sweeps_each_axis_once_and_drops_duplicates() {
        let sc = sphere();
        let d = Settings::of(&sc, Precision::Native);
        let mut stored = StoredVolumes::default();
        let (p, notes) = plan(&sc, &d, &[Axis::Step, Axis::Filter], &mut stored);
        // default + 4 other steps + exact, then the step x filter grid adds 4 exact steps.
        assert_eq!(p.len(), 1 + 4 + 1 + 4, "{:?}", p.iter().map(|x| &x.label).collect::<Vec<_>>());
        assert!(p[0].is_default && p[0].label == "default");
        assert_eq!(p.iter().filter(|x| x.is_default).count(), 1);
        assert!(notes.is_empty(), "{notes:?}");
        let (_, notes) = plan(&sc, &d, &[Axis::Refine, Axis::Gradient], &mut stored);
        assert_eq!(notes.len(), 2, "{notes:?}");
    }
}
