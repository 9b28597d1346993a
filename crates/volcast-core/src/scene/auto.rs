//! The automatic scene: what a command renders when it is given a volume file or folder where
//! it takes a scene (`volcast render scan.nii.gz`). Window, transfer function, camera and image
//! size are chosen from the volume by the rules of docs/AUTO_SCENE.md; everything else is the
//! scene file's defaults. The result is a `SceneFile`, so that `--save-scene` writes exactly
//! what was rendered and the user goes on from a file that states every choice.

use super::lighting::{IsoSection, ShadingSection};
use super::{CameraSection, ImageSection, Mode, RenderSection, SceneFile, TransferSection, VolumeSection};
use crate::error::{Error, Result};
use crate::volume::{Volume, Window};
use glam::DVec3;
use std::path::Path;

/// The image size of an automatic scene when the command gives no `--size`.
pub const AUTO_SIZE: [u32; 2] = [512, 512];
/// Equal bins over the data's [min, max] from which the percentile window is read.
pub const WINDOW_BINS: usize = 4096;
/// The fraction of voxels the percentile window leaves below and above it (0.5 % each side).
pub const WINDOW_TAIL: f64 = 0.005;
/// Bins of `s` over [0, 1] from which the TF threshold and the iso value are placed.
pub const TF_BINS: usize = 256;
/// Vertical field of view of the automatic camera, degrees.
pub const CAMERA_FOV_DEG: f64 = 30.0;
/// The fraction of the image's half width and half height that the box's farthest corner
/// reaches: the box framed with a margin.
pub const FRAME_FILL: f64 = 0.9;
/// A box whose shortest side is under this fraction of its longest is a slab (a single slice, a
/// thin stack), viewed face-on rather than from the default direction.
pub const SLAB_FRACTION: f64 = 0.25;
/// The automatic ramp's opacity at `s = 1`: material at `s = 1` through this fraction of the
/// box's longest side reaches `RAMP_OPACITY` (so a larger volume gets a smaller per-voxel `a`).
pub const RAMP_DEPTH_FRACTION: f64 = 0.25;
pub const RAMP_OPACITY: f64 = 0.95;
/// The window of the CT presets, Hounsfield units: the 12-bit CT range.
pub const CT_WINDOW: [f64; 2] = [-1024.0, 3071.0];

/// A named TF (and mode) for `--preset` (docs/AUTO_SCENE.md lists each one's points).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
pub enum Preset {
    /// CT in Hounsfield units: bone, lit.
    CtBone,
    /// CT in Hounsfield units: skin, muscle and bone, lit.
    CtSoftTissue,
    /// MR or any modality: the automatic ramp, lit.
    MrDefault,
    /// Maximum intensity projection with a grey ramp.
    Mip,
    /// An iso-surface at the histogram's first major valley-to-peak crossing.
    Iso,
}

impl Preset {
    pub fn name(self) -> &'static str {
        self.into()
    }
}

/// A CT preset's points `[HU, r, g, b, a]` and the lowest value it shows.
fn ct_points(p: Preset) -> (&'static [[f64; 5]], f64) {
    const BONE: [[f64; 5]; 6] = [
        [-1024.0, 0.55, 0.25, 0.15, 0.0],
        [150.0, 0.55, 0.25, 0.15, 0.0],
        [300.0, 0.85, 0.6, 0.4, 0.25],
        [600.0, 0.95, 0.85, 0.7, 0.6],
        [1500.0, 1.0, 0.98, 0.95, 0.8],
        [3071.0, 1.0, 1.0, 1.0, 0.9],
    ];
    const SOFT: [[f64; 5]; 7] = [
        [-1024.0, 0.6, 0.3, 0.25, 0.0],
        [-300.0, 0.6, 0.3, 0.25, 0.0],
        [-80.0, 0.8, 0.5, 0.4, 0.04],
        [60.0, 0.85, 0.35, 0.3, 0.12],
        [300.0, 0.95, 0.85, 0.75, 0.25],
        [1000.0, 1.0, 1.0, 0.95, 0.6],
        [3071.0, 1.0, 1.0, 1.0, 0.7],
    ];
    match p {
        Preset::CtBone => (&BONE, 150.0),
        _ => (&SOFT, -300.0),
    }
}

/// The automatic scene and, for messages and the saved file's header, what each choice came from.
#[derive(Debug, Clone)]
pub struct AutoScene {
    pub file: SceneFile,
    pub notes: Vec<String>,
}

/// The automatic scene of `vol`, loaded from `path` (written into the scene as it is given).
pub fn scene_file(vol: &Volume, path: &Path, preset: Option<Preset>, size: Option<[u32; 2]>) -> Result<AutoScene> {
    let mut notes = Vec::new();
    let is_ct = matches!(preset, Some(Preset::CtBone | Preset::CtSoftTissue));
    let window = if is_ct {
        notes.push(format!("window {} .. {} HU (the CT presets' range)", CT_WINDOW[0], CT_WINDOW[1]));
        Window { lo: CT_WINDOW[0], hi: CT_WINDOW[1] }
    } else {
        let (w, why) = window(vol);
        notes.push(format!("window {} .. {} ({why})", w.lo, w.hi));
        w
    };
    let hist = vol.histogram(window, TF_BINS);
    let [w, h] = size.unwrap_or(AUTO_SIZE);
    let mut render = RenderSection::default();
    let mut shading = None;
    let mut iso = Vec::new();
    let points: Vec<[f64; 5]> = match preset {
        Some(p @ (Preset::CtBone | Preset::CtSoftTissue)) => {
            let (pts, visible_from) = ct_points(p);
            if vol.range[1] <= visible_from {
                return Err(Error::Scene(format!(
                    "--preset {} places its TF in Hounsfield units and shows values above {visible_from} HU; {}'s values run \
                     {} .. {}, none of them shown: use --preset mr-default, or no preset for the automatic ramp",
                    p.name(),
                    vol.name,
                    vol.range[0],
                    vol.range[1]
                )));
            }
            shading = Some(lit());
            notes.push(format!("TF: preset {} (lit)", p.name()));
            pts.iter().map(|q| [window.normalize(q[0]), q[1], q[2], q[3], q[4]]).collect()
        }
        Some(Preset::Mip) => {
            render.mode = Some(Mode::Mip);
            notes.push("TF: preset mip (a grey ramp; the maximum along each ray)".into());
            vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]
        }
        Some(Preset::Iso) => {
            let v = iso_value(&hist);
            render.mode = Some(Mode::Iso);
            iso.push(IsoSection { value: Some(v), color: Some([0.9, 0.82, 0.7]), opacity: Some(1.0) });
            notes.push(format!("iso-surface at s = {v} (the histogram's first valley-to-peak crossing)"));
            vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]
        }
        Some(Preset::MrDefault) | None => {
            let t = otsu(&hist);
            let a = ramp_opacity(vol);
            let lit_ramp = preset == Some(Preset::MrDefault);
            if lit_ramp {
                shading = Some(lit());
            }
            notes.push(format!(
                "TF: {} ramp from s = {t} (Otsu's threshold of the histogram) to opacity {a:.4} at s = 1",
                if lit_ramp { "preset mr-default, a lit" } else { "the automatic" }
            ));
            ramp(t, a, lit_ramp)
        }
    };
    let (cam, from) = camera(vol, w, h);
    notes.push(format!("camera from {from}, the whole box framed"));
    let file = SceneFile {
        volume: VolumeSection { path: Some(path.to_path_buf()), window: Some([window.lo, window.hi]), ..Default::default() },
        transfer: Some(TransferSection { points }),
        camera: Some(cam),
        image: Some(ImageSection { size: Some([w, h]), background: None }),
        render: Some(render),
        shading,
        iso,
        ..Default::default()
    };
    Ok(AutoScene { file, notes })
}

fn lit() -> ShadingSection {
    ShadingSection { ambient: None, diffuse: None, specular: None, shininess: None, gradient: None }
}

/// The ramp: transparent up to `t`, then opacity rising linearly to `a` at `s = 1` through a
/// warm colour map (a cooler, skin-like one for the lit mr-default).
fn ramp(t: f64, a: f64, skin: bool) -> Vec<[f64; 5]> {
    let (c0, c1, c2) = if skin {
        ([0.6, 0.4, 0.35], [0.9, 0.75, 0.65], [1.0, 0.95, 0.9])
    } else {
        ([0.55, 0.25, 0.15], [0.95, 0.65, 0.4], [1.0, 0.98, 0.92])
    };
    let mid = t + 0.5 * (1.0 - t);
    vec![
        [0.0, c0[0], c0[1], c0[2], 0.0],
        [t, c0[0], c0[1], c0[2], 0.0],
        [mid, c1[0], c1[1], c1[2], 0.5 * a],
        [1.0, c2[0], c2[1], c2[2], a],
    ]
}

/// `a` such that a slab of `RAMP_DEPTH_FRACTION` of the box's longest side reaches
/// `RAMP_OPACITY`: `1 - (1 - RAMP_OPACITY)^(1 / (RAMP_DEPTH_FRACTION D))`, D the longest side
/// in reference lengths (model section 3); at most 0.9.
pub fn ramp_opacity(vol: &Volume) -> f64 {
    let depth = RAMP_DEPTH_FRACTION / vol.reference_length();
    (1.0 - (1.0 - RAMP_OPACITY).powf(1.0 / depth.max(1.0))).min(0.9)
}

/// The window of an automatic scene and where it came from: the file's display window (DICOM
/// Window Center/Width), else the percentile window.
pub fn window(vol: &Volume) -> (Window, String) {
    match vol.display_window {
        Some(w) if w.is_valid() => (w, "the file's Window Center/Width".into()),
        _ => {
            (percentile_window(vol), format!("the data's {} - {} percentiles", 100.0 * WINDOW_TAIL, 100.0 * (1.0 - WINDOW_TAIL)))
        }
    }
}

/// The 0.5 - 99.5 percentile window from a `WINDOW_BINS`-bin histogram over the data's [min,
/// max]: `lo` the lower edge of the bin where the count from below first exceeds `WINDOW_TAIL
/// N`, `hi` the upper edge of the bin where it first reaches `(1 - WINDOW_TAIL) N` (so the window
/// holds the percentile range, to one bin). Where they meet (a volume of one value or two), the
/// data's range; a constant volume `v` gets [v - 1, v], every voxel at s = 1.
pub fn percentile_window(vol: &Volume) -> Window {
    let [min, max] = vol.range;
    if max <= min {
        return Window { lo: min - 1.0, hi: min };
    }
    let range = Window { lo: min, hi: max };
    let hist = vol.histogram(range, WINDOW_BINS);
    let n: u64 = hist.iter().sum();
    let edge = |b: usize| min + (max - min) * b as f64 / WINDOW_BINS as f64;
    let (low_count, high_count) = (WINDOW_TAIL * n as f64, (1.0 - WINDOW_TAIL) * n as f64);
    let mut cum = 0u64;
    let (mut lo, mut hi) = (None, None);
    for (b, &c) in hist.iter().enumerate() {
        cum += c;
        if lo.is_none() && cum as f64 > low_count {
            lo = Some(edge(b));
        }
        if hi.is_none() && cum as f64 >= high_count {
            hi = Some(if b + 1 == WINDOW_BINS { max } else { edge(b + 1) });
        }
    }
    match (lo, hi) {
        (Some(lo), Some(hi)) if hi > lo => Window { lo, hi },
        _ => range,
    }
}

/// Otsu's threshold of a histogram of `s` (the bin edge that maximises the between-class
/// variance of the two sides), as `s`; 0.5 for a histogram of one bin's worth of voxels.
pub fn otsu(hist: &[u64]) -> f64 {
    let bins = hist.len();
    let total: f64 = hist.iter().map(|&c| c as f64).sum();
    let sum: f64 = hist.iter().enumerate().map(|(i, &c)| i as f64 * c as f64).sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    let (mut best, mut best_edge) = (-1.0, None);
    for (i, &c) in hist.iter().enumerate().take(bins.saturating_sub(1)) {
        w0 += c as f64;
        sum0 += i as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let d = sum0 / w0 - (sum - sum0) / w1;
        let between = w0 * w1 * d * d;
        if between > best {
            best = between;
            best_edge = Some(i + 1);
        }
    }
    best_edge.map_or(0.5, |e| e as f64 / bins as f64)
}

/// The iso preset's value: on the histogram of `s` (counts as `ln(1 + n)`, smoothed over 5
/// bins), after the first peak, the first valley followed by a rise of at least a tenth of the
/// histogram's span (a major peak); the value is where the rise from that valley first reaches
/// halfway to the peak's height (a bin's centre). Otsu's threshold where there is no such valley.
pub fn iso_value(hist: &[u64]) -> f64 {
    let n = hist.len();
    let raw: Vec<f64> = hist.iter().map(|&c| (c as f64).ln_1p()).collect();
    let l: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(2), (i + 3).min(n));
            raw[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect();
    let (lmin, lmax) = l.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let major = 0.1 * (lmax - lmin);
    if major <= 0.0 {
        return otsu(hist);
    }
    // Past the first peak: climb while the histogram rises.
    let mut i = 0;
    while i + 1 < n && l[i + 1] >= l[i] {
        i += 1;
    }
    // The valley: the lowest point before the histogram rises by `major` above it.
    let mut valley = i;
    for j in i..n {
        if l[j] < l[valley] {
            valley = j;
        }
        if l[j] >= l[valley] + major {
            // The peak: the highest point until the histogram falls by `major` below it.
            let mut peak = j;
            for k in j..n {
                if l[k] > l[peak] {
                    peak = k;
                }
                if l[k] <= l[peak] - major {
                    break;
                }
            }
            let half = 0.5 * (l[valley] + l[peak]);
            let c = (valley..=peak).find(|&k| l[k] >= half).unwrap_or(peak);
            return (c as f64 + 0.5) / n as f64;
        }
    }
    otsu(hist)
}

/// The camera: looking at the box's centre, from anterior with superior up where the file gives
/// the patient orientation, else from +x+y+z with +z up; a slab (one side under `SLAB_FRACTION`
/// of the longest) face-on instead. The eye at the nearest distance where every corner of the
/// box lies within `FRAME_FILL` of the image's half width and half height.
pub fn camera(vol: &Volume, width: u32, height: u32) -> (CameraSection, String) {
    let (lo, hi) = vol.world_box();
    let extent = DVec3::from_array(hi) - DVec3::from_array(lo);
    let (dir, up, from) = match slab_axis(extent) {
        Some(a) => face_on(a, vol.patient_axes),
        None => match vol.patient_axes.and_then(|axes| patient_view(axes, DVec3::new(0.0, -1.0, 0.0), DVec3::Z)) {
            Some((d, u)) => (d, u, "anterior (the file's patient orientation), superior up".to_string()),
            None => (DVec3::ONE.normalize(), DVec3::Z, "+x+y+z, +z up".to_string()),
        },
    };
    let tan_v = (0.5 * CAMERA_FOV_DEG).to_radians().tan();
    let tan_h = tan_v * width as f64 / height.max(1) as f64;
    // The basis `Camera::basis` derives: forward -dir, right f x up, up r x f.
    let f = -dir;
    let r = f.cross(up).normalize();
    let u = r.cross(f);
    // A corner p is inside the image when |p.r| <= FRAME_FILL tan_h (D - p.dir), the same for u:
    // the nearest D that holds for all eight.
    let distance = (0..8)
        .map(|c| {
            let p = DVec3::from_array(std::array::from_fn(|a| if c >> a & 1 == 1 { hi[a] } else { lo[a] }));
            p.dot(dir) + (p.dot(r).abs() / tan_h).max(p.dot(u).abs() / tan_v) / FRAME_FILL
        })
        .fold(0.0, f64::max);
    let cam = CameraSection {
        eye: (dir * distance).to_array(),
        target: Some([0.0; 3]),
        up: Some(up.to_array()),
        fov: Some(CAMERA_FOV_DEG),
        projection: None,
        half_height: None,
    };
    (cam, from)
}

/// The thin axis of a slab: the one whose extent is under `SLAB_FRACTION` of the longest.
fn slab_axis(extent: DVec3) -> Option<usize> {
    let e = extent.to_array();
    let (thin, _) = e.iter().enumerate().fold((0, f64::INFINITY), |b, (a, &v)| if v < b.1 { (a, v) } else { b });
    (e[thin] < SLAB_FRACTION * extent.max_element()).then_some(thin)
}

/// A slab viewed face-on along its thin axis `a`. With the patient orientation, as a reader
/// reads the slice: axial from inferior with anterior up, coronal from anterior with superior
/// up, sagittal from the patient's left with superior up (whichever patient axis lies nearest
/// the thin axis). Without it, from `+a`, with `+z` up (`+y` for a slab thin in z).
fn face_on(a: usize, axes: Option<[[f64; 3]; 3]>) -> (DVec3, DVec3, String) {
    if let Some(axes) = axes {
        let normal = DVec3::from_array(axes[a]);
        let nearest = (0..3).max_by(|&x, &y| normal[x].abs().total_cmp(&normal[y].abs())).unwrap_or(2);
        let (eye, up, name) = match nearest {
            2 => (DVec3::new(0.0, 0.0, -1.0), DVec3::new(0.0, -1.0, 0.0), "an axial slab: from inferior, anterior up"),
            1 => (DVec3::new(0.0, -1.0, 0.0), DVec3::Z, "a coronal slab: from anterior, superior up"),
            _ => (DVec3::X, DVec3::Z, "a sagittal slab: from the patient's left, superior up"),
        };
        if let Some((d, u)) = patient_view(axes, eye, up) {
            return (d, u, format!("{name} (the file's patient orientation)"));
        }
    }
    let mut dir = DVec3::ZERO;
    dir[a] = 1.0;
    let up = if a == 2 { DVec3::Y } else { DVec3::Z };
    let axis = ["x", "y", "z"][a];
    (dir, up, format!("+{axis}, face-on (a slab thin in {axis}), +{} up", if a == 2 { "y" } else { "z" }))
}

/// Patient directions `eye` and `up` (LPS) in world coordinates, whose axes are the index axes:
/// component `a` of a patient direction is its dot product with axis `a`'s direction. None where
/// they are degenerate (an axis set that does not span the two).
fn patient_view(axes: [[f64; 3]; 3], eye: DVec3, up: DVec3) -> Option<(DVec3, DVec3)> {
    let world = |p: DVec3| DVec3::new(p.dot(axes[0].into()), p.dot(axes[1].into()), p.dot(axes[2].into()));
    let (d, u) = (world(eye), world(up));
    let ok = d.length() > 0.5 && u.length() > 0.5 && d.normalize().cross(u.normalize()).length() > 0.1;
    ok.then(|| (d.normalize(), u.normalize()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_boxes_between_them() {
        let mut h = vec![0u64; 256];
        h[10..20].iter_mut().for_each(|c| *c = 1000);
        h[200..220].iter_mut().for_each(|c| *c = 100);
        let t = otsu(&h);
        assert!((20.0 / 256.0..=200.0 / 256.0).contains(&t), "{t}");
    }

    #[test]
    fn iso_value_is_on_the_rise_to_the_second_peak() {
        // Background peak at bins 0-9, valley 10-99, tissue peak 100-139.
        let mut h = vec![1u64; 256];
        h[0..10].iter_mut().for_each(|c| *c = 100_000);
        h[100..140].iter_mut().for_each(|c| *c = 5_000);
        let v = iso_value(&h);
        // The smoothing spreads the rise over bins 98..102; halfway is reached within it.
        assert!((96.0 / 256.0..=103.0 / 256.0).contains(&v), "{v}");
    }
}
