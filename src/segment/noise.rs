//! A robust estimate of the additive noise of an image, for the standard errors of region
//! means ([`Fusion::Means`](super::Fusion::Means)).

use super::image::Image;

/// Noise standard deviation per channel by the median absolute difference of neighbouring
/// pixels (the "MAD of differences"): for i.i.d. Gaussian noise of σ the difference of two
/// pixels of one flat region is N(0, 2σ²), whose median absolute value is 0.6745·√2·σ, so
/// σ̂ = median|xᵢ − xⱼ| / (0.6745·√2). Horizontal and vertical neighbour pairs are pooled; edges
/// are a minority of the pairs and the median ignores them (a soft edge of contrast c over w
/// pixels adds differences of about c/w, which bias σ̂ only when they make up half the pairs).
/// Exact zeros next to exact zeros (shadows, which receive no photons) count like any other
/// pair, so an image that is mostly zero estimates σ̂ ≈ 0 — the conservative direction for
/// the standard errors it feeds. Deterministic: a selection, not a sort of floats by address.
pub fn estimate_noise(image: &Image) -> Vec<f32> {
    let (w, h, c) = (image.width, image.height, image.channels);
    (0..c)
        .map(|k| {
            let v = |x: usize, y: usize| image.data[(y * w + x) * c + k];
            let mut diffs: Vec<f32> = Vec::with_capacity(2 * w * h);
            for y in 0..h {
                for x in 0..w {
                    if x + 1 < w {
                        diffs.push((v(x + 1, y) - v(x, y)).abs());
                    }
                    if y + 1 < h {
                        diffs.push((v(x, y + 1) - v(x, y)).abs());
                    }
                }
            }
            if diffs.is_empty() {
                return 0.0;
            }
            let mid = diffs.len() / 2;
            let (_, median, _) = diffs.select_nth_unstable_by(mid, f32::total_cmp);
            *median / (0.674_489_75 * std::f32::consts::SQRT_2)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::synthetic::add_noise;

    /// σ̂ is within 5 % of the σ of Gaussian noise on a flat image, and barely moved by a
    /// few soft edges.
    #[test]
    fn noise_estimate_recovers_sigma() {
        for sigma in [0.005f32, 0.02, 0.1] {
            let flat = Image::from_fn(128, 128, 1, |x, _, v| v[0] = if x < 64 { 0.3 } else { 0.5 });
            let noisy = add_noise(&flat, sigma, 7, false);
            let s = estimate_noise(&noisy)[0];
            assert!((s / sigma - 1.0).abs() < 0.05, "σ {sigma}: σ̂ {s}");
        }
        let flat = Image::from_fn(32, 32, 1, |_, _, v| v[0] = 0.4);
        assert_eq!(estimate_noise(&flat), vec![0.0]);
    }
}
