//! Feature masks: where a reference shows a shadow and where it shows a caustic, and when a
//! run's images show them — Table 7.3's question, "how long until the shadow and the caustic
//! are both visible?", answered the same way for every method (the path tracer included).
//!
//! The criterion, written down:
//! - **Shadow mask** (`feature.shadow`): the fraction of a pixel's 2×2 sub-pixel primary rays whose
//!   first hit is diffuse or glossy, faces at least one light (unoccluded direct irradiance
//!   E₀ > 0), and loses at least a third of it to occluders (E < ⅔ E₀, shadow rays to 32
//!   stratified light samples; a third, so that with two equal lights the shadow of one
//!   counts). This is the geometric definition of a shadow, computed from the scene, and it does
//!   not depend on any render. Caustic pixels are taken out of it.
//! - **Caustic mask** (`feature.caustic`): pixels where, after a 3×3 box filter, the reference's
//!   `lpt.caustic` layer (`LS+[DG]S*E`: light focused by specular surfaces onto a diffuse one)
//!   carries at least a third of the pixel's luminance and at least a tenth of the image's mean
//!   luminance.
//! - A feature is **visible** in an image when its *feature error* — the mask-weighted mean of
//!   `|Y_b(I) − Y_b(R)| / (Y_b(R) + 0.01 Ȳ(R))`, Y_b the luminance after a Gaussian blur of
//!   σ = 2 px ([`BLUR_PASSES`] passes of the 3×3 binomial), Ȳ(R) the reference's mean luminance —
//!   is at most [`VISIBLE_ERROR`] = 0.1: the feature is where it is and as bright as it is, within
//!   10 %, at the scale of a few pixels. Not HDR-FLIP: per-pixel FLIP also counts the noise of
//!   both images, and in the dimly lit shadows of a 1024-spp reference that floor (≈ 0.13 on
//!   metal-ring) lies above any threshold that means "visible"; blurred, the reference's noise
//!   is a few per cent. The time until it is visible is the logged time
//!   of the first image from which on it stays visible (every later image, the final one
//!   included), so a noisy image that dips under once does not count. "Both" is the later of the
//!   two.
//!
//! `glimpse reference` writes the masks into the reference EXR; `render --reference` then logs
//! `shadow_error,caustic_error` per image and states the times in its summary, and `glimpse report`
//! tabulates them.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use crate::{
    image::luminance,
    render::accel::{Accel, offset_ray_origin},
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::lights::Lights,
    scene::{Scene, SurfaceKind},
};

/// The shadow mask's channel in a reference EXR (layer `feature`: not Nuke's reserved `mask`).
pub const SHADOW_CHANNEL: &str = "feature.shadow";
/// The caustic mask's channel in a reference EXR.
pub const CAUSTIC_CHANNEL: &str = "feature.caustic";
/// The light path type whose layer marks the caustic (the default set's `LS+[DG]S*E`).
pub const CAUSTIC_TYPE: &str = "caustic";
/// The feature error at or below which a feature counts as visible.
pub const VISIBLE_ERROR: f64 = 0.1;
/// Passes of the 3×3 binomial blur before the feature error (σ² = passes / 2: σ = 2 px).
pub const BLUR_PASSES: usize = 8;
/// The feature error's floor, as a fraction of the reference's mean luminance.
const ERROR_FLOOR: f32 = 0.01;
/// Stratified light samples per sub-pixel hit for the shadow mask.
const LIGHT_SAMPLES: usize = 32;
/// The fraction of E₀ below which a point is in shadow.
const SHADOW_FRACTION: f32 = 2.0 / 3.0;
/// The caustic's minimum share of a pixel's luminance.
const CAUSTIC_SHARE: f32 = 1.0 / 3.0;
/// The caustic's minimum luminance, as a fraction of the image's mean luminance.
const CAUSTIC_LEVEL: f32 = 0.1;

/// The features a reference marks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    Shadow,
    Caustic,
}

impl Feature {
    pub const ALL: [Feature; 2] = [Feature::Shadow, Feature::Caustic];

    pub fn name(self) -> &'static str {
        match self {
            Feature::Shadow => "shadow",
            Feature::Caustic => "caustic",
        }
    }

    /// Its reference EXR channel.
    pub fn channel(self) -> &'static str {
        match self {
            Feature::Shadow => SHADOW_CHANNEL,
            Feature::Caustic => CAUSTIC_CHANNEL,
        }
    }

    /// The channel references written before the rename have it in (`mask.shadow`,
    /// `mask.caustic`: the layer Nuke reserves for its own mask).
    pub fn old_channel(self) -> &'static str {
        match self {
            Feature::Shadow => "mask.shadow",
            Feature::Caustic => "mask.caustic",
        }
    }

    /// Its mask in a reference: the [`channel`](Self::channel), else the
    /// [`old_channel`](Self::old_channel) of an older reference.
    pub fn mask(self, img: &crate::image::ChannelImage) -> Option<&[f32]> {
        img.channel(self.channel())
            .or_else(|| img.channel(self.old_channel()))
    }

    /// Whether `name` is one of the reference's mask channels, under its name or its old one
    /// (recomputed, never averaged).
    pub fn is_mask_channel(name: &str) -> bool {
        Self::ALL
            .iter()
            .any(|f| f.channel() == name || f.old_channel() == name)
    }

    /// Its column in the CSV log.
    pub fn column(self) -> &'static str {
        match self {
            Feature::Shadow => "shadow_error",
            Feature::Caustic => "caustic_error",
        }
    }
}

/// The shadow mask of `scene` seen by `camera` (row-major, values in [0, 1]).
pub fn shadow_mask(
    scene: &Scene,
    accel: &Accel,
    lights: &Lights,
    camera: &RasterCamera,
) -> Vec<f32> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            let mut shadowed = 0u32;
            for s in 0..4 {
                let offset = Vec2::new(0.25 + 0.5 * (s % 2) as f32, 0.25 + 0.5 * (s / 2) as f32);
                if in_shadow(scene, accel, lights, camera, x, y, offset) {
                    shadowed += 1;
                }
            }
            shadowed as f32 / 4.0
        })
        .collect()
}

/// Whether the primary hit through `(x, y) + offset` is a diffuse or glossy point that faces a
/// light and receives less than [`SHADOW_FRACTION`] of its unoccluded direct irradiance.
fn in_shadow(
    scene: &Scene,
    accel: &Accel,
    lights: &Lights,
    camera: &RasterCamera,
    x: u32,
    y: u32,
    offset: Vec2,
) -> bool {
    let dir = camera.ray_direction(x, y, offset);
    let Some(hit) = accel.intersect(camera.origin, dir, f32::INFINITY) else {
        return false;
    };
    let sp = SurfacePoint::from_hit(scene, &hit, camera.origin, dir);
    let material = &scene.materials[sp.material as usize];
    if material.is_emitter() || material.bsdf.kind() == SurfaceKind::Specular {
        return false;
    }
    // The side the camera sees.
    let n = if sp.ns.dot(dir) < 0.0 { sp.ns } else { -sp.ns };
    let origin = offset_ray_origin(sp.p, if sp.ng.dot(n) > 0.0 { sp.ng } else { -sp.ng });
    let (mut e0, mut e) = (0.0f32, 0.0f32);
    for j in 0..LIGHT_SAMPLES {
        // Stratified light choice and a 2D R2 point on it: deterministic, one per stratum.
        let u_pick = (j as f32 + 0.5) / LIGHT_SAMPLES as f32;
        let u = Vec2::new(
            (0.5 + j as f32 * 0.754_877_7).fract(),
            (0.5 + j as f32 * 0.569_840_3).fract(),
        );
        let Some(ls) = lights.sample(scene, sp.p, u_pick, u) else {
            continue;
        };
        let cos = n.dot(ls.wi);
        if cos <= 0.0 || ls.pdf <= 0.0 {
            continue;
        }
        let contribution = luminance(ls.li) * cos / ls.pdf;
        if !contribution.is_finite() {
            continue;
        }
        e0 += contribution;
        if !accel.occluded(origin, ls.wi, ls.distance * (1.0 - 1e-4)) {
            e += contribution;
        }
    }
    e0 > 0.0 && e < SHADOW_FRACTION * e0
}

/// The caustic mask from a reference's total image and its caustic layer (row-major).
pub fn caustic_mask(width: usize, height: usize, total: &[Vec3], caustic: &[Vec3]) -> Vec<f32> {
    let y_total: Vec<f32> = total.iter().map(|c| luminance(*c).max(0.0)).collect();
    let y_caustic: Vec<f32> = caustic.iter().map(|c| luminance(*c).max(0.0)).collect();
    let finite_mean = |v: &[f32]| {
        let (s, n) = v
            .iter()
            .filter(|x| x.is_finite())
            .fold((0.0f64, 0usize), |(s, n), &x| (s + f64::from(x), n + 1));
        if n == 0 { 0.0 } else { (s / n as f64) as f32 }
    };
    let level = CAUSTIC_LEVEL * finite_mean(&y_total);
    let box3 = |v: &[f32]| -> Vec<f32> {
        (0..width * height)
            .map(|i| {
                let (x, y) = (i % width, i / width);
                let (mut s, mut n) = (0.0f32, 0u32);
                for yy in y.saturating_sub(1)..(y + 2).min(height) {
                    for xx in x.saturating_sub(1)..(x + 2).min(width) {
                        let v = v[yy * width + xx];
                        if v.is_finite() {
                            s += v;
                            n += 1;
                        }
                    }
                }
                if n == 0 { 0.0 } else { s / n as f32 }
            })
            .collect()
    };
    let (t, c) = (box3(&y_total), box3(&y_caustic));
    t.iter()
        .zip(&c)
        .map(|(&t, &c)| {
            if c > 0.0 && c >= level && c >= CAUSTIC_SHARE * t {
                1.0
            } else {
                0.0
            }
        })
        .collect()
}

/// Adds the feature masks to a reference image: the shadow mask from the scene, the caustic
/// mask from its `lpt.caustic` layer (no caustic mask without that layer).
pub fn add_masks(
    img: &mut crate::image::ChannelImage,
    rgb: &[Vec3],
    scene: &Scene,
    accel: &Accel,
    lights: &Lights,
    camera: &RasterCamera,
) {
    let _s = tracing::info_span!("feature_masks", stage = "Output").entered();
    let mut shadow = shadow_mask(scene, accel, lights, camera);
    if let Some(caustic) = img.rgb(&format!("lpt.{CAUSTIC_TYPE}.")) {
        let caustic = caustic_mask(img.width, img.height, rgb, &caustic);
        exclude(&mut shadow, &caustic);
        img.push_channel(CAUSTIC_CHANNEL, caustic);
    }
    img.push_channel(SHADOW_CHANNEL, shadow);
}

/// `<stem>.features.png` beside a reference: the image through `display` with the shadow mask
/// tinted blue and the caustic mask orange, each at half strength where the mask is 1.
pub fn write_overlay(
    path: &std::path::Path,
    img: &crate::image::ChannelImage,
    rgb: &[Vec3],
    display: &crate::image::Display,
) -> anyhow::Result<()> {
    let mut bytes = display.encode(rgb);
    for (f, tint) in [
        (Feature::Shadow, [40.0, 90.0, 255.0]),
        (Feature::Caustic, [255.0, 150.0, 0.0]),
    ] {
        let Some(mask) = f.mask(img) else {
            continue;
        };
        for (px, &m) in bytes.chunks_exact_mut(3).zip(mask) {
            let a = 0.5 * m.clamp(0.0, 1.0);
            for (c, t) in px.iter_mut().zip(tint) {
                *c = (f32::from(*c) * (1.0 - a) + t * a).round() as u8;
            }
        }
    }
    crate::image::write_png_rgb8(path, img.width, img.height, &bytes)
}

/// Takes the caustic's pixels out of the shadow mask (a caustic inside a shadow is the
/// caustic's).
pub fn exclude(shadow: &mut [f32], caustic: &[f32]) {
    for (s, &c) in shadow.iter_mut().zip(caustic) {
        *s *= 1.0 - c.clamp(0.0, 1.0);
    }
}

/// The luminance of `rgb` after the feature error's blur ([`BLUR_PASSES`]).
pub fn blurred_luminance(rgb: &[Vec3], width: usize, height: usize) -> Vec<f32> {
    let clean: Vec<Vec3> = rgb
        .iter()
        .map(|c| {
            if c.is_finite() {
                c.max(Vec3::ZERO)
            } else {
                Vec3::ZERO
            }
        })
        .collect();
    crate::method::blur::gaussian_blur(&clean, width, height, BLUR_PASSES)
        .iter()
        .map(|c| luminance(*c))
        .collect()
}

/// The per-pixel relative error of blurred luminances `test` against `reference`
/// (`|t − r| / (r + floor)`, floor = `ERROR_FLOOR` (0.01) × the reference's mean).
pub fn feature_error_map(test: &[f32], reference: &[f32]) -> Vec<f32> {
    let mean = reference.iter().map(|&r| f64::from(r)).sum::<f64>() / reference.len().max(1) as f64;
    let floor = (ERROR_FLOOR as f64 * mean).max(1e-12) as f32;
    test.iter()
        .zip(reference)
        .map(|(&t, &r)| (t - r).abs() / (r.max(0.0) + floor))
        .collect()
}

/// The mask-weighted mean of a per-pixel error map; `None` for an empty mask.
pub fn masked_mean(error: &[f32], mask: &[f32]) -> Option<f64> {
    let (mut s, mut wsum) = (0.0f64, 0.0f64);
    for (&e, &m) in error.iter().zip(mask) {
        if m > 0.0 && e.is_finite() {
            s += f64::from(e) * f64::from(m);
            wsum += f64::from(m);
        }
    }
    (wsum > 0.0).then(|| s / wsum)
}

/// The index of the first value from which on every value is at most `threshold` (`None`
/// when the last is above it or missing): the step from which a feature stays visible.
pub fn stays_below(values: &[Option<f64>], threshold: f64) -> Option<usize> {
    let mut first = None;
    for (i, v) in values.iter().enumerate() {
        match v {
            Some(v) if *v <= threshold => {
                first.get_or_insert(i);
            }
            _ => first = None,
        }
    }
    first
}

/// The time from which each feature stays visible and when both are, from a run's logged
/// `(seconds, shadow_error, caustic_error)` rows in order. A feature without a mask (the scene
/// has none) is `Absent`; both are visible when every present feature is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Visible {
    /// The reference has no pixel of this feature.
    Absent,
    /// Never stays visible in the logged images.
    Never,
    /// From this logged time on.
    At(f64),
}

impl Visible {
    pub fn text(self) -> String {
        match self {
            Visible::Absent => "–".into(),
            Visible::Never => "never".into(),
            Visible::At(t) => format!("{t:.1} s"),
        }
    }
}

/// Per feature and for both: when they become visible for good (see the module's criterion).
pub fn visible_times(seconds: &[f64], columns: [&[Option<f64>]; 2]) -> [Visible; 3] {
    let one = |column: &[Option<f64>]| {
        if column.iter().all(Option::is_none) {
            return Visible::Absent;
        }
        match stays_below(column, VISIBLE_ERROR) {
            Some(i) => Visible::At(seconds[i]),
            None => Visible::Never,
        }
    };
    let (a, b) = (one(columns[0]), one(columns[1]));
    let both = match (a, b) {
        (Visible::Never, _) | (_, Visible::Never) => Visible::Never,
        (Visible::At(x), Visible::At(y)) => Visible::At(x.max(y)),
        (Visible::At(x), Visible::Absent) | (Visible::Absent, Visible::At(x)) => Visible::At(x),
        (Visible::Absent, Visible::Absent) => Visible::Absent,
    };
    [a, b, both]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_feature_counts_from_the_image_it_stays_visible_in() {
        let v = |x: f64| Some(x);
        // Dips under at 1, goes back over at 2, stays under from 3.
        let col = [v(0.3), v(0.05), v(0.2), v(0.09), v(0.1), v(0.01)];
        assert_eq!(stays_below(&col, 0.1), Some(3));
        assert_eq!(stays_below(&[v(0.05), v(0.2)], 0.1), None);
        assert_eq!(stays_below(&[v(0.05), None], 0.1), None);
        let seconds = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let none = [None; 6];
        let caustic = [v(0.5), v(0.5), v(0.5), v(0.5), v(0.08), v(0.07)];
        assert_eq!(
            visible_times(&seconds, [&col, &caustic]),
            [Visible::At(4.0), Visible::At(5.0), Visible::At(5.0)]
        );
        assert_eq!(
            visible_times(&seconds, [&col, &none]),
            [Visible::At(4.0), Visible::Absent, Visible::At(4.0)]
        );
        let never = [v(0.5); 6];
        assert_eq!(visible_times(&seconds, [&col, &never])[2], Visible::Never);
    }

    #[test]
    fn masked_means_weigh_by_the_mask() {
        let err = [1.0, 0.0, 0.5, 9.0];
        assert_eq!(masked_mean(&err, &[1.0, 1.0, 0.0, 0.0]), Some(0.5));
        assert_eq!(masked_mean(&err, &[0.0, 0.0, 0.5, 0.0]), Some(0.5));
        assert_eq!(masked_mean(&err, &[0.0; 4]), None);
    }

    #[test]
    fn the_caustic_mask_needs_a_share_and_a_level() {
        // 5×1: a caustic-dominated pixel block in the middle, a faint one at the left end.
        let total = [1.0, 1.0, 3.0, 1.0, 1.0].map(Vec3::splat);
        let caustic = [0.001, 0.0, 2.5, 0.0, 0.0].map(Vec3::splat);
        let m = caustic_mask(5, 1, &total, &caustic);
        // Box-filtered, x = 1..=3 hold the caustic with a share of about a half; x = 0 is under the
        // level (a tenth of the mean) and x = 4 has none.
        assert_eq!(m, vec![0.0, 1.0, 1.0, 1.0, 0.0]);
        let mut shadow = vec![1.0, 1.0, 0.5, 0.0, 0.25];
        exclude(&mut shadow, &m);
        assert_eq!(shadow, vec![1.0, 0.0, 0.0, 0.0, 0.25]);
    }
}
