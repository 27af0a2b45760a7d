//! The adaptive grid of the estimate (docs/method.md, Estimate "AB", thesis §5.2.2).
//!
//! Start with the image's four corner pixels. For a rectangle, compare each pair of diagonal
//! corners: with `d` the distance between their gather points and `r` the mean of their
//! gather radii, the *overlap degree* of their photon disks is `1 − ½·d/r` (linear form) or the
//! volume fraction two spheres of radius `r` at distance `d` share, `1 − ¾x + x³/16`, `x = d/r`
//! (exact sphere-lens form; 0 for `x ≥ 2`). When the smaller of the two diagonals' overlaps is
//! below the threshold `D` (default 0.75), the rectangle is split in four and the new corners
//! are estimated; otherwise its pixels are bilinearly interpolated from its four corners.
//! A rectangle with a corner that sees no D/G surface while another does always splits (no
//! disk to compare); one whose four corners all see nothing is split down to
//! [`BACKGROUND_RECT`] pixels, so objects inside it are still found.
//!
//! **Normal-aware distance.** Across a crease the straight distance between two gather points
//! underestimates how far apart they are on the surfaces (by up to ~30% at 90°, thesis §7.3.3,
//! §8.2.6), so the grid interpolates across corners it should resolve. With `normals` on, for
//! points `p₁, p₂` with normals `n₁, n₂` that are not parallel, the distance is measured
//! over the line where their two tangent planes meet, with the planes unfolded flat:
//! `√((a + b)² + t²)` with `a = |(p₁−p₂)·n₂| / |n₁×n₂|` (the distance of `p₁` from that line
//! within its own plane), `b` likewise, and `t` the offset along the line; clamped to
//! `[d, 2d]` so points on unrelated surfaces are never pulled closer or pushed absurdly far.
//! For (nearly) coplanar points it is `d`.
//!
//! Rectangles are processed level by level; the corners each level needs are estimated in
//! parallel, and the decisions depend only on those estimates, so the result does not depend
//! on the thread count.

use glam::Vec3;
use rayon::prelude::*;

use crate::analysis::estimate::{GatherPoint, PixelEstimate};

/// Rectangles whose corners all see no surface are split until their sides are at most this
/// many pixels (a background pixel costs one ray; an object smaller than this that no corner
/// sees can still be missed).
pub const BACKGROUND_RECT: u32 = 8;

/// Which overlap formula the grid uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OverlapForm {
    /// `1 − ½·d/r` (thesis §5.2.2).
    Linear,
    /// The shared volume of two spheres, `1 − ¾x + x³/16`.
    Lens,
}

/// Parameters of the adaptive grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridParams {
    /// Split when the overlap degree is below this (`--overlap`, default 0.75).
    pub threshold: f32,
    pub form: OverlapForm,
    /// Measure distances across creases with the normals.
    pub normals: bool,
}

impl Default for GridParams {
    fn default() -> Self {
        Self {
            threshold: 0.75,
            form: OverlapForm::Linear,
            normals: true,
        }
    }
}

/// The overlap degree for `x = d / r`.
pub fn overlap(form: OverlapForm, x: f32) -> f32 {
    let x = x.max(0.0);
    match form {
        OverlapForm::Linear => (1.0 - 0.5 * x).max(0.0),
        OverlapForm::Lens => {
            if x >= 2.0 {
                0.0
            } else {
                1.0 - 0.75 * x + x * x * x / 16.0
            }
        }
    }
}

/// Distance between two gather points, straight or (with `normals`) across the crease
/// between their tangent planes (see the module docs).
pub fn distance(a: &GatherPoint, b: &GatherPoint, normals: bool) -> f32 {
    let v = b.position - a.position;
    let d = v.length();
    if !normals {
        return d;
    }
    let edge = a.normal.cross(b.normal);
    let sin = edge.length();
    if sin < 1e-3 {
        return d;
    }
    let da = v.dot(b.normal).abs() / sin;
    let db = v.dot(a.normal).abs() / sin;
    let t = v.dot(edge / sin);
    ((da + db).powi(2) + t * t).sqrt().clamp(d, 2.0 * d)
}

/// The overlap degree of two corners, `None` unless both see a surface.
pub fn corner_overlap(a: &PixelEstimate, b: &PixelEstimate, params: &GridParams) -> Option<f32> {
    match (&a.hit, &b.hit) {
        (Some(p), Some(q)) => {
            let r = 0.5 * (p.radius + q.radius);
            if r <= 0.0 {
                return Some(0.0);
            }
            Some(overlap(params.form, distance(p, q, params.normals) / r))
        }
        _ => None,
    }
}

/// What the grid produced: every pixel's estimate (estimated or interpolated) and which were
/// estimated.
pub struct GridEstimate {
    pub pixels: Vec<PixelEstimate>,
    pub estimated: Vec<bool>,
}

impl GridEstimate {
    /// Fraction of the pixels that were estimated from the photon map.
    pub fn estimated_fraction(&self) -> f64 {
        self.estimated.iter().filter(|&&e| e).count() as f64 / self.estimated.len().max(1) as f64
    }
}

/// The Morton code of a pixel: the bits of `x` and `y` interleaved (`x` in the even bits).
fn interleave(x: u32, y: u32) -> u64 {
    fn spread(v: u32) -> u64 {
        let mut v = u64::from(v);
        v = (v | (v << 16)) & 0x0000_ffff_0000_ffff;
        v = (v | (v << 8)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333_3333_3333;
        v = (v | (v << 1)) & 0x5555_5555_5555_5555;
        v
    }
    spread(x) | (spread(y) << 1)
}

/// The pixel of a Morton code, the inverse of [`interleave`].
fn deinterleave(code: u64) -> (u32, u32) {
    fn compact(v: u64) -> u32 {
        let mut v = v & 0x5555_5555_5555_5555;
        v = (v | (v >> 1)) & 0x3333_3333_3333_3333;
        v = (v | (v >> 2)) & 0x0f0f_0f0f_0f0f_0f0f;
        v = (v | (v >> 4)) & 0x00ff_00ff_00ff_00ff;
        v = (v | (v >> 8)) & 0x0000_ffff_0000_ffff;
        v = (v | (v >> 16)) & 0x0000_0000_ffff_ffff;
        v as u32
    }
    (compact(code), compact(code >> 1))
}

#[derive(Clone, Copy)]
struct Rect {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

/// What the grid decided for one rectangle of a level.
enum Decision {
    /// Every pixel is a corner: nothing left to do.
    Done,
    /// Interpolated from its four corners.
    Leaf,
    /// Split in four (or two) at its midpoint.
    Split,
}

/// Rows of the output image filled per parallel task.
const ROWS_PER_TASK: u32 = 16;

/// Runs the adaptive grid over a `width × height` image, estimating pixels with `estimate`.
///
/// The estimates are kept in the order they were made and found through a per-pixel index
/// (4 bytes a pixel), so the per-level decisions read a compact, mostly sequential array; the
/// decisions and the final interpolation run in parallel and in a fixed order, so the result
/// does not depend on the thread count.
pub fn adaptive_estimate<F, S>(
    width: u32,
    height: u32,
    params: &GridParams,
    estimate: F,
) -> GridEstimate
where
    F: Fn(u32, u32, &mut S) -> PixelEstimate + Sync,
    S: Default,
{
    const NONE: u32 = u32::MAX;
    let n = (width * height) as usize;
    let idx = |x: u32, y: u32| (y * width + x) as usize;
    // slot[pixel] = index into `est` of the pixel's estimate, NONE if not estimated.
    let mut slot = vec![NONE; n];
    let mut est: Vec<PixelEstimate> = Vec::new();
    let mut level = vec![Rect {
        x0: 0,
        y0: 0,
        x1: width - 1,
        y1: height - 1,
    }];
    let mut leaves = Vec::new();
    while !level.is_empty() {
        // Estimate the corners this level needs, in parallel.
        // Along a Morton curve over the image: consecutive estimates (and each parallel
        // chunk) gather around nearby points, whose photons are still in cache. The codes are
        // what is sorted (computed once per corner, not per comparison) and decoded after.
        let mut codes: Vec<u64> = level
            .iter()
            .flat_map(|r| [(r.x0, r.y0), (r.x1, r.y0), (r.x0, r.y1), (r.x1, r.y1)])
            .filter(|&(x, y)| slot[idx(x, y)] == NONE)
            .map(|(x, y)| interleave(x, y))
            .collect();
        codes.par_sort_unstable();
        codes.dedup();
        let need: Vec<(u32, u32)> = codes.into_iter().map(deinterleave).collect();
        let first = est.len() as u32;
        // Straight into `est` (an indexed iterator writes in place, no intermediate copies).
        est.par_extend(
            need.par_iter()
                .with_min_len(64)
                .map_init(S::default, |s, &(x, y)| estimate(x, y, s)),
        );
        for (i, &(x, y)) in need.iter().enumerate() {
            slot[idx(x, y)] = first + i as u32;
        }
        let corner = |x: u32, y: u32| &est[slot[idx(x, y)] as usize];
        let decisions: Vec<Decision> = level
            .par_iter()
            .map(|r| {
                let (w, h) = (r.x1 - r.x0, r.y1 - r.y0);
                if w <= 1 && h <= 1 {
                    return Decision::Done;
                }
                let c = [
                    corner(r.x0, r.y0),
                    corner(r.x1, r.y0),
                    corner(r.x0, r.y1),
                    corner(r.x1, r.y1),
                ];
                let o1 = corner_overlap(c[0], c[3], params);
                let o2 = corner_overlap(c[1], c[2], params);
                let seen = c.iter().filter(|e| e.hit.is_some()).count();
                let split = match (o1, o2) {
                    (Some(a), Some(b)) => a.min(b) < params.threshold,
                    _ if seen == 0 => w > BACKGROUND_RECT || h > BACKGROUND_RECT,
                    _ => true,
                };
                if split {
                    Decision::Split
                } else {
                    Decision::Leaf
                }
            })
            .collect();
        let mut next = Vec::with_capacity(level.len() * 4);
        for (r, d) in level.into_iter().zip(decisions) {
            match d {
                Decision::Done => {}
                Decision::Leaf => leaves.push(r),
                Decision::Split => {
                    let (w, h) = (r.x1 - r.x0, r.y1 - r.y0);
                    let (xm, ym) = (r.x0 + w / 2, r.y0 + h / 2);
                    let xs: &[(u32, u32)] = if w > 1 {
                        &[(r.x0, xm), (xm, r.x1)]
                    } else {
                        &[(r.x0, r.x1)]
                    };
                    let ys: &[(u32, u32)] = if h > 1 {
                        &[(r.y0, ym), (ym, r.y1)]
                    } else {
                        &[(r.y0, r.y1)]
                    };
                    for &(y0, y1) in ys {
                        for &(x0, x1) in xs {
                            next.push(Rect { x0, y0, x1, y1 });
                        }
                    }
                }
            }
        }
        level = next;
    }
    let types = est.first().map_or(0, |e| e.rgb.len());
    let mut pixels: Vec<PixelEstimate> = Vec::with_capacity(n);
    // Bands of rows in parallel: each band copies its estimated pixels, then applies every
    // accepted rectangle that reaches into it, in the rectangles' order (where two
    // rectangles share edge pixels the later one wins, as in a serial pass).
    (0..n)
        .into_par_iter()
        .map(|i| match slot[i] {
            NONE => PixelEstimate {
                rgb: smallvec::smallvec![Vec3::ZERO; types],
                hit: None,
            },
            s => est[s as usize].clone(),
        })
        .collect_into_vec(&mut pixels);
    pixels
        .par_chunks_mut((ROWS_PER_TASK * width) as usize)
        .enumerate()
        .for_each(|(band, rows)| {
            let (b0, b1) = (
                band as u32 * ROWS_PER_TASK,
                (band as u32 + 1) * ROWS_PER_TASK - 1,
            );
            for r in leaves.iter().filter(|r| r.y0 <= b1 && r.y1 >= b0) {
                // Bilinear interpolation of the rectangle's inner and edge pixels.
                let (w, h) = ((r.x1 - r.x0) as f32, (r.y1 - r.y0) as f32);
                let c = [
                    &est[slot[idx(r.x0, r.y0)] as usize].rgb,
                    &est[slot[idx(r.x1, r.y0)] as usize].rgb,
                    &est[slot[idx(r.x0, r.y1)] as usize].rgb,
                    &est[slot[idx(r.x1, r.y1)] as usize].rgb,
                ];
                for y in r.y0.max(b0)..=r.y1.min(b1) {
                    for x in r.x0..=r.x1 {
                        let i = idx(x, y);
                        if slot[i] != NONE {
                            continue;
                        }
                        let fx = if w > 0.0 { (x - r.x0) as f32 / w } else { 0.0 };
                        let fy = if h > 0.0 { (y - r.y0) as f32 / h } else { 0.0 };
                        let p = &mut rows[i - (b0 * width) as usize];
                        for (t, v) in p.rgb.iter_mut().enumerate() {
                            *v = (c[0][t] * (1.0 - fx) + c[1][t] * fx) * (1.0 - fy)
                                + (c[2][t] * (1.0 - fx) + c[3][t] * fx) * fy;
                        }
                    }
                }
            }
        });
    let estimated = slot.iter().map(|&s| s != NONE).collect();
    GridEstimate { pixels, estimated }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deinterleave_inverts_interleave() {
        for (x, y) in [
            (0, 0),
            (1, 0),
            (0, 1),
            (511, 3),
            (4095, 4094),
            (u32::MAX, 7),
        ] {
            assert_eq!(deinterleave(interleave(x, y)), (x, y));
        }
    }

    #[test]
    fn overlap_forms_have_their_values() {
        for (x, lin, lens) in [
            (0.0, 1.0, 1.0),
            (0.5, 0.75, 1.0 - 0.375 + 0.125 / 16.0),
            (1.0, 0.5, 0.3125),
            (2.0, 0.0, 0.0),
            (3.0, 0.0, 0.0),
        ] {
            assert!(
                (overlap(OverlapForm::Linear, x) - lin).abs() < 1e-6,
                "linear {x}"
            );
            assert!(
                (overlap(OverlapForm::Lens, x) - lens).abs() < 1e-6,
                "lens {x}"
            );
        }
        // The lens form is continuous at 2 and decreasing on [0, 2].
        let mut prev = 1.0;
        for i in 1..=200 {
            let v = overlap(OverlapForm::Lens, i as f32 / 100.0);
            assert!(v <= prev + 1e-7);
            prev = v;
        }
        assert!(prev.abs() < 1e-6);
    }

    fn gp(p: Vec3, n: Vec3) -> GatherPoint {
        GatherPoint {
            position: p,
            normal: n,
            object: 0,
            radius: 1.0,
            photons: 1,
        }
    }

    /// Across a 90° crease the normal-aware distance is the path over the surfaces, a + b;
    /// on one plane it is the straight distance.
    #[test]
    fn normal_aware_distance_measures_over_the_crease() {
        let floor = gp(Vec3::new(0.0, 0.0, 0.3), Vec3::Y);
        let wall = gp(Vec3::new(0.0, 0.4, 0.0), Vec3::Z);
        assert!((distance(&floor, &wall, false) - 0.5).abs() < 1e-6);
        assert!((distance(&floor, &wall, true) - 0.7).abs() < 1e-6);
        // Along the crease the planes unfold: √((a + b)² + t²).
        let along = gp(Vec3::new(0.5, 0.4, 0.0), Vec3::Z);
        assert!((distance(&floor, &along, true) - (0.49f32 + 0.25).sqrt()).abs() < 1e-6);
        let other = gp(Vec3::new(0.3, 0.0, -0.4), Vec3::Y);
        assert!((distance(&floor, &other, true) - distance(&floor, &other, false)).abs() < 1e-6);
    }

    /// A synthetic 90° crease: rows above row 38 are a wall (z = 0, normal +z), rows below
    /// a floor (y = 0, normal +y), 1 cm per pixel, gather radius 10.8 cm, so a 4-pixel
    /// rectangle's diagonal (5.7 cm, 4.9 cm straight through the crease) is accepted
    /// (d/r < ½) by the straight distance, split by the unfolded one. The normal-aware grid estimates
    /// more pixels next to the crease.
    #[test]
    fn normal_aware_grid_samples_a_crease_more_densely() {
        let (w, h) = (65u32, 65u32);
        let est = |x: u32, y: u32| {
            let (px, py) = (x as f32 * 0.01, y as f32 * 0.01);
            let crease = 38.0 * 0.01;
            let (position, normal) = if py < crease {
                (Vec3::new(px, crease - py, 0.0), Vec3::Z)
            } else {
                (Vec3::new(px, 0.0, py - crease), Vec3::Y)
            };
            PixelEstimate {
                rgb: smallvec::smallvec![Vec3::ONE],
                hit: Some(GatherPoint {
                    position,
                    normal,
                    object: 0,
                    radius: 0.108,
                    photons: 100,
                }),
            }
        };
        let run = |normals| {
            let params = GridParams {
                normals,
                ..GridParams::default()
            };
            adaptive_estimate(w, h, &params, |x, y, _: &mut ()| est(x, y))
        };
        let (euclid, aware) = (run(false), run(true));
        let near = |y: u32| (33..=41).contains(&y);
        let count = |g: &GridEstimate, f: &dyn Fn(u32) -> bool| {
            (0..w * h)
                .filter(|&i| f(i / w) && g.estimated[i as usize])
                .count()
        };
        assert!(
            count(&aware, &near) > count(&euclid, &near),
            "{} vs {}",
            count(&aware, &near),
            count(&euclid, &near)
        );
        assert!(count(&aware, &|_| true) < (w * h) as usize);
    }

    /// A flat field with huge disks is interpolated from the four corners; one with tiny
    /// disks is estimated everywhere.
    #[test]
    fn grid_interpolates_smooth_regions_and_refines_detailed_ones() {
        let est = |r: f32| {
            move |x: u32, y: u32| PixelEstimate {
                rgb: smallvec::smallvec![Vec3::new(x as f32, y as f32, 1.0)],
                hit: Some(GatherPoint {
                    position: Vec3::new(x as f32, y as f32, 0.0) * 0.01,
                    normal: Vec3::Z,
                    object: 0,
                    radius: r,
                    photons: 10,
                }),
            }
        };
        let params = GridParams::default();
        let coarse = adaptive_estimate(17, 9, &params, |x, y, _: &mut ()| est(100.0)(x, y));
        assert_eq!(coarse.estimated.iter().filter(|&&e| e).count(), 4);
        // Bilinear interpolation of a bilinear function is exact.
        for (i, p) in coarse.pixels.iter().enumerate() {
            let (x, y) = ((i % 17) as f32, (i / 17) as f32);
            assert!(
                (p.rgb[0] - Vec3::new(x, y, 1.0)).abs().max_element() < 1e-4,
                "{i}: {}",
                p.rgb[0]
            );
        }
        let fine = adaptive_estimate(17, 9, &params, |x, y, _: &mut ()| est(1e-4)(x, y));
        assert!(fine.estimated.iter().all(|&e| e));
    }
}
