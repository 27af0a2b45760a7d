//! From filtered modes to regions: connected regions of close modes, transitive fusion of close
//! neighbouring regions, and pruning of small regions (fixed or thesis §5.6.3 adaptive size).
//! Every step decides from the state at the start of a pass and joins through union–find, so the
//! partition does not depend on how regions happen to be numbered.

use super::filter::Filtered;
use super::image::Labels;
use super::params::{MeanShiftParams, MinRegion};
use super::regions::{Adjacency, UnionFind, connected_components, scaled_dist2};

/// ‖m / hr‖² / s² < ε: the thesis's "near zero" test (§5.6.2), `s` the pixel's or region's
/// bandwidth factor.
fn is_near_zero(m: &[f32], inv_hr: &[f32], scale: f32, epsilon: f32) -> bool {
    let n2: f32 = m.iter().zip(inv_hr).map(|(&v, &s)| (v * s).powi(2)).sum();
    n2 < epsilon * scale * scale
}

/// Connected regions of pixels whose modes are closer than `connect_radius · hr` (for a
/// variable bandwidth: times the mean of the two pixels' factors), never joining a near-zero
/// mode to one that is not when `near_zero` is set.
pub fn connect_modes(filtered: &Filtered, params: &MeanShiftParams) -> Labels {
    let modes = &filtered.modes;
    let inv_hr = filtered.inv_hr();
    let nz: Vec<bool> = match params.near_zero {
        Some(eps) => (0..modes.len())
            .map(|i| is_near_zero(modes.pixel(i), &inv_hr, filtered.scale(i), eps))
            .collect(),
        None => Vec::new(),
    };
    let radius = params.connect_radius;
    connected_components(modes.width, modes.height, params.connectivity, |i, j| {
        if !nz.is_empty() && nz[i] != nz[j] {
            return false;
        }
        let r = radius * 0.5 * (filtered.scale(i) + filtered.scale(j));
        scaled_dist2(modes.pixel(i), modes.pixel(j), &inv_hr) < r * r
    })
}

/// The region adjacency graph with the sums needed to merge regions without revisiting pixels:
/// fusion and pruning contract this graph pass after pass and relabel the pixels once at the end.
pub(crate) struct RegionGraph {
    channels: usize,
    area: Vec<usize>,
    /// Σ modes per region (f64, `channels` each).
    sum: Vec<f64>,
    /// Σ bandwidth factors per region.
    scale_sum: Vec<f64>,
    /// Smallest raster index per region (order-independent tie-break).
    first_pixel: Vec<usize>,
    /// Sorted, unique neighbour lists.
    adjacency: Vec<Vec<u32>>,
    /// Current region of every region of the labels the graph was built from.
    origin: Vec<u32>,
}

impl RegionGraph {
    pub(crate) fn new(
        labels: &Labels,
        filtered: &Filtered,
        connectivity: super::image::Connectivity,
    ) -> Self {
        let c = filtered.modes.channels;
        let n = labels.count;
        let mut area = vec![0usize; n];
        let mut sum = vec![0f64; n * c];
        let mut scale_sum = vec![0f64; n];
        let mut first_pixel = vec![usize::MAX; n];
        for (i, &l) in labels.labels.iter().enumerate() {
            let l = l as usize;
            area[l] += 1;
            first_pixel[l] = first_pixel[l].min(i);
            scale_sum[l] += f64::from(filtered.scale(i));
            for (s, &v) in sum[l * c..(l + 1) * c]
                .iter_mut()
                .zip(filtered.modes.pixel(i))
            {
                *s += f64::from(v);
            }
        }
        let adj = Adjacency::compute(labels, connectivity);
        let adjacency = (0..n).map(|r| adj.neighbours(r).to_vec()).collect();
        Self {
            channels: c,
            area,
            sum,
            scale_sum,
            first_pixel,
            adjacency,
            origin: (0..n as u32).collect(),
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.area.len()
    }

    /// Mean mode of region `r` (f64 sums, rounded to f32 like [`RegionStats`](super::RegionStats)).
    fn mean(&self, r: usize) -> Vec<f32> {
        let a = self.area[r].max(1) as f64;
        self.sum[r * self.channels..(r + 1) * self.channels]
            .iter()
            .map(|&s| (s / a) as f32)
            .collect()
    }

    fn scale(&self, r: usize) -> f32 {
        (self.scale_sum[r] / self.area[r].max(1) as f64) as f32
    }

    /// Merges the sets of `sets`; new ids follow the smallest old id of each set.
    fn contract(&mut self, sets: &mut UnionFind) {
        let n = self.len();
        let c = self.channels;
        let mut map = vec![u32::MAX; n];
        let mut next = 0u32;
        for r in 0..n as u32 {
            let root = sets.find(r) as usize;
            if map[root] == u32::MAX {
                map[root] = next;
                next += 1;
            }
            map[r as usize] = map[root];
        }
        let m = next as usize;
        let mut area = vec![0usize; m];
        let mut sum = vec![0f64; m * c];
        let mut scale_sum = vec![0f64; m];
        let mut first_pixel = vec![usize::MAX; m];
        let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); m];
        for r in 0..n {
            let t = map[r] as usize;
            area[t] += self.area[r];
            scale_sum[t] += self.scale_sum[r];
            first_pixel[t] = first_pixel[t].min(self.first_pixel[r]);
            for k in 0..c {
                sum[t * c + k] += self.sum[r * c + k];
            }
            for &q in &self.adjacency[r] {
                let u = map[q as usize];
                if u as usize != t {
                    adjacency[t].push(u);
                }
            }
        }
        for list in &mut adjacency {
            list.sort_unstable();
            list.dedup();
        }
        for o in &mut self.origin {
            *o = map[*o as usize];
        }
        *self = Self {
            channels: c,
            area,
            sum,
            scale_sum,
            first_pixel,
            adjacency,
            origin: std::mem::take(&mut self.origin),
        };
    }

    /// The label map of the current regions.
    pub(crate) fn relabel(&self, labels: &Labels) -> Labels {
        let mut out = labels.clone();
        for l in &mut out.labels {
            *l = self.origin[*l as usize];
        }
        out.count = self.len();
        out
    }

    /// Transitive fusion on the graph (see [`fuse_regions`]).
    pub(crate) fn fuse(&mut self, inv_hr: &[f32], params: &MeanShiftParams) {
        loop {
            let means: Vec<Vec<f32>> = (0..self.len()).map(|r| self.mean(r)).collect();
            let scales: Vec<f32> = (0..self.len()).map(|r| self.scale(r)).collect();
            let nz: Vec<bool> = match params.near_zero {
                Some(eps) => (0..self.len())
                    .map(|r| is_near_zero(&means[r], inv_hr, scales[r], eps))
                    .collect(),
                None => vec![false; self.len()],
            };
            let mut sets = UnionFind::new(self.len());
            let mut joined = false;
            for r in 0..self.len() {
                for &q in &self.adjacency[r] {
                    let q = q as usize;
                    if q <= r || nz[r] != nz[q] {
                        continue;
                    }
                    let radius = params.fuse_radius * 0.5 * (scales[r] + scales[q]);
                    if scaled_dist2(&means[r], &means[q], inv_hr) < radius * radius {
                        joined |= sets.union(r as u32, q as u32);
                    }
                }
            }
            if !joined {
                return;
            }
            self.contract(&mut sets);
        }
    }

    /// Pruning on the graph (see [`prune_regions`]).
    pub(crate) fn prune(&mut self, inv_hr: &[f32], image_area: usize, params: &MeanShiftParams) {
        let length = |m: &[f32]| m.iter().map(|v| v * v).sum::<f32>().sqrt();
        let lmax = (0..self.len())
            .map(|r| length(&self.mean(r)))
            .fold(0.0f32, f32::max);
        loop {
            let means: Vec<Vec<f32>> = (0..self.len()).map(|r| self.mean(r)).collect();
            let minimum = |r: usize| -> f32 {
                match params.min_region {
                    MinRegion::None => 0.0,
                    MinRegion::Fixed(m) => m as f32,
                    MinRegion::Adaptive(a) => a.min_size(image_area, length(&means[r]), lmax),
                }
            };
            let mut sets = UnionFind::new(self.len());
            let mut joined = false;
            for r in 0..self.len() {
                if self.area[r] as f32 >= minimum(r) {
                    continue;
                }
                let best = self.adjacency[r]
                    .iter()
                    .map(|&q| q as usize)
                    .min_by(|&a, &b| {
                        let da = scaled_dist2(&means[r], &means[a], inv_hr);
                        let db = scaled_dist2(&means[r], &means[b], inv_hr);
                        da.total_cmp(&db)
                            .then(self.area[b].cmp(&self.area[a]))
                            .then(self.first_pixel[a].cmp(&self.first_pixel[b]))
                    });
                if let Some(q) = best {
                    joined |= sets.union(r as u32, q as u32);
                }
            }
            if !joined {
                return;
            }
            self.contract(&mut sets);
        }
    }
}

/// Transitive fusion: neighbouring regions whose mean modes are closer than
/// `fuse_radius · hr` join (respecting the near-zero rule); means are recomputed and the pass
/// repeated until no pair joins.
pub fn fuse_regions(labels: &Labels, filtered: &Filtered, params: &MeanShiftParams) -> Labels {
    let mut graph = RegionGraph::new(labels, filtered, params.connectivity);
    graph.fuse(&filtered.inv_hr(), params);
    graph.relabel(labels)
}

/// Pruning: every region smaller than its minimum size joins its neighbour closest in range
/// (distance between mean modes in units of hr; ties → the larger neighbour, then the one whose
/// first pixel comes first in raster order). All small regions of a pass choose from the same
/// statistics; passes repeat until none is small (or it has no neighbour).
///
/// For [`MinRegion::Adaptive`], `Lmax` is the longest mean mode among the regions handed in
/// (after fusion) and stays fixed during pruning, so the thresholds do not drift as regions merge.
pub fn prune_regions(labels: &Labels, filtered: &Filtered, params: &MeanShiftParams) -> Labels {
    let mut graph = RegionGraph::new(labels, filtered, params.connectivity);
    graph.prune(&filtered.inv_hr(), labels.len(), params);
    graph.relabel(labels)
}
