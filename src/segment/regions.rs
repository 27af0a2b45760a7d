//! Region bookkeeping shared by all segmenters: statistics (area, mean range vector, bounding
//! box), the region adjacency graph, connected components and contiguous relabelling.

use super::image::{Connectivity, Image, Labels, Rect, for_each_neighbour_pair};

/// Disjoint sets over `0..n` with path halving. The partition it describes is independent of
/// the order of the `union` calls, which is what keeps fusion and pruning order-free.
#[derive(Clone, Debug)]
pub(crate) struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            parent: (0..n as u32).collect(),
        }
    }

    pub(crate) fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let grand = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = grand;
            a = grand;
        }
        a
    }

    /// Joins the sets of `a` and `b`; `true` when they were separate.
    pub(crate) fn union(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        // The smaller root wins: deterministic, and irrelevant to the partition.
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.parent[hi as usize] = lo;
        true
    }
}

/// Connected components of the pixel graph whose edges are the neighbouring pairs `(i, j)` with
/// `same(i, j)`. Regions are numbered by first occurrence in raster order.
pub fn connected_components(
    width: usize,
    height: usize,
    connectivity: Connectivity,
    mut same: impl FnMut(usize, usize) -> bool,
) -> Labels {
    let mut sets = UnionFind::new(width * height);
    for_each_neighbour_pair(width, height, connectivity, |i, j| {
        if same(i, j) {
            sets.union(i as u32, j as u32);
        }
    });
    let mut root_label = vec![u32::MAX; width * height];
    let mut next = 0u32;
    let mut labels = vec![0u32; width * height];
    for (i, l) in labels.iter_mut().enumerate() {
        let r = sets.find(i as u32) as usize;
        if root_label[r] == u32::MAX {
            root_label[r] = next;
            next += 1;
        }
        *l = root_label[r];
    }
    Labels {
        width,
        height,
        labels,
        count: next as usize,
    }
}

/// Compacts ids to `0..count` keeping their relative order; returns `old → new` (`u32::MAX` for
/// ids that labelled no pixel).
pub fn relabel_contiguous(labels: &mut Labels) -> Vec<u32> {
    let mut used = vec![false; labels.count];
    for &l in &labels.labels {
        used[l as usize] = true;
    }
    let mut map = vec![u32::MAX; labels.count];
    let mut next = 0u32;
    for (old, &u) in used.iter().enumerate() {
        if u {
            map[old] = next;
            next += 1;
        }
    }
    if next as usize != labels.count {
        for l in &mut labels.labels {
            *l = map[*l as usize];
        }
        labels.count = next as usize;
    }
    map
}

/// Per-region statistics of a range image over a label map.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionStats {
    /// Channels of the range vectors.
    pub channels: usize,
    /// Pixels per region.
    pub area: Vec<usize>,
    /// Mean range vector per region, `channels` floats each (zero for an empty region).
    pub mean: Vec<f32>,
    /// Bounding box per region (zero-sized for an empty region).
    pub bbox: Vec<Rect>,
    /// Smallest raster index per region (`usize::MAX` when empty): a key that does not depend
    /// on how regions are numbered, used for order-independent tie-breaks.
    pub first_pixel: Vec<usize>,
}

impl RegionStats {
    /// Statistics of `values` (same size as `labels`) over each region.
    pub fn compute(labels: &Labels, values: &Image) -> Self {
        assert_eq!((labels.width, labels.height), (values.width, values.height));
        let c = values.channels;
        let n = labels.count;
        let mut area = vec![0usize; n];
        let mut sum = vec![0f64; n * c];
        let mut bounds = vec![[usize::MAX, usize::MAX, 0, 0]; n];
        let mut first_pixel = vec![usize::MAX; n];
        for (i, &l) in labels.labels.iter().enumerate() {
            let l = l as usize;
            let (x, y) = (i % labels.width, i / labels.width);
            area[l] += 1;
            if first_pixel[l] == usize::MAX {
                first_pixel[l] = i;
            }
            for (s, &v) in sum[l * c..(l + 1) * c].iter_mut().zip(values.pixel(i)) {
                *s += f64::from(v);
            }
            let b = &mut bounds[l];
            b[0] = b[0].min(x);
            b[1] = b[1].min(y);
            b[2] = b[2].max(x + 1);
            b[3] = b[3].max(y + 1);
        }
        let mean = sum
            .iter()
            .enumerate()
            .map(|(k, &s)| {
                if area[k / c] > 0 {
                    (s / area[k / c] as f64) as f32
                } else {
                    0.0
                }
            })
            .collect();
        let bbox = bounds
            .iter()
            .zip(&area)
            .map(|(b, &a)| {
                if a == 0 {
                    Rect::default()
                } else {
                    Rect {
                        x: b[0],
                        y: b[1],
                        width: b[2] - b[0],
                        height: b[3] - b[1],
                    }
                }
            })
            .collect();
        Self {
            channels: c,
            area,
            mean,
            bbox,
            first_pixel,
        }
    }

    /// Number of regions.
    pub fn len(&self) -> usize {
        self.area.len()
    }

    /// `true` when there are no regions.
    pub fn is_empty(&self) -> bool {
        self.area.is_empty()
    }

    /// Mean range vector of region `r`.
    pub fn mean(&self, r: usize) -> &[f32] {
        &self.mean[r * self.channels..(r + 1) * self.channels]
    }
}

/// Fewest pixels off a ramp from which [`levels`] takes a region's level from them alone.
const MIN_FLAT: usize = 9;

/// Each region's level: the mean of `values` over its pixels that are not on a ramp (`ramp`,
/// [`ramp_pixels`](super::ramp_pixels)) when it has at least 9 of them, else its mean (`stats`,
/// of the same labels and values). Flat `channels` per region.
///
/// Why: a region that received the strip pixels of a soft edge on its side — a shadow beside
/// a lit surface 100 times brighter — has a mean pulled towards the far side of that edge by
/// more than the contrast to its other neighbours; its flat ground has its level.
pub(crate) fn levels(
    labels: &Labels,
    values: &Image,
    ramp: &[bool],
    stats: &RegionStats,
) -> Vec<f32> {
    let c = values.channels;
    let mut count = vec![0usize; labels.count];
    let mut sum = vec![0f64; labels.count * c];
    for (i, (&l, &r)) in labels.labels.iter().zip(ramp).enumerate() {
        if !r {
            let l = l as usize;
            count[l] += 1;
            for (s, &v) in sum[l * c..(l + 1) * c].iter_mut().zip(values.pixel(i)) {
                *s += f64::from(v);
            }
        }
    }
    (0..labels.count)
        .flat_map(|l| {
            let (n, sum) = (count[l], &sum[l * c..(l + 1) * c]);
            let mean = stats.mean(l);
            (0..c).map(move |k| {
                if n >= MIN_FLAT {
                    (sum[k] / n as f64) as f32
                } else {
                    mean[k]
                }
            })
        })
        .collect()
}

/// The region adjacency graph in compressed rows: `neighbours(r)` is sorted and unique.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Adjacency {
    offsets: Vec<usize>,
    targets: Vec<u32>,
}

impl Adjacency {
    /// Regions adjacent (under `connectivity`) to each region of `labels`.
    pub fn compute(labels: &Labels, connectivity: Connectivity) -> Self {
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for_each_neighbour_pair(labels.width, labels.height, connectivity, |i, j| {
            let (a, b) = (labels.labels[i], labels.labels[j]);
            if a != b {
                pairs.push((a, b));
                pairs.push((b, a));
            }
        });
        pairs.sort_unstable();
        pairs.dedup();
        let mut offsets = vec![0usize; labels.count + 1];
        for &(a, _) in &pairs {
            offsets[a as usize + 1] += 1;
        }
        for k in 0..labels.count {
            offsets[k + 1] += offsets[k];
        }
        Self {
            offsets,
            targets: pairs.into_iter().map(|(_, b)| b).collect(),
        }
    }

    /// Sorted neighbours of region `r`.
    pub fn neighbours(&self, r: usize) -> &[u32] {
        &self.targets[self.offsets[r]..self.offsets[r + 1]]
    }

    /// Number of regions.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    /// `true` when there are no regions.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Squared Euclidean distance between two range vectors, each channel divided by its bandwidth.
pub(crate) fn scaled_dist2(a: &[f32], b: &[f32], inv_h: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .zip(inv_h)
        .map(|((&p, &q), &s)| ((p - q) * s).powi(2))
        .sum()
}

/// Variance of one pixel's value in units of hr², summed over channels: σ̂ (`noise`, per
/// channel) scaled by the bandwidths. The variance of the difference of two regions' means is
/// this × (1/nₐ + 1/n_b).
pub(crate) fn unit_variance(noise: &[f32], inv_h: &[f32]) -> f32 {
    noise
        .iter()
        .zip(inv_h)
        .map(|(&s, &i)| (s * i).powi(2))
        .sum()
}

/// The per-channel (2·`radius`+1)² box means of an image, read per pixel (interleaved like
/// the image, so a pixel's values are one slice).
pub(crate) struct BoxMeans {
    channels: usize,
    values: Vec<f32>,
}

impl BoxMeans {
    pub(crate) fn new(image: &Image, radius: usize) -> Self {
        let (w, h, c) = (image.width, image.height, image.channels);
        let planes: Vec<Vec<f32>> = (0..c)
            .map(|k| super::image::box_blur(&image.channel(k), w, h, radius))
            .collect();
        Self {
            channels: c,
            values: (0..w * h)
                .flat_map(|i| planes.iter().map(move |p| p[i]))
                .collect(),
        }
    }

    /// The box mean at pixel `i`, one value per channel.
    pub(crate) fn at(&self, i: usize) -> &[f32] {
        &self.values[i * self.channels..(i + 1) * self.channels]
    }
}

/// Marks pixels not yet in a region (`grow`'s `current`).
pub(crate) const FREE: u32 = u32::MAX;

/// Jacobi-style growth: each pass, every `FREE` pixel of `current` with neighbours (under
/// `connectivity`) already assigned and `eligible(pixel, neighbour)` takes the label `choose`
/// picks among those neighbours' distinct labels; all claims of a pass are decided on the labels
/// before it, so scan order does not matter. Stops when a pass claims nothing; returns the
/// pixels left `FREE`.
pub(crate) fn grow(
    w: usize,
    h: usize,
    connectivity: Connectivity,
    current: &mut [u32],
    eligible: impl Fn(usize, usize) -> bool,
    choose: impl Fn(usize, &[u32]) -> Option<u32>,
) -> Vec<usize> {
    let mut free: Vec<usize> = (0..w * h).filter(|&i| current[i] == FREE).collect();
    let mut claims: Vec<(usize, u32)> = Vec::new();
    let mut candidates: Vec<u32> = Vec::with_capacity(8);
    loop {
        claims.clear();
        for &i in &free {
            candidates.clear();
            for j in connectivity.neighbours(i, w, h) {
                let l = current[j];
                if l != FREE && eligible(i, j) && !candidates.contains(&l) {
                    candidates.push(l);
                }
            }
            if let Some(l) = choose(i, &candidates) {
                claims.push((i, l));
            }
        }
        if claims.is_empty() {
            return free;
        }
        for &(i, l) in &claims {
            current[i] = l;
        }
        free.retain(|&i| current[i] == FREE);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A region's level is the mean of its pixels off the ramp once it has nine of them, its
    /// plain mean below that.
    #[test]
    fn levels_leave_out_ramp_pixels_from_nine_flat_pixels_on() {
        // Two regions in one row: 12 pixels of region 0 (value 0, the last two 0.5 and on a
        // ramp), 10 of region 1 (value 1, the first two 0.5 and on a ramp: 8 flat).
        let (w, h) = (22, 1);
        let labels = Labels {
            width: w,
            height: h,
            labels: (0..w).map(|x| u32::from(x >= 12)).collect(),
            count: 2,
        };
        let image = Image::from_fn(w, h, 1, |x, _, v| {
            v[0] = match x {
                0..10 => 0.0,
                10..14 => 0.5,
                _ => 1.0,
            }
        });
        let ramp: Vec<bool> = (0..w).map(|x| (10..14).contains(&x)).collect();
        let stats = RegionStats::compute(&labels, &image);
        let levels = levels(&labels, &image, &ramp, &stats);
        assert_eq!(stats.mean(0), &[1.0 / 12.0]);
        assert_eq!(levels[0], 0.0, "ten flat pixels: their mean");
        assert_eq!(levels[1], 0.9, "eight flat pixels: the plain mean");
    }
}
