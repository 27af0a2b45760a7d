//! Image error metrics: (relative) mean squared error and LDR-/HDR-FLIP.
//!
//! All functions take the *test* image first and the *reference* image
//! second, as flat row-major slices of [`Vec3`] (RGB) pixels.
//!
//! # Metrics
//!
//! * [`mse`], [`rel_mse`] and [`rel_mse_map`]: the squared-error metrics
//!   commonly reported in rendering papers.
//! * [`ldr_flip`] and [`hdr_flip`]: the perceptual FLIP difference evaluator
//!   (Andersson et al., "FLIP: A Difference Evaluator for Alternating Images",
//!   HPG 2020, and "Visualizing Errors in Rendered High Dynamic Range Images",
//!   Eurographics 2021). The implementation follows the published algorithm
//!   and the constants of NVIDIA's reference implementation (`flip-evaluator`
//!   1.7), including its separable filters and clamp-to-edge borders, and
//!   matches its mean error to well below 1e-3 on the bundled fixtures.
//!
//! # Non-finite values
//!
//! Renderers occasionally produce NaN or infinite samples. No function here
//! returns NaN for finite input, and non-finite input is handled explicitly:
//!
//! * MSE metrics *skip* any pixel in which a channel of either image is not
//!   finite, and report how many were skipped in [`ErrorSummary::invalid`].
//! * FLIP metrics replace every non-finite channel by `0.0` and report the
//!   number of affected pixels in [`FlipResult::invalid`].

use glam::{Vec3, Vec4};
use rayon::prelude::*;

/// Default `eps` for [`rel_mse`] and [`rel_mse_map`]: the denominator is
/// `reference² + 0.01`, the usual choice in the rendering literature, which
/// keeps near-black reference pixels from dominating the mean.
pub const DEFAULT_REL_MSE_EPS: f32 = 1e-2;

/// A pooled (mean) error value together with the number of pixels that were
/// excluded because they contained a non-finite channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorSummary {
    /// Mean error over the valid pixels and their three channels; `0.0` when
    /// no pixel is valid.
    pub value: f64,
    /// Number of pixels skipped because a channel of the test or the
    /// reference pixel was NaN or infinite.
    pub invalid: usize,
}

/// Result of [`rel_mse`]: the relative MSE and the count of skipped pixels.
pub type RelMse = ErrorSummary;

/// Returns true when every channel of `v` is finite.
fn finite3(v: Vec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}

fn check_same_len(test: &[Vec3], reference: &[Vec3]) {
    assert_eq!(
        test.len(),
        reference.len(),
        "test and reference images must have the same number of pixels"
    );
}

fn check_eps(eps: f32) {
    assert!(
        eps.is_finite() && eps > 0.0,
        "rel_mse eps must be finite and > 0 (got {eps})"
    );
}

/// Sum over channels of `f(t, r)` in f64, or `None` for an invalid pixel.
fn pixel_sum(t: Vec3, r: Vec3, f: impl Fn(f64, f64) -> f64) -> Option<f64> {
    if !finite3(t) || !finite3(r) {
        return None;
    }
    Some(f(t.x as f64, r.x as f64) + f(t.y as f64, r.y as f64) + f(t.z as f64, r.z as f64))
}

fn pooled(test: &[Vec3], reference: &[Vec3], f: impl Fn(f64, f64) -> f64 + Sync) -> ErrorSummary {
    check_same_len(test, reference);
    let (sum, valid) = test
        .par_iter()
        .zip(reference.par_iter())
        .map(|(&t, &r)| match pixel_sum(t, r, &f) {
            Some(s) => (s, 1usize),
            None => (0.0, 0usize),
        })
        .reduce(|| (0.0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    let value = if valid == 0 {
        0.0
    } else {
        sum / (3.0 * valid as f64)
    };
    ErrorSummary {
        value,
        invalid: test.len() - valid,
    }
}

/// Mean squared error, averaged over valid pixels and the three channels.
///
/// Pixels with a non-finite channel in either image are skipped and counted
/// in [`ErrorSummary::invalid`]. Computed in f64, so finite input never
/// yields NaN (very large inputs may yield `+inf`).
///
/// # Panics
/// If `test` and `reference` have different lengths.
pub fn mse(test: &[Vec3], reference: &[Vec3]) -> ErrorSummary {
    pooled(test, reference, |t, r| (t - r) * (t - r))
}

/// Relative mean squared error: the mean over valid pixels and channels of
/// `(t − r)² / (r² + eps)`.
///
/// `eps` is usually [`DEFAULT_REL_MSE_EPS`] (`1e-2`). Pixels with a
/// non-finite channel in either image are skipped and counted in
/// [`ErrorSummary::invalid`].
///
/// # Panics
/// If the lengths differ or `eps` is not a finite positive number.
pub fn rel_mse(test: &[Vec3], reference: &[Vec3], eps: f32) -> RelMse {
    check_eps(eps);
    let e = eps as f64;
    pooled(test, reference, move |t, r| (t - r) * (t - r) / (r * r + e))
}

/// Per-pixel relative squared error map: for each pixel the mean over its
/// three channels of `(t − r)² / (r² + eps)`.
///
/// Invalid pixels (a non-finite channel in either image) are set to `0.0`.
/// The mean of the map over valid pixels equals [`rel_mse`] (up to f32
/// rounding of the per-pixel values).
///
/// # Panics
/// If the lengths differ or `eps` is not a finite positive number.
pub fn rel_mse_map(test: &[Vec3], reference: &[Vec3], eps: f32) -> Vec<f32> {
    check_eps(eps);
    check_same_len(test, reference);
    let e = eps as f64;
    test.par_iter()
        .zip(reference.par_iter())
        .map(|(&t, &r)| {
            pixel_sum(t, r, |t, r| (t - r) * (t - r) / (r * r + e))
                .map_or(0.0, |s| (s / 3.0) as f32)
        })
        .collect()
}

// ---------------------------------------------------------------------------
// FLIP
// ---------------------------------------------------------------------------

/// Pixels per degree of visual angle for a display of `width_m` metres and
/// `resolution_x` pixels across, viewed from `distance_m` metres (small-angle
/// approximation, as in the FLIP paper).
pub fn pixels_per_degree(distance_m: f32, width_m: f32, resolution_x: f32) -> f32 {
    distance_m * (resolution_x / width_m) * (std::f32::consts::PI / 180.0)
}

/// FLIP's default viewing condition: a 0.7 m wide, 3840 pixel monitor viewed
/// from 0.7 m, i.e. about 67.02 pixels per degree.
pub fn default_ppd() -> f32 {
    pixels_per_degree(0.7, 0.7, 3840.0)
}

/// Tone mapper used by HDR-FLIP to turn each exposure into an LDR image (defined with the
/// PNGs' display transform in [`crate::image`], which offers the same curves).
pub use crate::image::ToneMapper;

/// How the values passed to [`ldr_flip`] are encoded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LdrEncoding {
    /// sRGB-encoded values in `[0, 1]` (what FLIP's reference implementation
    /// assumes for LDR images, e.g. 8-bit PNGs divided by 255). Default.
    #[default]
    Srgb,
    /// Linear RGB values in `[0, 1]`.
    Linear,
}

/// Parameters for [`ldr_flip`] and [`hdr_flip`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlipParams {
    /// Pixels per degree of visual angle; see [`pixels_per_degree`].
    /// Default [`default_ppd`] (≈ 67.02). Non-finite or non-positive values
    /// fall back to the default.
    pub ppd: f32,
    /// Tone mapper used by HDR-FLIP (ignored by LDR-FLIP). Default ACES.
    pub tone_mapper: ToneMapper,
    /// HDR start exposure `c_start` (stops); `None` computes it from the
    /// reference as in the HDR-FLIP paper.
    pub start_exposure: Option<f32>,
    /// HDR stop exposure `c_stop` (stops); `None` computes it from the
    /// reference as in the HDR-FLIP paper.
    pub stop_exposure: Option<f32>,
    /// Number of HDR exposures; `None` (or `Some(0)`) uses
    /// `max(2, ceil(c_stop − c_start))`. The cost of [`hdr_flip`] is one
    /// LDR-FLIP evaluation per exposure.
    pub num_exposures: Option<usize>,
}

impl Default for FlipParams {
    fn default() -> Self {
        Self {
            ppd: default_ppd(),
            tone_mapper: ToneMapper::Aces,
            start_exposure: None,
            stop_exposure: None,
            num_exposures: None,
        }
    }
}

/// Exposure range actually used by [`hdr_flip`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExposureRange {
    /// First exposure, in stops (the image is scaled by `2^start`).
    pub start: f32,
    /// Last exposure, in stops.
    pub stop: f32,
    /// Number of evenly spaced exposures from `start` to `stop` inclusive.
    pub count: usize,
}

impl ExposureRange {
    /// The `i`-th exposure in stops (`start` when there is only one).
    pub fn exposure(&self, i: usize) -> f32 {
        if self.count > 1 {
            self.start + i as f32 * ((self.stop - self.start) / (self.count - 1) as f32)
        } else {
            self.start
        }
    }
}

/// Output of [`ldr_flip`] / [`hdr_flip`].
#[derive(Clone, Debug, PartialEq)]
pub struct FlipResult {
    /// Per-pixel FLIP error (nominally in `[0, 1]`; 0 where the images agree),
    /// row-major, `width * height` values.
    pub error_map: Vec<f32>,
    /// Mean of `error_map` (accumulated in f64).
    pub mean: f64,
    /// Number of pixels where the test or the reference had a non-finite
    /// channel; such channels were replaced by `0.0` before evaluation.
    pub invalid: usize,
    /// For HDR-FLIP, the exposure range used; `None` for LDR-FLIP.
    pub exposures: Option<ExposureRange>,
    /// For HDR-FLIP, per pixel the normalised index `i / (count − 1)` of the
    /// exposure that produced the maximum error (`0` where the error is 0,
    /// and everywhere when `count == 1`); empty for LDR-FLIP.
    pub exposure_map: Vec<f32>,
    /// For HDR-FLIP, the mean LDR-FLIP at each exposure (in exposure order): which exposures
    /// the per-pixel maximum, and so `mean`, comes from. Empty for LDR-FLIP.
    pub exposure_means: Vec<f64>,
}

// FLIP constants (paper, Section 4; reference implementation).
const QC: f32 = 0.7; // colour-difference exponent
const PC: f32 = 0.4; // fraction of cmax where the colour remapping bends
const PT: f32 = 0.95; // remapped value at pc * cmax
const GW: f32 = 0.082; // feature-filter width in degrees
const QF: f32 = 0.5; // feature-difference exponent

// CSF-derived Gaussian parameters (a1, b1, a2, b2) for the Y, Cx, Cz channels.
const A1: [f32; 3] = [1.0, 1.0, 34.1];
const B1: [f32; 3] = [0.0047, 0.0053, 0.04];
const A2: [f32; 3] = [0.0, 0.0, 13.5];
const B2: [f32; 3] = [1.0e-5, 1.0e-5, 0.025];

// D65 white point and its reciprocal, as published (more digits than f32).
#[allow(clippy::excessive_precision)]
const WHITE: [f32; 3] = [0.950428545, 1.0, 1.088900371];
#[allow(clippy::excessive_precision)]
const INV_WHITE: [f32; 3] = [1.052156925, 1.0, 0.918357670];

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_rgb_to_xyz(c: [f32; 3]) -> [f32; 3] {
    let m = [
        [
            10135552.0 / 24577794.0,
            8788810.0 / 24577794.0,
            4435075.0 / 24577794.0,
        ],
        [
            2613072.0 / 12288897.0,
            8788810.0 / 12288897.0,
            887015.0 / 12288897.0,
        ],
        [
            1425312.0 / 73733382.0,
            8788810.0 / 73733382.0,
            70074185.0 / 73733382.0,
        ],
    ];
    let row = |r: [f32; 3]| r[0] * c[0] + r[1] * c[1] + r[2] * c[2];
    [row(m[0]), row(m[1]), row(m[2])]
}

// Matrix coefficients kept with their published precision.
#[allow(clippy::excessive_precision)]
fn xyz_to_linear_rgb(c: [f32; 3]) -> [f32; 3] {
    let m = [
        [3.241003275, -1.537398934, -0.498615861],
        [-0.969224334, 1.875930071, 0.041554224],
        [0.055639423, -0.204011202, 1.057148933],
    ];
    let row = |r: [f32; 3]| r[0] * c[0] + r[1] * c[1] + r[2] * c[2];
    [row(m[0]), row(m[1]), row(m[2])]
}

fn xyz_to_ycxcz(c: [f32; 3]) -> [f32; 3] {
    let x = c[0] * INV_WHITE[0];
    let y = c[1] * INV_WHITE[1];
    let z = c[2] * INV_WHITE[2];
    [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
}

fn ycxcz_to_xyz(c: [f32; 3]) -> [f32; 3] {
    let y = (c[0] + 16.0) / 116.0;
    let cx = c[1] / 500.0;
    let cz = c[2] / 200.0;
    [(y + cx) * WHITE[0], y * WHITE[1], (y - cz) * WHITE[2]]
}

fn xyz_to_lab(c: [f32; 3]) -> [f32; 3] {
    const DELTA: f32 = 6.0 / 29.0;
    let delta_cube = DELTA * DELTA * DELTA;
    let factor = 1.0 / (3.0 * DELTA * DELTA);
    let term = 4.0 / 29.0;
    let f = |v: f32| {
        if v > delta_cube {
            cbrt_pos(v)
        } else {
            factor * v + term
        }
    };
    let x = f(c[0] * INV_WHITE[0]);
    let y = f(c[1] * INV_WHITE[1]);
    let z = f(c[2] * INV_WHITE[2]);
    [116.0 * y - 16.0, 500.0 * (x - y), 200.0 * (y - z)]
}

/// Cube root of a positive, finite `v`: bit-level initial guess refined by
/// two Halley steps in f64 (accurate to f32 rounding, and several times
/// faster than a general `powf`/`cbrtf`).
fn cbrt_pos(v: f32) -> f32 {
    let guess = f32::from_bits(v.to_bits() / 3 + 709_921_077) as f64;
    let x = v as f64;
    let mut y = guess;
    for _ in 0..2 {
        let y3 = y * y * y;
        y *= (y3 + 2.0 * x) / (2.0 * y3 + x);
    }
    y as f32
}

/// Hunt-adjusted CIELAB: chroma scaled by `0.01 * L`.
fn hunt(lab: [f32; 3]) -> [f32; 3] {
    [lab[0], 0.01 * lab[0] * lab[1], 0.01 * lab[0] * lab[2]]
}

/// HyAB distance: city-block in L plus Euclidean in (a, b).
fn hyab(a: [f32; 3], b: [f32; 3]) -> f32 {
    let da = a[1] - b[1];
    let db = a[2] - b[2];
    (a[0] - b[0]).abs() + (da * da + db * db).sqrt()
}

/// `cmax`: the HyAB distance (raised to `qc`) between Hunt-adjusted green
/// and blue, the largest difference between two colours in the gamut.
fn max_color_distance() -> f32 {
    let g = hunt(xyz_to_lab(linear_rgb_to_xyz([0.0, 1.0, 0.0])));
    let b = hunt(xyz_to_lab(linear_rgb_to_xyz([0.0, 0.0, 1.0])));
    hyab(g, b).powf(QC)
}

/// Gaussian in FLIP's `a·sqrt(π/b)·exp(−π²x²/b)` form (`x2` = x²).
fn csf_gaussian(x2: f32, a: f32, b: f32) -> f32 {
    let pi = std::f32::consts::PI;
    a * (pi / b).sqrt() * (-pi * pi * x2 / b).exp()
}

/// Square root of the amplitude variant, used to separate the two-Gaussian
/// Cz filter into two separable filters.
fn csf_gaussian_sqrt(x2: f32, a: f32, b: f32) -> f32 {
    let pi = std::f32::consts::PI;
    (a * (pi / b).sqrt()).sqrt() * (-pi * pi * x2 / b).exp()
}

/// Separable spatial (CSF) filter taps: `[Y, Cx, Cz1, Cz2]` per tap.
fn spatial_filter(ppd: f32) -> Vec<[f32; 4]> {
    let pi2 = std::f32::consts::PI * std::f32::consts::PI;
    let max_b = B1.iter().chain(B2.iter()).copied().fold(0.0f32, f32::max);
    let radius = (3.0 * (max_b / (2.0 * pi2)).sqrt() * ppd).ceil() as i64;
    let dx = 1.0 / ppd;
    let mut taps: Vec<[f32; 4]> = (-radius..=radius)
        .map(|i| {
            let x = i as f32 * dx;
            let x2 = x * x;
            [
                csf_gaussian(x2, A1[0], B1[0]),
                csf_gaussian(x2, A1[1], B1[1]),
                csf_gaussian_sqrt(x2, A1[2], B1[2]),
                csf_gaussian_sqrt(x2, A2[2], B2[2]),
            ]
        })
        .collect();
    let sum = taps.iter().fold([0.0f32; 4], |mut s, t| {
        for k in 0..4 {
            s[k] += t[k];
        }
        s
    });
    let norm_cz = 1.0 / (sum[2] * sum[2] + sum[3] * sum[3]).sqrt();
    for t in &mut taps {
        t[0] /= sum[0];
        t[1] /= sum[1];
        t[2] *= norm_cz;
        t[3] *= norm_cz;
    }
    taps
}

/// Feature filter taps `[g, dg, ddg]`: Gaussian, first and second derivative
/// with std `0.5 · 0.082° · ppd` pixels; the derivatives' positive and
/// negative lobes are normalised to sum to ±1.
fn feature_filter(ppd: f32) -> Vec<[f32; 3]> {
    let sd = 0.5 * GW * ppd;
    let radius = (3.0 * sd).ceil() as i64;
    let mut taps = Vec::with_capacity((2 * radius + 1) as usize);
    let (mut gs, mut dpos, mut dneg, mut ddpos, mut ddneg) = (0.0f32, 0.0, 0.0, 0.0, 0.0);
    for i in -radius..=radius {
        let x = i as f32;
        let g = (-(x * x) / (2.0 * sd * sd)).exp();
        gs += g;
        let dg = -x * g;
        if dg > 0.0 {
            dpos += dg;
        } else {
            dneg -= dg;
        }
        let ddg = (x * x / (sd * sd) - 1.0) * g;
        if ddg > 0.0 {
            ddpos += ddg;
        } else {
            ddneg -= ddg;
        }
        taps.push([g, dg, ddg]);
    }
    for t in &mut taps {
        t[0] /= gs;
        t[1] /= if t[1] > 0.0 { dpos } else { dneg };
        t[2] /= if t[2] > 0.0 { ddpos } else { ddneg };
    }
    taps
}

/// `acc[i][c] += weights[c] * src[i][c]` for every pixel `i` of a row.
#[inline]
fn madd_row(acc: &mut [[f32; 8]], src: &[[f32; 8]], weights: &[f32; 8]) {
    // glam's Vec4 is SIMD-backed, which guarantees packed arithmetic here.
    let w0 = Vec4::from_slice(&weights[..4]);
    let w1 = Vec4::from_slice(&weights[4..]);
    for (a, v) in acc.iter_mut().zip(src) {
        let lo = Vec4::from_slice(&a[..4]) + w0 * Vec4::from_slice(&v[..4]);
        let hi = Vec4::from_slice(&a[4..]) + w1 * Vec4::from_slice(&v[4..]);
        lo.write_to_slice(&mut a[..4]);
        hi.write_to_slice(&mut a[4..]);
    }
}

/// Reusable intermediate buffers for [`FlipKernel::evaluate`].
#[derive(Default)]
struct Scratch {
    hs: Vec<[f32; 8]>,
    hf: Vec<[f32; 8]>,
}

/// Precomputed filters and constants for one `ppd`.
struct FlipKernel {
    spatial: Vec<[f32; 4]>,
    feature: Vec<[f32; 3]>,
    cmax: f32,
}

impl FlipKernel {
    fn new(ppd: f32) -> Self {
        Self {
            spatial: spatial_filter(ppd),
            feature: feature_filter(ppd),
            cmax: max_color_distance(),
        }
    }

    /// LDR-FLIP of two linear-RGB images already clamped to `[0, 1]`.
    /// `out` receives the per-pixel error. The inputs are overwritten (they
    /// are converted to YCxCz in place) and `scratch` holds the intermediate
    /// filter results so repeated calls (HDR exposures) do not reallocate.
    fn evaluate(
        &self,
        test: &mut [[f32; 3]],
        reference: &mut [[f32; 3]],
        width: usize,
        height: usize,
        scratch: &mut Scratch,
        out: &mut [f32],
    ) {
        let w = width;
        let n = w * height;
        debug_assert!(test.len() == n && reference.len() == n && out.len() == n);
        if n == 0 {
            return;
        }
        let sr = self.spatial.len() as isize / 2;
        let fr = self.feature.len() as isize / 2;

        // Opponent (YCxCz) representation of both images.
        for img in [&mut *reference, &mut *test] {
            img.par_iter_mut()
                .for_each(|c| *c = xyz_to_ycxcz(linear_rgb_to_xyz(*c)));
        }
        let (opp_r, opp_t) = (&*reference, &*test);

        // Horizontal pass. Spatial: [Y, Cx, Cz1, Cz2] for reference then
        // test. Feature: [dx, ddx, g, g] of normalised Y for reference then
        // test. Rows are padded with clamp-to-edge copies, and every pass is
        // an 8-wide multiply-add streamed along the row (vectorises well);
        // per output value the taps are still summed in ascending order.
        let pad = sr.max(fr) as usize;
        let spatial_w: Vec<[f32; 8]> = self
            .spatial
            .iter()
            .map(|t| [t[0], t[1], t[2], t[3], t[0], t[1], t[2], t[3]])
            .collect();
        let feature_h: Vec<[f32; 8]> = self
            .feature
            .iter()
            .map(|t| [t[1], t[2], t[0], t[0], t[1], t[2], t[0], t[0]])
            .collect();
        let feature_v: Vec<[f32; 8]> = self
            .feature
            .iter()
            .map(|t| [t[0], t[0], t[1], t[2], t[0], t[0], t[1], t[2]])
            .collect();
        scratch.hs.resize(n, [0.0; 8]);
        scratch.hf.resize(n, [0.0; 8]);
        let (hs, hf) = (&mut scratch.hs, &mut scratch.hf);
        hs.par_chunks_mut(w)
            .zip(hf.par_chunks_mut(w))
            .enumerate()
            .for_each(|(y, (srow, frow))| {
                let base = y * w;
                let len = w + 2 * pad;
                let mut ps = Vec::with_capacity(len);
                let mut pf = Vec::with_capacity(len);
                for i in 0..len {
                    let x = (i as isize - pad as isize).clamp(0, w as isize - 1) as usize;
                    let (r, t) = (opp_r[base + x], opp_t[base + x]);
                    ps.push([r[0], r[1], r[2], r[2], t[0], t[1], t[2], t[2]]);
                    let yr = r[0] * (1.0 / 116.0) + 16.0 / 116.0;
                    let yt = t[0] * (1.0 / 116.0) + 16.0 / 116.0;
                    pf.push([yr, yr, yr, yr, yt, yt, yt, yt]);
                }
                srow.fill([0.0; 8]);
                frow.fill([0.0; 8]);
                let s_off = pad - sr as usize;
                for (k, wt) in spatial_w.iter().enumerate() {
                    madd_row(srow, &ps[s_off + k..s_off + k + w], wt);
                }
                let f_off = pad - fr as usize;
                for (k, wt) in feature_h.iter().enumerate() {
                    madd_row(frow, &pf[f_off + k..f_off + k + w], wt);
                }
            });

        // Vertical pass, colour difference, feature difference and final error.
        let cmax = self.cmax;
        let pccmax = PC * cmax;
        let h = height as isize;
        out.par_chunks_mut(w).enumerate().for_each(|(y, orow)| {
            let clampy = |yy: isize| yy.clamp(0, h - 1) as usize * w;
            let mut sacc = vec![[0.0f32; 8]; w];
            for (k, wt) in spatial_w.iter().enumerate() {
                let row = &hs[clampy(y as isize + k as isize - sr)..][..w];
                madd_row(&mut sacc, row, wt);
            }
            // [dx, ddx, dy, ddy] for reference then test.
            let mut facc = vec![[0.0f32; 8]; w];
            for (k, wt) in feature_v.iter().enumerate() {
                let row = &hf[clampy(y as isize + k as isize - fr)..][..w];
                madd_row(&mut facc, row, wt);
            }
            for ((o, s), f) in orow.iter_mut().zip(&sacc).zip(&facc) {
                let to_lab = |c: [f32; 3]| {
                    let rgb = xyz_to_linear_rgb(ycxcz_to_xyz(c)).map(|v| v.clamp(0.0, 1.0));
                    hunt(xyz_to_lab(linear_rgb_to_xyz(rgb)))
                };
                let lr = to_lab([s[0], s[1], s[2] + s[3]]);
                let lt = to_lab([s[4], s[5], s[6] + s[7]]);
                let mut cdiff = hyab(lr, lt).powf(QC);
                cdiff = if cdiff < pccmax {
                    cdiff * (PT / pccmax)
                } else {
                    PT + ((cdiff - pccmax) / (cmax - pccmax)) * (1.0 - PT)
                };

                let edge_r = (f[0] * f[0] + f[2] * f[2]).sqrt();
                let edge_t = (f[4] * f[4] + f[6] * f[6]).sqrt();
                let point_r = (f[1] * f[1] + f[3] * f[3]).sqrt();
                let point_t = (f[5] * f[5] + f[7] * f[7]).sqrt();
                let fd = (edge_r - edge_t).abs().max((point_r - point_t).abs());
                let fdiff = (std::f32::consts::FRAC_1_SQRT_2 * fd)
                    .powf(QF)
                    .clamp(0.0, 1.0);

                let e = cdiff.powf(1.0 - fdiff);
                *o = if e.is_finite() { e } else { 0.0 };
            }
        });
    }
}

/// Converts input pixels to `[f32; 3]`, replacing non-finite channels by 0.
/// Returns the converted images and the number of invalid pixels (a pixel is
/// invalid when either image has a non-finite channel there).
fn sanitize(test: &[Vec3], reference: &[Vec3]) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, usize) {
    let fix = |v: Vec3| v.to_array().map(|c| if c.is_finite() { c } else { 0.0 });
    let t: Vec<[f32; 3]> = test.par_iter().map(|&v| fix(v)).collect();
    let r: Vec<[f32; 3]> = reference.par_iter().map(|&v| fix(v)).collect();
    let invalid = test
        .par_iter()
        .zip(reference.par_iter())
        .filter(|(a, b)| !finite3(**a) || !finite3(**b))
        .count();
    (t, r, invalid)
}

fn check_dims(test: &[Vec3], reference: &[Vec3], width: usize, height: usize) {
    check_same_len(test, reference);
    assert_eq!(
        width.checked_mul(height),
        Some(test.len()),
        "image slices must hold width * height pixels"
    );
}

fn valid_ppd(ppd: f32) -> f32 {
    if ppd.is_finite() && ppd > 0.0 {
        ppd
    } else {
        default_ppd()
    }
}

fn mean_of(map: &[f32]) -> f64 {
    if map.is_empty() {
        0.0
    } else {
        map.par_iter().map(|&v| v as f64).sum::<f64>() / map.len() as f64
    }
}

/// LDR-FLIP error between `test` and `reference` (`width × height`,
/// row-major).
///
/// Input values are interpreted according to `encoding` (sRGB-encoded by
/// default, like FLIP's reference implementation) and clamped to `[0, 1]`.
/// Pipeline: linear RGB → YCxCz, CSF spatial filtering, back to linear RGB
/// (clamped), Hunt-adjusted CIELAB, HyAB difference raised to `qc = 0.7`
/// and remapped to `[0, 1]` (`pc = 0.4`, `pt = 0.95`); edge and point
/// feature differences on the achromatic channel (filter std
/// `0.5 · 0.082°`), `ΔE_f = (max(Δedge, Δpoint)/√2)^0.5`; final error
/// `ΔE_c^(1 − ΔE_f)`. Borders are clamp-to-edge.
///
/// Non-finite channels are treated as `0.0` and counted in
/// [`FlipResult::invalid`]. `params.ppd` is used; the HDR fields are ignored.
///
/// # Panics
/// If the slices differ in length or do not hold `width * height` pixels.
pub fn ldr_flip(
    test: &[Vec3],
    reference: &[Vec3],
    width: usize,
    height: usize,
    encoding: LdrEncoding,
    params: &FlipParams,
) -> FlipResult {
    check_dims(test, reference, width, height);
    let (mut t, mut r, invalid) = sanitize(test, reference);
    let decode = |img: &mut Vec<[f32; 3]>| {
        img.par_iter_mut().for_each(|p| {
            *p = p.map(|c| {
                let c = c.clamp(0.0, 1.0);
                match encoding {
                    LdrEncoding::Srgb => srgb_to_linear(c),
                    LdrEncoding::Linear => c,
                }
            })
        })
    };
    decode(&mut t);
    decode(&mut r);
    let kernel = FlipKernel::new(valid_ppd(params.ppd));
    let mut error_map = vec![0.0f32; t.len()];
    kernel.evaluate(
        &mut t,
        &mut r,
        width,
        height,
        &mut Scratch::default(),
        &mut error_map,
    );
    let mean = mean_of(&error_map);
    FlipResult {
        error_map,
        mean,
        invalid,
        exposures: None,
        exposure_map: Vec::new(),
        exposure_means: Vec::new(),
    }
}

/// Computes HDR-FLIP's automatic exposure range from a (sanitised,
/// non-negative) reference, following the HDR-FLIP paper: `c_start =
/// log2(x_max / Y_max)` and `c_stop = log2(x_max / Y_median)`, where `x_max`
/// is the input at which the tone mapper reaches 0.85.
///
/// Degenerate references are handled where the reference implementation
/// would produce infinities: a zero median falls back to the smallest
/// non-zero luminance, and an all-black reference uses `[0, 0]`.
fn auto_exposures(reference: &[[f32; 3]], tm: ToneMapper) -> (f32, f32) {
    let tc = tm.coefficients();
    let t = 0.85f32;
    let (a, b, c) = (tc[0] - t * tc[3], tc[1] - t * tc[4], tc[2] - t * tc[5]);
    let x_max = if a == 0.0 {
        -c / b
    } else {
        let d1 = -0.5 * (b / a);
        let d2 = (d1 * d1 - c / a).sqrt();
        d1 + d2
    };
    let mut lum: Vec<f32> = reference
        .par_iter()
        .map(|p| {
            let l = 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
            l.min(f32::MAX as f64) as f32
        })
        .collect();
    let y_max = lum.iter().copied().fold(0.0f32, f32::max);
    let y_min_nonzero = lum
        .iter()
        .copied()
        .filter(|&l| l > 0.0)
        .fold(f32::INFINITY, f32::min);
    if lum.is_empty() || y_max <= 0.0 {
        return (0.0, 0.0);
    }
    let mid = lum.len() / 2;
    let (_, median, _) = lum.select_nth_unstable_by(mid, f32::total_cmp);
    let median = if *median > 0.0 {
        *median
    } else {
        y_min_nonzero
    };
    let start = (x_max as f64 / y_max as f64).log2() as f32;
    let stop = (x_max as f64 / median as f64).log2() as f32;
    (start, stop)
}

/// HDR-FLIP error between linear-RGB `test` and `reference` images
/// (`width × height`, row-major).
///
/// For each of `count` exposures `c` evenly spaced in `[c_start, c_stop]`
/// (computed from the reference with the chosen tone mapper unless given in
/// `params`), both images are scaled by `2^c`, tone mapped, clamped to
/// `[0, 1]` and compared with LDR-FLIP (as linear RGB); the result is the
/// per-pixel maximum over exposures.
///
/// Non-finite channels are treated as `0.0` and counted in
/// [`FlipResult::invalid`]; negative values are clamped to `0.0` (the
/// reference implementation requires non-negative input). If the given
/// start exposure exceeds the stop exposure they are swapped.
///
/// # Panics
/// If the slices differ in length or do not hold `width * height` pixels.
pub fn hdr_flip(
    test: &[Vec3],
    reference: &[Vec3],
    width: usize,
    height: usize,
    params: &FlipParams,
) -> FlipResult {
    check_dims(test, reference, width, height);
    let (mut t, mut r, invalid) = sanitize(test, reference);
    for img in [&mut t, &mut r] {
        img.par_iter_mut().for_each(|p| *p = p.map(|c| c.max(0.0)));
    }
    let tm = params.tone_mapper;
    let given = |v: Option<f32>| v.filter(|x| x.is_finite());
    let (mut start, mut stop) = match (given(params.start_exposure), given(params.stop_exposure)) {
        (Some(a), Some(b)) => (a, b),
        (a, b) => {
            let (s, e) = auto_exposures(&r, tm);
            (a.unwrap_or(s), b.unwrap_or(e))
        }
    };
    if start > stop {
        std::mem::swap(&mut start, &mut stop);
    }
    let count = params
        .num_exposures
        .filter(|&n| n > 0)
        .unwrap_or_else(|| (stop - start).ceil().max(2.0) as usize);

    let kernel = FlipKernel::new(valid_ppd(params.ppd));
    let n = t.len();
    let mut error_map = vec![0.0f32; n];
    let mut exposure_map = vec![0.0f32; n];
    let mut tmp = vec![0.0f32; n];
    let range = ExposureRange { start, stop, count };
    let mut lt = vec![[0.0f32; 3]; n];
    let mut lr = vec![[0.0f32; 3]; n];
    let mut scratch = Scratch::default();
    let mut exposure_means = Vec::with_capacity(count);
    for i in 0..count {
        let exposure = range.exposure(i);
        let scale = 2.0f64.powf(exposure as f64);
        lt.par_iter_mut()
            .zip(t.par_iter())
            .for_each(|(o, &p)| *o = tm.apply(p, scale));
        lr.par_iter_mut()
            .zip(r.par_iter())
            .for_each(|(o, &p)| *o = tm.apply(p, scale));
        kernel.evaluate(&mut lt, &mut lr, width, height, &mut scratch, &mut tmp);
        exposure_means.push(mean_of(&tmp));
        let norm = if count > 1 {
            i as f32 / (count - 1) as f32
        } else {
            0.0
        };
        error_map
            .par_iter_mut()
            .zip(exposure_map.par_iter_mut())
            .zip(tmp.par_iter())
            .for_each(|((e, x), &v)| {
                if v > *e {
                    *e = v;
                    *x = norm;
                }
            });
    }
    let mean = mean_of(&error_map);
    FlipResult {
        error_map,
        mean,
        invalid,
        exposures: Some(range),
        exposure_map,
        exposure_means,
    }
}

/// The error of one image against the reference (the CSV log's
/// `relmse,flip,shadow_error,caustic_error`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageError {
    pub relmse: Option<f64>,
    pub flip: Option<f64>,
    /// The feature error over each mask of the reference ([`Feature::ALL`](crate::evaluation::features::Feature::ALL) order).
    pub features: [Option<f64>; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    // ---- deterministic image generators, mirrored from check/compare.py ----

    fn hash_u01(index: u64, seed: u64) -> f64 {
        let mut x = (index.wrapping_add(seed * 1000003) & 0xFFFF_FFFF) as u32;
        x ^= x >> 16;
        x = x.wrapping_mul(0x7FEB_352D);
        x ^= x >> 15;
        x = x.wrapping_mul(0x846C_A68B);
        x ^= x >> 16;
        (x >> 8) as f64 / 16777216.0
    }

    type Img = Vec<[f64; 3]>;

    fn noise3(w: usize, h: usize, seed: u64) -> Img {
        (0..w * h)
            .map(|i| std::array::from_fn(|c| hash_u01((i * 3 + c) as u64, seed)))
            .collect()
    }

    fn clamp01(v: f64) -> f64 {
        v.clamp(0.0, 1.0)
    }

    fn gradient(w: usize, h: usize) -> (Img, Img) {
        let n = noise3(w, h, 1);
        let mut r = Vec::new();
        let mut t = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let u = x as f64 / (w as f64 - 1.0);
                let v = y as f64 / (h as f64 - 1.0);
                let p = [u, v, 0.25 + 0.5 * u * v];
                let q = n[y * w + x];
                t.push(std::array::from_fn(|c| clamp01(p[c] + 0.12 * (q[c] - 0.5))));
                r.push(p);
            }
        }
        (r, t)
    }

    fn edge_image(w: usize, h: usize, shift: usize) -> Img {
        let mut img = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let mut val = if x >= 50 + shift { 0.8 } else { 0.15 };
                if x >= 90 + shift && x < 92 + shift {
                    val = 1.0;
                }
                if (40..43).contains(&y) && x < 40 {
                    val = 0.95;
                }
                img.push([val, val, val * 0.9]);
            }
        }
        img
    }

    fn edges(w: usize, h: usize) -> (Img, Img) {
        (edge_image(w, h, 0), edge_image(w, h, 3))
    }

    fn patches(w: usize, h: usize) -> (Img, Img) {
        let bw = w.div_ceil(8);
        let mut r = Vec::new();
        let mut t = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let block = (y / 8) * bw + x / 8;
                let p: [f64; 3] =
                    std::array::from_fn(|c| hash_u01((block * 3 + c) as u64, 2) * 0.9 + 0.05);
                t.push([
                    0.7 * p[0] + 0.3 * p[1],
                    0.7 * p[1] + 0.3 * p[2],
                    0.7 * p[2] + 0.3 * p[0],
                ]);
                r.push(p);
            }
        }
        (r, t)
    }

    fn noisy(w: usize, h: usize) -> (Img, Img) {
        let a = noise3(w, h, 3);
        let b = noise3(w, h, 4);
        let r: Img = a.iter().map(|p| p.map(|v| 0.5 + 0.4 * (v - 0.5))).collect();
        let t = r
            .iter()
            .zip(&b)
            .map(|(p, q)| std::array::from_fn(|c| clamp01(p[c] + 0.04 * (q[c] - 0.5))))
            .collect();
        (r, t)
    }

    fn to_hdr(img: &Img, w: usize) -> Img {
        img.iter()
            .enumerate()
            .map(|(i, p)| {
                let u = (i % w) as f64 / (w as f64 - 1.0);
                p.map(|v| v * v * (1.0 + 19.0 * u))
            })
            .collect()
    }

    fn to_vec3(img: &Img) -> Vec<Vec3> {
        img.iter()
            .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32))
            .collect()
    }

    fn case_images(name: &str, kind: &str, w: usize, h: usize) -> (Vec<Vec3>, Vec<Vec3>) {
        let (r, t) = match name {
            "gradient" => gradient(w, h),
            "edges" => edges(w, h),
            "patches" => patches(w, h),
            "noise" => noisy(w, h),
            "emitter" => gradient(w, h),
            other => panic!("unknown fixture case {other}"),
        };
        if kind == "hdr" {
            let (mut r, mut t) = (to_hdr(&r, w), to_hdr(&t, w));
            if name == "emitter" {
                // An 8x8 block of 500.0 at x in [20, 28), y in [10, 18).
                for img in [&mut r, &mut t] {
                    for y in 10..18 {
                        for x in 20..28 {
                            img[y * w + x] = [500.0; 3];
                        }
                    }
                }
            }
            (to_vec3(&r), to_vec3(&t))
        } else {
            (to_vec3(&r), to_vec3(&t))
        }
    }

    fn fixture_text() -> String {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for dir in ["tests/fixtures/flip", "fixtures"] {
            let p = root.join(dir).join("flip_reference.txt");
            if let Ok(s) = std::fs::read_to_string(&p) {
                return s;
            }
        }
        panic!("flip_reference.txt not found under tests/fixtures/flip/ or fixtures/");
    }

    fn sum(img: &[Vec3]) -> f64 {
        img.iter()
            .map(|p| p.x as f64 + p.y as f64 + p.z as f64)
            .sum()
    }

    fn run(
        name: &str,
        kind: &str,
        w: usize,
        h: usize,
        p: &FlipParams,
    ) -> (Vec<Vec3>, Vec<Vec3>, FlipResult) {
        let (r, t) = case_images(name, kind, w, h);
        let p = *p;
        let res = if kind == "hdr" {
            hdr_flip(&t, &r, w, h, &p)
        } else {
            ldr_flip(&t, &r, w, h, LdrEncoding::Srgb, &p)
        };
        (r, t, res)
    }

    #[test]
    fn flip_matches_reference_fixtures() {
        let text = fixture_text();
        let mut cases = 0;
        let mut report = String::new();
        let mut current: Option<(String, String, usize, FlipResult)> = None;
        for line in text.lines() {
            let f: Vec<&str> = line.split_whitespace().collect();
            match f.first().copied() {
                Some("case") => {
                    let (name, kind) = (f[1], f[2]);
                    let w: usize = f[3].parse().unwrap();
                    let h: usize = f[4].parse().unwrap();
                    let expected: f64 = f[5].parse().unwrap();
                    let tone_mapper = match f[12] {
                        "aces" => ToneMapper::Aces,
                        "hable" => ToneMapper::Hable,
                        "reinhard" => ToneMapper::Reinhard,
                        other => panic!("unknown tone mapper {other}"),
                    };
                    let params = FlipParams {
                        ppd: f[11].parse().unwrap(),
                        tone_mapper,
                        ..FlipParams::default()
                    };
                    let (r, t, res) = run(name, kind, w, h, &params);
                    // The regenerated images must be the ones the reference saw.
                    let (sr, st): (f64, f64) = (f[6].parse().unwrap(), f[7].parse().unwrap());
                    assert!(
                        (sum(&r) - sr).abs() < 1e-6 * sr.max(1.0),
                        "{name} {kind} ref"
                    );
                    assert!(
                        (sum(&t) - st).abs() < 1e-6 * st.max(1.0),
                        "{name} {kind} test"
                    );
                    if kind == "hdr" {
                        let e = res.exposures.unwrap();
                        let (s0, s1): (f32, f32) = (f[8].parse().unwrap(), f[9].parse().unwrap());
                        let cnt: usize = f[10].parse().unwrap();
                        assert!((e.start - s0).abs() < 1e-4, "{name} start {}", e.start);
                        assert!((e.stop - s1).abs() < 1e-4, "{name} stop {}", e.stop);
                        assert_eq!(e.count, cnt, "{name} exposure count");
                    }
                    let diff = (res.mean - expected).abs();
                    report.push_str(&format!(
                        "{name:9} {kind} ppd={:5.2} {:8} ref={expected:.6} ours={:.6} diff={diff:.2e}\n",
                        params.ppd, f[12], res.mean
                    ));
                    assert!(diff < 1e-3, "{name} {kind}: {} vs {expected}", res.mean);
                    cases += 1;
                    current = Some((name.into(), kind.into(), w, res));
                }
                Some("pixel") => {
                    let (cname, ckind, w, res) = current.as_ref().unwrap();
                    assert!(cname == f[1] && ckind == f[2]);
                    let x: usize = f[3].parse().unwrap();
                    let y: usize = f[4].parse().unwrap();
                    let v: f32 = f[5].parse().unwrap();
                    let ours = res.error_map[y * w + x];
                    assert!(
                        (ours - v).abs() < 1e-4,
                        "{cname} {ckind} ({x},{y}): {ours} vs {v}"
                    );
                }
                _ => {}
            }
        }
        eprintln!("{report}");
        assert_eq!(cases, 12);
    }

    fn ramp(w: usize, h: usize, k: f32) -> Vec<Vec3> {
        (0..w * h)
            .map(|i| {
                let x = (i % w) as f32 / w as f32;
                let y = (i / w) as f32 / h as f32;
                Vec3::new(x * k, y * k, (x + y) * 0.5 * k)
            })
            .collect()
    }

    #[test]
    fn identical_images_have_zero_error() {
        let img = ramp(40, 30, 0.9);
        let l = ldr_flip(
            &img,
            &img,
            40,
            30,
            LdrEncoding::Srgb,
            &FlipParams::default(),
        );
        assert_eq!(l.mean, 0.0);
        assert!(l.error_map.iter().all(|&v| v == 0.0));
        let hdr = ramp(40, 30, 15.0);
        let hres = hdr_flip(&hdr, &hdr, 40, 30, &FlipParams::default());
        assert_eq!(hres.mean, 0.0);
        assert_eq!(mse(&img, &img).value, 0.0);
        assert_eq!(rel_mse(&img, &img, DEFAULT_REL_MSE_EPS).value, 0.0);
    }

    #[test]
    fn black_vs_white_is_near_max() {
        let (w, h) = (32, 32);
        let black = vec![Vec3::ZERO; w * h];
        let white = vec![Vec3::ONE; w * h];
        let r = ldr_flip(
            &black,
            &white,
            w,
            h,
            LdrEncoding::Linear,
            &FlipParams::default(),
        );
        assert!(r.mean > 0.9 && r.mean <= 1.0, "{}", r.mean);
    }

    #[test]
    fn cbrt_pos_is_accurate() {
        let mut v = 0.008856f32;
        while v < 1e6 {
            let e = (cbrt_pos(v) as f64 - (v as f64).cbrt()).abs() / (v as f64).cbrt();
            assert!(e < 2e-7, "{v}: {e}");
            v *= 1.01;
        }
    }

    #[test]
    fn default_ppd_is_about_67() {
        assert!((default_ppd() - 67.0206).abs() < 1e-3);
        assert!((FlipParams::default().ppd - default_ppd()).abs() < 1e-6);
    }

    #[test]
    fn filters_are_normalised() {
        let s = spatial_filter(default_ppd());
        assert_eq!(s.len(), 21);
        let sum = s.iter().fold([0.0f32; 4], |mut a, t| {
            for k in 0..4 {
                a[k] += t[k];
            }
            a
        });
        assert!((sum[0] - 1.0).abs() < 1e-5 && (sum[1] - 1.0).abs() < 1e-5);
        assert!(((sum[2] * sum[2] + sum[3] * sum[3]).sqrt() - 1.0).abs() < 1e-5);
        let f = feature_filter(default_ppd());
        assert_eq!(f.len(), 19);
        let g: f32 = f.iter().map(|t| t[0]).sum();
        let dpos: f32 = f.iter().map(|t| t[1].max(0.0)).sum();
        let ddneg: f32 = f.iter().map(|t| t[2].min(0.0)).sum();
        assert!((g - 1.0).abs() < 1e-5 && (dpos - 1.0).abs() < 1e-5);
        assert!((ddneg + 1.0).abs() < 1e-5);
    }

    #[test]
    fn srgb_and_linear_encodings_differ_consistently() {
        let (w, h) = (24, 24);
        let a = ramp(w, h, 0.8);
        let b: Vec<Vec3> = a.iter().map(|p| *p * 0.9).collect();
        let linear = |img: &[Vec3]| -> Vec<Vec3> {
            img.iter()
                .map(|p| {
                    Vec3::new(
                        srgb_to_linear(p.x),
                        srgb_to_linear(p.y),
                        srgb_to_linear(p.z),
                    )
                })
                .collect()
        };
        let (lin, lin_b) = (linear(&a), linear(&b));
        let p = FlipParams::default();
        let s = ldr_flip(&b, &a, w, h, LdrEncoding::Srgb, &p);
        let l = ldr_flip(&lin_b, &lin, w, h, LdrEncoding::Linear, &p);
        assert!((s.mean - l.mean).abs() < 1e-6);
    }

    #[test]
    fn non_finite_inputs_are_counted_and_never_nan() {
        let (w, h) = (16, 12);
        let r = ramp(w, h, 4.0);
        let mut t = r.clone();
        t[3] = Vec3::new(f32::NAN, 0.5, 0.5);
        t[20] = Vec3::new(0.1, f32::INFINITY, 0.5);
        let mut r2 = r.clone();
        r2[20] = Vec3::splat(f32::NEG_INFINITY);
        r2[50] = Vec3::new(0.0, 0.0, f32::NAN);
        let p = FlipParams::default();
        let l = ldr_flip(&t, &r2, w, h, LdrEncoding::Srgb, &p);
        assert_eq!(l.invalid, 3);
        assert!(l.mean.is_finite() && l.error_map.iter().all(|v| v.is_finite()));
        let hr = hdr_flip(&t, &r2, w, h, &p);
        assert_eq!(hr.invalid, 3);
        assert!(hr.mean.is_finite() && hr.error_map.iter().all(|v| v.is_finite()));
        let m = rel_mse(&t, &r2, DEFAULT_REL_MSE_EPS);
        assert_eq!(m.invalid, 3);
        assert!(m.value.is_finite());
        let map = rel_mse_map(&t, &r2, DEFAULT_REL_MSE_EPS);
        assert_eq!(map[3], 0.0);
        assert!(map.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn extreme_finite_inputs_never_nan() {
        let (w, h) = (16, 16);
        let vals = [0.0, -5.0, 1e-30, 3e38, f32::MAX, -f32::MAX, 1e20];
        let t: Vec<Vec3> = (0..w * h)
            .map(|i| Vec3::new(vals[i % 7], vals[(i / 3) % 7], vals[(i / 5) % 7]))
            .collect();
        let r: Vec<Vec3> = t.iter().rev().copied().collect();
        for tm in [ToneMapper::Aces, ToneMapper::Hable, ToneMapper::Reinhard] {
            let p = FlipParams {
                tone_mapper: tm,
                ..FlipParams::default()
            };
            let res = hdr_flip(&t, &r, w, h, &p);
            assert!(res.mean.is_finite(), "{tm:?}");
            assert!(res.error_map.iter().all(|v| v.is_finite() && *v >= 0.0));
        }
        let l = ldr_flip(&t, &r, w, h, LdrEncoding::Srgb, &FlipParams::default());
        assert!(l.error_map.iter().all(|v| v.is_finite()));
        // All-black reference: exposures must stay finite.
        let black = vec![Vec3::ZERO; w * h];
        let res = hdr_flip(&t, &black, w, h, &FlipParams::default());
        assert!(res.mean.is_finite());
        assert!(!rel_mse(&t, &r, 1e-2).value.is_nan());
        assert!(!mse(&t, &r).value.is_nan());
    }

    #[test]
    fn explicit_exposures_are_used() {
        let (w, h) = (20, 20);
        let r = ramp(w, h, 10.0);
        let t: Vec<Vec3> = r.iter().map(|p| *p * 1.3).collect();
        let p = FlipParams {
            start_exposure: Some(1.0),
            stop_exposure: Some(-2.0),
            num_exposures: Some(4),
            ..FlipParams::default()
        };
        let res = hdr_flip(&t, &r, w, h, &p);
        let e = res.exposures.unwrap();
        assert_eq!((e.start, e.stop, e.count), (-2.0, 1.0, 4));
        assert!(res.mean > 0.0);
        assert!(res.exposure_map.iter().all(|&x| (0.0..=1.0).contains(&x)));
        let one = hdr_flip(
            &t,
            &r,
            w,
            h,
            &FlipParams {
                num_exposures: Some(1),
                ..p
            },
        );
        assert!(one.mean.is_finite() && one.mean > 0.0);
        // Each exposure's mean is that exposure alone (a one-exposure run at it), and none
        // exceeds the mean of the per-pixel maximum.
        assert_eq!(res.exposure_means.len(), 4);
        for (i, &m) in res.exposure_means.iter().enumerate() {
            let c = -2.0 + i as f32;
            let alone = hdr_flip(
                &t,
                &r,
                w,
                h,
                &FlipParams {
                    start_exposure: Some(c),
                    stop_exposure: Some(c),
                    num_exposures: Some(1),
                    ..p
                },
            );
            assert_eq!(alone.exposure_means, [alone.mean]);
            assert!(
                (m - alone.mean).abs() < 1e-12,
                "exposure {c}: {m} vs {}",
                alone.mean
            );
            assert!(m <= res.mean + 1e-12);
        }
        assert!(
            ldr_flip(&t, &r, w, h, LdrEncoding::Srgb, &p)
                .exposure_means
                .is_empty()
        );
    }

    #[test]
    fn mse_and_rel_mse_values() {
        let r = vec![Vec3::new(1.0, 0.0, 2.0), Vec3::new(0.5, 0.5, 0.5)];
        let t = vec![Vec3::new(2.0, 0.1, 2.0), Vec3::new(0.5, 0.5, 0.0)];
        let m = mse(&t, &r);
        let expected = (1.0 + 0.01 + 0.0 + 0.0 + 0.0 + 0.25) / 6.0;
        assert!((m.value - expected).abs() < 1e-7);
        assert_eq!(m.invalid, 0);
        let rm = rel_mse(&t, &r, 0.01);
        let e = 0.01f64;
        let expected = (1.0 / (1.0 + e) + (0.1f32 as f64).powi(2) / e + 0.25 / (0.25 + e)) / 6.0;
        assert!(
            (rm.value - expected).abs() < 1e-6,
            "{} {expected}",
            rm.value
        );
        let map = rel_mse_map(&t, &r, 0.01);
        let mean_map = map.iter().map(|&v| v as f64).sum::<f64>() / 2.0;
        assert!((mean_map - rm.value).abs() < 1e-6);
        let empty = rel_mse(&[], &[], 0.01);
        assert_eq!((empty.value, empty.invalid), (0.0, 0));
    }

    #[test]
    #[should_panic]
    fn mismatched_sizes_panic() {
        let a = vec![Vec3::ZERO; 4];
        let b = vec![Vec3::ZERO; 5];
        let _ = mse(&a, &b);
    }

    #[test]
    fn degenerate_sizes() {
        let one = vec![Vec3::splat(0.3)];
        let two = vec![Vec3::splat(0.6)];
        let r = ldr_flip(&two, &one, 1, 1, LdrEncoding::Srgb, &FlipParams::default());
        assert!(r.mean > 0.0 && r.mean.is_finite());
        let e = ldr_flip(&[], &[], 0, 0, LdrEncoding::Srgb, &FlipParams::default());
        assert_eq!(e.mean, 0.0);
        let eh = hdr_flip(&[], &[], 0, 7, &FlipParams::default());
        assert_eq!(eh.mean, 0.0);
    }

    /// Timing check: `cargo test --release -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn hdr_flip_512_timing() {
        let (w, h) = (512, 512);
        let (r, t) = noisy(w, h);
        let (r, t) = (to_vec3(&to_hdr(&r, w)), to_vec3(&to_hdr(&t, w)));
        let p = FlipParams::default();
        let _ = hdr_flip(&t, &r, w, h, &p); // warm-up
        let start = std::time::Instant::now();
        let res = hdr_flip(&t, &r, w, h, &p);
        let el = start.elapsed();
        eprintln!(
            "hdr_flip 512x512: {:?} ({} exposures, {} threads), mean {:.5}",
            el,
            res.exposures.unwrap().count,
            rayon::current_num_threads(),
            res.mean
        );
        // A render-like pair with a bright emitter: many automatic exposures.
        let lit = |img: &[Vec3]| -> Vec<Vec3> {
            img.iter()
                .enumerate()
                .map(|(i, &p)| {
                    let (x, y) = (i % w, i / w);
                    if (200..260).contains(&x) && (20..60).contains(&y) {
                        Vec3::splat(800.0)
                    } else {
                        p
                    }
                })
                .collect()
        };
        let (rl, tl) = (lit(&r), lit(&t));
        let start = std::time::Instant::now();
        let res = hdr_flip(&tl, &rl, w, h, &p);
        eprintln!(
            "hdr_flip 512x512 with emitter: {:?} ({} exposures), mean {:.5}",
            start.elapsed(),
            res.exposures.unwrap().count,
            res.mean
        );
        let start = std::time::Instant::now();
        let _ = ldr_flip(&t, &r, w, h, LdrEncoding::Linear, &p);
        eprintln!("ldr_flip 512x512: {:?}", start.elapsed());
    }
}
