//! Measuring a render: the reference image a run is compared with (`render --reference`), the
//! error of every written image against it (relMSE and HDR-FLIP, the `relmse,flip` columns of the
//! CSV log), and the convergence of a reference itself (`glimpse reference`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use bevy_ecs::prelude::Resource;
use glam::Vec3;

use crate::{
    evaluation::features::{self, Feature},
    evaluation::metrics,
    evaluation::metrics::ImageError,
    image::Attribute,
    image::luminance,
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
    /// The feature masks of [`crate::evaluation::features`] (shadow, caustic) when the reference holds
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
        // Under their names, or the `mask.*` ones of an older reference.
        let masks = Feature::ALL.map(|f| {
            f.mask(img)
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
    /// The feature error ([`crate::evaluation::features`]) of `rgb` over each of the reference's masks.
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

/// The header keys of a reference's out-of-reach parts: `(count, batches, seconds, paths)` —
/// the light-traced part's ([`light_attributes`]) and the gathered part's
/// ([`gather_attributes`]). `--combine` sums the first three.
const PART_KEYS: [[&str; 4]; 2] = [
    [
        "referenceLightParticles",
        "referenceLightBatches",
        "referenceLightSeconds",
        "referenceLightPaths",
    ],
    [
        "referenceGatherPhotons",
        "referenceGatherIterations",
        "referenceGatherSeconds",
        "referenceGatherPaths",
    ],
];

/// A part's attributes under `keys`: the count as text (it may pass 2³¹), the batches, the
/// seconds and which paths it holds; a reference without the part says so (count 0).
fn part_attributes(
    keys: [&str; 4],
    part: Option<&crate::render::lighttrace::LightImage>,
    paths: &str,
) -> Vec<(String, Attribute)> {
    let (count, batches, seconds) =
        part.map_or((0, 0, 0.0), |l| (l.particles, l.batches, l.seconds));
    vec![
        (keys[0].into(), Attribute::Text(count.to_string())),
        (keys[1].into(), Attribute::I32(batches as i32)),
        (keys[2].into(), Attribute::F32(seconds as f32)),
        (keys[3].into(), Attribute::Text(paths.into())),
    ]
}

/// The header attributes of a reference's light-traced part: `referenceLightParticles`,
/// `referenceLightBatches`, `referenceLightSeconds` and `referenceLightPaths`.
pub fn light_attributes(
    light: Option<&crate::render::lighttrace::LightImage>,
) -> Vec<(String, Attribute)> {
    part_attributes(PART_KEYS[0], light, LIGHT_PATHS)
}

/// The header attributes of a reference's gathered part ([`crate::render::gather`]):
/// `referenceGatherPhotons`, `referenceGatherIterations` (over all chains),
/// `referenceGatherSeconds` and `referenceGatherPaths`.
pub fn gather_attributes(
    gathered: Option<&crate::render::lighttrace::LightImage>,
) -> Vec<(String, Attribute)> {
    part_attributes(PART_KEYS[1], gathered, GATHER_PATHS)
}

/// Independent references of one scene, made with different `--seed`s and otherwise the same
/// parameters (`referenceSpp`, `referenceLightParticles`, size and channels), combined into one:
/// every channel the mean of theirs, `variance` (of the mean luminance) Σv / N², the header's
/// samples, particles, batches and seconds summed, the seeds listed (`"a+b"`) and the standard
/// error recomputed. A reference made in parts — on two machines, or two runs of one — is then
/// a reference of N× the samples, and the parts' disagreement is the floor any image measured
/// against one of them reaches. The feature masks are dropped: they follow the combined image
/// (the caller recomputes them from the scene). `named` pairs each image with the name its
/// errors cite.
pub fn combine_references(
    named: &[(String, crate::image::ChannelImage)],
) -> Result<crate::image::ChannelImage> {
    if named.len() < 2 {
        bail!(
            "--combine needs at least two references (got {})",
            named.len()
        );
    }
    let (first_name, first) = &named[0];
    let text = |img: &crate::image::ChannelImage, name: &str, key: &str| -> Result<String> {
        match img.attribute(key) {
            Some(Attribute::Text(t)) => Ok(t.clone()),
            Some(Attribute::I32(v)) => Ok(v.to_string()),
            Some(Attribute::F32(v)) => Ok(v.to_string()),
            None => bail!(
                "{name}: no `{key}` header attribute; give references written by `glimpse reference`"
            ),
        }
    };
    // The channels a part must share with the first (the masks are recomputed).
    let channels = |i: &crate::image::ChannelImage| -> Vec<String> {
        let mut c: Vec<String> = i
            .channels
            .iter()
            .map(|(n, _)| n.clone())
            .filter(|n| !Feature::is_mask_channel(n))
            .collect();
        c.sort();
        c
    };
    let first_channels = channels(first);
    let mut seeds = Vec::new();
    for (name, img) in named {
        if (img.width, img.height) != (first.width, first.height) {
            bail!(
                "{name}: {}×{}, but {first_name} is {}×{}; combine references of one size",
                img.width,
                img.height,
                first.width,
                first.height
            );
        }
        if channels(img) != first_channels {
            bail!(
                "{name}: its channels differ from {first_name}'s; combine references made with the same --aov and light path types"
            );
        }
        if img.channel("variance").is_none() {
            bail!("{name}: no `variance` channel; give references written by `glimpse reference`");
        }
        if img.attribute("maxDepth") != first.attribute("maxDepth") {
            bail!(
                "{name}: its maxDepth differs from {first_name}'s; make the parts with the same --max-depth"
            );
        }
        for key in ["referenceSpp", "referenceLightParticles"] {
            let (a, b) = (text(img, name, key)?, text(first, first_name, key)?);
            if a != b {
                bail!(
                    "{name}: {key} {a}, but {first_name} has {b}; the parts are weighted equally, so make them with the same --spp and --light-particles"
                );
            }
        }
        // Older references have no gathered part: they combine with each other, not with newer.
        let gathered = |i: &crate::image::ChannelImage, n: &str| {
            i.attribute("referenceGatherPhotons")
                .map(|_| text(i, n, "referenceGatherPhotons"))
                .transpose()
        };
        let (a, b) = (gathered(img, name)?, gathered(first, first_name)?);
        if a != b {
            bail!(
                "{name}: referenceGatherPhotons {}, but {first_name} has {}; the parts are weighted equally, so make them with the same --gather-photons and --gather-iterations",
                a.as_deref().unwrap_or("absent"),
                b.as_deref().unwrap_or("absent")
            );
        }
        let seed = text(img, name, "referenceSeed")?;
        if let Some(k) = seeds.iter().position(|s| *s == seed) {
            bail!(
                "{name} and {}: the same seed {seed}, so the same samples — not independent; make the parts with different --seed",
                named[k].0
            );
        }
        seeds.push(seed);
    }
    let n = named.len() as f32;
    let mut out = crate::image::ChannelImage::new(first.width, first.height);
    for (channel, _) in &first.channels {
        if Feature::is_mask_channel(channel) {
            continue;
        }
        let parts: Vec<&[f32]> = named
            .iter()
            .map(|(_, img)| {
                img.channel(channel)
                    .expect("the same channels, checked above")
            })
            .collect();
        // The parts are independent: the variance of their mean is Σv / N².
        let scale = if channel == "variance" {
            1.0 / (n * n)
        } else {
            1.0 / n
        };
        let data = (0..first.width * first.height)
            .map(|i| parts.iter().map(|p| p[i]).sum::<f32>() * scale)
            .collect();
        out.push_channel(channel, data);
    }
    let sum_f32 = |key: &str| -> f32 {
        named
            .iter()
            .filter_map(|(_, img)| match img.attribute(key) {
                Some(Attribute::F32(v)) => Some(*v),
                _ => None,
            })
            .sum()
    };
    let sum_int = |key: &str| -> Result<u64> {
        named.iter().try_fold(0u64, |acc, (name, img)| {
            let t = text(img, name, key)?;
            let v: u64 = t
                .parse()
                .with_context(|| format!("{name}: `{key}` is {t:?}, not a count"))?;
            Ok(acc + v)
        })
    };
    let spp = sum_int("referenceSpp")?;
    let rgb = out
        .rgb("")
        .context("the references have no R, G, B channels")?;
    let std_error = relative_std_error(&rgb, out.channel("variance").expect("checked above"));
    let mut attributes = reference_attributes(
        u32::try_from(spp).context("more than 2³² samples per pixel")?,
        f64::from(sum_f32("referenceSeconds")),
        0,
        std_error,
    );
    for (k, v) in attributes.iter_mut() {
        if k == "referenceSeed" {
            *v = Attribute::Text(seeds.join("+"));
        }
    }
    for [count, batches, seconds, _] in PART_KEYS {
        if first.attribute(count).is_some() {
            attributes.extend([
                (
                    count.to_string(),
                    Attribute::Text(sum_int(count)?.to_string()),
                ),
                (
                    batches.to_string(),
                    Attribute::I32(i32::try_from(sum_int(batches)?).context("too many batches")?),
                ),
                (seconds.to_string(), Attribute::F32(sum_f32(seconds))),
            ]);
        }
    }
    // The render's own header: times and samples summed, seeds listed; the rest (method,
    // maxDepth, light paths, …) is the first part's.
    for (k, v) in &first.attributes {
        if attributes.iter().any(|(a, _)| a == k) {
            continue;
        }
        let v = match k.as_str() {
            "renderTimeSeconds" => Attribute::F32(sum_f32(k)),
            "samplesPerPixel" => {
                Attribute::I32(i32::try_from(sum_int(k)?).context("too many samples per pixel")?)
            }
            "seed" => Attribute::Text(
                named
                    .iter()
                    .map(|(name, img)| text(img, name, k))
                    .collect::<Result<Vec<_>>>()?
                    .join("+"),
            ),
            _ => v.clone(),
        };
        attributes.push((k.clone(), v));
    }
    attributes.sort_by(|a, b| a.0.cmp(&b.0));
    out.attributes = attributes;
    Ok(out)
}

/// What a reference's gathered part holds.
pub const GATHER_PATHS: &str = "progressive photon gathering of the point-light paths whose first hit after the light is specular and whose last vertex before the eye is specular (L S ... [DG] S+ E): out of both the path tracer's and the light tracer's reach";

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

    /// A reference's masks read under their names (`feature.*`), and under the `mask.*` ones
    /// of references written before the rename; the new name wins when a file has both.
    #[test]
    fn masks_read_under_the_feature_names_and_the_old_mask_ones() {
        use crate::evaluation::features::{CAUSTIC_CHANNEL, SHADOW_CHANNEL};
        let mut img = crate::image::ChannelImage::new(2, 1);
        img.push_rgb("", &[Vec3::ONE; 2]);
        img.push_channel("mask.shadow", vec![1.0, 0.0]);
        img.push_channel(CAUSTIC_CHANNEL, vec![0.0, 1.0]);
        let r = ReferenceImage::from_image(Path::new("old.exr"), &img).unwrap();
        assert_eq!(r.masks, [Some(vec![1.0, 0.0]), Some(vec![0.0, 1.0])]);
        img.push_channel(SHADOW_CHANNEL, vec![0.0, 1.0]);
        let r = ReferenceImage::from_image(Path::new("both.exr"), &img).unwrap();
        assert_eq!(r.masks[0], Some(vec![0.0, 1.0]));
        assert!(SHADOW_CHANNEL.starts_with("feature.") && CAUSTIC_CHANNEL.starts_with("feature."));
        for name in [
            "mask.shadow",
            "mask.caustic",
            SHADOW_CHANNEL,
            CAUSTIC_CHANNEL,
        ] {
            assert!(Feature::is_mask_channel(name), "{name}");
        }
        assert!(!Feature::is_mask_channel("mask.other"));
    }

    /// A reference part: a 2×1 image of constant colour `v`, variance `var`, and the header of
    /// `glimpse reference` with `spp` samples and `seed`.
    fn part(v: f32, var: f32, spp: u32, seed: u64) -> crate::image::ChannelImage {
        let mut img = crate::image::ChannelImage::new(2, 1);
        img.push_rgb("", &[Vec3::splat(v); 2]);
        img.push_channel("variance", vec![var; 2]);
        img.push_channel(crate::evaluation::features::SHADOW_CHANNEL, vec![1.0, 0.0]);
        // And a mask under its old name, as an older reference has it.
        img.push_channel("mask.caustic", vec![0.0, 1.0]);
        img.attributes = reference_attributes(spp, 10.0, seed, Some(0.5));
        img.attributes.extend(light_attributes(None));
        img.attributes
            .push(("samplesPerPixel".into(), Attribute::I32(spp as i32)));
        img.attributes
            .push(("seed".into(), Attribute::Text(seed.to_string())));
        img
    }

    #[test]
    fn combined_references_average_and_their_variance_falls_as_one_over_n() {
        let named = vec![
            ("a".to_string(), part(1.0, 0.04, 16, 1)),
            ("b".to_string(), part(3.0, 0.08, 16, 2)),
        ];
        let c = combine_references(&named).unwrap();
        assert_eq!(c.rgb("").unwrap(), vec![Vec3::splat(2.0); 2]);
        // (0.04 + 0.08) / 4.
        assert!((c.channel("variance").unwrap()[0] - 0.03).abs() < 1e-7);
        assert!(
            c.channel(crate::evaluation::features::SHADOW_CHANNEL)
                .is_none()
                && c.channel("mask.caustic").is_none(),
            "masks are recomputed"
        );
        assert_eq!(c.attribute("referenceSpp"), Some(&Attribute::I32(32)));
        assert_eq!(c.attribute("samplesPerPixel"), Some(&Attribute::I32(32)));
        assert_eq!(
            c.attribute("referenceSeed"),
            Some(&Attribute::Text("1+2".into()))
        );
        assert_eq!(c.attribute("seed"), Some(&Attribute::Text("1+2".into())));
        assert_eq!(c.attribute("referenceSeconds"), Some(&Attribute::F32(20.0)));
        assert_eq!(
            c.attribute("referenceLightParticles"),
            Some(&Attribute::Text("0".into()))
        );
        // sqrt(0.03) / 2.
        match c.attribute("referenceStdErr") {
            Some(Attribute::F32(e)) => assert!((e - 0.03f32.sqrt() / 2.0).abs() < 1e-6, "{e}"),
            other => panic!("{other:?}"),
        }
    }

    /// Parts with a gathered part sum its photons, iterations and seconds; a part without one
    /// (an older reference) or with other photon counts is refused, naming the flags.
    #[test]
    fn gathered_parts_combine_and_unequal_ones_are_refused() {
        let gathered = |seed: u64, photons: u64| {
            let mut p = part(1.0, 0.1, 16, seed);
            let g = crate::render::lighttrace::LightImage {
                width: 2,
                height: 1,
                rgb: Vec::new(),
                variance: Vec::new(),
                per_type: Vec::new(),
                particles: photons,
                batches: 8,
                seconds: 1.5,
            };
            p.attributes.extend(gather_attributes(Some(&g)));
            p
        };
        let c = combine_references(&[
            ("a".to_string(), gathered(1, 1 << 20)),
            ("b".to_string(), gathered(2, 1 << 20)),
        ])
        .unwrap();
        assert_eq!(
            c.attribute("referenceGatherPhotons"),
            Some(&Attribute::Text((2u64 << 20).to_string()))
        );
        assert_eq!(
            c.attribute("referenceGatherIterations"),
            Some(&Attribute::I32(16))
        );
        assert_eq!(
            c.attribute("referenceGatherSeconds"),
            Some(&Attribute::F32(3.0))
        );
        for b in [part(1.0, 0.1, 16, 2), gathered(2, 1 << 19)] {
            let e = combine_references(&[
                ("a".to_string(), gathered(1, 1 << 20)),
                ("b".to_string(), b),
            ])
            .unwrap_err()
            .to_string();
            assert!(
                e.starts_with("b:")
                    && e.contains("referenceGatherPhotons")
                    && e.contains("--gather-photons"),
                "{e}"
            );
        }
    }

    #[test]
    fn references_that_are_not_independent_equal_parts_are_refused() {
        let err = |named: Vec<(String, crate::image::ChannelImage)>| {
            combine_references(&named).unwrap_err().to_string()
        };
        let e = err(vec![
            ("a".into(), part(1.0, 0.1, 16, 1)),
            ("b".into(), part(1.0, 0.1, 16, 1)),
        ]);
        assert!(e.contains("same seed") && e.contains("--seed"), "{e}");
        let e = err(vec![
            ("a".into(), part(1.0, 0.1, 16, 1)),
            ("b".into(), part(1.0, 0.1, 32, 2)),
        ]);
        assert!(
            e.starts_with("b:") && e.contains("referenceSpp") && e.contains("--spp"),
            "{e}"
        );
        let e = err(vec![("a".into(), part(1.0, 0.1, 16, 1))]);
        assert!(e.contains("at least two"), "{e}");
        let mut small = part(1.0, 0.1, 16, 2);
        small.width = 1;
        let e = err(vec![
            ("a".into(), part(1.0, 0.1, 16, 1)),
            ("b".into(), small),
        ]);
        assert!(e.contains("one size"), "{e}");
        let mut bare = part(1.0, 0.1, 16, 2);
        bare.attributes.retain(|(k, _)| k != "referenceSeed");
        let e = err(vec![
            ("a".into(), part(1.0, 0.1, 16, 1)),
            ("b".into(), bare),
        ]);
        assert!(
            e.contains("referenceSeed") && e.contains("glimpse reference"),
            "{e}"
        );
    }
}
