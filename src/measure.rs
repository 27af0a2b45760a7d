//! Measuring a render: the reference image a run is compared with (`render --reference`), the
//! error of every written image against it (relMSE and HDR-FLIP, the `relmse,flip` columns of the
//! CSV log), and the convergence of a reference itself (`glimpse reference`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use bevy_ecs::prelude::Resource;
use glam::Vec3;

use crate::{
    components::luminance,
    features::{self, Feature},
    image::Attribute,
    metrics,
};

/// The floor of the luminance in [`relative_std_error`]: pixels darker than this are judged
/// against it (as relMSE's `+ 0.01` keeps near-black pixels from dominating).
pub const STD_ERROR_LUMINANCE_FLOOR: f64 = 1e-2;

/// What `referenceStdErr` is, written beside it in the reference's header.
pub const STD_ERROR_DEFINITION: &str =
    "mean over pixels of sqrt(variance of the mean luminance) / max(mean luminance, 0.01)";

/// A reference image every written image of a run is compared with.
#[derive(Resource, Clone, Debug)]
pub struct ReferenceImage {
    pub path: PathBuf,
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<Vec3>,
    /// The feature masks of [`crate::features`] (shadow, caustic) when the reference holds
    /// them with at least one pixel.
    pub masks: [Option<Vec<f32>>; 2],
    /// The reference's blurred luminance for the feature error (empty without masks).
    pub blurred: Vec<f32>,
}

impl ReferenceImage {
    /// Reads `path` (an RGB EXR) and checks it is `width`×`height`; every problem is an error
    /// naming the file and what to do.
    pub fn load(path: &Path, width: u32, height: u32) -> Result<Self> {
        if !path.is_file() {
            bail!(
                "{}: no such file (--reference); render one with `glimpse reference SCENE -o {}`",
                path.display(),
                path.display()
            );
        }
        let img = crate::image::read_exr(path).with_context(|| {
            format!(
                "{}: cannot read the reference (--reference needs an EXR from `glimpse reference` or `glimpse render`)",
                path.display()
            )
        })?;
        let reference = Self::from_image(path, &img)?;
        if (img.width, img.height) != (width as usize, height as usize) {
            bail!(
                "{}: the reference is {}×{} but the render is {width}×{height}; pass --resolution {}x{} or render a reference at {width}x{height}",
                path.display(),
                img.width,
                img.height,
                img.width,
                img.height
            );
        }
        Ok(reference)
    }

    /// The reference held by `img` (read from `path`, named in messages): its RGB, feature
    /// masks and the blurred luminance the feature error needs.
    pub fn from_image(path: &Path, img: &crate::image::ChannelImage) -> Result<Self> {
        let rgb = img.rgb("").with_context(|| {
            format!(
                "{}: the reference has no R, G, B channels; give an RGB EXR (e.g. from `glimpse reference`)",
                path.display()
            )
        })?;
        let invalid = rgb.iter().filter(|v| !v.is_finite()).count();
        if invalid > 0 {
            tracing::warn!(
                "{}: {invalid} reference pixels are NaN or infinite; relMSE skips them, FLIP reads them as 0",
                path.display()
            );
        }
        let masks = Feature::ALL.map(|f| {
            img.channel(f.channel())
                .filter(|m| m.iter().any(|&v| v > 0.0))
                .map(<[f32]>::to_vec)
        });
        let blurred = if masks.iter().any(Option::is_some) {
            features::blurred_luminance(&rgb, img.width, img.height)
        } else {
            Vec::new()
        };
        Ok(Self {
            path: path.to_path_buf(),
            width: img.width,
            height: img.height,
            rgb,
            masks,
            blurred,
        })
    }

    /// relMSE and HDR-FLIP of `rgb` against the reference; never NaN (a non-finite value, which
    /// finite input cannot give, is reported as `None` with a warning).
    pub fn measure(&self, rgb: &[Vec3]) -> ImageError {
        let rel = metrics::rel_mse(rgb, &self.rgb, metrics::DEFAULT_REL_MSE_EPS).value;
        let flip =
            metrics::hdr_flip(rgb, &self.rgb, self.width, self.height, &Default::default()).mean;
        let features = self.feature_errors(rgb);
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Some(v)
            } else {
                tracing::warn!("{name} against {} is not finite", self.path.display());
                None
            }
        };
        ImageError {
            relmse: finite("relMSE", rel),
            flip: finite("HDR-FLIP", flip),
            features,
        }
    }
}

impl ReferenceImage {
    /// The feature error ([`crate::features`]) of `rgb` over each of the reference's masks.
    pub fn feature_errors(&self, rgb: &[Vec3]) -> [Option<f64>; 2] {
        if self.masks.iter().all(Option::is_none) {
            return [None, None];
        }
        let test = features::blurred_luminance(rgb, self.width, self.height);
        let map = features::feature_error_map(&test, &self.blurred);
        self.masks
            .each_ref()
            .map(|m| m.as_ref().and_then(|m| features::masked_mean(&map, m)))
    }
}

/// The error of one image against the reference (the CSV log's
/// `relmse,flip,shadow_error,caustic_error`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageError {
    pub relmse: Option<f64>,
    pub flip: Option<f64>,
    /// The feature error over each mask of the reference ([`Feature::ALL`] order).
    pub features: [Option<f64>; 2],
}

impl ImageError {
    /// `relmse,flip,shadow_error,caustic_error` for the CSV log (empty fields without a value).
    pub fn csv(&self) -> String {
        let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6e}"));
        format!(
            "{},{},{},{}",
            f(self.relmse),
            f(self.flip),
            f(self.features[0]),
            f(self.features[1])
        )
    }
}

/// Marks a `glimpse reference` run: the final EXR gets the reference attributes.
#[derive(Resource, Clone, Copy, Debug)]
pub struct ReferenceRun;

/// The mean relative standard error of an image: over the pixels with a finite variance, the
/// mean of `sqrt(variance of the mean luminance) / max(mean luminance, 0.01)`. It falls as
/// 1/√spp; `None` when no pixel has a finite variance (fewer than two samples).
pub fn relative_std_error(rgb: &[Vec3], variance_of_mean: &[f32]) -> Option<f64> {
    let (mut sum, mut n) = (0.0f64, 0usize);
    for (c, &v) in rgb.iter().zip(variance_of_mean) {
        let y = f64::from(luminance(*c));
        if !(v.is_finite() && v >= 0.0 && y.is_finite()) {
            continue;
        }
        sum += f64::from(v).sqrt() / y.max(STD_ERROR_LUMINANCE_FLOOR);
        n += 1;
    }
    (n > 0).then(|| sum / n as f64)
}

/// The header attributes of a reference: `referenceSpp`, `referenceSeconds`, `referenceSeed`,
/// `referenceStdErr` (when defined) and `referenceStdErrDefinition`.
pub fn reference_attributes(
    spp: u32,
    seconds: f64,
    seed: u64,
    std_error: Option<f64>,
) -> Vec<(String, Attribute)> {
    let mut a = vec![
        ("referenceSpp".to_string(), Attribute::I32(spp as i32)),
        (
            "referenceSeconds".to_string(),
            Attribute::F32(seconds as f32),
        ),
        (
            "referenceSeed".to_string(),
            Attribute::Text(seed.to_string()),
        ),
    ];
    if let Some(e) = std_error {
        a.push(("referenceStdErr".into(), Attribute::F32(e as f32)));
        a.push((
            "referenceStdErrDefinition".into(),
            Attribute::Text(STD_ERROR_DEFINITION.into()),
        ));
    }
    a
}

/// The header attributes of a reference's light-traced part: `referenceLightParticles` (text:
/// it may pass 2³¹), `referenceLightBatches`, `referenceLightSeconds`, and
/// `referenceLightPaths` saying which paths it holds; a reference without one says so
/// (`referenceLightParticles` 0).
pub fn light_attributes(light: Option<&crate::lighttrace::LightImage>) -> Vec<(String, Attribute)> {
    let (particles, batches, seconds) =
        light.map_or((0, 0, 0.0), |l| (l.particles, l.batches, l.seconds));
    vec![
        (
            "referenceLightParticles".into(),
            Attribute::Text(particles.to_string()),
        ),
        (
            "referenceLightBatches".into(),
            Attribute::I32(batches as i32),
        ),
        (
            "referenceLightSeconds".into(),
            Attribute::F32(seconds as f32),
        ),
        (
            "referenceLightPaths".into(),
            Attribute::Text(LIGHT_PATHS.into()),
        ),
    ]
}

/// What a reference's light-traced part holds.
pub const LIGHT_PATHS: &str = "light tracing of the paths whose first hit after the light is specular (L S ... [DG] E): out of the path tracer's reach for point lights, left to the light tracer for area lights";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn std_error_is_the_mean_relative_standard_error() {
        let rgb = [Vec3::ONE, Vec3::splat(0.5), Vec3::ZERO];
        // σ = 0.1 on white, 0.1 on grey (relative 0.2), 0.01 on black (floor 0.01 → 1).
        let var = [0.01, 0.01, 1e-4];
        let e = relative_std_error(&rgb, &var).unwrap();
        assert!((e - (0.1 + 0.2 + 1.0) / 3.0).abs() < 1e-5, "{e}");
        // Infinite variance (one sample) is skipped; none at all is undefined.
        assert!((relative_std_error(&rgb[..1], &[f32::INFINITY])).is_none());
        let e = relative_std_error(&rgb[..2], &[0.01, f32::INFINITY]).unwrap();
        assert!((e - 0.1).abs() < 1e-6);
    }

    #[test]
    fn identical_images_have_zero_error_and_csv_fields() {
        let r = ReferenceImage {
            path: "ref.exr".into(),
            width: 4,
            height: 2,
            rgb: (0..8).map(|i| Vec3::splat(i as f32 * 0.1)).collect(),
            masks: [Some(vec![0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]), None],
            blurred: Vec::new(),
        };
        let r = ReferenceImage {
            blurred: features::blurred_luminance(&r.rgb, 4, 2),
            ..r
        };
        let e = r.measure(&r.rgb);
        assert_eq!(e.relmse, Some(0.0));
        assert_eq!(e.flip, Some(0.0));
        assert_eq!(e.features, [Some(0.0), None]);
        assert_eq!(ImageError::default().csv(), ",,,");
        let noisy: Vec<Vec3> = r.rgb.iter().map(|v| *v + Vec3::splat(0.3)).collect();
        let e = r.measure(&noisy);
        assert!(e.relmse.unwrap() > 0.0 && e.flip.unwrap() > 0.0);
        // The shadow's error is the mean of the blurred relative error over its two pixels.
        let test = features::blurred_luminance(&noisy, 4, 2);
        let map = features::feature_error_map(&test, &r.blurred);
        let shadow = 0.5 * (f64::from(map[3]) + f64::from(map[4]));
        assert!(shadow > 0.1 && (e.features[0].unwrap() - shadow).abs() < 1e-9);
        assert_eq!(e.features[1], None);
        // NaN test pixels do not make the metrics NaN.
        let mut nan = r.rgb.clone();
        nan[3] = Vec3::NAN;
        let e = r.measure(&nan);
        assert!(e.relmse.unwrap().is_finite() && e.flip.unwrap().is_finite());
    }
}
