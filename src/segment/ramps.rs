//! Soft-edge strips dissolved before fusion ([`RampDissolve`](super::RampDissolve)).
//!
//! Why: where a soft edge spans more than a range bandwidth in a few pixels — two rectangles
//! of levels 0.1 and 0.9 blurred over 5 pixels, at hr = 0.1 — the ramp's pixels are too far
//! apart in range for the filter to pull them to either side, and each column of the ramp
//! becomes a strip of its own intermediate level. Strips are regions the ground truth does not
//! have, and a strip of level 0.5 runs into every rectangle of level 0.5 it touches, so fusion
//! chains rectangles that never meet into one network (Mondrian seed 1: three rectangles and
//! their strips in one region). A strip is recognisable before fusion: most of its pixels sit
//! on a slope that the noise cannot explain. Its pixels go to the neighbouring regions of flat
//! ground whose mean is nearest — for a box-blurred step that is exactly the side the step
//! was on.

use rayon::prelude::*;

use super::image::{Connectivity, Image, Labels, for_each_neighbour_pair};
use super::params::RampDissolve;
use super::regions::{
    Adjacency, BoxMeans, FREE, RegionStats, connected_components, grow, levels, relabel_contiguous,
    scaled_dist2,
};

/// Per pixel, whether it lies on a ramp: the least-squares slope of a plane fitted to its 3×3
/// neighbourhood (borders clamped) is significant against the noise σ̂ (`noise`, per channel)
/// at `params.chi2` and at least `params.min_slope` hr per pixel (`inv_hr`).
///
/// The fit's gradient is gx = (Σ right column − Σ left column) / 6 (likewise gy), of variance
/// σ²/6 per component on flat ground, so Σ (gx² + gy²)·6/σ² is χ² with two degrees of freedom
/// per channel there. `params.chi2` is the threshold for one channel; with c channels the
/// threshold is the χ²(2c) quantile of the same false-positive rate, e^(−chi2/2). A channel
/// without noise (σ̂ = 0) counts every slope as significant.
pub fn ramp_pixels(
    image: &Image,
    noise: &[f32],
    inv_hr: &[f32],
    params: &RampDissolve,
) -> Vec<bool> {
    let (w, h, c) = (image.width, image.height, image.channels);
    let min_slope2 = params.min_slope * params.min_slope;
    let threshold = chi2_threshold(c, params.chi2);
    let mut ramp = vec![false; w * h];
    // Rows in parallel: each pixel's flag depends on the input alone.
    ramp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, flag) in row.iter_mut().enumerate() {
            let (mut chi2, mut slope2) = (0f32, 0f32);
            for k in 0..c {
                let (gx, gy) = differences(image, x, y, k);
                let g2 = (gx * gx + gy * gy) / 36.0;
                slope2 += g2 * inv_hr[k] * inv_hr[k];
                let var = noise[k] * noise[k] / 6.0;
                chi2 += if var > 0.0 {
                    g2 / var
                } else if g2 > 0.0 {
                    f32::INFINITY
                } else {
                    0.0
                };
            }
            *flag = chi2 > threshold && slope2 >= min_slope2;
        }
    });
    ramp
}

/// The ramp test of every pixel and the 3×3 box means the strip dissolve and the strip sides
/// compare with: computed once per segmentation.
pub(crate) struct RampMap {
    /// Per pixel, whether it lies on a ramp ([`ramp_pixels`]).
    pub(crate) on: Vec<bool>,
    /// 3×3 box means of the input.
    boxes: BoxMeans,
}

impl RampMap {
    pub(crate) fn new(image: &Image, noise: &[f32], inv_hr: &[f32], test: &RampDissolve) -> Self {
        Self {
            on: ramp_pixels(image, noise, inv_hr, test),
            boxes: BoxMeans::new(image, 1),
        }
    }
}

/// Channel `k`'s 3×3 differences at (`x`, `y`), borders clamped: (Σ right column − Σ left
/// column, Σ bottom row − Σ top row), six times the least-squares plane's gradient.
fn differences(image: &Image, x: usize, y: usize, k: usize) -> (f32, f32) {
    let (w, h) = (image.width as isize, image.height as isize);
    let at =
        |x: isize, y: isize| image.at(x.clamp(0, w - 1) as usize, y.clamp(0, h - 1) as usize)[k];
    let (x, y) = (x as isize, y as isize);
    let (mut gx, mut gy) = (0f32, 0f32);
    for d in -1..=1 {
        gx += at(x + 1, y + d) - at(x - 1, y + d);
        gy += at(x + d, y + 1) - at(x + d, y - 1);
    }
    (gx, gy)
}

/// The χ² threshold with 2·`channels` degrees of freedom whose tail probability equals that of
/// `one` with two, e^(−one/2). For 2k degrees of freedom the tail is
/// e^(−x/2) Σ_{i<k} (x/2)^i / i!, decreasing in x: bisection.
fn chi2_threshold(channels: usize, one: f32) -> f32 {
    if channels <= 1 {
        return one;
    }
    let target = -f64::from(one) / 2.0; // log of the tail probability
    let log_tail = |x: f64| {
        let (mut term, mut sum) = (1.0f64, 1.0f64);
        for i in 1..channels {
            term *= x / 2.0 / i as f64;
            sum += term;
        }
        -x / 2.0 + sum.ln()
    };
    let (mut lo, mut hi) = (f64::from(one), f64::from(one) * 4.0 + 8.0 * channels as f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if log_tail(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)) as f32
}

/// How far from a region on a ramp its sides are looked for: a box blur of half-width 2 leaves
/// four intermediate columns, the first of them 5 pixels from the far side's first flat one
/// (3 measured worse on the any-step shapes and the Mondrians, 4 on the any-step shapes).
const SIDE: usize = 5;

/// Dissolves the strips of `labels` (connected regions, e.g. from
/// [`connect_modes`](super::connect_modes)): a region more than `params.min_fraction` of whose
/// pixels lie on a ramp ([`ramp_pixels`]), whose mean input value lies between those of two
/// staying regions within 5 pixels of it (within `params.keep_radius` hr of the segment joining
/// them, strictly between its ends) and farther than `keep_radius` from every adjacent staying
/// region's. (A small shape is all ramp but has one side, its surroundings, and stays; a gap of
/// background between two shapes is at the level of the background it touches, and stays.)
/// Staying: not more than `min_fraction` on a ramp. The dissolved regions' pixels join, in
/// Jacobi passes (`regions::grow`) growing from the regions that stay, the adjacent (under `connectivity`) staying region whose mean input value is
/// nearest, in units of hr, to the pixel's 3×3 box mean (ties: the region with the earlier
/// first pixel). Pixels no staying region reaches keep their regions. The result has
/// contiguous ids; every region is still connected.
pub fn dissolve_ramps(
    labels: &Labels,
    image: &Image,
    noise: &[f32],
    inv_hr: &[f32],
    params: &RampDissolve,
    connectivity: Connectivity,
) -> Labels {
    let map = RampMap::new(image, noise, inv_hr, params);
    dissolve_ramps_with(labels, image, &map, inv_hr, params, connectivity)
}

/// [`dissolve_ramps`] with the [`RampMap`] already computed.
pub(crate) fn dissolve_ramps_with(
    labels: &Labels,
    image: &Image,
    map: &RampMap,
    inv_hr: &[f32],
    params: &RampDissolve,
    connectivity: Connectivity,
) -> Labels {
    let ramp = &map.on;
    let stats = RegionStats::compute(labels, image);
    let mut on_ramp = vec![0usize; labels.count];
    for (&l, &r) in labels.labels.iter().zip(ramp) {
        on_ramp[l as usize] += usize::from(r);
    }
    let on_a_ramp: Vec<bool> = stats
        .area
        .iter()
        .zip(&on_ramp)
        .map(|(&a, &r)| r as f32 > params.min_fraction * a as f32)
        .collect();
    if !on_a_ramp.iter().any(|&d| d) {
        return labels.clone();
    }
    let adjacency = Adjacency::compute(labels, connectivity);
    let keep2 = params.keep_radius * params.keep_radius;
    // Kept for fusion: a region on a ramp at the level of a staying neighbour — background in
    // a narrow gap between two shapes, the bridge between the background's two sides.
    let candidate: Vec<bool> = (0..labels.count)
        .map(|l| {
            on_a_ramp[l]
                && !adjacency.neighbours(l).iter().any(|&m| {
                    !on_a_ramp[m as usize]
                        && scaled_dist2(stats.mean(l), stats.mean(m as usize), inv_hr) <= keep2
                })
        })
        .collect();
    // The staying regions within `SIDE` pixels of each candidate: the sides of its ramp.
    let (w, h) = (labels.width, labels.height);
    let mut sides: Vec<Vec<u32>> = vec![Vec::new(); labels.count];
    for (i, &l) in labels.labels.iter().enumerate() {
        if !candidate[l as usize] {
            continue;
        }
        let (x, y) = (i % w, i / w);
        for ny in y.saturating_sub(SIDE)..(y + SIDE + 1).min(h) {
            for nx in x.saturating_sub(SIDE)..(x + SIDE + 1).min(w) {
                let m = labels.labels[ny * w + nx];
                if !on_a_ramp[m as usize] && !sides[l as usize].contains(&m) {
                    sides[l as usize].push(m);
                }
            }
        }
    }
    let dissolved: Vec<bool> = (0..labels.count)
        .map(|l| {
            let mean = stats.mean(l);
            let sides: Vec<&[f32]> = sides[l].iter().map(|&m| stats.mean(m as usize)).collect();
            candidate[l]
                && sides.iter().enumerate().any(|(k, a)| {
                    sides[k + 1..]
                        .iter()
                        .any(|b| between(mean, a, b, inv_hr) <= keep2)
                })
        })
        .collect();
    // (A dissolved region has staying sides, so some region always stays.)
    if !dissolved.iter().any(|&d| d) {
        return labels.clone();
    }
    let boxes = &map.boxes;
    let mut current: Vec<u32> = labels
        .labels
        .iter()
        .map(|&l| if dissolved[l as usize] { FREE } else { l })
        .collect();
    let free = grow(
        w,
        h,
        connectivity,
        &mut current,
        |_, _| true,
        |i, candidates| {
            let v = boxes.at(i);
            candidates.iter().copied().min_by(|&a, &b| {
                let da = scaled_dist2(v, stats.mean(a as usize), inv_hr);
                let db = scaled_dist2(v, stats.mean(b as usize), inv_hr);
                da.total_cmp(&db)
                    .then(stats.first_pixel[a as usize].cmp(&stats.first_pixel[b as usize]))
            })
        },
    );
    for &i in &free {
        current[i] = labels.labels[i];
    }
    let mut out = Labels {
        width: w,
        height: h,
        labels: current,
        count: labels.count,
    };
    relabel_contiguous(&mut out);
    out
}

/// How far along the slope a ramp pixel's sides are looked for: past the four intermediate
/// columns of a box blur of half-width 2 and the flat pixel each side the 3×3 test flags.
const WALK: usize = SIDE + 1;

/// The unit direction of steepest change at (`x`, `y`), from the 3×3 differences of every
/// channel (units of hr): the principal axis of their structure tensor. `None` on flat ground.
fn slope_direction(image: &Image, x: usize, y: usize, inv_hr: &[f32]) -> Option<(f32, f32)> {
    let (mut jxx, mut jxy, mut jyy) = (0f32, 0f32, 0f32);
    for (k, &ih) in inv_hr.iter().enumerate() {
        let (gx, gy) = differences(image, x, y, k);
        let s = ih * ih;
        jxx += gx * gx * s;
        jxy += gx * gy * s;
        jyy += gy * gy * s;
    }
    // Principal eigenvector of [[jxx, jxy], [jxy, jyy]]: angle ½·atan2(2 jxy, jxx − jyy).
    if jxx + jyy <= 0.0 {
        return None;
    }
    let angle = 0.5 * (2.0 * jxy).atan2(jxx - jyy);
    Some((angle.cos(), angle.sin()))
}

/// Gives the pixels of a ramp that belong to neither of its sides to the nearer side
/// ([`BoundaryRefinement::strip_sides`](super::BoundaryRefinement::strip_sides)). For each
/// pixel on a ramp (`ramp`), its sides are the regions of the first pixels off the ramp
/// within 6 pixels along the slope, uphill and downhill. When they are two regions other than
/// the pixel's own, and its own region's level (its mean off the ramp, as
/// [`flat_levels`](super::BoundaryRefinement::flat_levels) takes it) lies between theirs (within
/// `keep_radius` hr of the segment joining them), the pixel goes to the side whose level is
/// nearer its 3×3 box mean (ties: the earlier first pixel). Only ramp pixels move, and sides
/// are read off pixels off the ramp, so one pass decides everything. Ids come out contiguous;
/// a region may be left in pieces.
///
/// Why: a rectangle's region can reach along a soft edge of two others — a strip of the
/// edge at the rectangle's level joins it at a T-junction, and boundary refinement cannot
/// take it back, because on a linear ramp a box mean is the ramp's own value, which is the
/// rectangle's level there.
pub(crate) fn strips_to_sides(
    labels: &Labels,
    image: &Image,
    map: &RampMap,
    inv_hr: &[f32],
    keep_radius: f32,
    min_piece: usize,
    connectivity: Connectivity,
) -> Labels {
    let (w, h, c) = (labels.width, labels.height, image.channels);
    let (ramp, boxes) = (&map.on, &map.boxes);
    let stats = RegionStats::compute(labels, image);
    let levels = levels(labels, image, ramp, &stats);
    let level = |l: u32| &levels[l as usize * c..(l as usize + 1) * c];
    let keep2 = keep_radius * keep_radius;
    let mut out = labels.labels.clone();
    // Rows in parallel: every decision reads the input labels only.
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, slot) in row.iter_mut().enumerate() {
            let i = y * w + x;
            if !ramp[i] {
                continue;
            }
            let Some((dx, dy)) = slope_direction(image, x, y, inv_hr) else {
                continue;
            };
            let side = |sign: f32| {
                (1..=WALK).find_map(|t| {
                    let px = (x as f32 + sign * t as f32 * dx).round();
                    let py = (y as f32 + sign * t as f32 * dy).round();
                    if px < 0.0 || py < 0.0 || px >= w as f32 || py >= h as f32 {
                        return Some(None);
                    }
                    let j = py as usize * w + px as usize;
                    (!ramp[j]).then_some(Some(labels.labels[j]))
                })?
            };
            let own = labels.labels[i];
            let (Some(a), Some(b)) = (side(1.0), side(-1.0)) else {
                continue;
            };
            if a == b
                || a == own
                || b == own
                || between(level(own), level(a), level(b), inv_hr) > keep2
            {
                continue;
            }
            let v = boxes.at(i);
            let (da, db) = (
                scaled_dist2(v, level(a), inv_hr),
                scaled_dist2(v, level(b), inv_hr),
            );
            let first = |l: u32| stats.first_pixel[l as usize];
            *slot = match da.total_cmp(&db).then(first(a).cmp(&first(b))) {
                std::cmp::Ordering::Greater => b,
                _ => a,
            };
        }
    });
    // Moves that would cut a region into large pieces are taken back: the ramp pixels of a gap
    // of background between two shapes are its only way to a pocket beyond (one-step seed 6:
    // a pocket at the image border), a strip's are a dead end. A bridge is a connected set of
    // moved pixels of one region touching two or more pieces of at least `min_piece` pixels of
    // what stays of that region.
    let moved: Vec<bool> = out
        .iter()
        .zip(&labels.labels)
        .map(|(a, b)| a != b)
        .collect();
    if moved.iter().any(|&m| m) {
        let own = &labels.labels;
        let staying = connected_components(w, h, connectivity, |i, j| {
            own[i] == own[j] && !moved[i] && !moved[j]
        });
        let mut area = vec![0usize; staying.count];
        for (i, &p) in staying.labels.iter().enumerate() {
            area[p as usize] += usize::from(!moved[i]);
        }
        let bridges = connected_components(w, h, connectivity, |i, j| {
            own[i] == own[j] && moved[i] && moved[j]
        });
        let mut touched: Vec<Vec<u32>> = vec![Vec::new(); bridges.count];
        for_each_neighbour_pair(w, h, connectivity, |i, j| {
            for (m, s) in [(i, j), (j, i)] {
                let p = staying.labels[s];
                if moved[m] && !moved[s] && own[m] == own[s] && area[p as usize] >= min_piece {
                    let list = &mut touched[bridges.labels[m] as usize];
                    if !list.contains(&p) {
                        list.push(p);
                    }
                }
            }
        });
        for (i, o) in out.iter_mut().enumerate() {
            if moved[i] && touched[bridges.labels[i] as usize].len() >= 2 {
                *o = own[i];
            }
        }
    }
    let mut out = Labels {
        width: w,
        height: h,
        labels: out,
        count: labels.count,
    };
    relabel_contiguous(&mut out);
    out
}

/// Squared distance (in units of hr) from `v` to the segment between `a` and `b`, or infinity
/// when `v` does not project strictly between them: how far `v` is from being an intermediate
/// level of a ramp from `a` to `b`.
fn between(v: &[f32], a: &[f32], b: &[f32], inv_hr: &[f32]) -> f32 {
    let (mut ab, mut av) = (0f32, 0f32);
    for k in 0..v.len() {
        let s = inv_hr[k] * inv_hr[k];
        ab += (b[k] - a[k]).powi(2) * s;
        av += (b[k] - a[k]) * (v[k] - a[k]) * s;
    }
    if ab <= 0.0 {
        return f32::INFINITY;
    }
    let t = av / ab;
    if t <= 0.0 || t >= 1.0 {
        return f32::INFINITY;
    }
    (0..v.len())
        .map(|k| ((v[k] - a[k] - t * (b[k] - a[k])) * inv_hr[k]).powi(2))
        .sum()
}

/// Splits every region of `labels` that is two or more cores joined by necks: the pixels whose
/// (2·`radius`+1)² window (clipped at the image border) lies wholly in their region are its
/// core; when a region's core falls into several connected pieces (under `connectivity`) of at
/// least `min_core` pixels, each such piece becomes a region and the region's other pixels join
/// the piece they are reached from first, growing within the region (Jacobi passes; ties: the
/// piece with the earlier first pixel). Regions with `keep[region]` are never split
/// ([`NeckSplit`](super::NeckSplit) keeps the flat ones). Ids come out contiguous, numbered by
/// first pixel.
pub fn split_necks(
    labels: &Labels,
    radius: usize,
    min_core: usize,
    connectivity: Connectivity,
    keep: &[bool],
) -> Labels {
    let (w, h) = (labels.width, labels.height);
    let core: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let l = labels.labels[i];
            (y.saturating_sub(radius)..(y + radius + 1).min(h)).all(|ny| {
                labels.labels[ny * w + x.saturating_sub(radius)..ny * w + (x + radius + 1).min(w)]
                    .iter()
                    .all(|&m| m == l)
            })
        })
        .collect();
    let pieces = super::regions::connected_components(w, h, connectivity, |i, j| {
        core[i] && core[j] && labels.labels[i] == labels.labels[j]
    });
    let mut area = vec![0usize; pieces.count];
    for (i, &p) in pieces.labels.iter().enumerate() {
        if core[i] {
            area[p as usize] += 1;
        }
    }
    // Big core pieces per region.
    let mut big = vec![0usize; labels.count];
    let mut owner = vec![u32::MAX; pieces.count];
    for (i, &p) in pieces.labels.iter().enumerate() {
        if core[i]
            && !keep[labels.labels[i] as usize]
            && area[p as usize] >= min_core
            && owner[p as usize] == u32::MAX
        {
            owner[p as usize] = labels.labels[i];
            big[labels.labels[i] as usize] += 1;
        }
    }
    if big.iter().all(|&b| b < 2) {
        return labels.clone();
    }
    // Regions of one piece keep one id: the region's own (offset past the pieces' ids).
    let n = pieces.count as u32;
    let mut current: Vec<u32> = (0..w * h)
        .map(|i| {
            let l = labels.labels[i];
            let p = pieces.labels[i];
            if big[l as usize] < 2 {
                n + l
            } else if core[i] && owner[p as usize] != u32::MAX {
                p
            } else {
                FREE
            }
        })
        .collect();
    // Pieces are numbered by first pixel: the smaller id is the earlier piece.
    let free = grow(
        w,
        h,
        connectivity,
        &mut current,
        |i, j| labels.labels[i] == labels.labels[j],
        |_, candidates| candidates.iter().copied().min(),
    );
    // Unreached pixels (cut off from every big piece of their region) keep their region.
    for &i in &free {
        current[i] = n + labels.labels[i];
    }
    let split = Labels {
        width: w,
        height: h,
        labels: current,
        count: (n as usize) + labels.count,
    };
    // Number by first pixel.
    super::regions::connected_components(w, h, connectivity, |i, j| {
        split.labels[i] == split.labels[j]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::NeckSplit;
    use crate::segment::synthetic::{add_noise, blur};

    const PARAMS: RampDissolve = RampDissolve::DEFAULT;

    /// On pure Gaussian noise of known σ the 3×3 fit's statistic is χ² with two degrees of
    /// freedom, so P(χ² > 16) = e⁻⁸ ≈ 3.4·10⁻⁴ of the pixels lie "on a ramp" (slope test off);
    /// on a noise-free linear ramp of 0.3 hr per pixel every pixel does, on one of 0.1 hr none.
    #[test]
    fn the_ramp_test_has_its_false_positive_rate_and_sees_slopes() {
        let (w, h) = (256, 256);
        let sigma = 0.05;
        let grey = Image::from_fn(w, h, 1, |_, _, v| v[0] = 0.5);
        let noise = add_noise(&grey, sigma, 11, false);
        let any_slope = RampDissolve {
            min_slope: 0.0,
            ..PARAMS
        };
        let flagged = ramp_pixels(&noise, &[sigma], &[10.0], &any_slope)
            .iter()
            .filter(|&&r| r)
            .count();
        // Expected 22 of 65,536 (border pixels, whose clamped windows repeat a column, aside).
        assert!((8..=45).contains(&flagged), "{flagged} flagged");
        let ramp = |slope: f32| Image::from_fn(w, h, 1, |x, _, v| v[0] = slope * 0.1 * x as f32);
        let interior = |r: &[bool]| {
            (0..w * h)
                .filter(|&i| i % w > 0 && i % w < w - 1 && r[i])
                .count()
        };
        let steep = ramp_pixels(&ramp(0.3), &[0.0], &[10.0], &PARAMS);
        assert_eq!(interior(&steep), (w - 2) * h);
        let gentle = ramp_pixels(&ramp(0.1), &[0.0], &[10.0], &PARAMS);
        assert_eq!(interior(&gentle), 0);
    }

    /// [`strips_to_sides`] at hr 0.1 with the default keep radius and piece size.
    fn to_sides(labels: &Labels, image: &Image, ramp: &[bool]) -> Labels {
        let (keep, piece) = (PARAMS.keep_radius, NeckSplit::DEFAULT.min_core);
        let map = RampMap {
            on: ramp.to_vec(),
            boxes: BoxMeans::new(image, 1),
        };
        strips_to_sides(
            labels,
            image,
            &map,
            &[10.0],
            keep,
            piece,
            Connectivity::Eight,
        )
    }

    /// A T-junction: 0.9 | 0.1 above (step between columns 19 and 20), 0.7 across below,
    /// blurred. A column of the 0.9/0.1 ramp that fusion gave the 0.7 rectangle (column 19,
    /// 0.58 after the blur) goes back to the side nearer its value, the 0.9 side it belongs
    /// to; the rectangle's own border with the sides stays.
    #[test]
    fn a_strip_of_a_third_region_goes_to_the_nearer_side() {
        let (w, h) = (40, 40);
        let truth = |x: usize, y: usize| -> u32 { if y >= 20 { 2 } else { u32::from(x >= 20) } };
        let clean = Image::from_fn(w, h, 1, |x, y, v| {
            v[0] = [0.9, 0.1, 0.7][truth(x, y) as usize]
        });
        let image = add_noise(&blur(&clean, 2), 0.01, 3, false);
        let inv_hr = [10.0];
        let ramp = ramp_pixels(&image, &[0.01], &inv_hr, &PARAMS);
        // The tendril: column 19 of rows 0–17, labelled as the 0.7 rectangle.
        let labels = Labels::new(
            w,
            h,
            (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    if x == 19 && y < 18 { 2 } else { truth(x, y) }
                })
                .collect(),
        );
        assert!(
            (0..18).all(|y| ramp[y * w + 19]),
            "the tendril lies on the ramp"
        );
        let out = to_sides(&labels, &image, &ramp);
        let (bright, rect) = (out.at(0, 0), out.at(0, h - 1));
        for y in 0..18 {
            assert_eq!(
                out.at(19, y),
                bright,
                "tendril pixel (19, {y}) to the 0.9 side"
            );
        }
        for y in 22..h {
            for x in 0..w {
                assert_eq!(out.at(x, y), rect, "rectangle pixel ({x}, {y}) stays");
            }
        }
    }

    /// Two bars (0.3 left, 0.7 right, rows 10–29) that reach the image's sides leave a gap of
    /// background (0.5) two pixels wide between them, the only way between the background above
    /// and below. Its pixels lie on the bars' ramps, their sides are the two bars and their
    /// level is between: strips by every local test, but taking them away would cut the
    /// background in two large pieces, so they stay; the same gap as a dead end (the bars
    /// ending at row 0) is given to the bars.
    #[test]
    fn a_gap_that_is_the_only_way_between_two_pieces_stays() {
        let (w, h) = (40, 40);
        for top in [10usize, 0] {
            let truth = |x: usize, y: usize| -> u32 {
                if (top..30).contains(&y) && x != 19 && x != 20 {
                    1 + u32::from(x > 20)
                } else {
                    0
                }
            };
            let clean = Image::from_fn(w, h, 1, |x, y, v| {
                v[0] = [0.5, 0.3, 0.7][truth(x, y) as usize]
            });
            let image = blur(&clean, 2);
            let inv_hr = [10.0];
            let ramp = ramp_pixels(&image, &[0.005], &inv_hr, &PARAMS);
            let labels = Labels::new(w, h, (0..w * h).map(|i| truth(i % w, i / w)).collect());
            let out = to_sides(&labels, &image, &ramp);
            // Away from the mouth at row 30, where the slope turns along the bars.
            let gap: Vec<u32> = (top.max(12)..25).map(|y| out.at(19, y)).collect();
            if top == 10 {
                assert!(out.same_partition(&labels), "the bridge stays");
            } else {
                let background = out.at(0, h - 1);
                assert!(
                    gap.iter().all(|&l| l != background),
                    "the dead-end gap goes to the bars: {gap:?}"
                );
            }
        }
    }

    /// A step 0.1 | 0.9 blurred over 5 columns, labelled as mean shift leaves it at hr = 0.1:
    /// the two sides and one strip per ramp column. The strips dissolve and each ramp pixel
    /// joins the side whose level is nearer — exactly the side of the step it was on. A small
    /// dark square on the bright side (all ramp, one side) stays.
    #[test]
    fn strips_go_to_the_side_of_the_step_and_small_shapes_stay() {
        let (w, h) = (40, 40);
        let square = |x: usize, y: usize| (30..34).contains(&x) && (18..22).contains(&y);
        let clean = Image::from_fn(w, h, 1, |x, y, v| {
            v[0] = if square(x, y) || x < 20 { 0.1 } else { 0.9 };
        });
        let image = add_noise(&blur(&clean, 2), 0.01, 5, false);
        // Side 0, strips at columns 18–21, side 5, the square's 8×8 footprint 6.
        let labels = Labels::new(
            w,
            h,
            (0..w * h)
                .map(|i| {
                    let (x, y) = (i % w, i / w);
                    if (28..36).contains(&x) && (16..24).contains(&y) {
                        6
                    } else if x < 18 {
                        0
                    } else if x < 22 {
                        (x - 17) as u32
                    } else {
                        5
                    }
                })
                .collect(),
        );
        let out = dissolve_ramps(
            &labels,
            &image,
            &[0.01],
            &[10.0],
            &PARAMS,
            Connectivity::Eight,
        );
        assert_eq!(out.count, 3, "the two sides and the square");
        let (left, right, shape) = (out.at(0, 0), out.at(w - 1, 0), out.at(31, 19));
        assert!(left != right && shape != right && shape != left);
        for y in 0..h {
            for x in 0..w {
                if (28..36).contains(&x) && (16..24).contains(&y) {
                    continue;
                }
                let want = if x < 20 { left } else { right };
                assert_eq!(out.at(x, y), want, "pixel ({x}, {y})");
            }
        }
    }

    /// The threshold for c channels keeps the one-channel tail probability: χ²(6) > 26.97 has
    /// tail e⁻⁸ (by the closed form e^(−x/2)(1 + x/2 + x²/8) = 3.35·10⁻⁴), and three noisy
    /// channels flag as few flat pixels as one.
    #[test]
    fn the_ramp_threshold_keeps_its_rate_on_several_channels() {
        assert_eq!(chi2_threshold(1, 16.0), 16.0);
        let x = f64::from(chi2_threshold(3, 16.0));
        let tail = (-x / 2.0).exp() * (1.0 + x / 2.0 + x * x / 8.0);
        assert!(
            (tail / (-8f64).exp() - 1.0).abs() < 1e-4,
            "x {x} tail {tail}"
        );
        let (w, h) = (256, 256);
        let sigma = 0.05;
        let grey = Image::from_fn(w, h, 3, |_, _, v| v.fill(0.5));
        let noisy = add_noise(&grey, sigma, 13, false);
        let any_slope = RampDissolve {
            min_slope: 0.0,
            ..PARAMS
        };
        let flagged = ramp_pixels(&noisy, &[sigma; 3], &[10.0; 3], &any_slope)
            .iter()
            .filter(|&&r| r)
            .count();
        assert!((8..=45).contains(&flagged), "{flagged} flagged");
    }

    /// Two 12×12 squares joined by a bar two pixels wide become two regions, the bar split
    /// between them; a bar six pixels wide is no neck; a region marked `keep` is never split.
    #[test]
    fn two_cores_joined_by_a_neck_are_split() {
        let (w, h) = (40, 20);
        let dumbbell = |bar: usize| {
            Labels::new(
                w,
                h,
                (0..w * h)
                    .map(|i| {
                        let (x, y) = (i % w, i / w);
                        let square =
                            (2..14).contains(&y) && ((2..14).contains(&x) || (26..38).contains(&x));
                        let neck =
                            (14..26).contains(&x) && (8 - bar / 2..8 + bar - bar / 2).contains(&y);
                        u32::from(!(square || neck))
                    })
                    .collect(),
            )
        };
        let thin = dumbbell(2);
        let split = split_necks(&thin, 2, 64, Connectivity::Eight, &[false, false]);
        assert_eq!(split.count, 3);
        let (a, b) = (split.at(5, 5), split.at(30, 5));
        assert_ne!(a, b);
        assert_eq!(split.at(15, 8), a);
        assert_eq!(split.at(24, 8), b);
        assert_eq!(split.at(0, 0), split.at(39, 19));
        assert!(
            split_necks(&thin, 2, 64, Connectivity::Eight, &[true, false]).same_partition(&thin)
        );
        let wide = dumbbell(6);
        assert!(
            split_necks(&wide, 2, 64, Connectivity::Eight, &[false, false]).same_partition(&wide)
        );
    }
}
