//! Mean-shift filtering in the joint spatial–range domain (Comaniciu & Meer 2002, §4 and the
//! EDISON implementation): every pixel climbs the density of the (x, y, range) point cloud to its
//! mode; its filtered value is the range part of that mode.
//!
//! The image lattice is the spatial index: a window centred at (x, y) only scans the pixels of
//! the disc of radius hs around it, row span by row span, and rejects points whose range is not
//! within hr. Work is split into fixed 32×32 tiles processed in parallel; inside a tile pixels go
//! in raster order, which is what EDISON's order-dependent basin-of-attraction speed-ups need.
//! Because tiles never share their mode tables, the output does not depend on the number of
//! threads or on scheduling.

use glam::Vec4;
use rayon::prelude::*;

use super::image::{Image, Rect};
use super::noise::estimate_noise;
use super::params::{Bandwidth, FilterBorder, Kernel, MeanShiftParams, SpeedUp};

/// Side of the square tiles that carry their own basin-of-attraction tables.
pub const TILE: usize = 32;

/// The output of [`mean_shift_filter`].
#[derive(Clone, Debug, PartialEq)]
pub struct Filtered {
    /// The range part of each pixel's mode (same size and channels as the input).
    pub modes: Image,
    /// Per-pixel factor on the range bandwidth (variable bandwidth); empty when fixed.
    pub scale: Vec<f32>,
    /// Spatial bandwidth used.
    pub hs: f32,
    /// Range bandwidth the filter used, per channel (the bandwidth's hr, or more with a
    /// [`filter_noise_floor`](MeanShiftParams::filter_noise_floor)).
    pub hr: Vec<f32>,
    /// Work counters.
    pub stats: FilterStats,
}

impl Filtered {
    /// The range-bandwidth factor of pixel `i` (1 for a fixed bandwidth).
    pub fn scale(&self, i: usize) -> f32 {
        if self.scale.is_empty() {
            1.0
        } else {
            self.scale[i]
        }
    }

    /// `1 / hr` per channel.
    pub fn inv_hr(&self) -> Vec<f32> {
        self.hr.iter().map(|h| 1.0 / h).collect()
    }
}

/// How much work the filter did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FilterStats {
    /// Trajectories started (pixels not already given a mode by a basin).
    pub trajectories: usize,
    /// Window evaluations (mean-shift iterations) over all trajectories.
    pub iterations: usize,
    /// Pixels that took another trajectory's mode instead of climbing themselves.
    pub reused: usize,
}

/// Silverman's rule per channel, `h = (4σ⁵ / 3n)^{1/5}`, σ the channel's standard deviation
/// (floored at 1e-6 so a constant channel still gets a usable window).
pub fn silverman_hr(image: &Image) -> Vec<f32> {
    let n = image.len() as f64;
    (0..image.channels)
        .map(|c| {
            let values = image.channel(c);
            let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
            let var = values
                .iter()
                .map(|&v| (f64::from(v) - mean).powi(2))
                .sum::<f64>()
                / n;
            let sigma = var.sqrt();
            ((4.0 * sigma.powi(5) / (3.0 * n)).powf(0.2) as f32).max(1e-6)
        })
        .collect()
}

/// The spatial and per-channel range bandwidths a [`Bandwidth`] stands for on `image` (for
/// `Variable`, the pilot bandwidth).
pub fn resolve_bandwidth(image: &Image, bandwidth: &Bandwidth) -> (f32, Vec<f32>) {
    match *bandwidth {
        Bandwidth::Fixed { hs, hr } | Bandwidth::Variable { hs, hr } => {
            (hs, vec![hr; image.channels])
        }
        Bandwidth::Silverman { hs } => (hs, silverman_hr(image)),
    }
}

/// Pilot density at each pixel: Σⱼ k(‖Δxy/hs‖²)·k(‖Δr/hr‖²) over its window, `k` the density
/// profile of `kernel` (normalisation constants dropped: only ratios to their geometric mean are
/// used). Every pixel counts itself, so the density is ≥ 1.
pub fn pilot_density(image: &Image, hs: f32, hr: &[f32], kernel: Kernel) -> Vec<f32> {
    let (w, h, c) = (image.width, image.height, image.channels);
    let inv_hr2: Vec<f32> = hr.iter().map(|h| 1.0 / (h * h)).collect();
    let r = hs.floor() as isize;
    let inv_hs2 = 1.0 / (hs * hs);
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = ((i % w) as isize, (i / w) as isize);
            let ri = image.pixel(i);
            let mut f = 0.0;
            for py in (y - r).max(0)..=(y + r).min(h as isize - 1) {
                for px in (x - r).max(0)..=(x + r).min(w as isize - 1) {
                    let ds2 = (((px - x).pow(2) + (py - y).pow(2)) as f32) * inv_hs2;
                    if ds2 >= 1.0 {
                        continue;
                    }
                    let rj = image.pixel(py as usize * w + px as usize);
                    let dr2: f32 = (0..c).map(|k| (rj[k] - ri[k]).powi(2) * inv_hr2[k]).sum();
                    if dr2 < 1.0 {
                        f += kernel.density(ds2) * kernel.density(dr2);
                    }
                }
            }
            f
        })
        .collect()
}

/// Per-pixel range-bandwidth factors `(λ / f̂ᵢ)^{1/2}`, `log λ` the mean of `log f̂` (thesis
/// §5.6.1 steps 2–3).
pub fn variable_scale(density: &[f32]) -> Vec<f32> {
    let n = density.len().max(1) as f64;
    let log_lambda = density
        .iter()
        .map(|&f| f64::from(f.max(1e-12)).ln())
        .sum::<f64>()
        / n;
    let lambda = log_lambda.exp();
    density
        .iter()
        .map(|&f| ((lambda / f64::from(f.max(1e-12))).sqrt()) as f32)
        .collect()
}

/// The weight profile as a type, so the inner loop is compiled once per kernel.
trait Profile {
    /// Constant weight: the loop only counts.
    const UNIT: bool;
    fn g(d2: f32) -> f32;
}

struct FlatProfile;
impl Profile for FlatProfile {
    const UNIT: bool = true;
    #[inline(always)]
    fn g(_: f32) -> f32 {
        1.0
    }
}

struct EpanechnikovProfile;
impl Profile for EpanechnikovProfile {
    const UNIT: bool = false;
    #[inline(always)]
    fn g(d2: f32) -> f32 {
        1.0 - d2
    }
}

struct GaussianProfile;
impl Profile for GaussianProfile {
    const UNIT: bool = false;
    #[inline(always)]
    fn g(d2: f32) -> f32 {
        (-4.5 * d2).exp()
    }
}

/// The read-only data every trajectory scans.
struct Lattice<'a> {
    width: usize,
    height: usize,
    channels: usize,
    data: &'a [f32],
    inv_hr2: &'a [f32],
    hs: f32,
    hs2: f32,
    inv_hs2: f32,
    /// 1/sⱼ² per pixel (variable bandwidth only).
    inv_s2: &'a [f32],
    /// 1/sⱼ^(d+2), the sample-point estimator's weight (variable bandwidth only).
    wnorm: &'a [f32],
}

impl Lattice<'_> {
    /// The kernel weight of sample `j` at squared spatial distance `ds2` and squared scaled
    /// range distance `dr2` from the window's centre (range scaled by sample `j`'s own
    /// bandwidth with `VAR`), or `None` outside the range window.
    #[inline(always)]
    fn weight<P: Profile, const VAR: bool>(&self, j: usize, ds2: f32, dr2: f32) -> Option<f32> {
        let dr2 = if VAR { dr2 * self.inv_s2[j] } else { dr2 };
        if dr2 >= 1.0 {
            return None;
        }
        let w = if P::UNIT {
            1.0
        } else {
            P::g(ds2 * self.inv_hs2) * P::g(dr2)
        };
        Some(if VAR { w * self.wnorm[j] } else { w })
    }
}

/// Trajectory settings.
struct Run {
    speedup: SpeedUp,
    basin_radius: f32,
    basin2: f32,
    conv2: f32,
    max_iterations: u32,
}

/// `ceil` and `floor` without libm calls (the baseline x86-64 target has no `roundss`).
#[inline(always)]
fn ceil_i(v: f32) -> i32 {
    let t = v as i32;
    if (t as f32) < v { t + 1 } else { t }
}

#[inline(always)]
fn floor_i(v: f32) -> i32 {
    let t = v as i32;
    if (t as f32) > v { t - 1 } else { t }
}

/// The columns `[lo, hi]` of row offset `dy` inside the open disc ‖(Δx, dy)‖ < hs around `x`,
/// clipped to the image; `None` when empty.
#[inline(always)]
fn row_span(lat: &Lattice, x: f32, dy2: f32) -> Option<(usize, usize)> {
    let rem = lat.hs2 - dy2;
    if rem <= 0.0 {
        return None;
    }
    let half = rem.sqrt();
    // Correct the rounded ends against the exact test so the disc is strict at both ends.
    let mut lo = ceil_i(x - half);
    if (lo as f32 - x) * (lo as f32 - x) + dy2 >= lat.hs2 {
        lo += 1;
    }
    let mut hi = floor_i(x + half);
    if (hi as f32 - x) * (hi as f32 - x) + dy2 >= lat.hs2 {
        hi -= 1;
    }
    let lo = lo.max(0);
    let hi = hi.min(lat.width as i32 - 1);
    (hi >= lo).then_some((lo as usize, hi as usize))
}

/// Sums of one window, relative to the window centre: Σw, Σw·Δx, Σw·Δy (range sums go to
/// `sr`). Offsets rather than absolute coordinates keep a window of identical values exactly
/// where it is — a flat region's mode is its value to the bit.
#[inline(always)]
fn window<const C: usize, const VAR: bool, P: Profile>(
    lat: &Lattice,
    x: f32,
    y: f32,
    yr: &[f32],
    sr: &mut [f32],
) -> (f32, f32, f32) {
    if C == 0 {
        return window_dyn::<VAR, P>(lat, x, y, yr, sr);
    }
    if C == 1 && P::UNIT && !VAR {
        return window_flat1(lat, x, y, yr, sr);
    }
    let mut centre = [0.0f32; C];
    centre.copy_from_slice(&yr[..C]);
    let mut inv_hr2 = [0.0f32; C];
    inv_hr2.copy_from_slice(&lat.inv_hr2[..C]);
    let mut acc = [0.0f32; C];
    let (mut sw, mut sx, mut sy) = (0.0f32, 0.0f32, 0.0f32);
    let y_lo = ceil_i(y - lat.hs).max(0);
    let y_hi = floor_i(y + lat.hs).min(lat.height as i32 - 1);
    for py in y_lo..=y_hi {
        let py = py as usize;
        let dy = py as f32 - y;
        let dy2 = dy * dy;
        let Some((lo, hi)) = row_span(lat, x, dy2) else {
            continue;
        };
        let row = py * lat.width;
        let values = &lat.data[(row + lo) * C..(row + hi + 1) * C];
        let mut dx = lo as f32 - x;
        let (mut row_w, mut row_x) = (0.0f32, 0.0f32);
        for (n, v) in values.chunks_exact(C).enumerate() {
            let mut d = [0.0f32; C];
            let mut dr2 = 0.0f32;
            for k in 0..C {
                d[k] = v[k] - centre[k];
                dr2 += d[k] * d[k] * inv_hr2[k];
            }
            let j = row + lo + n;
            if let Some(wgt) = lat.weight::<P, VAR>(j, dx * dx + dy2, dr2) {
                row_w += wgt;
                row_x += wgt * dx;
                for k in 0..C {
                    acc[k] += wgt * d[k];
                }
            }
            dx += 1.0;
        }
        sw += row_w;
        sx += row_x;
        sy += row_w * dy;
    }
    sr[..C].copy_from_slice(&acc);
    (sw, sx, sy)
}

/// [`window`] for the common case — one channel, flat kernel, fixed bandwidth — over the
/// square (2hs+1)² around the centre with both tests as masks, four pixels at a time (glam's
/// SSE2 `Vec4`). Lane sums are reduced in a fixed order: deterministic.
#[inline(always)]
fn window_flat1(lat: &Lattice, x: f32, y: f32, yr: &[f32], sr: &mut [f32]) -> (f32, f32, f32) {
    let centre = Vec4::splat(yr[0]);
    let hr2 = Vec4::splat(1.0 / lat.inv_hr2[0]);
    let hs2 = Vec4::splat(lat.hs2);
    let lane = Vec4::new(0.0, 1.0, 2.0, 3.0);
    let x_lo = ceil_i(x - lat.hs).max(0) as usize;
    let x_hi = floor_i(x + lat.hs).min(lat.width as i32 - 1);
    let y_lo = ceil_i(y - lat.hs).max(0);
    let y_hi = floor_i(y + lat.hs).min(lat.height as i32 - 1);
    if x_hi < x_lo as i32 {
        return (0.0, 0.0, 0.0);
    }
    let x_hi = x_hi as usize;
    let (mut w, mut wx, mut wy, mut wr) = (Vec4::ZERO, Vec4::ZERO, Vec4::ZERO, Vec4::ZERO);
    for py in y_lo..=y_hi {
        let py = py as usize;
        let dy = py as f32 - y;
        if dy * dy >= lat.hs2 {
            continue;
        }
        let dy2 = Vec4::splat(dy * dy);
        let dyv = Vec4::splat(dy);
        let start = py * lat.width + x_lo;
        let count = x_hi + 1 - x_lo;
        let mut dx0 = x_lo as f32 - x;
        let mut step = |v: Vec4, dx0: f32, valid: glam::BVec4A| {
            let dx = Vec4::splat(dx0) + lane;
            let d = v - centre;
            let inside = (dx * dx + dy2).cmplt(hs2) & (d * d).cmplt(hr2) & valid;
            let m = Vec4::select(inside, Vec4::ONE, Vec4::ZERO);
            w += m;
            wx += m * dx;
            wy += m * dyv;
            // Select, not multiply: a masked-off lane may hold any value read past the span.
            wr += Vec4::select(inside, d, Vec4::ZERO);
        };
        let mut k = 0;
        while k + 4 <= count {
            step(
                Vec4::from_slice(&lat.data[start + k..start + k + 4]),
                dx0,
                glam::BVec4A::splat(true),
            );
            dx0 += 4.0;
            k += 4;
        }
        if k < count {
            // The last partial chunk: read past the span when the data allows (masked off),
            // copy into a padded chunk only at the end of the image.
            let valid = lane.cmplt(Vec4::splat((count - k) as f32));
            let v = if start + k + 4 <= lat.data.len() {
                Vec4::from_slice(&lat.data[start + k..start + k + 4])
            } else {
                let mut pad = [0.0f32; 4];
                pad[..count - k].copy_from_slice(&lat.data[start + k..start + count]);
                Vec4::from_array(pad)
            };
            step(v, dx0, valid);
        }
    }
    let sum = |v: Vec4| (v.x + v.y) + (v.z + v.w);
    sr[0] = sum(wr);
    (sum(w), sum(wx), sum(wy))
}

/// [`window`] for any number of channels (slices instead of arrays).
fn window_dyn<const VAR: bool, P: Profile>(
    lat: &Lattice,
    x: f32,
    y: f32,
    yr: &[f32],
    sr: &mut [f32],
) -> (f32, f32, f32) {
    let c = lat.channels;
    let (mut sw, mut sx, mut sy) = (0.0f32, 0.0f32, 0.0f32);
    sr.fill(0.0);
    let y_lo = ceil_i(y - lat.hs).max(0);
    let y_hi = floor_i(y + lat.hs).min(lat.height as i32 - 1);
    for py in y_lo..=y_hi {
        let py = py as usize;
        let dy = py as f32 - y;
        let dy2 = dy * dy;
        let Some((lo, hi)) = row_span(lat, x, dy2) else {
            continue;
        };
        let row = py * lat.width;
        let mut dx = lo as f32 - x;
        for px in lo..=hi {
            let j = row + px;
            let v = &lat.data[j * c..(j + 1) * c];
            let dr2: f32 = v
                .iter()
                .zip(yr)
                .zip(lat.inv_hr2)
                .map(|((a, b), s)| (a - b) * (a - b) * s)
                .sum();
            if let Some(wgt) = lat.weight::<P, VAR>(j, dx * dx + dy2, dr2) {
                sw += wgt;
                sx += wgt * dx;
                sy += wgt * dy;
                for ((a, &vk), &ck) in sr.iter_mut().zip(v).zip(yr) {
                    *a += wgt * (vk - ck);
                }
            }
            dx += 1.0;
        }
    }
    (sw, sx, sy)
}

/// The high speed-up's capture: calls `f(x, y)` for every lattice point inside the joint ball
/// ‖(Δxy/hs, Δr/hr)‖ < `radius` around the window centre.
fn capture_ball(
    lat: &Lattice,
    x: f32,
    y: f32,
    yr: &[f32],
    radius: f32,
    mut f: impl FnMut(usize, usize),
) {
    let c = lat.channels;
    let r2 = radius * radius;
    let reach = radius * lat.hs;
    let x_lo = ceil_i(x - reach).max(0);
    let x_hi = floor_i(x + reach).min(lat.width as i32 - 1);
    let y_lo = ceil_i(y - reach).max(0);
    let y_hi = floor_i(y + reach).min(lat.height as i32 - 1);
    for py in y_lo..=y_hi {
        let dy = py as f32 - y;
        for px in x_lo..=x_hi {
            let dx = px as f32 - x;
            let ds2 = (dx * dx + dy * dy) * lat.inv_hs2;
            if ds2 >= r2 {
                continue;
            }
            let j = py as usize * lat.width + px as usize;
            let v = &lat.data[j * c..(j + 1) * c];
            let dr2: f32 = v
                .iter()
                .zip(yr)
                .zip(lat.inv_hr2)
                .map(|((a, b), s)| (a - b) * (a - b) * s)
                .sum();
            if ds2 + dr2 < r2 {
                f(px as usize, py as usize);
            }
        }
    }
}

/// The modes of one tile's pixels (tile-local raster order, `channels` floats each).
struct TileOutput {
    modes: Vec<f32>,
    stats: FilterStats,
}

fn filter_tile<const C: usize, const VAR: bool, P: Profile>(
    lat: &Lattice,
    run: &Run,
    tile: Rect,
) -> TileOutput {
    let c = lat.channels;
    let n = tile.area();
    // 0: no mode yet, 1: has a mode, 2: on the current trajectory's path.
    let mut status = vec![0u8; n];
    let mut modes = vec![0.0f32; n * c];
    let mut path: Vec<usize> = Vec::new();
    let mut yr = vec![0.0f32; c];
    let mut sr = vec![0.0f32; c];
    let mut stats = FilterStats::default();
    let local = |x: usize, y: usize| -> Option<usize> {
        tile.contains(x, y)
            .then(|| (y - tile.y) * tile.width + (x - tile.x))
    };
    let high = run.speedup == SpeedUp::High;
    for ly in 0..tile.height {
        for lx in 0..tile.width {
            let start = ly * tile.width + lx;
            if status[start] == 1 {
                continue;
            }
            let (px, py) = (tile.x + lx, tile.y + ly);
            let i = py * lat.width + px;
            stats.trajectories += 1;
            path.clear();
            path.push(start);
            status[start] = 2;
            let (mut x, mut y) = (px as f32, py as f32);
            yr.copy_from_slice(&lat.data[i * c..(i + 1) * c]);
            let mut adopted = None;
            for _ in 0..run.max_iterations {
                if high {
                    capture_ball(lat, x, y, &yr, run.basin_radius, |qx, qy| {
                        if let Some(lj) = local(qx, qy)
                            && status[lj] == 0
                        {
                            status[lj] = 2;
                            path.push(lj);
                        }
                    });
                }
                let (sw, sx, sy) = window::<C, VAR, P>(lat, x, y, &yr, &mut sr);
                stats.iterations += 1;
                if sw <= 0.0 {
                    break;
                }
                let inv = 1.0 / sw;
                let (mx, my) = (sx * inv, sy * inv);
                x += mx;
                y += my;
                let mut shift2 = (mx * mx + my * my) * lat.inv_hs2;
                for k in 0..c {
                    let m = sr[k] * inv;
                    yr[k] += m;
                    shift2 += m * m * lat.inv_hr2[k];
                }
                if shift2 < run.conv2 {
                    break;
                }
                if run.speedup != SpeedUp::None {
                    // The lattice site under the trajectory: claim it, or adopt its mode.
                    let qx = (floor_i(x + 0.5).max(0) as usize).min(lat.width - 1);
                    let qy = (floor_i(y + 0.5).max(0) as usize).min(lat.height - 1);
                    let site = qy * lat.width + qx;
                    if let Some(ls) = local(qx, qy)
                        && status[ls] != 2
                    {
                        let rs = &lat.data[site * c..(site + 1) * c];
                        let d2: f32 = (0..c)
                            .map(|k| (rs[k] - yr[k]).powi(2) * lat.inv_hr2[k])
                            .sum();
                        if d2 < run.basin2 {
                            if status[ls] == 0 {
                                status[ls] = 2;
                                path.push(ls);
                            } else {
                                adopted = Some(ls);
                                break;
                            }
                        }
                    }
                }
            }
            if let Some(ls) = adopted {
                yr.copy_from_slice(&modes[ls * c..(ls + 1) * c]);
            }
            stats.reused += path.len() - 1;
            for &lj in &path {
                status[lj] = 1;
                modes[lj * c..(lj + 1) * c].copy_from_slice(&yr);
            }
        }
    }
    TileOutput { modes, stats }
}

/// Mean-shift filtering of `image` with the kernel, bandwidth (raised to
/// [`filter_noise_floor`](MeanShiftParams::filter_noise_floor) · σ̂ when set), speed-up and
/// stopping rule of `params`. Deterministic and independent of the rayon thread count.
pub fn mean_shift_filter(image: &Image, params: &MeanShiftParams) -> Filtered {
    let noise = params.filter_noise_floor.map(|_| estimate_noise(image));
    mean_shift_filter_with_noise(image, params, noise.as_deref())
}

/// [`mean_shift_filter`] with the noise estimate σ̂ per channel already at hand (needed only
/// with a [`filter_noise_floor`](MeanShiftParams::filter_noise_floor)).
pub(crate) fn mean_shift_filter_with_noise(
    image: &Image,
    params: &MeanShiftParams,
    noise: Option<&[f32]>,
) -> Filtered {
    let (w, h, c) = (image.width, image.height, image.channels);
    let (hs, mut hr) = resolve_bandwidth(image, &params.bandwidth);
    if let (Some(k), Some(noise)) = (params.filter_noise_floor, noise) {
        for (h, &s) in hr.iter_mut().zip(noise) {
            *h = h.max(k * s);
        }
    }
    assert!(
        hs > 0.0 && hr.iter().all(|&h| h > 0.0),
        "bandwidths must be positive"
    );
    let variable = matches!(params.bandwidth, Bandwidth::Variable { .. });
    let scale = if variable {
        variable_scale(&pilot_density(image, hs, &hr, params.kernel))
    } else {
        Vec::new()
    };
    // With a reflected border the lattice is the image mirrored by `pad` pixels on every
    // side (twice the window radius, so a trajectory that wanders a little past the border
    // still sees a full window); trajectories start only at the image's own pixels.
    let pad = match params.filter_border {
        FilterBorder::Clip => 0,
        FilterBorder::Reflect => 2 * hs.ceil() as usize,
    };
    let (pw, ph) = (w + 2 * pad, h + 2 * pad);
    let padded = (pad > 0).then(|| reflect_pad(&image.data, w, h, c, pad));
    let data: &[f32] = padded.as_deref().unwrap_or(&image.data);
    let pad_scale = |v: Vec<f32>| -> Vec<f32> {
        if pad > 0 && !v.is_empty() {
            reflect_pad(&v, w, h, 1, pad)
        } else {
            v
        }
    };
    let inv_s2: Vec<f32> = pad_scale(scale.iter().map(|s| 1.0 / (s * s)).collect());
    let wnorm: Vec<f32> = pad_scale(scale.iter().map(|s| s.powi(-(c as i32 + 2))).collect());
    let inv_hr2: Vec<f32> = hr.iter().map(|h| 1.0 / (h * h)).collect();
    let lat = Lattice {
        width: pw,
        height: ph,
        channels: c,
        data,
        inv_hr2: &inv_hr2,
        hs,
        hs2: hs * hs,
        inv_hs2: 1.0 / (hs * hs),
        inv_s2: &inv_s2,
        wnorm: &wnorm,
    };
    let run = Run {
        speedup: params.speedup,
        basin_radius: params.basin_radius,
        basin2: params.basin_radius * params.basin_radius,
        conv2: params.convergence * params.convergence,
        max_iterations: params.max_iterations.max(1),
    };
    let tiles: Vec<Rect> = (0..h.div_ceil(TILE))
        .flat_map(|ty| {
            (0..w.div_ceil(TILE)).map(move |tx| Rect {
                x: tx * TILE,
                y: ty * TILE,
                width: TILE.min(w - tx * TILE),
                height: TILE.min(h - ty * TILE),
            })
        })
        .collect();

    // The tiles in the lattice's coordinates.
    let work: Vec<Rect> = tiles
        .iter()
        .map(|t| Rect {
            x: t.x + pad,
            y: t.y + pad,
            ..*t
        })
        .collect();
    macro_rules! dispatch {
        ($c:literal, $var:literal) => {
            match params.kernel {
                Kernel::Flat => work
                    .par_iter()
                    .map(|&t| filter_tile::<$c, $var, FlatProfile>(&lat, &run, t))
                    .collect(),
                Kernel::Epanechnikov => work
                    .par_iter()
                    .map(|&t| filter_tile::<$c, $var, EpanechnikovProfile>(&lat, &run, t))
                    .collect(),
                Kernel::Gaussian => work
                    .par_iter()
                    .map(|&t| filter_tile::<$c, $var, GaussianProfile>(&lat, &run, t))
                    .collect(),
            }
        };
    }
    let outputs: Vec<TileOutput> = match (c, variable) {
        (1, false) => dispatch!(1, false),
        (1, true) => dispatch!(1, true),
        (2, false) => dispatch!(2, false),
        (3, false) => dispatch!(3, false),
        (_, false) => dispatch!(0, false),
        (_, true) => dispatch!(0, true),
    };

    let mut modes = Image::new(w, h, c);
    let mut stats = FilterStats::default();
    for (tile, out) in tiles.iter().zip(&outputs) {
        for ly in 0..tile.height {
            let src = &out.modes[ly * tile.width * c..(ly + 1) * tile.width * c];
            let dst = ((tile.y + ly) * w + tile.x) * c;
            modes.data[dst..dst + tile.width * c].copy_from_slice(src);
        }
        stats.trajectories += out.stats.trajectories;
        stats.iterations += out.stats.iterations;
        stats.reused += out.stats.reused;
    }
    Filtered {
        modes,
        scale,
        hs,
        hr,
        stats,
    }
}

/// Index `i` (which may lie outside `0..n`) mirrored about the outermost pixels
/// (`…, 2, 1, 0, 1, 2, …, n − 2, n − 1, n − 2, …`), repeatedly for offsets beyond `n`.
fn reflect(i: isize, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let period = 2 * (n as isize - 1);
    let m = i.rem_euclid(period);
    (if m < n as isize { m } else { period - m }) as usize
}

/// `data` (`w × h` pixels of `c` floats) mirrored by `pad` pixels on every side.
fn reflect_pad(data: &[f32], w: usize, h: usize, c: usize, pad: usize) -> Vec<f32> {
    let (pw, ph) = (w + 2 * pad, h + 2 * pad);
    let mut out = vec![0.0f32; pw * ph * c];
    for y in 0..ph {
        let sy = reflect(y as isize - pad as isize, h);
        for x in 0..pw {
            let sx = reflect(x as isize - pad as isize, w);
            let (src, dst) = ((sy * w + sx) * c, (y * pw + x) * c);
            out[dst..dst + c].copy_from_slice(&data[src..src + c]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::synthetic::SplitMix64;

    #[test]
    fn reflection_mirrors_about_the_outermost_pixels() {
        let got: Vec<usize> = (-5..9).map(|i| reflect(i, 4)).collect();
        assert_eq!(got, [1, 2, 3, 2, 1, 0, 1, 2, 3, 2, 1, 0, 1, 2]);
        assert_eq!(reflect(-3, 1), 0);
        let data: Vec<f32> = (0..6).map(|v| v as f32).collect(); // 3 × 2
        let padded = reflect_pad(&data, 3, 2, 1, 1);
        assert_eq!(
            padded,
            [
                4., 3., 4., 5., 4., 1., 0., 1., 2., 1., 4., 3., 4., 5., 4., 1., 0., 1., 2., 1.
            ]
        );
    }

    /// The window sums by brute force over every pixel of the image.
    fn brute(
        lat: &Lattice,
        kernel: Kernel,
        x: f32,
        y: f32,
        yr: &[f32],
    ) -> (f64, f64, f64, Vec<f64>) {
        let c = lat.channels;
        let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
        let mut sr = vec![0.0; c];
        for py in 0..lat.height {
            for px in 0..lat.width {
                let (dx, dy) = (px as f32 - x, py as f32 - y);
                let ds2 = (dx * dx + dy * dy) * lat.inv_hs2;
                let j = py * lat.width + px;
                let v = &lat.data[j * c..(j + 1) * c];
                let dr2: f32 = (0..c)
                    .map(|k| (v[k] - yr[k]).powi(2) * lat.inv_hr2[k])
                    .sum();
                if dx * dx + dy * dy < lat.hs2 && dr2 < 1.0 {
                    let w = f64::from(kernel.weight(ds2) * kernel.weight(dr2));
                    sw += w;
                    sx += w * f64::from(dx);
                    sy += w * f64::from(dy);
                    for k in 0..c {
                        sr[k] += w * f64::from(v[k] - yr[k]);
                    }
                }
            }
        }
        (sw, sx, sy, sr)
    }

    #[test]
    fn window_sums_match_a_brute_force_scan() {
        let mut rng = SplitMix64::new(11);
        for c in [1usize, 2, 5] {
            let (w, h) = (23, 17);
            let data: Vec<f32> = (0..w * h * c).map(|_| rng.range(0.0, 1.0)).collect();
            let inv_hr2 = vec![1.0 / (0.3f32 * 0.3); c];
            let lat = Lattice {
                width: w,
                height: h,
                channels: c,
                data: &data,
                inv_hr2: &inv_hr2,
                hs: 4.5,
                hs2: 4.5 * 4.5,
                inv_hs2: 1.0 / (4.5 * 4.5),
                inv_s2: &[],
                wnorm: &[],
            };
            for _ in 0..200 {
                // Centres anywhere, including on pixel centres and near the borders.
                let (x, y) = if rng.below(4) == 0 {
                    (rng.below(w) as f32, rng.below(h) as f32)
                } else {
                    (rng.range(-1.0, w as f32), rng.range(-1.0, h as f32))
                };
                let yr: Vec<f32> = (0..c).map(|_| rng.range(0.0, 1.0)).collect();
                for kernel in [Kernel::Flat, Kernel::Epanechnikov, Kernel::Gaussian] {
                    let mut sr = vec![0.0f32; c];
                    let got = match (c, kernel) {
                        (1, Kernel::Flat) => {
                            window::<1, false, FlatProfile>(&lat, x, y, &yr, &mut sr)
                        }
                        (1, Kernel::Gaussian) => {
                            window::<1, false, GaussianProfile>(&lat, x, y, &yr, &mut sr)
                        }
                        (2, Kernel::Epanechnikov) => {
                            window::<2, false, EpanechnikovProfile>(&lat, x, y, &yr, &mut sr)
                        }
                        (_, Kernel::Flat) => {
                            window::<0, false, FlatProfile>(&lat, x, y, &yr, &mut sr)
                        }
                        (_, Kernel::Epanechnikov) => {
                            window::<0, false, EpanechnikovProfile>(&lat, x, y, &yr, &mut sr)
                        }
                        (_, Kernel::Gaussian) => {
                            window::<0, false, GaussianProfile>(&lat, x, y, &yr, &mut sr)
                        }
                    };
                    let want = brute(&lat, kernel, x, y, &yr);
                    let close = |a: f32, b: f64| (f64::from(a) - b).abs() < 1e-4 * (1.0 + b.abs());
                    assert!(
                        close(got.0, want.0),
                        "c {c} {kernel:?} at ({x}, {y}): Σw {} vs {}",
                        got.0,
                        want.0
                    );
                    assert!(close(got.1, want.1) && close(got.2, want.2), "spatial sums");
                    for (k, (&got_k, &want_k)) in sr.iter().zip(&want.3).enumerate() {
                        assert!(close(got_k, want_k), "range sum {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn variable_scale_has_unit_geometric_mean() {
        let density = [1.0f32, 4.0, 16.0, 2.0];
        let s = variable_scale(&density);
        let log_mean: f64 = s.iter().map(|&v| f64::from(v).ln()).sum::<f64>() / 4.0;
        assert!(log_mean.abs() < 1e-6);
        // Denser points get narrower windows: h ∝ f^{-1/2}.
        assert!((s[0] / s[2] - 4.0).abs() < 1e-5);
    }
}
