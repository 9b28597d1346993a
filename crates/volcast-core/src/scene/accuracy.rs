//! The accuracy options of `[render]` (docs/ACCURACY.md): how segments are integrated, whether
//! sample positions are jittered, and the precision the volume is stored in on the GPU.
//!
//! Each is a rule of the model as extended in docs/ACCURACY.md, evaluated by the CPU reference
//! in f64 and by every GPU backend in f32, so backends are checked against the reference under
//! the same setting; `volcast study` measures what each costs against a fine native reference.

use super::{Mode, Scene};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// How a segment's contribution is computed (docs/ACCURACY.md section 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
#[serde(rename_all = "lowercase")]
pub enum Integration {
    /// One sample at the segment's midpoint, opacity-corrected for its length (model 4).
    #[default]
    Midpoint,
    /// Pre-integrated TF (Engel, Kraus and Ertl 2001): s linear between the samples at the
    /// segment's two ends, the segment's colour and opacity integrated exactly for that s.
    Preintegrated,
}

impl Integration {
    pub const ALL: [Integration; 2] = [Integration::Midpoint, Integration::Preintegrated];
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// The stored precision is the volume's own property (volume/precision.rs); scenes name it.
pub use crate::volume::precision::Precision;

/// Jitter of sample positions (docs/ACCURACY.md section 3): each pixel's samples sit at
/// `ta + u (tb - ta)` of their segment `[ta, tb]` instead of its midpoint, with `u` in [0, 1)
/// from `jitter_u(px, py, seed)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Jitter {
    pub on: bool,
    pub seed: u32,
}

/// The stated integer hash of (pixel, seed): a 32-bit PCG output permutation (O'Neill's
/// `pcg_hash`, RXS-M-XS) of `px + 0x9E3779B9 * py + 0x85EBCA6B * seed` (wrapping). Twins:
/// `jitter_hash` in wgsl/common.wgsl and opencl/common.h, word for word.
pub fn jitter_hash(px: u32, py: u32, seed: u32) -> u32 {
    let x = px.wrapping_add(py.wrapping_mul(0x9E37_79B9)).wrapping_add(seed.wrapping_mul(0x85EB_CA6B));
    let state = x.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// The pixel's offset `u` in [0, 1): the hash's top 24 bits over 2^24, exact in f32 and f64,
/// so every backend places the samples at the same fraction of their segments.
pub fn jitter_u(px: u32, py: u32, seed: u32) -> f64 {
    (jitter_hash(px, py, seed) >> 8) as f64 / 16_777_216.0
}

/// Bisection steps an iso bracket may take: more than f64 can halve a step-wide bracket.
pub const MAX_ISO_REFINE: u32 = 64;

impl Scene {
    /// The scene with its volume stored at `p` (docs/ACCURACY.md 4): the volume replaced by
    /// its stored form and the window by the one that normalises it. `Native` changes nothing;
    /// a scene already stored at some precision is converted from that stored form.
    pub fn with_precision(mut self, p: Precision) -> Result<Scene> {
        if let Some((vol, window)) = crate::volume::precision::store(&self.volume, self.window, p)? {
            self.volume = Arc::new(vol);
            self.window = window;
        }
        self.precision = p;
        Ok(self)
    }

    /// The accuracy options against the mode and the scene's other features.
    pub(super) fn validate_accuracy(&self) -> Result<()> {
        if self.integration == Integration::Preintegrated {
            let why = if self.mode != Mode::Composite {
                Some(format!(
                    "mode {:?} (pre-integration integrates a segment's emission and absorption; use mode = \"composite\")",
                    self.mode.name()
                ))
            } else if self.has_geometry() {
                Some("[[mesh]] or [[clip]] (segments cut at layers are not pre-integrated yet)".to_string())
            } else if self.jitter.on {
                Some(
                    "jitter = true (pre-integration samples the segments' ends, which jitter would move; not combined yet)"
                        .to_string(),
                )
            } else if self.shading.is_some() {
                Some("[shading] (lit pre-integration needs the segment's gradient; not built yet)".to_string())
            } else {
                None
            };
            if let Some(why) = why {
                return Err(Error::Scene(format!("[render] integration = \"preintegrated\" with {why}")));
            }
        }
        match (self.iso_refine, self.mode) {
            (Some(_), m) if m != Mode::Iso => {
                return Err(Error::Scene(format!("[render] iso_refine needs mode = \"iso\" (mode is {:?})", m.name())))
            }
            (Some(n), _) if n > MAX_ISO_REFINE => {
                return Err(Error::Scene(format!("[render] iso_refine = {n}: at most {MAX_ISO_REFINE} bisection steps")))
            }
            _ => {}
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_u_is_in_the_unit_interval_and_depends_on_pixel_and_seed() {
        let mut seen = std::collections::HashSet::new();
        for py in 0..16 {
            for px in 0..16 {
                let u = jitter_u(px, py, 7);
                assert!((0.0..1.0).contains(&u));
                seen.insert(jitter_hash(px, py, 7));
            }
        }
        assert!(seen.len() > 250, "the hash repeats: {} distinct of 256", seen.len());
        assert_ne!(jitter_hash(3, 4, 0), jitter_hash(3, 4, 1));
        // Known answers from an independent (Python) evaluation of the stated hash.
        assert_eq!(jitter_hash(0, 0, 0), 0x07BB_2FE2);
        assert_eq!(jitter_hash(5, 9, 42), 0xF1EF_911E);
    }
}
