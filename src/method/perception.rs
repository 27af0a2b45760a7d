//! Perceptual threshold map after Ramasubramanian, Pattanaik & Greenberg (1999), "A Perceptually
//! Based Physical Error Metric for Realistic Image Synthesis" — the per-pixel luminance change the
//! eye cannot see, used by the incremental strategy (thesis §3.7.1, Fig. 3.9; docs/method.md, Render) to decide
//! when a pixel has converged (standard error ≤ threshold).
//!
//! The model has a luminance-dependent and a spatially-dependent part:
//!
//! 1. **Adaptation luminance** `L_a`: the image's Gaussian (Burt–Adelson) pyramid level whose pixel
//!    covers about [`ThresholdParams::adaptation_degrees`] of visual angle (1° by default, the
//!    foveal field), expanded back to full resolution. A uniform image adapts to its own luminance,
//!    exactly.
//! 2. **Threshold-vs-intensity** [`tvi`]`(L_a)`: the piecewise log–log fit Ward Larson, Rushmeier &
//!    Piatko (1997) made of Ferwerda et al.'s rod and cone data, as the paper uses; Weber's law
//!    (ΔL ≈ 5.6 % of L) above ≈ 80 cd/m².
//! 3. **Spatial masking**: a Laplacian pyramid of the luminance; in band k the local band-limited
//!    contrast (Peli 1990: band value over the local mean one octave lower) is expressed in
//!    threshold units by multiplying with the contrast sensitivity [`csf`] at the band's centre
//!    frequency, and turned into a threshold elevation by Daly's masking function
//!    [`masking_elevation`] (≈ 1 below threshold contrast, a power law with exponent 0.7 above).
//!    The bands' elevations are combined as a CSF-weighted mean — an error is mostly seen in the
//!    bands where the eye is most sensitive, so masking confined to one band raises a broadband
//!    threshold only by that band's share. (The combination rule is this module's choice; the paper
//!    leaves it open.)
//!
//! threshold = [`tvi`]`(L_a)` × elevation, converted back to the input's units.
//!
//! Units: the input is linear luminance in renderer units (radiance); it is multiplied by
//! [`ThresholdParams::nits_per_unit`] (default 100: radiance 1 ↦ 100 cd/m², a display white) to get
//! cd/m², and the threshold is divided by it again. Non-finite and negative inputs are treated as 0;
//! luminances above [`MAX_LUMINANCE`] cd/m² are clamped, so every output is finite and positive.
//!
//! All passes are separable and computed per output row in parallel with rayon; every pixel's
//! arithmetic is fixed, so results do not depend on the number of threads.

use rayon::prelude::*;

/// Luminance in cd/m² (10^−3.94) below which the TVI is flat: the absolute dark threshold. Also the
/// floor of the local mean in the contrast computation (contrast against a darker mean means
/// nothing to the eye).
pub const DARK_LUMINANCE: f32 = 1.148_153_6e-4;

/// Largest luminance in cd/m² the model accepts; larger values are clamped (the sun's disc is
/// ≈ 1.6·10⁹ cd/m²).
pub const MAX_LUMINANCE: f32 = 1.0e12;

/// Output rows per rayon task in the separable passes (fixed, so the work split never depends on
/// the thread count).
const ROWS_PER_TASK: usize = 8;

/// Parameters of the threshold map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThresholdParams {
    /// cd/m² per unit of input luminance (default 100: radiance 1 is a 100 cd/m² display white).
    /// A non-finite or non-positive value is replaced by 1.
    pub nits_per_unit: f32,
    /// Pixels per degree of visual angle (default 30: a 512-pixel image seen at ≈ 17° — about a
    /// 30 cm wide picture at 1 m). Sets the bands' frequencies and, with `adaptation_degrees`, the
    /// number of pyramid levels; when their product is below ≈ 1.4 (or non-finite) no level is
    /// built: L_a is the pixel's own luminance and there is no masking.
    pub pixels_per_degree: f32,
    /// Size of the adaptation field in degrees (default 1°, the fovea).
    pub adaptation_degrees: f32,
    /// Whether spatial masking raises the threshold (default true; false gives plain TVI(L_a)).
    pub masking: bool,
}

impl Default for ThresholdParams {
    fn default() -> Self {
        Self {
            nits_per_unit: 100.0,
            pixels_per_degree: 30.0,
            adaptation_degrees: 1.0,
            masking: true,
        }
    }
}

/// The map and the two factors it is the product of, all per pixel, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ThresholdDetail {
    /// Adaptation luminance L_a in cd/m².
    pub adaptation: Vec<f32>,
    /// Masking elevation factor (≥ 1; exactly 1 where the image has no contrast or masking is off).
    pub elevation: Vec<f32>,
    /// Threshold ΔL in the input's units: `tvi(L_a) · elevation / nits_per_unit`.
    pub threshold: Vec<f32>,
}

/// Maps NaN, ±∞ and negative values to 0 and clamps to [`MAX_LUMINANCE`].
#[inline]
fn sanitize(v: f32) -> f32 {
    if v.is_finite() && v > 0.0 {
        v.min(MAX_LUMINANCE)
    } else {
        0.0
    }
}

/// log10 ΔL at the joint log L_a = −1.44 of the published fit, where the next piece starts
/// 0.012 lower; pieces are clamped from below by it so the TVI is monotone.
const TVI_JOINT_SCOTOPIC: f32 = -1.823_012_6;
/// log10 ΔL at the joint log L_a = 1.9 (next piece starts 0.003 lower), same treatment.
const TVI_JOINT_PHOTOPIC: f32 = 0.648_137_5;

/// Threshold-vs-intensity: the just-visible luminance increment ΔL (cd/m²) against a background the
/// eye is adapted to, `la` in cd/m² (Ward Larson, Rushmeier & Piatko 1997, after Ferwerda et al.
/// 1996, as used by Ramasubramanian et al. 1999):
///
/// | log10 L_a          | log10 ΔL                         |
/// |--------------------|----------------------------------|
/// | < −3.94            | −2.86                            |
/// | [−3.94, −1.44)     | (0.405 log L_a + 1.6)^2.18 − 2.86 |
/// | [−1.44, −0.0184)   | log L_a − 0.395                  |
/// | [−0.0184, 1.9)     | (0.249 log L_a + 0.65)^2.7 − 0.72 |
/// | ≥ 1.9              | log L_a − 1.255                  |
///
/// The published pieces step down by 0.012 and 0.003 log units at −1.44 and 1.9; here each is
/// clamped from below by the previous piece's end value, so the function is monotone
/// non-decreasing (the flat stretches are 0.012 and 0.003 decades long). Non-finite, zero and
/// negative `la` are treated as 0 (→ 10^−2.86).
pub fn tvi(la: f32) -> f32 {
    let la = sanitize(la);
    if la <= DARK_LUMINANCE {
        return exp10(-2.86);
    }
    let x = la.log10();
    let r = if x < -3.94 {
        -2.86
    } else if x < -1.44 {
        (0.405 * x + 1.6).max(0.0).powf(2.18) - 2.86
    } else if x < -0.0184 {
        (x - 0.395).max(TVI_JOINT_SCOTOPIC)
    } else if x < 1.9 {
        (0.249 * x + 0.65).powf(2.7) - 0.72
    } else {
        (x - 1.255).max(TVI_JOINT_PHOTOPIC)
    };
    exp10(r)
}

#[inline]
fn exp10(x: f32) -> f32 {
    (x * std::f32::consts::LN_10).exp()
}

/// Contrast sensitivity (1 / threshold contrast) of a grating of `freq_cpd` cycles per degree seen
/// at adaptation luminance `la` cd/m² — the fit Ramasubramanian et al. use (after Barten 1989 /
/// Daly 1993):
///
/// S(ρ, L_a) = a ρ e^{−bρ} √(1 + 0.06 e^{bρ}), a = 440 (1 + 0.7/L_a)^−0.2, b = 0.3 (1 + 100/L_a)^0.15,
///
/// evaluated as a ρ √(e^{−2bρ} + 0.06 e^{−bρ}) so it cannot overflow. It peaks at ≈ 3.3 cpd (≈ 500)
/// at 100 cd/m², moving to lower frequencies and sensitivities in the dark. Non-positive or
/// non-finite frequencies give 0; `la` is sanitised like [`tvi`]'s and floored at
/// [`DARK_LUMINANCE`].
pub fn csf(freq_cpd: f32, la: f32) -> f32 {
    if !(freq_cpd.is_finite() && freq_cpd > 0.0) {
        return 0.0;
    }
    let f = freq_cpd.min(1.0e4);
    let la = sanitize(la).max(DARK_LUMINANCE);
    let a = 440.0 * (1.0 + 0.7 / la).powf(-0.2);
    let b = 0.3 * (1.0 + 100.0 / la).powf(0.15);
    let e = (-b * f).exp();
    a * f * (e * e + 0.06 * e).sqrt()
}

/// Daly's (1993) masking constants: elevation = (1 + (K1 (K2 c)^S)^B)^{1/B}.
const MASK_K1: f32 = 0.0153;
const MASK_K2: f32 = 392.498;
const MASK_S: f32 = 0.7;
const MASK_B: f32 = 4.0;

/// Threshold elevation caused by a masker of normalised contrast `contrast` (contrast × contrast
/// sensitivity, so 1 = the masker is just visible): Daly's masking function
/// (1 + (0.0153 (392.498 c)^0.7)^4)^{1/4}, as in Ramasubramanian et al. It is 1 at c = 0, ≈ 1.19
/// at c = 1 (where the two asymptotes meet) and ≈ c^0.7 above. Monotone; NaN and non-positive
/// contrasts give 1; contrasts are capped at 10⁶ (elevation ≈ 1.6·10⁴).
pub fn masking_elevation(contrast: f32) -> f32 {
    if contrast.is_nan() || contrast <= 0.0 {
        return 1.0;
    }
    let c = contrast.min(1.0e6);
    // (K1 (K2 c)^S)^B = K1^B (K2 c)^(S·B); B = 4, so the 1/B-th root is two square roots.
    let t = MASK_K1.powi(4) * (MASK_K2 * c).powf(MASK_S * MASK_B);
    (1.0 + t).sqrt().sqrt()
}

/// A single-channel image plane (one pyramid level).
#[derive(Clone, Debug)]
struct Plane {
    w: usize,
    h: usize,
    data: Vec<f32>,
}

/// A 1-D resampling: output sample i = Σ_t wt[i][t] · input[idx[i][t]] (unused taps have weight 0).
struct Taps {
    idx: Vec<[usize; 5]>,
    wt: Vec<[f64; 5]>,
    /// Taps in use (the first `n` of each sample's five; unused ones have weight 0).
    n: usize,
}

/// Mirror `i` into 0..n without repeating the edge sample (… 2 1 | 0 1 2 … n−2 n−1 | n−2 …).
fn reflect(i: isize, n: usize) -> usize {
    if n <= 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let m = i.rem_euclid(period);
    (if m >= n as isize { period - m } else { m }) as usize
}

/// Burt–Adelson REDUCE taps (5-tap binomial [1 4 6 4 1]/16, a = 0.375, then decimation by two)
/// from `n` samples to ⌈n/2⌉, mirrored at the ends. The weights are dyadic, so with f64
/// accumulation a constant signal is reproduced bit-exactly.
fn reduce_taps(n: usize) -> Taps {
    const W: [f64; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
    let m = n.div_ceil(2);
    let idx = (0..m)
        .map(|i| std::array::from_fn(|t| reflect(2 * i as isize + t as isize - 2, n)))
        .collect();
    Taps {
        idx,
        wt: vec![W; m],
        n: 5,
    }
}

/// Burt–Adelson EXPAND taps from `nc` coarse samples to `n` fine ones (4 × the binomial kernel on
/// the zero-stuffed signal: even samples (1 6 1)/8 of their three coarse neighbours, odd ones (1 1)/2
/// of their two). Coarse samples beyond the ends are mirrored at fine resolution.
fn expand_taps(nc: usize, n: usize) -> Taps {
    let coarse = |i: isize| -> usize {
        if (0..nc as isize).contains(&i) {
            i as usize
        } else {
            (reflect(2 * i, n) / 2).min(nc - 1)
        }
    };
    let mut idx = Vec::with_capacity(n);
    let mut wt = Vec::with_capacity(n);
    for x in 0..n {
        let i = (x / 2) as isize;
        if x % 2 == 0 {
            idx.push([coarse(i - 1), coarse(i), coarse(i + 1), 0, 0]);
            wt.push([1.0 / 8.0, 6.0 / 8.0, 1.0 / 8.0, 0.0, 0.0]);
        } else {
            idx.push([coarse(i), coarse(i + 1), 0, 0, 0]);
            wt.push([0.5, 0.5, 0.0, 0.0, 0.0]);
        }
    }
    Taps { idx, wt, n: 3 }
}

/// Resamples each row of a `w`-wide image with `taps` (output width = taps length).
fn apply_rows(src: &[f32], w: usize, taps: &Taps) -> Vec<f32> {
    match taps.n {
        3 => apply_rows_n::<3>(src, w, taps),
        _ => apply_rows_n::<5>(src, w, taps),
    }
}

fn apply_rows_n<const N: usize>(src: &[f32], w: usize, taps: &Taps) -> Vec<f32> {
    let ow = taps.idx.len();
    let h = src.len() / w.max(1);
    let mut out = vec![0.0f32; ow * h];
    out.par_chunks_mut(ow * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(task, chunk)| {
            for (r, orow) in chunk.chunks_mut(ow).enumerate() {
                let y = task * ROWS_PER_TASK + r;
                let row = &src[y * w..(y + 1) * w];
                for (o, (idx, wt)) in orow.iter_mut().zip(taps.idx.iter().zip(&taps.wt)) {
                    let mut acc = 0.0f64;
                    for t in 0..N {
                        acc += wt[t] * row[idx[t]] as f64;
                    }
                    *o = acc as f32;
                }
            }
        });
    out
}

/// Resamples each column of a `w`-wide image with `taps` (output height = taps length).
fn apply_cols(src: &[f32], w: usize, taps: &Taps) -> Vec<f32> {
    let oh = taps.idx.len();
    let mut out = vec![0.0f32; w * oh];
    out.par_chunks_mut(w * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(task, chunk)| {
            let mut acc = vec![0.0f64; w];
            for (r, orow) in chunk.chunks_mut(w).enumerate() {
                let y = task * ROWS_PER_TASK + r;
                acc.iter_mut().for_each(|a| *a = 0.0);
                for t in 0..taps.n {
                    let wt = taps.wt[y][t];
                    if wt == 0.0 {
                        continue;
                    }
                    let row = &src[taps.idx[y][t] * w..(taps.idx[y][t] + 1) * w];
                    for (a, &v) in acc.iter_mut().zip(row) {
                        *a += wt * v as f64;
                    }
                }
                for (o, &a) in orow.iter_mut().zip(&acc) {
                    *o = a as f32;
                }
            }
        });
    out
}

fn reduce(p: &Plane) -> Plane {
    let (w, h) = (p.w.div_ceil(2), p.h.div_ceil(2));
    let rows = apply_rows(&p.data, p.w, &reduce_taps(p.w));
    let data = apply_cols(&rows, w, &reduce_taps(p.h));
    Plane { w, h, data }
}

fn expand(p: &Plane, w: usize, h: usize) -> Plane {
    let rows = apply_rows(&p.data, p.w, &expand_taps(p.w, w));
    let data = apply_cols(&rows, w, &expand_taps(p.h, h));
    Plane { w, h, data }
}

/// Centre frequency (cycles/degree) of Laplacian band `k`: the band spans the octave
/// [N/2^{k+1}, N/2^k] below the Nyquist frequency N = ppd/2, centred (geometrically) at N/2^{k+½}.
pub fn band_frequency(k: usize, pixels_per_degree: f32) -> f32 {
    0.5 * pixels_per_degree / 2f32.powf(k as f32 + 0.5)
}

/// Number of pyramid levels above full resolution used for the adaptation field: 2^level ≈
/// `adaptation_degrees · pixels_per_degree`, limited to the levels the image has (a level is made
/// while either side is still larger than one pixel). This is also the number of masking bands.
pub fn adaptation_level(width: usize, height: usize, params: &ThresholdParams) -> usize {
    let field = params.adaptation_degrees * params.pixels_per_degree;
    let wanted = if field.is_finite() && field > 1.0 {
        field.log2().round().clamp(0.0, 30.0) as usize
    } else {
        0
    };
    let mut available = 0;
    let (mut w, mut h) = (width, height);
    while (w > 1 || h > 1) && available < wanted {
        w = w.div_ceil(2);
        h = h.div_ceil(2);
        available += 1;
    }
    available
}

/// The threshold map with its adaptation luminance and masking elevation; see the module docs for
/// the model. `lum` is row-major, `width × height`, in renderer units.
///
/// # Panics
/// If `lum.len() != width * height`.
pub fn threshold_map_detail(
    lum: &[f32],
    width: usize,
    height: usize,
    params: &ThresholdParams,
) -> ThresholdDetail {
    assert_eq!(lum.len(), width * height, "luminance buffer size");
    if lum.is_empty() {
        return ThresholdDetail::default();
    }
    let nits = if params.nits_per_unit.is_finite() && params.nits_per_unit > 0.0 {
        params.nits_per_unit
    } else {
        1.0
    };
    let base = Plane {
        w: width,
        h: height,
        data: lum
            .par_iter()
            .map(|&v| (sanitize(v) * nits).min(MAX_LUMINANCE))
            .collect(),
    };
    let levels = adaptation_level(width, height, params);

    // Gaussian pyramid G_0 … G_levels.
    let mut gauss = vec![base];
    for k in 0..levels {
        let next = reduce(&gauss[k]);
        gauss.push(next);
    }
    // Adaptation luminance: G_levels expanded back to full resolution step by step.
    let mut adapt = gauss[levels].clone();
    for k in (0..levels).rev() {
        adapt = expand(&adapt, gauss[k].w, gauss[k].h);
    }

    let n = width * height;
    let elevation = if params.masking && levels > 0 {
        masking_field(&gauss, params.pixels_per_degree)
    } else {
        vec![1.0; n]
    };
    let adaptation = adapt.data;
    let threshold = adaptation
        .par_iter()
        .zip(&elevation)
        .map(|(&la, &e)| tvi(la) * e / nits)
        .collect();
    ThresholdDetail {
        adaptation,
        elevation,
        threshold,
    }
}

/// Per-pixel masking elevation at full resolution from the Gaussian pyramid `gauss` (levels
/// 0..=L, L ≥ 1): bands 0..L, combined as 1 + Σ_k S_k (E_k − 1) / Σ_k S_k with S_k the CSF of band
/// k at the adaptation luminance. The sensitivities are evaluated on the coarse adaptation grid
/// (level L, where L_a lives) and expanded to each band's level — they vary as slowly as L_a, and
/// this keeps transcendental functions off the fine levels.
fn masking_field(gauss: &[Plane], ppd: f32) -> Vec<f32> {
    let bands = gauss.len() - 1;
    let coarse = &gauss[bands];
    let sens_coarse: Vec<Vec<f32>> = (0..bands)
        .map(|k| {
            let f = band_frequency(k, ppd);
            coarse.data.par_iter().map(|&la| csf(f, la)).collect()
        })
        .collect();
    let to_level = |mut p: Plane, k: usize| {
        for j in (k..bands).rev() {
            p = expand(&p, gauss[j].w, gauss[j].h);
        }
        p
    };
    // Σ_k S_k (E_k − 1), accumulated coarse to fine (Horner: expand, then add the next band).
    let mut excess: Option<Plane> = None;
    for (k, sens) in sens_coarse.iter().enumerate().rev() {
        let g = &gauss[k];
        let mean = expand(&gauss[k + 1], g.w, g.h);
        let sens = to_level(
            Plane {
                w: coarse.w,
                h: coarse.h,
                data: sens.clone(),
            },
            k,
        );
        let mut x: Vec<f32> = g
            .data
            .par_iter()
            .zip(&mean.data)
            .zip(&sens.data)
            .map(|((&l, &m), &s)| {
                let contrast = (l - m).abs() / m.max(DARK_LUMINANCE);
                s * (masking_elevation(contrast * s) - 1.0)
            })
            .collect();
        if let Some(ex) = &excess {
            let ex = expand(ex, g.w, g.h);
            x.par_iter_mut().zip(&ex.data).for_each(|(a, b)| *a += b);
        }
        excess = Some(Plane {
            w: g.w,
            h: g.h,
            data: x,
        });
    }
    let excess = excess.expect("bands > 0");
    // Σ_k S_k is linear in the coarse sensitivities: sum there, expand once.
    let mut total = vec![0.0f32; coarse.data.len()];
    for s in &sens_coarse {
        total.iter_mut().zip(s).for_each(|(t, v)| *t += v);
    }
    let weight = to_level(
        Plane {
            w: coarse.w,
            h: coarse.h,
            data: total,
        },
        0,
    );
    excess
        .data
        .par_iter()
        .zip(&weight.data)
        .map(|(&x, &s)| if s > 0.0 && x > 0.0 { 1.0 + x / s } else { 1.0 })
        .collect()
}

/// Per-pixel visibility threshold ΔL (input units) of the linear luminance image `lum`
/// (`width × height`, row-major): [`tvi`] of the adaptation luminance times the masking elevation.
/// See [`threshold_map_detail`] for the factors, the module docs for the model.
///
/// # Panics
/// If `lum.len() != width * height`.
pub fn threshold_map(
    lum: &[f32],
    width: usize,
    height: usize,
    params: &ThresholdParams,
) -> Vec<f32> {
    threshold_map_detail(lum, width, height, params).threshold
}

/// Colour ramp of [`threshold_picture`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Palette {
    /// Black (low threshold) to white (high), like the thesis's Fig. 3.9(b).
    Grey,
    /// Black → blue → red → yellow → white.
    Heat,
}

/// An RGB8 picture (3 bytes per pixel, same order as `map`) of a threshold map on a log scale:
/// log10 of each value mapped linearly from `range` (default: the smallest and largest positive
/// finite values in `map`) to the palette. Values ≤ 0 or non-finite are black.
pub fn threshold_picture(map: &[f32], range: Option<(f32, f32)>, palette: Palette) -> Vec<u8> {
    let (lo, hi) = range.unwrap_or_else(|| {
        map.iter()
            .filter(|v| v.is_finite() && **v > 0.0)
            .fold((f32::INFINITY, 0.0f32), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    });
    let (llo, lhi) = if lo > 0.0 && hi >= lo && hi.is_finite() {
        (lo.log10(), hi.log10())
    } else {
        (0.0, 0.0)
    };
    let span = lhi - llo;
    let mut out = Vec::with_capacity(map.len() * 3);
    for &v in map {
        let rgb = if v.is_finite() && v > 0.0 && lo > 0.0 {
            let t = if span > 0.0 {
                ((v.log10() - llo) / span).clamp(0.0, 1.0)
            } else {
                1.0
            };
            ramp(t, palette)
        } else {
            [0, 0, 0]
        };
        out.extend_from_slice(&rgb);
    }
    out
}

fn ramp(t: f32, palette: Palette) -> [u8; 3] {
    let to8 = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    match palette {
        Palette::Grey => [to8(t); 3],
        Palette::Heat => {
            const STOPS: [[f32; 3]; 5] = [
                [0.0, 0.0, 0.0],
                [0.1, 0.1, 0.8],
                [0.85, 0.1, 0.15],
                [1.0, 0.85, 0.0],
                [1.0, 1.0, 1.0],
            ];
            let s = t * 4.0;
            let i = (s.floor() as usize).min(3);
            let f = s - i as f32;
            let (a, b) = (STOPS[i], STOPS[i + 1]);
            [
                to8(a[0] + (b[0] - a[0]) * f),
                to8(a[1] + (b[1] - a[1]) * f),
                to8(a[2] + (b[2] - a[2]) * f),
            ]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic hash noise in [0, 1) (the sampler's hash).
    fn hash01(i: u32) -> f32 {
        crate::render::sampling::unit_f32(crate::render::sampling::hash4(i, 0, 0, 0x006e_6f69_7365))
    }

    fn log_sweep(lo: f32, hi: f32, n: usize) -> impl Iterator<Item = f32> {
        (0..=n).map(move |i| 10f32.powf(lo + (hi - lo) * i as f32 / n as f32))
    }

    #[test]
    fn tvi_joint_constants_match_the_published_pieces() {
        let j1 = (0.405f64 * -1.44 + 1.6).powf(2.18) - 2.86;
        let j3 = (0.249f64 * 1.9 + 0.65).powf(2.7) - 0.72;
        assert!((j1 - TVI_JOINT_SCOTOPIC as f64).abs() < 2e-6, "{j1}");
        assert!((j3 - TVI_JOINT_PHOTOPIC as f64).abs() < 2e-6, "{j3}");
        // And the clamps only cover the published down-steps (≤ 0.013 decades).
        assert!(j1 - (-1.44 - 0.395) < 0.013 && j1 > -1.44 - 0.395);
        assert!(j3 - (1.9 - 1.255) < 0.004 && j3 > 1.9 - 1.255);
    }

    #[test]
    fn tvi_is_monotone_and_continuous_over_twelve_decades() {
        let mut prev = tvi(0.0);
        let mut prev_l = 0.0f32;
        for l in log_sweep(-6.0, 8.0, 20000) {
            let t = tvi(l);
            assert!(t.is_finite() && t > 0.0);
            assert!(t >= prev, "tvi({l}) = {t} < tvi({prev_l}) = {prev}");
            // No jumps: a step of 14/20000 decades in L moves ΔL by < 0.002 decades.
            assert!(t.log10() - prev.log10() < 2e-3, "jump at {l}");
            prev = t;
            prev_l = l;
        }
    }

    #[test]
    fn tvi_follows_webers_law_at_photopic_levels() {
        let fraction = 10f32.powf(-1.255); // 5.56 %
        for l in log_sweep(2.0, 4.0, 200) {
            let w = tvi(l) / l;
            assert!((w / fraction - 1.0).abs() < 1e-3, "ΔL/L at {l} = {w}");
        }
        // And not at scotopic levels: the fraction there is far larger.
        assert!(tvi(1e-3) / 1e-3 > 1.0);
    }

    #[test]
    fn tvi_known_values() {
        assert!((tvi(1e-5) - 10f32.powf(-2.86)).abs() < 1e-7);
        assert!((tvi(0.1) / 10f32.powf(-1.395) - 1.0).abs() < 1e-4);
        let l1 = (0.249f32 * 1.0 + 0.65).powf(2.7) - 0.72; // log L = 1
        assert!((tvi(10.0) / 10f32.powf(l1) - 1.0).abs() < 1e-4);
    }

    #[test]
    fn tvi_csf_masking_are_nan_free() {
        for v in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0,
            0.0,
            f32::MIN_POSITIVE,
            1e-30,
            1e30,
            f32::MAX,
        ] {
            assert!(tvi(v).is_finite() && tvi(v) > 0.0, "tvi({v})");
            assert!(masking_elevation(v).is_finite() && masking_elevation(v) >= 1.0);
            for f in [v, 4.0] {
                for la in [v, 100.0] {
                    let s = csf(f, la);
                    assert!(s.is_finite() && s >= 0.0, "csf({f}, {la}) = {s}");
                }
            }
        }
        assert_eq!(tvi(f32::NAN), tvi(0.0));
        assert_eq!(tvi(-5.0), tvi(0.0));
    }

    #[test]
    fn csf_peaks_at_a_few_cycles_per_degree_and_falls_off() {
        for la in [50.0f32, 100.0, 1000.0] {
            let (peak_f, peak) = (1..=600)
                .map(|i| i as f32 * 0.05)
                .map(|f| (f, csf(f, la)))
                .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            assert!(
                (2.0..=6.0).contains(&peak_f),
                "peak at {peak_f} cpd for {la}"
            );
            assert!(peak > 100.0 && peak < 1000.0, "peak sensitivity {peak}");
            assert!(csf(30.0, la) < 0.2 * peak);
            assert!(csf(60.0, la) < csf(30.0, la));
            assert!(csf(0.1, la) < 0.3 * peak, "low-frequency fall-off");
        }
        // Dark adaptation lowers sensitivity and the peak frequency.
        let peak_at = |la: f32| {
            (1..=600)
                .map(|i| i as f32 * 0.05)
                .max_by(|&a, &b| csf(a, la).total_cmp(&csf(b, la)))
                .unwrap()
        };
        assert!(peak_at(0.1) < peak_at(100.0));
        assert!(csf(peak_at(0.1), 0.1) < csf(peak_at(100.0), 100.0));
    }

    #[test]
    fn masking_is_unity_below_threshold_and_a_07_power_law_above() {
        assert_eq!(masking_elevation(0.0), 1.0);
        assert!(masking_elevation(0.1) < 1.001);
        assert!((masking_elevation(1.0) - 2f32.powf(0.25)).abs() < 0.02);
        for c in [30.0f32, 100.0, 1000.0] {
            let ratio = masking_elevation(c) / c.powf(0.7);
            assert!((ratio - 1.0).abs() < 0.02, "{c}: {ratio}");
        }
        let mut prev = 1.0;
        for i in 0..10000 {
            let e = masking_elevation(i as f32 * 0.1);
            assert!(e >= prev);
            prev = e;
        }
    }

    #[test]
    fn uniform_image_threshold_is_exactly_tvi() {
        let p = ThresholdParams::default();
        for (w, h) in [(64, 64), (37, 23), (1, 9), (200, 3), (1, 1)] {
            for v in [0.0f32, 1e-6, 0.003, 0.37, 1.0, 1.1, 7.3, 12345.0] {
                let lum = vec![v; w * h];
                let d = threshold_map_detail(&lum, w, h, &p);
                let expect = tvi(v * p.nits_per_unit) / p.nits_per_unit;
                assert!(d.elevation.iter().all(|&e| e == 1.0), "{w}x{h} {v}");
                assert!(d.adaptation.iter().all(|&a| a == v * p.nits_per_unit));
                assert!(
                    d.threshold.iter().all(|&t| t == expect),
                    "{w}x{h} {v}: {} vs {expect}",
                    d.threshold[0]
                );
            }
        }
    }

    /// A brighter display lowers a dark pixel's threshold relative to its luminance (towards
    /// Weber's 5.6 %), and never raises it: what `--display-nits` asks of a dark scene.
    #[test]
    fn a_brighter_display_lowers_dark_thresholds_relative_to_luminance() {
        let relative = |nits: f32, v: f32| {
            let p = ThresholdParams {
                nits_per_unit: nits,
                ..Default::default()
            };
            threshold_map(&[v; 16], 4, 4, &p)[0] / v
        };
        for v in [0.005f32, 0.05, 0.5] {
            let (dim, bright) = (relative(100.0, v), relative(800.0, v));
            assert!(bright <= dim * 1.0001, "{v}: {dim} → {bright}");
        }
        // A two-rooms wall (0.058 ↦ 5.8 cd/m²): ≈ 14 % at 100 cd/m², ≈ 5.6 % at 1600.
        let (dim, bright) = (relative(100.0, 0.058), relative(1600.0, 0.058));
        assert!((0.12..0.16).contains(&dim), "{dim}");
        assert!((bright / 10f32.powf(-1.255) - 1.0).abs() < 0.02, "{bright}");
    }

    #[test]
    fn units_follow_nits_per_unit() {
        // Photopic uniform images: the threshold in input units is Weber's fraction of the input,
        // whatever the scale; huge values clamp instead of overflowing to black.
        for nits in [100.0f32, 1000.0, 1e5] {
            let p = ThresholdParams {
                nits_per_unit: nits,
                ..Default::default()
            };
            let t = threshold_map(&[10.0; 16], 4, 4, &p)[0];
            assert!(
                (t / 10.0 / 10f32.powf(-1.255) - 1.0).abs() < 1e-3,
                "{nits}: {t}"
            );
        }
        let p = ThresholdParams {
            nits_per_unit: 1e30,
            ..Default::default()
        };
        let t = threshold_map(&[1e30; 4], 2, 2, &p)[0];
        assert_eq!(t, tvi(MAX_LUMINANCE) / 1e30);
        assert!(t > 0.0);
    }

    #[test]
    fn uniform_threshold_is_monotone_in_luminance() {
        let p = ThresholdParams::default();
        let mut prev = 0.0;
        for v in log_sweep(-8.0, 6.0, 300) {
            let t = threshold_map(&vec![v; 16 * 16], 16, 16, &p)[0];
            assert!(t >= prev, "{v}");
            prev = t;
        }
    }

    /// Left half flat at 1, right half a 1-pixel checkerboard 0.5 / 1.5 (same mean).
    fn half_textured(w: usize, h: usize, amplitude: f32) -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if x < w / 2 {
                    1.0
                } else if (x + y) % 2 == 0 {
                    1.0 + amplitude
                } else {
                    1.0 - amplitude
                }
            })
            .collect()
    }

    fn median(mut v: Vec<f32>) -> f32 {
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    }

    fn region(
        map: &[f32],
        w: usize,
        xs: std::ops::Range<usize>,
        ys: std::ops::Range<usize>,
    ) -> Vec<f32> {
        ys.flat_map(|y| xs.clone().map(move |x| map[y * w + x]))
            .collect()
    }

    #[test]
    fn texture_masks_flat_region_does_not() {
        let (w, h) = (128, 64);
        let p = ThresholdParams::default();
        let lum = half_textured(w, h, 0.5);
        let d = threshold_map_detail(&lum, w, h, &p);
        let flat = median(region(&d.threshold, w, 4..40, 8..56));
        let tex = median(region(&d.threshold, w, 88..124, 8..56));
        // Far from the texture the flat side is pure TVI at its luminance.
        let base = tvi(100.0) / 100.0;
        assert!((flat / base - 1.0).abs() < 1e-3, "flat {flat} vs {base}");
        assert!(tex > 2.0 * flat, "textured {tex} vs flat {flat}");
        // Adaptation is about the same on both sides (equal mean luminance).
        let la_flat = median(region(&d.adaptation, w, 4..40, 8..56));
        let la_tex = median(region(&d.adaptation, w, 88..124, 8..56));
        assert!((la_tex / la_flat - 1.0).abs() < 0.02);
        // Noise texture masks too, and more contrast masks more.
        let noise: Vec<f32> = (0..w * h)
            .map(|i| {
                if i % w < w / 2 {
                    1.0
                } else {
                    0.4 + 1.2 * hash01(i as u32)
                }
            })
            .collect();
        let dn = threshold_map(&noise, w, h, &p);
        assert!(median(region(&dn, w, 88..124, 8..56)) > 1.5 * flat);
        let weak = threshold_map(&half_textured(w, h, 0.1), w, h, &p);
        let weak_tex = median(region(&weak, w, 88..124, 8..56));
        assert!(weak_tex > flat && weak_tex < tex);
        // Masking off: the texture no longer matters.
        let off = ThresholdParams {
            masking: false,
            ..p
        };
        let d_off = threshold_map(&lum, w, h, &off);
        let tex_off = median(region(&d_off, w, 88..124, 8..56));
        assert!((tex_off / flat - 1.0).abs() < 0.05);
    }

    #[test]
    fn hostile_inputs_give_finite_positive_thresholds() {
        let (w, h) = (33, 17);
        let specials = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -3.0,
            0.0,
            1e30,
            f32::MAX,
            1e-30,
        ];
        let lum: Vec<f32> = (0..w * h)
            .map(|i| {
                if i % 3 == 0 {
                    specials[i % specials.len()]
                } else {
                    hash01(i as u32) * 10.0
                }
            })
            .collect();
        for params in [
            ThresholdParams::default(),
            ThresholdParams {
                nits_per_unit: f32::NAN,
                pixels_per_degree: f32::INFINITY,
                ..Default::default()
            },
            ThresholdParams {
                nits_per_unit: 1e30,
                pixels_per_degree: 0.0,
                ..Default::default()
            },
        ] {
            let d = threshold_map_detail(&lum, w, h, &params);
            assert!(
                d.threshold.iter().all(|t| t.is_finite() && *t > 0.0),
                "{params:?}"
            );
            assert!(d.elevation.iter().all(|e| e.is_finite() && *e >= 1.0));
        }
        // Non-finite pixels count as black: NaN image == black image.
        let nan = threshold_map(&vec![f32::NAN; 64], 8, 8, &ThresholdParams::default());
        let black = threshold_map(&[0.0; 64], 8, 8, &ThresholdParams::default());
        assert_eq!(nan, black);
        assert!(threshold_map(&[], 0, 0, &ThresholdParams::default()).is_empty());
    }

    #[test]
    fn result_does_not_depend_on_thread_count() {
        let (w, h) = (97, 61);
        let lum: Vec<f32> = (0..w * h)
            .map(|i| hash01(i as u32).powi(3) * 50.0)
            .collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| threshold_map_detail(&lum, w, h, &ThresholdParams::default()))
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(5));
    }

    #[test]
    fn pyramid_reduce_expand_preserve_constants_at_odd_sizes() {
        for (w, h) in [(1, 1), (2, 3), (5, 7), (31, 2)] {
            let p = Plane {
                w,
                h,
                data: vec![0.7; w * h],
            };
            let r = reduce(&p);
            assert_eq!((r.w, r.h), (w.div_ceil(2), h.div_ceil(2)));
            assert!(r.data.iter().all(|&v| v == 0.7));
            let e = expand(&r, w, h);
            assert!(e.data.iter().all(|&v| v == 0.7));
        }
        assert_eq!(reflect(-1, 5), 1);
        assert_eq!(reflect(5, 5), 3);
        assert_eq!(reflect(-2, 2), 0);
        assert_eq!(reflect(7, 1), 0);
    }

    #[test]
    fn band_frequencies_and_levels() {
        let p = ThresholdParams::default();
        assert!((band_frequency(0, 30.0) - 15.0 / 2f32.sqrt()).abs() < 1e-5);
        assert!((band_frequency(1, 30.0) * 2.0 - band_frequency(0, 30.0)).abs() < 1e-5);
        assert_eq!(adaptation_level(512, 512, &p), 5); // 32 px ≈ 1.07°
        assert_eq!(adaptation_level(4, 4, &p), 2);
        assert_eq!(adaptation_level(1, 1, &p), 0);
    }

    #[test]
    fn picture_is_log_scaled_rgb() {
        let map = [0.01f32, 0.1, 1.0, 0.0, f32::NAN];
        let grey = threshold_picture(&map, None, Palette::Grey);
        assert_eq!(grey.len(), 15);
        assert_eq!(&grey[0..3], &[0, 0, 0]);
        assert_eq!(&grey[3..6], &[128, 128, 128]); // half-way in log
        assert_eq!(&grey[6..9], &[255, 255, 255]);
        assert_eq!(&grey[9..15], &[0; 6]);
        let heat = threshold_picture(&map, Some((0.01, 1.0)), Palette::Heat);
        assert_eq!(&heat[6..9], &[255, 255, 255]);
        assert_eq!(&heat[3..6], &[217, 26, 38]);
    }
}
