//! Boundary refinement: pixels on a region border move to the neighbouring region whose mean is
//! closest to their local mean ([`BoundaryRefinement`](super::BoundaryRefinement)).
//!
//! Why: at a soft edge of contrast c (a linear ramp across it after blurring) the pixels next
//! to the edge lie 0.1–0.2 c from the midpoint, and mean shift decides them by their own noisy
//! value — its range window starts at the pixel's value and climbs the nearer side's mode. With
//! σ = c/2 that is a coin toss biased only 0.2σ: about 40 % of the pixels touching an edge end on
//! the wrong side (measured on the one-step shapes), which alone costs ≈ 0.1 of ARI. A box mean
//! of (2k+1)² input values is unbiased on a linear ramp (the ramp of a box blur of half-width b
//! is linear over 2b + 1 pixels, so for k ≤ b) and has σ/(2k+1) noise, so comparing it with the
//! two regions' means decides those pixels far better.

use super::image::{Connectivity, Image, Labels, for_each_neighbour_pair};
use super::params::BlobSplit;
use super::regions::{BoxMeans, RegionStats, levels, scaled_dist2, unit_variance};

/// Moves border pixels to the neighbouring region (under `connectivity`) whose mean input value
/// is closest, in units of hr (`inv_hr` per channel), to the pixel's (2·`radius`+1)² box mean;
/// a pixel keeps its region on ties. Passes are Jacobi-style (every decision from the previous
/// pass's labels and region means), so the result does not depend on scan order or threads;
/// they repeat until nothing moves or `max_passes` are done. A region a pass empties
/// disappears (ids are compacted); regions may end up disconnected where the border moved
/// through a thin part.
pub fn refine_boundaries(
    labels: &Labels,
    image: &Image,
    inv_hr: &[f32],
    radius: usize,
    max_passes: u32,
    connectivity: Connectivity,
) -> Labels {
    let boxes = BoxMeans::new(image, radius);
    refine_boundaries_with(
        labels,
        image,
        &boxes,
        None,
        inv_hr,
        max_passes,
        connectivity,
    )
}

/// [`refine_boundaries`] with the box means already computed; with `ramp` (per pixel, whether
/// it lies on a ramp) regions are represented by their [`levels`] instead of their means.
pub(crate) fn refine_boundaries_with(
    labels: &Labels,
    image: &Image,
    boxes: &BoxMeans,
    ramp: Option<&[bool]>,
    inv_hr: &[f32],
    max_passes: u32,
    connectivity: Connectivity,
) -> Labels {
    let (w, h) = (image.width, image.height);
    let local = |i: usize| boxes.at(i);
    let mut current = labels.clone();
    let offsets = connectivity.all();
    for _ in 0..max_passes {
        let stats = RegionStats::compute(&current, image);
        let levels = ramp.map(|r| levels(&current, image, r, &stats));
        let level = |l: u32| match &levels {
            Some(v) => &v[l as usize * image.channels..(l as usize + 1) * image.channels],
            None => stats.mean(l as usize),
        };
        let mut next = current.labels.clone();
        let mut moved = false;
        let mut candidates: Vec<u32> = Vec::with_capacity(9);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let own = current.labels[i];
                candidates.clear();
                for &(dx, dy) in offsets {
                    let (nx, ny) = (x as isize + dx, y as isize + dy);
                    if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                        continue;
                    }
                    let l = current.labels[ny as usize * w + nx as usize];
                    if l != own && !candidates.contains(&l) {
                        candidates.push(l);
                    }
                }
                if candidates.is_empty() {
                    continue;
                }
                let v = local(i);
                let mut best = own;
                let mut best_d = scaled_dist2(v, level(own), inv_hr);
                // Ties between neighbours: the earlier first pixel (ids decide nothing).
                candidates.sort_unstable_by_key(|&l| stats.first_pixel[l as usize]);
                for &l in &candidates {
                    let d = scaled_dist2(v, level(l), inv_hr);
                    if d < best_d {
                        best = l;
                        best_d = d;
                    }
                }
                if best != own {
                    next[i] = best;
                    moved = true;
                }
            }
        }
        current.labels = next;
        if !moved {
            break;
        }
    }
    super::regions::relabel_contiguous(&mut current);
    current
}

/// One region per connected piece (under `connectivity`) of every region of `labels`: pieces
/// are numbered by first occurrence in raster order. A partition of connected regions comes back
/// unchanged up to its ids.
pub fn split_disconnected(labels: &Labels, connectivity: Connectivity) -> Labels {
    super::regions::connected_components(labels.width, labels.height, connectivity, |i, j| {
        labels.labels[i] == labels.labels[j]
    })
}

/// Splits off the blobs a region's mean does not explain ([`BlobSplit`]): each such blob of
/// `labels` becomes a region of its own (ids after the existing ones, in raster order of the
/// blobs' first pixels). `noise` is σ̂ per channel (for the standard errors), `radius` the
/// box half-width. Blobs that would fuse with a neighbouring region stay: those pixels belong
/// to the neighbour, and boundary refinement moves them.
///
/// Why: at noise near the contrast the mean shift filter pulls the modes of a small shape
/// towards its surroundings, the shape's fragments join the surroundings one by one while each
/// is small enough for its standard error to excuse the step, and the shape is gone before
/// boundary refinement could place its border (σ = 0.75 c: four of seed 17's nine shapes);
/// its box means, with σ/(2·radius+1) noise, still show it.
pub fn split_unexplained(
    labels: &Labels,
    image: &Image,
    inv_hr: &[f32],
    noise: &[f32],
    radius: usize,
    blobs: &BlobSplit,
    connectivity: Connectivity,
) -> Labels {
    let boxes = BoxMeans::new(image, radius);
    split_unexplained_with(labels, image, &boxes, inv_hr, noise, blobs, connectivity)
}

/// [`split_unexplained`] with the box means already computed.
pub(crate) fn split_unexplained_with(
    labels: &Labels,
    image: &Image,
    boxes: &BoxMeans,
    inv_hr: &[f32],
    noise: &[f32],
    blobs: &BlobSplit,
    connectivity: Connectivity,
) -> Labels {
    let (w, h, c) = (image.width, image.height, image.channels);
    let local = |i: usize| boxes.at(i);
    let stats = RegionStats::compute(labels, image);
    let deviation2 = blobs.deviation * blobs.deviation;
    let off: Vec<bool> = (0..w * h)
        .map(|i| scaled_dist2(local(i), stats.mean(labels.labels[i] as usize), inv_hr) > deviation2)
        .collect();
    let pieces = super::regions::connected_components(w, h, connectivity, |i, j| {
        off[i]
            && off[j]
            && labels.labels[i] == labels.labels[j]
            && scaled_dist2(local(i), local(j), inv_hr) < deviation2
    });
    // Per piece of off pixels: area, Σ input, its region, the other regions it touches.
    let n = pieces.count;
    let mut area = vec![0usize; n];
    let mut sum = vec![0f64; n * c];
    let mut region = vec![u32::MAX; n];
    let mut touches: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (i, &p) in pieces.labels.iter().enumerate() {
        if off[i] {
            let p = p as usize;
            area[p] += 1;
            region[p] = labels.labels[i];
            for (s, &v) in sum[p * c..(p + 1) * c].iter_mut().zip(image.pixel(i)) {
                *s += f64::from(v);
            }
        }
    }
    for_each_neighbour_pair(w, h, connectivity, |i, j| {
        let (li, lj) = (labels.labels[i], labels.labels[j]);
        if li != lj {
            for (p, other) in [(i, lj), (j, li)] {
                let piece = &mut touches[pieces.labels[p] as usize];
                if off[p] && !piece.contains(&other) {
                    piece.push(other);
                }
            }
        }
    });
    let unit_var = unit_variance(noise, inv_hr);
    let mut new_id = vec![u32::MAX; n];
    let mut next = labels.count as u32;
    for p in 0..n {
        if area[p] < blobs.min_area.max(1) {
            continue;
        }
        let r = region[p] as usize;
        let rest = stats.area[r] - area[p];
        if rest == 0 {
            continue;
        }
        let mean: Vec<f32> = (0..c)
            .map(|k| (sum[p * c + k] / area[p] as f64) as f32)
            .collect();
        let rest_mean: Vec<f32> = (0..c)
            .map(|k| {
                let total = f64::from(stats.mean(r)[k]) * stats.area[r] as f64;
                ((total - sum[p * c + k]) / rest as f64) as f32
            })
            .collect();
        let distinct = |other: &[f32], other_area: usize| {
            let se = (unit_var * (1.0 / area[p] as f32 + 1.0 / other_area as f32)).sqrt();
            let limit = blobs.radius + blobs.z * se;
            scaled_dist2(&mean, other, inv_hr) > limit * limit
        };
        if distinct(&rest_mean, rest)
            && touches[p]
                .iter()
                .all(|&q| distinct(stats.mean(q as usize), stats.area[q as usize]))
        {
            new_id[p] = next;
            next += 1;
        }
    }
    let mut out = labels.clone();
    for (i, l) in out.labels.iter_mut().enumerate() {
        let id = new_id[pieces.labels[i] as usize];
        if off[i] && id != u32::MAX {
            *l = id;
        }
    }
    out.count = next as usize;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::synthetic::{add_noise, blur};

    /// A soft vertical step (0.3 | 0.5, blur 2, σ = 0.05 = contrast / 4) labelled with its
    /// border three columns too far right: refinement puts the border back at the step, up to
    /// a few noisy pixels, and leaves a border-free image alone.
    #[test]
    fn refinement_moves_a_displaced_border_back_to_the_step() {
        let (w, h) = (40, 32);
        let clean = Image::from_fn(w, h, 1, |x, _, v| v[0] = if x < 20 { 0.3 } else { 0.5 });
        let image = add_noise(&blur(&clean, 2), 0.05, 3, false);
        let displaced = Labels::new(w, h, (0..w * h).map(|i| u32::from(i % w >= 23)).collect());
        let inv_hr = [1.0 / 0.1];
        let refined = refine_boundaries(&displaced, &image, &inv_hr, 2, 8, Connectivity::Eight);
        let wrong = |l: &Labels| {
            (0..w * h)
                .filter(|&i| (l.labels[i] == 1) != (i % w >= 20))
                .count()
        };
        assert_eq!(wrong(&displaced), 3 * h);
        assert!(wrong(&refined) <= h / 8, "{} wrong", wrong(&refined));
        let one = Labels::constant(w, h);
        assert_eq!(
            refine_boundaries(&one, &image, &inv_hr, 2, 8, Connectivity::Eight),
            one
        );
    }

    /// A 14×14 square of contrast 0.1 (blur 2) under noise σ = 0.09, labelled one region with
    /// its surroundings (what fusion leaves when a shape's fragments joined the background one
    /// by one): the square's core comes back as a second region, with few pixels outside the
    /// square (the box means spill a pixel or two past its edge). The same noise without the
    /// square splits nothing.
    #[test]
    fn an_unexplained_blob_is_split_off_and_noise_is_not() {
        let (w, h) = (64, 64);
        let inside = |x: usize, y: usize| (25..39).contains(&x) && (25..39).contains(&y);
        let clean = Image::from_fn(w, h, 1, |x, y, v| {
            v[0] = if inside(x, y) { 0.6 } else { 0.5 }
        });
        let flat = Image::from_fn(w, h, 1, |_, _, v| v[0] = 0.5);
        let one = Labels::constant(w, h);
        let split = |image: &Image| {
            split_unexplained(
                &one,
                image,
                &[1.0 / 0.05],
                &[0.09],
                3,
                &BlobSplit::DEFAULT,
                Connectivity::Eight,
            )
        };
        for seed in 1..=8 {
            let s = split(&add_noise(&blur(&clean, 2), 0.09, seed, false));
            assert_eq!(s.count, 2, "seed {seed}");
            let (mut hits, mut strays) = (0, 0);
            for (i, &l) in s.labels.iter().enumerate() {
                if l == 1 {
                    if inside(i % w, i / w) {
                        hits += 1;
                    } else {
                        strays += 1;
                    }
                }
            }
            assert!(
                hits >= 14 * 14 / 2 && strays * 5 <= hits,
                "seed {seed}: {hits} pixels in the square, {strays} outside"
            );
            assert_eq!(split(&add_noise(&flat, 0.09, seed, false)).count, 1);
        }
    }

    /// A border displaced six columns into the brighter side leaves a strip of the bright
    /// level in the dark region: its box means deviate, but it would fuse with the region it
    /// touches, so it is left for boundary refinement (no third region).
    #[test]
    fn a_strip_that_matches_its_neighbour_is_not_split_off() {
        let (w, h) = (40, 32);
        let clean = Image::from_fn(w, h, 1, |x, _, v| v[0] = if x < 20 { 0.5 } else { 0.6 });
        let image = add_noise(&blur(&clean, 2), 0.02, 5, false);
        let displaced = Labels::new(w, h, (0..w * h).map(|i| u32::from(i % w >= 26)).collect());
        let s = split_unexplained(
            &displaced,
            &image,
            &[1.0 / 0.05],
            &[0.02],
            2,
            &BlobSplit::DEFAULT,
            Connectivity::Eight,
        );
        assert_eq!(s, displaced);
    }

    /// A region in pieces becomes one region per piece; pixels touching only at a corner are
    /// one piece under 8-connectivity and two under 4; a partition of connected regions keeps
    /// its regions.
    #[test]
    fn split_gives_one_region_per_connected_piece() {
        // 0 0 1 0
        // 1 1 1 0
        // 0 1 0 0   (label 0 in three pieces: the top-left pair, the right column with (2,2),
        //            and (0,2), whose every neighbour is label 1; label 1 is one piece)
        let l = Labels::new(4, 3, vec![0, 0, 1, 0, 1, 1, 1, 0, 0, 1, 0, 0]);
        let eight = split_disconnected(&l, Connectivity::Eight);
        let four = split_disconnected(&l, Connectivity::Four);
        assert_eq!(eight.labels, vec![0, 0, 1, 2, 1, 1, 1, 2, 3, 1, 2, 2]);
        assert_eq!(four.count, 4);
        let chequer = Labels::new(2, 2, vec![0, 1, 1, 0]);
        assert_eq!(split_disconnected(&chequer, Connectivity::Eight).count, 2);
        assert_eq!(split_disconnected(&chequer, Connectivity::Four).count, 4);
        let connected = Labels::new(4, 1, vec![0, 0, 1, 1]);
        assert!(split_disconnected(&connected, Connectivity::Eight).same_partition(&connected));
    }
}
