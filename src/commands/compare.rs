//! `glimpse compare`: relMSE, HDR-FLIP and the feature errors of an image against a reference.

use std::path::Path;

use anyhow::{Context, Result, bail};
use glam::Vec3;

use crate::{
    evaluation::features::Feature,
    evaluation::measure::ReferenceImage,
    evaluation::metrics::{self, FlipResult},
    image::{self, ChannelImage},
};

/// `glimpse compare TEST REFERENCE [--map OUT.png]`.
pub fn run(test: &Path, reference: &Path, map: Option<&Path>) -> Result<()> {
    if let Some(m) = map
        && m.extension().and_then(|e| e.to_str()) != Some("png")
    {
        bail!("{}: --map must be a .png path", m.display());
    }
    let c = compare(test, reference)?;
    for line in c.lines() {
        println!("{line}");
    }
    if let Some(m) = map {
        let bytes: Vec<u8> = c
            .flip
            .error_map
            .iter()
            .flat_map(|&e| crate::evaluation::magma::magma(e))
            .collect();
        image::write_png_rgb8(m, c.width, c.height, &bytes)?;
        println!(
            "wrote {} (HDR-FLIP per pixel in magma, as FLIP's maps: black 0 → purple → orange → pale yellow 1)",
            m.display()
        );
    }
    Ok(())
}

/// An image measured against a reference.
pub struct Comparison {
    pub width: usize,
    pub height: usize,
    pub rel_mse: metrics::RelMse,
    pub flip: FlipResult,
    /// Per feature of [`Feature::ALL`], its error when the reference marks it.
    pub features: Vec<(Feature, Option<f64>)>,
    /// Mean luminance over the image of the test image and of the reference (a bias shows
    /// here before any per-pixel error does).
    pub mean: (f64, f64),
}

/// Mean luminance over the pixels, non-finite pixels left out.
fn mean_luminance(img: &[Vec3]) -> f64 {
    let finite = img.iter().filter(|v| v.is_finite());
    let n = finite.clone().count().max(1) as f64;
    finite
        .map(|&v| f64::from(crate::image::luminance(v)))
        .sum::<f64>()
        / n
}

impl Comparison {
    /// What `glimpse compare` prints: the means, then HDR-FLIP's exposures.
    pub fn lines(&self) -> Vec<String> {
        let (w, h) = (self.width, self.height);
        let features: String = self
            .features
            .iter()
            .filter_map(|(f, e)| Some(format!("  {} error {:.4}", f.name(), (*e)?)))
            .collect();
        let mut lines = vec![format!(
            "relMSE {:.6}  HDR-FLIP {:.4}{features}  ({w}×{h}; invalid pixels: {} / {})",
            self.rel_mse.value, self.flip.mean, self.rel_mse.invalid, self.flip.invalid
        )];
        let (t, r) = self.mean;
        let off = if r > 0.0 {
            format!(" ({:+.2} %)", 100.0 * (t / r - 1.0))
        } else {
            String::new()
        };
        lines.push(format!(
            "  mean luminance {t:.6} against the reference's {r:.6}{off}"
        ));
        if let Some(e) = self.flip.exposures {
            let each: Vec<String> = self
                .flip
                .exposure_means
                .iter()
                .enumerate()
                .map(|(i, m)| format!("{:+.1}: {m:.4}", e.exposure(i)))
                .collect();
            lines.push(format!(
                "  HDR-FLIP is the per-pixel maximum over {} exposures (stops, mean FLIP at each): {}",
                e.count,
                each.join(", ")
            ));
        }
        lines
    }
}

fn read(p: &Path) -> Result<ChannelImage> {
    image::read_exr(p).with_context(|| format!("cannot read {}", p.display()))
}

fn no_rgb(p: &Path) -> String {
    format!(
        "{}: no R, G, B channels (compare needs an RGB image)",
        p.display()
    )
}

/// Reads both images and measures `test` against `reference` (same size, RGB).
pub fn compare(test: &Path, reference: &Path) -> Result<Comparison> {
    let img = read(test)?;
    let (w, h) = (img.width, img.height);
    let t: Vec<Vec3> = img.rgb("").with_context(|| no_rgb(test))?;
    // Read once: the RGB, and the feature masks a `glimpse reference` holds.
    let reference_img = read(reference)?;
    let r = ReferenceImage::from_image(reference, &reference_img)
        .map_err(|_| anyhow::anyhow!(no_rgb(reference)))?;
    if (w, h) != (r.width, r.height) {
        bail!(
            "{} is {w}×{h} but the reference {} is {}×{}: compare images of one size",
            test.display(),
            reference.display(),
            r.width,
            r.height
        );
    }
    Ok(Comparison {
        width: w,
        height: h,
        rel_mse: metrics::rel_mse(&t, &r.rgb, metrics::DEFAULT_REL_MSE_EPS),
        flip: metrics::hdr_flip(&t, &r.rgb, w, h, &Default::default()),
        features: Feature::ALL.into_iter().zip(r.feature_errors(&t)).collect(),
        mean: (mean_luminance(&t), mean_luminance(&r.rgb)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, w: usize, h: usize, v: f32) -> std::path::PathBuf {
        let mut img = ChannelImage::new(w, h);
        img.push_rgb("", &vec![Vec3::splat(v); w * h]);
        let p = dir.join(name);
        image::write_exr(&p, &img).unwrap();
        p
    }

    #[test]
    fn an_image_against_itself_has_no_error() {
        let dir = tempfile::tempdir().unwrap();
        let a = write(dir.path(), "a.exr", 4, 3, 0.5);
        let c = compare(&a, &a).unwrap();
        assert_eq!(c.rel_mse.value, 0.0);
        assert_eq!(c.flip.mean, 0.0);
        let lines = c.lines();
        assert_eq!(
            lines[0],
            "relMSE 0.000000  HDR-FLIP 0.0000  (4×3; invalid pixels: 0 / 0)"
        );
    }

    /// Twice the reference everywhere: relMSE = r² / (r² + ε) = 1 / 1.01 at r = 1.
    #[test]
    fn twice_the_reference_has_the_known_rel_mse() {
        let dir = tempfile::tempdir().unwrap();
        let t = write(dir.path(), "t.exr", 2, 2, 2.0);
        let r = write(dir.path(), "r.exr", 2, 2, 1.0);
        let c = compare(&t, &r).unwrap();
        assert!(
            (c.rel_mse.value - 1.0 / 1.01).abs() < 1e-6,
            "{}",
            c.rel_mse.value
        );
        assert!(c.flip.mean > 0.0);
        assert_eq!(
            c.lines()[1],
            "  mean luminance 2.000000 against the reference's 1.000000 (+100.00 %)"
        );
        assert!(
            c.lines()[0].starts_with("relMSE 0.990099  HDR-FLIP "),
            "{:?}",
            c.lines()
        );
    }

    #[test]
    fn images_of_two_sizes_or_a_non_png_map_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let t = write(dir.path(), "t.exr", 2, 2, 1.0);
        let r = write(dir.path(), "r.exr", 3, 2, 1.0);
        let e = compare(&t, &r).err().unwrap().to_string();
        assert_eq!(
            e,
            format!(
                "{} is 2×2 but the reference {} is 3×2: compare images of one size",
                t.display(),
                r.display()
            )
        );
        let e = run(&t, &t, Some(Path::new("m.jpg")))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "m.jpg: --map must be a .png path");
        let mut grey = ChannelImage::new(2, 2);
        grey.push_channel("Y", vec![1.0; 4]);
        let g = dir.path().join("g.exr");
        image::write_exr(&g, &grey).unwrap();
        let e = compare(&g, &t).err().unwrap().to_string();
        assert!(
            e.ends_with("g.exr: no R, G, B channels (compare needs an RGB image)"),
            "{e}"
        );
    }
}
