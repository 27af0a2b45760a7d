//! Rounding of region borders (thesis §5.7) and refinement by the geometric segmentation.
//!
//! Rounding a region = its morphological closing with a disc of radius n (dilate, then erode).
//! Geometric borders never move: a region is closed separately on each geometric label it
//! covers (a *piece*), pixels of other geometric labels count as "inside" like the space beyond
//! the image border, and a piece only takes pixels of its own geometric label. Hence every
//! pixel ends in a region that already covered its geometric label.
//!
//! The thesis closes region after region on the current map, so the first region processed wins
//! every contested pixel ([`round_sequential`]). [`round_symmetric`] computes all closings from
//! the same input instead; a pixel claimed by other regions goes to the candidate (its own region
//! or a claimant) that owns most pixels of its radius-n disc on its geometric label — ties keep
//! the pixel's own region, then favour the region whose first pixel comes first in raster order
//! — except that a region claimed whole (narrower than 2n and lying in holes of others, such as
//! a small caustic spot on a floor) keeps its pixels: rounding smooths borders and
//! leaves the choice of regions to pruning. Every quantity in these rules is a property of the
//! partition, not of the region numbering.

use std::collections::BTreeMap;

use rayon::prelude::*;

use super::image::{Connectivity, Labels, Rect};
use super::regions::{RegionStats, connected_components};

const FAR: f64 = 1e20;

/// Squared Euclidean distance transform (Felzenszwalb & Huttenlocher 2012) of a `w × h` grid
/// to its cells with `source[i]` (FAR everywhere when there is none).
fn distance_transform(w: usize, h: usize, source: &[bool]) -> Vec<f32> {
    let mut grid: Vec<f64> = source.iter().map(|&s| if s { 0.0 } else { FAR }).collect();
    let n = w.max(h);
    let (mut f, mut d) = (vec![0.0f64; n], vec![0.0f64; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0f64; n + 1]);
    for x in 0..w {
        for y in 0..h {
            f[y] = grid[y * w + x];
        }
        dt_1d(&f[..h], &mut d[..h], &mut v, &mut z);
        for y in 0..h {
            grid[y * w + x] = d[y];
        }
    }
    for y in 0..h {
        f[..w].copy_from_slice(&grid[y * w..(y + 1) * w]);
        dt_1d(&f[..w], &mut d[..w], &mut v, &mut z);
        grid[y * w..(y + 1) * w].copy_from_slice(&d[..w]);
    }
    grid.into_iter().map(|g| g as f32).collect()
}

/// One-dimensional squared distance transform of the sampled function `f`: the lower envelope
/// of the parabolas (q − p)² + f(p).
fn dt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f64;
        let mut s;
        loop {
            let p = v[k];
            s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                break;
            }
        }
        if s <= z[k] {
            // k == 0: the new parabola lies below the old one everywhere.
            v[0] = q;
        } else {
            k += 1;
            v[k] = q;
            z[k] = s;
        }
        z[k + 1] = f64::INFINITY;
    }
    let mut k = 0usize;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *dq = (q as f64 - p as f64).powi(2) + f[p];
    }
}

/// Pixels (image indices) that closing the piece `in_piece` with radius `r` adds, inside the
/// piece's domain (its geometric label), within `bbox` grown by the reach of the closing.
fn closing_additions(
    width: usize,
    height: usize,
    bbox: Rect,
    radius: f32,
    in_piece: impl Fn(usize) -> bool,
    in_domain: impl Fn(usize) -> bool,
) -> Vec<usize> {
    let r2 = radius * radius;
    let margin = (2.0 * radius).ceil() as usize + 1;
    let x0 = bbox.x.saturating_sub(margin);
    let y0 = bbox.y.saturating_sub(margin);
    let x1 = (bbox.x + bbox.width + margin).min(width);
    let y1 = (bbox.y + bbox.height + margin).min(height);
    let (w, h) = (x1 - x0, y1 - y0);
    let index = |lx: usize, ly: usize| (y0 + ly) * width + x0 + lx;
    let mut source = vec![false; w * h];
    for ly in 0..h {
        for lx in 0..w {
            source[ly * w + lx] = in_piece(index(lx, ly));
        }
    }
    let to_piece = distance_transform(w, h, &source);
    // Erosion sources: domain pixels the dilation did not reach. Other geometric labels and the
    // space beyond the image count as dilated, so they never erode the piece.
    for ly in 0..h {
        for lx in 0..w {
            let k = ly * w + lx;
            source[k] = in_domain(index(lx, ly)) && to_piece[k] > r2;
        }
    }
    let to_outside = distance_transform(w, h, &source);
    let mut added = Vec::new();
    for ly in 0..h {
        for lx in 0..w {
            let k = ly * w + lx;
            let i = index(lx, ly);
            if to_outside[k] > r2 && !in_piece(i) && in_domain(i) {
                added.push(i);
            }
        }
    }
    added
}

/// The geometric label of every pixel (all 0 without a geometry).
fn geometry_of(labels: &Labels, geometry: Option<&Labels>) -> Vec<u32> {
    match geometry {
        Some(g) => {
            assert_eq!(
                (g.width, g.height),
                (labels.width, labels.height),
                "geometry of another size"
            );
            g.labels.clone()
        }
        None => vec![0; labels.len()],
    }
}

/// The pieces (region ∩ geometric label) of region `l` inside `bbox`, with their bounding boxes.
fn pieces(labels: &[u32], geom: &[u32], width: usize, l: u32, bbox: Rect) -> BTreeMap<u32, Rect> {
    let mut boxes: BTreeMap<u32, [usize; 4]> = BTreeMap::new();
    for y in bbox.y..bbox.y + bbox.height {
        for x in bbox.x..bbox.x + bbox.width {
            let i = y * width + x;
            if labels[i] == l {
                let b = boxes.entry(geom[i]).or_insert([x, y, x + 1, y + 1]);
                b[0] = b[0].min(x);
                b[1] = b[1].min(y);
                b[2] = b[2].max(x + 1);
                b[3] = b[3].max(y + 1);
            }
        }
    }
    boxes
        .into_iter()
        .map(|(g, b)| {
            (
                g,
                Rect {
                    x: b[0],
                    y: b[1],
                    width: b[2] - b[0],
                    height: b[3] - b[1],
                },
            )
        })
        .collect()
}

/// The thesis's rounding (§5.7): for each region in `order`, close it (radius `radius`) on the
/// *current* map and hand it every pixel the closing adds on its geometric labels. The result
/// depends on `order`. Region ids are kept; a region can lose all its pixels (`count` is
/// unchanged — see [`relabel_contiguous`](super::relabel_contiguous)).
pub fn round_sequential(
    labels: &Labels,
    geometry: Option<&Labels>,
    radius: f32,
    order: &[u32],
) -> Labels {
    let geom = geometry_of(labels, geometry);
    let (w, h) = (labels.width, labels.height);
    let mut out = labels.clone();
    // Bounding boxes only grow as regions take pixels; a stale (too large) box is still a cover.
    let mut bbox = RegionStats::compute(labels, &super::Image::new(w, h, 1)).bbox;
    for &l in order {
        let lu = l as usize;
        if bbox[lu].area() == 0 {
            continue;
        }
        for (g, piece_box) in pieces(&out.labels, &geom, w, l, bbox[lu]) {
            let added = closing_additions(
                w,
                h,
                piece_box,
                radius,
                |i| out.labels[i] == l && geom[i] == g,
                |i| geom[i] == g,
            );
            for i in added {
                out.labels[i] = l;
                let (x, y) = (i % w, i / w);
                let b = &mut bbox[lu];
                let (bx1, by1) = ((b.x + b.width).max(x + 1), (b.y + b.height).max(y + 1));
                b.x = b.x.min(x);
                b.y = b.y.min(y);
                b.width = bx1 - b.x;
                b.height = by1 - b.y;
            }
        }
    }
    out
}

/// Order-independent rounding: every region's closing (radius `radius`) is computed from the
/// same input map; a pixel claimed by other regions goes to the candidate owning most of its
/// disc, unless its whole region is claimed (see the module notes). Permuting region ids permutes the output ids and nothing else.
/// Region ids are kept; `count` is unchanged.
pub fn round_symmetric(labels: &Labels, geometry: Option<&Labels>, radius: f32) -> Labels {
    let geom = geometry_of(labels, geometry);
    let (w, h) = (labels.width, labels.height);
    let stats = RegionStats::compute(labels, &super::Image::new(w, h, 1));
    let input = &labels.labels;
    let mut claims: Vec<(usize, u32)> = (0..labels.count as u32)
        .into_par_iter()
        .flat_map_iter(|l| {
            let boxes = if stats.area[l as usize] > 0 {
                pieces(input, &geom, w, l, stats.bbox[l as usize])
            } else {
                BTreeMap::new()
            };
            let geom = &geom;
            boxes.into_iter().flat_map(move |(g, b)| {
                closing_additions(
                    w,
                    h,
                    b,
                    radius,
                    |i| input[i] == l && geom[i] == g,
                    |i| geom[i] == g,
                )
                .into_iter()
                .map(move |i| (i, l))
            })
        })
        .collect();
    claims.par_sort_unstable();
    claims.dedup();
    // A region all of whose pixels other regions' closings claim lies in holes narrower than 2n
    // in them (a small caustic spot on a floor): it keeps its pixels. Pruning has already
    // decided which regions may stand; rounding only smooths their borders. (Pieces of a region
    // on another object are not protected on their own: those fragments are what the geometric
    // refinement would turn into slivers.)
    let mut claimed = vec![0usize; labels.count];
    for group in claims.chunk_by(|a, b| a.0 == b.0) {
        claimed[input[group[0].0] as usize] += 1;
    }
    let whole: Vec<bool> = claimed
        .iter()
        .zip(&stats.area)
        .map(|(&c, &a)| a > 0 && c == a)
        .collect();
    claims.retain(|&(p, _)| !whole[input[p] as usize]);

    let reach = radius.floor() as isize;
    let r2 = radius * radius;
    let disc: Vec<(isize, isize)> = (-reach..=reach)
        .flat_map(|dy| (-reach..=reach).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| ((dx * dx + dy * dy) as f32) <= r2)
        .collect();
    let groups: Vec<&[(usize, u32)]> = claims.chunk_by(|a, b| a.0 == b.0).collect();
    let decisions: Vec<(usize, u32)> = groups
        .par_iter()
        .map(|group| {
            let p = group[0].0;
            let own = input[p];
            let mut candidates: Vec<u32> = group.iter().map(|&(_, l)| l).collect();
            if !candidates.contains(&own) {
                candidates.push(own);
            }
            let mut score = vec![0usize; candidates.len()];
            let (px, py) = ((p % w) as isize, (p / w) as isize);
            for &(dx, dy) in &disc {
                let (qx, qy) = (px + dx, py + dy);
                if qx < 0 || qy < 0 || qx >= w as isize || qy >= h as isize {
                    continue;
                }
                let q = qy as usize * w + qx as usize;
                if geom[q] != geom[p] {
                    continue;
                }
                if let Some(k) = candidates.iter().position(|&c| c == input[q]) {
                    score[k] += 1;
                }
            }
            let best = (0..candidates.len())
                .max_by(|&a, &b| {
                    score[a]
                        .cmp(&score[b])
                        .then((candidates[a] == own).cmp(&(candidates[b] == own)))
                        .then(
                            stats.first_pixel[candidates[b] as usize]
                                .cmp(&stats.first_pixel[candidates[a] as usize]),
                        )
                })
                .map_or(own, |k| candidates[k]);
            (p, best)
        })
        .collect();
    let mut out = labels.clone();
    for (p, l) in decisions {
        out.labels[p] = l;
    }
    out
}

/// Splits regions at the borders of the geometric segmentation: the connected components of
/// pixels sharing both their region and their geometric label (the intersection partition).
pub fn refine_with_geometry(
    labels: &Labels,
    geometry: &Labels,
    connectivity: Connectivity,
) -> Labels {
    assert_eq!(
        (geometry.width, geometry.height),
        (labels.width, labels.height),
        "geometry of another size"
    );
    connected_components(labels.width, labels.height, connectivity, |i, j| {
        labels.labels[i] == labels.labels[j] && geometry.labels[i] == geometry.labels[j]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::synthetic::SplitMix64;

    #[test]
    fn distance_transform_matches_brute_force() {
        let mut rng = SplitMix64::new(5);
        for (w, h, density) in [(17, 11, 0.1f32), (9, 23, 0.02), (30, 30, 0.3), (5, 4, 0.0)] {
            let source: Vec<bool> = (0..w * h).map(|_| rng.next_f32() < density).collect();
            let dt = distance_transform(w, h, &source);
            for (i, &got) in dt.iter().enumerate() {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let want = (0..w * h)
                    .filter(|&j| source[j])
                    .map(|j| ((j % w) as f32 - x).powi(2) + ((j / w) as f32 - y).powi(2))
                    .fold(f32::INFINITY, f32::min);
                if want.is_finite() {
                    assert_eq!(got, want, "pixel {i} of {w}×{h}");
                } else {
                    assert!(got > 1e19);
                }
            }
        }
    }
}
