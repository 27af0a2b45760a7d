//! Approximations of a light path type over its regions (thesis §3.5, §6.3.3).
//!
//! The *uniform* approximation gives every pixel of a region the region's mean. The *photon*
//! approximation keeps the estimate's detail where the estimate resolves it and smooths
//! where it does not:
//!
//! 1. Per pixel a blur radius: how far (in pixels, Manhattan) the pixel's photons reach —
//!    the farthest pixel that gathered one of the same photons.
//! 2. `r_max` = ¼ of the largest radius; pixels whose radius exceeds it take the region's
//!    uniform value.
//! 3. An adaptive blur: `r_max` passes of the partitioned 3×3 Gaussian (the region cells
//!    are the partition); after pass `j` the pixels of radius `j` take the blurred value.
//!    Radius 0 keeps the estimate.
//! 4. Per region, rescale (per channel) so the mean equals the uniform mean: the
//!    approximation moves energy within a region, never between regions.
//!
//! Two ways to get the radii:
//! - [`RadiusSource::References`], the thesis's: every pixel's photon references per type
//!   (slot, type), and per photon the extremes of `x + y` and `x − y` over the pixels that
//!   gathered it, from which the farthest sharing pixel follows exactly. The references cost
//!   about 5 bytes per gathered photon (≈ 200 MB at 512², k = 160; the thesis needed ~2 GB
//!   for 10 types).
//! - [`RadiusSource::Projected`], the lean one: two photon disks of radius `R` share photons
//!   when their centres are less than `2R` apart, so the farthest sharing pixel is about
//!   `2R` over the pixel's footprint across the view (`t · 2·tan(fov/2) / height` at eye
//!   distance `t`). One number per pixel, the same for every type (4 bytes per pixel).
//!   Pixels without a gather of their own (the adaptive grid's interpolated ones) take the
//!   largest radius among their nearest gathered neighbours (grown one pixel at a time).

use glam::Vec3;
use rayon::prelude::*;

use crate::{
    analysis::estimate::GatherPoint,
    method::blur::partitioned_blur_each,
    method::component::{cells, mean_over},
};

/// Which approximation the incremental methods start from (`--approximation`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ApproxKind {
    /// The region's mean radiance everywhere in the region (§3.5).
    #[default]
    Uniform,
    /// The photon approximation with the thesis's per-pixel photon references (§6.3.3).
    Photon,
    /// The photon approximation with radii projected from the gather radius (lean).
    Lean,
}

/// Where the photon approximation's radii come from (see the module docs).
pub enum RadiusSource<'a> {
    /// Per pixel, the (slot, type) of every photon its gather added to a type.
    References {
        refs: &'a [Vec<(u32, u8)>],
        slots: usize,
    },
    /// Per pixel, its gather point (`None`: not gathered); the footprint of a pixel at unit
    /// distance (`2·tan(fov/2) / height`); the eye position.
    Projected {
        gathers: &'a [Option<GatherPoint>],
        pixel_angle: f32,
        eye: Vec3,
    },
}

/// Per-type blur radii in pixels (`radii[t][pixel]`); `Projected` gives one shared row.
pub fn radii(source: &RadiusSource, width: usize, height: usize, types: usize) -> Vec<Vec<u32>> {
    match source {
        RadiusSource::References { refs, slots } => {
            reference_radii(refs, *slots, width, height, types)
        }
        RadiusSource::Projected {
            gathers,
            pixel_angle,
            eye,
        } => vec![projected_radii(gathers, *pixel_angle, *eye, width, height)],
    }
}

/// Exact farthest-sharing-pixel radii from photon references (the thesis's way).
fn reference_radii(
    refs: &[Vec<(u32, u8)>],
    slots: usize,
    width: usize,
    height: usize,
    types: usize,
) -> Vec<Vec<u32>> {
    assert_eq!(refs.len(), width * height, "one reference list per pixel");
    // Per (slot, type): max and min of x + y and of x − y over the pixels that gathered it.
    const EMPTY: [i32; 4] = [i32::MIN, i32::MAX, i32::MIN, i32::MAX];
    let mut ext = vec![EMPTY; slots * types];
    for (i, list) in refs.iter().enumerate() {
        let (x, y) = ((i % width) as i32, (i / width) as i32);
        for &(s, t) in list {
            let e = &mut ext[s as usize * types + t as usize];
            e[0] = e[0].max(x + y);
            e[1] = e[1].min(x + y);
            e[2] = e[2].max(x - y);
            e[3] = e[3].min(x - y);
        }
    }
    let mut out = vec![vec![0u32; width * height]; types];
    for (i, list) in refs.iter().enumerate() {
        let (x, y) = ((i % width) as i32, (i / width) as i32);
        for &(s, t) in list {
            let e = &ext[s as usize * types + t as usize];
            let far = (e[0] - (x + y))
                .max((x + y) - e[1])
                .max(e[2] - (x - y))
                .max((x - y) - e[3]);
            let r = &mut out[t as usize][i];
            *r = (*r).max(far as u32);
        }
    }
    out
}

/// The lean radii: `2R / footprint` per gathered pixel, then filled in for the others.
fn projected_radii(
    gathers: &[Option<GatherPoint>],
    pixel_angle: f32,
    eye: Vec3,
    width: usize,
    height: usize,
) -> Vec<u32> {
    assert_eq!(gathers.len(), width * height, "one gather per pixel");
    let mut r: Vec<Option<u32>> = gathers
        .iter()
        .map(|g| {
            g.as_ref().map(|g| {
                let footprint = (g.position - eye).length() * pixel_angle;
                let px = 2.0 * g.radius / footprint.max(1e-12);
                if px.is_finite() {
                    px.round().clamp(0.0, (width + height) as f32) as u32
                } else {
                    0
                }
            })
        })
        .collect();
    // Grow the known radii into the pixels without one, one pixel (4-neighbourhood) per round.
    while r.iter().any(Option::is_none) && r.iter().any(Option::is_some) {
        let prev = r.clone();
        for (i, v) in r.iter_mut().enumerate() {
            if v.is_some() {
                continue;
            }
            let (x, y) = (i % width, i / width);
            let mut best: Option<u32> = None;
            let mut take = |j: usize| {
                if let Some(q) = prev[j] {
                    best = Some(best.map_or(q, |b| b.max(q)));
                }
            };
            if x > 0 {
                take(i - 1);
            }
            if x + 1 < width {
                take(i + 1);
            }
            if y > 0 {
                take(i - width);
            }
            if y + 1 < height {
                take(i + width);
            }
            *v = best;
        }
    }
    // A fresh buffer: collecting in place would keep the `Option`s' (twice as large) one.
    let mut out = Vec::with_capacity(r.len());
    out.extend(r.into_iter().map(|v| v.unwrap_or(0)));
    out
}

/// The photon approximation of one type (steps 2–4 of the module docs): `layer` is the
/// type's estimate, `labels` its region cells, `radius` the per-pixel blur radii, `r_max` the
/// radius above which a pixel takes its region's uniform value (see [`thesis_r_max`]).
pub fn photon_approximation(
    layer: &[Vec3],
    labels: &[u32],
    radius: &[u32],
    r_max: u32,
    width: usize,
    height: usize,
) -> Vec<Vec3> {
    let n = width * height;
    assert!(layer.len() == n && labels.len() == n && radius.len() == n);
    let cells = cells(labels);
    let mean = |img: &[Vec3], px: &[u32]| mean_over(img, px.iter().copied()).0;
    let uniform: Vec<Vec3> = cells.iter().map(|px| mean(layer, px)).collect();
    // Poorly approximated pixels take the uniform value, and are blurred with r_max too
    // ("to counter visible artefacts", §6.3.3).
    let start: Vec<Vec3> = (0..n)
        .map(|i| {
            if radius[i] > r_max {
                uniform[labels[i] as usize]
            } else {
                layer[i]
            }
        })
        .collect();
    let mut out = start.clone();
    if r_max > 0 {
        partitioned_blur_each(
            &start,
            labels,
            width,
            height,
            r_max as usize,
            |pass, img| {
                out.par_iter_mut()
                    .zip(radius.par_iter())
                    .zip(img.par_iter())
                    .for_each(|((o, &r), &v)| {
                        if r.min(r_max) as usize == pass {
                            *o = Vec3::from(v);
                        }
                    });
            },
        );
    }
    // Rescale each region to its uniform mean, channel by channel (a channel that came out
    // all zero takes the uniform value).
    for (px, want) in cells.iter().zip(&uniform) {
        let got = mean(&out, px);
        for &i in px {
            let o = &mut out[i as usize];
            for c in 0..3 {
                o[c] = if got[c] > 0.0 {
                    o[c] * (want[c] / got[c])
                } else {
                    want[c]
                };
            }
        }
    }
    out
}

/// The thesis's `r_max`: a quarter of the largest radius found (it chose 14 for its egg).
/// Its reference radii have a long tail (photons shared between a surface and its reflection
/// reach far), so most pixels stay below it.
pub fn thesis_r_max(radii: &[Vec<u32>]) -> u32 {
    radii.iter().flatten().copied().max().unwrap_or(0) / 4
}

/// `r_max` for the lean radii, which have no such tail (the k-nearest radius follows the
/// photon density): every pixel is blurred by its own radius, capped at [`LEAN_MAX_PASSES`].
pub fn lean_r_max(radii: &[Vec<u32>]) -> u32 {
    radii
        .iter()
        .flatten()
        .copied()
        .max()
        .unwrap_or(0)
        .min(LEAN_MAX_PASSES)
}

/// The lean approximation's cap on blur passes.
pub const LEAN_MAX_PASSES: u32 = 64;

/// Bytes the thesis's references take (the lists' capacity plus the per-photon extremes).
pub fn reference_bytes(refs: &[Vec<(u32, u8)>], slots: usize, types: usize) -> usize {
    refs.iter()
        .map(|l| l.capacity() * std::mem::size_of::<(u32, u8)>())
        .sum::<usize>()
        + std::mem::size_of_val(refs)
        + slots * types * 16
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gp(p: Vec3, radius: f32) -> GatherPoint {
        GatherPoint {
            position: p,
            normal: Vec3::Z,
            object: 0,
            radius,
            photons: 1,
        }
    }

    /// Two pixels share a photon: each one's radius is the Manhattan distance to the other;
    /// a pixel alone with its photon has radius 0; types are kept apart.
    #[test]
    fn reference_radii_are_the_farthest_sharing_pixel() {
        let (w, h) = (6, 5);
        let mut refs = vec![Vec::new(); w * h];
        refs[1 + w] = vec![(7, 0), (3, 1)];
        refs[4 + 3 * w] = vec![(7, 0)];
        refs[2 + 4 * w] = vec![(3, 1), (9, 0)];
        refs[5] = vec![(5, 0)];
        let r = radii(
            &RadiusSource::References {
                refs: &refs,
                slots: 10,
            },
            w,
            h,
            2,
        );
        assert_eq!(r[0][1 + w], 3 + 2);
        assert_eq!(r[0][4 + 3 * w], 3 + 2);
        assert_eq!(r[1][1 + w], 1 + 3);
        assert_eq!(r[1][2 + 4 * w], 1 + 3);
        assert_eq!(r[0][2 + 4 * w], 0, "photon 9 is its own");
        assert_eq!(r[0][5], 0);
        assert_eq!(r[1][4 + 3 * w], 0, "no type-1 photon");
    }

    /// The projected radius is 2R over the footprint; pixels without a gather take their
    /// nearest gathered neighbour's.
    #[test]
    fn projected_radii_follow_the_footprint() {
        let (w, h) = (4, 1);
        let eye = Vec3::ZERO;
        let gathers = vec![
            Some(gp(Vec3::new(0.0, 0.0, 2.0), 0.05)),
            None,
            None,
            Some(gp(Vec3::new(0.0, 0.0, 4.0), 0.05)),
        ];
        let r = radii(
            &RadiusSource::Projected {
                gathers: &gathers,
                pixel_angle: 0.01,
                eye,
            },
            w,
            h,
            3,
        );
        assert_eq!(r.len(), 1, "one row for every type");
        assert_eq!(r[0], vec![5, 5, 3, 3]);
    }

    /// Radius 0 keeps the estimate, radius above r_max gives the uniform value, and every
    /// region keeps its mean (per channel) exactly; nothing crosses region borders.
    #[test]
    fn photon_approximation_keeps_region_means() {
        let (w, h) = (16, 8);
        let n = w * h;
        let labels: Vec<u32> = (0..n).map(|i| u32::from(i % w >= 8)).collect();
        let layer: Vec<Vec3> = (0..n)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                Vec3::new(
                    (x * y) as f32 * 0.1,
                    (x + y) as f32,
                    if x < 8 { 0.0 } else { 1.0 },
                )
            })
            .collect();
        let mut radius = vec![2u32; n];
        radius[0] = 40; // r_max = 10: this pixel takes the uniform value
        radius[3 + 3 * w] = 0;
        radius[5 + 6 * w] = 0;
        let out = photon_approximation(&layer, &labels, &radius, 40 / 4, w, h);
        for cell in 0..2u32 {
            let px: Vec<usize> = (0..n).filter(|&i| labels[i] == cell).collect();
            let m = |img: &[Vec3]| px.iter().map(|&i| img[i].as_dvec3()).sum::<glam::DVec3>();
            let (a, b) = (m(&layer), m(&out));
            assert!((a - b).abs().max_element() < 1e-3 * a.abs().max_element().max(1.0));
        }
        // The right half is constant in z (1.0): blurring and rescaling keep it 1.
        for i in (0..n).filter(|&i| labels[i] == 1) {
            assert!((out[i].z - 1.0).abs() < 1e-5);
        }
        // The left half's z is 0 everywhere: still 0 (nothing leaked across the border).
        for i in (0..n).filter(|&i| labels[i] == 0) {
            assert_eq!(out[i].z, 0.0);
        }
        // Radius-0 pixels keep their estimate up to the region's rescale factor: the same
        // ratio for both.
        let k = |i: usize| out[i].y / layer[i].y;
        assert!((k(3 + 3 * w) - k(5 + 6 * w)).abs() < 1e-5 * k(3 + 3 * w));
    }

    /// Where every pixel's photons are its own (radius 0) the approximation is the estimate
    /// itself: the detail the uniform approximation throws away is kept.
    #[test]
    fn radius_zero_keeps_the_estimate() {
        let (w, h) = (9, 7);
        let layer: Vec<Vec3> = (0..w * h).map(|i| Vec3::splat(1.0 + i as f32)).collect();
        let labels: Vec<u32> = (0..w * h).map(|i| u32::from(i % w > 4)).collect();
        let out = photon_approximation(&layer, &labels, &vec![0; w * h], 0, w, h);
        for (a, b) in out.iter().zip(&layer) {
            assert!((*a - *b).abs().max_element() < 1e-4 * b.x, "{a} vs {b}");
        }
    }

    /// Stability suite 6: the lean radii at 512² with 10 types are one `u32` per pixel
    /// (1 MiB) whatever the number of types; the thesis's references grow with the photons
    /// gathered (≈ 5 bytes each, ~130 MB measured on cornell-bunny, ~2 GB in the thesis).
    #[test]
    fn lean_radii_memory_does_not_grow_with_the_types() {
        let (w, h) = (512, 512);
        let gathers = vec![Some(gp(Vec3::new(0.0, 0.0, 3.0), 0.05)); w * h];
        let source = RadiusSource::Projected {
            gathers: &gathers,
            pixel_angle: 1e-3,
            eye: Vec3::ZERO,
        };
        let r = radii(&source, w, h, 10);
        let bytes: usize = r.iter().map(|row| row.capacity() * 4).sum();
        assert!(bytes <= 1 << 20, "{bytes} bytes");
        assert!(r[0].iter().all(|&v| v == 33), "2·0.05 / (3·0.001) = 33.3");
    }
}
