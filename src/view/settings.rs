//! The render settings the side panel edits (and a script's `set NAME VALUE`): a plain copy of
//! the scene's values, compared to tell an edit, and applied back with the mode's rules (a mode
//! that cannot be lit drops the lighting; iso mode gets a surface when it has none).

use crate::scene::{Filter, IsoSurface, Mode, NnBuild, Passes, Scene, Shading, SkipMode, Tile};

#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub mode: Mode,
    pub skip: SkipMode,
    pub passes: Passes,
    pub step: f64,
    pub termination: f64,
    pub filter: Filter,
    pub tile: Tile,
    pub samples_per_pass: u32,
    /// None: the backend decides by its device (`Scene::compaction_on`).
    pub compaction: Option<bool>,
    pub nn_build: NnBuild,
    pub background: [f64; 3],
    /// `[shading]` (composite: lit per sample when Some; iso: always Some).
    pub shading: Option<Shading>,
    pub iso: Vec<IsoSurface>,
}

/// The iso-surface a scene switched to iso mode gets when it has none: s = 0.5, white, opaque.
pub const DEFAULT_ISO: IsoSurface = IsoSurface { value: 0.5, color: [1.0; 3], opacity: 1.0 };

impl Settings {
    pub fn of(sc: &Scene) -> Settings {
        Settings {
            mode: sc.mode,
            skip: sc.skip,
            passes: sc.passes,
            step: sc.step,
            termination: sc.termination,
            filter: sc.filter,
            tile: sc.tile,
            samples_per_pass: sc.samples_per_pass,
            compaction: sc.compaction,
            nn_build: sc.nn_build,
            background: sc.background,
            shading: sc.shading,
            iso: sc.iso.clone(),
        }
    }

    /// Writes the settings into `sc`, with the mode's rules; `sc.validate()` judges the rest.
    pub fn apply(&self, sc: &mut Scene) {
        sc.mode = self.mode;
        sc.skip = self.skip;
        sc.passes = self.passes;
        sc.step = self.step;
        sc.termination = self.termination;
        sc.filter = self.filter;
        sc.tile = self.tile;
        sc.samples_per_pass = self.samples_per_pass;
        sc.compaction = self.compaction;
        sc.nn_build = self.nn_build;
        sc.background = self.background;
        sc.shading = self.shading;
        sc.iso = self.iso.clone();
        match self.mode {
            Mode::Mip | Mode::Xray => {
                sc.shading = None;
                sc.lights.clear();
            }
            Mode::Composite => {
                if sc.shading.is_none() {
                    sc.lights.clear();
                }
            }
            Mode::Iso => {
                sc.shading = Some(sc.shading.unwrap_or_default());
                if sc.iso.is_empty() {
                    sc.iso.push(DEFAULT_ISO);
                }
            }
        }
        if self.mode != Mode::Iso {
            sc.iso.clear();
        }
    }

    /// `set NAME VALUE` of a script: the names are the scene file's keys (`[render] skip`,
    /// `[shading] ambient`, `iso.0.value`, ...). Errors say what was wrong.
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        let num = || value.parse::<f64>().map_err(|_| format!("{name}: {value:?} is not a number"));
        let bad = |what: &str| format!("{name}: {value:?} is not {what}");
        match name {
            "mode" => self.mode = Mode::ALL.into_iter().find(|m| m.name() == value).ok_or_else(|| bad("a mode"))?,
            "skip" => self.skip = SkipMode::parse(value).ok_or_else(|| bad("a skip mode"))?,
            "passes" => {
                self.passes = match value {
                    "single" => Passes::Single,
                    "multi" => Passes::Multi,
                    _ => return Err(bad("single or multi")),
                }
            }
            "step" => self.step = num()?,
            "termination" => self.termination = num()?,
            "filter" => {
                self.filter = match value {
                    "hardware" => Filter::Hardware,
                    "exact" => Filter::Exact,
                    _ => return Err(bad("hardware or exact")),
                }
            }
            "tile" => self.tile = crate::scene::Tile::parse_arg(value)?,
            "samples_per_pass" => self.samples_per_pass = value.parse().map_err(|_| bad("a count"))?,
            "compaction" => {
                self.compaction = match value {
                    "auto" => None,
                    v => Some(v.parse().map_err(|_| bad("auto, true or false"))?),
                }
            }
            "lit" => {
                let on: bool = value.parse().map_err(|_| bad("true or false"))?;
                self.shading = if on { Some(self.shading.unwrap_or_default()) } else { None };
            }
            "ambient" | "diffuse" | "specular" | "shininess" => {
                let v = num()?;
                let s = self.shading.get_or_insert_with(Shading::default);
                match name {
                    "ambient" => s.ambient = v,
                    "diffuse" => s.diffuse = v,
                    "specular" => s.specular = v,
                    _ => s.shininess = v,
                }
            }
            _ => {
                // iso.K.value / iso.K.opacity
                let parts: Vec<&str> = name.split('.').collect();
                match parts.as_slice() {
                    ["iso", k, field] => {
                        let k: usize = k.parse().map_err(|_| format!("{name}: bad surface index"))?;
                        let surf = self.iso.get_mut(k).ok_or_else(|| format!("{name}: no iso-surface {k}"))?;
                        match *field {
                            "value" => surf.value = num()?,
                            "opacity" => surf.opacity = num()?,
                            _ => return Err(format!("{name}: iso fields are value and opacity")),
                        }
                    }
                    _ => {
                        return Err(format!(
                            "unknown setting {name:?}: mode, skip, passes, step, termination, filter, tile, samples_per_pass, \
                             compaction, lit, ambient, diffuse, specular, shininess, iso.K.value, iso.K.opacity"
                        ))
                    }
                }
            }
        }
        Ok(())
    }
}
