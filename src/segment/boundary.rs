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

use super::edges::box_blur;
use super::image::{Connectivity, Image, Labels};
use super::regions::{RegionStats, scaled_dist2};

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
    let (w, h, c) = (image.width, image.height, image.channels);
    let planes: Vec<Vec<f32>> = (0..c)
        .map(|k| box_blur(&image.channel(k), w, h, radius))
        .collect();
    let local = |i: usize| -> Vec<f32> { planes.iter().map(|p| p[i]).collect() };
    let mut current = labels.clone();
    let offsets = connectivity.all();
    for _ in 0..max_passes {
        let stats = RegionStats::compute(&current, image);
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
                let mut best_d = scaled_dist2(&v, stats.mean(own as usize), inv_hr);
                // Ties between neighbours: the earlier first pixel (ids decide nothing).
                candidates.sort_unstable_by_key(|&l| stats.first_pixel[l as usize]);
                for &l in &candidates {
                    let d = scaled_dist2(&v, stats.mean(l as usize), inv_hr);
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
