//! From filtered modes to regions: connected regions of close modes, transitive fusion of close
//! neighbouring regions, and pruning of small regions (fixed or thesis §5.6.3 adaptive size).
//! Connecting, fusion and pruning in passes decide from the state at the start of a pass and
//! join through union–find; pruning smallest first orders its merges by (area, first pixel).
//! Either way the partition does not depend on how regions happen to be numbered.

use super::filter::Filtered;
use super::image::Labels;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::image::Image;
use super::params::{MeanFusion, MeanOf, MeanShiftParams, MinRegion, PruneOrder};
use super::regions::{Adjacency, UnionFind, connected_components, scaled_dist2, unit_variance};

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
    /// Σ input values per region (f64, `channels` each); empty unless asked for.
    value_sum: Vec<f64>,
    /// Σ bandwidth factors per region.
    scale_sum: Vec<f64>,
    /// Smallest raster index per region (order-independent tie-break).
    first_pixel: Vec<usize>,
    /// Sorted, unique neighbour lists.
    adjacency: Vec<Vec<u32>>,
    /// Pixels whose mode is near zero, per region, for fusion by means (empty unless
    /// [`count_near_zero`](Self::count_near_zero) filled it).
    zeros: Vec<usize>,
    /// Current region of every region of the labels the graph was built from.
    origin: Vec<u32>,
}

impl RegionGraph {
    pub(crate) fn new(
        labels: &Labels,
        filtered: &Filtered,
        connectivity: super::image::Connectivity,
    ) -> Self {
        Self::with_input(labels, filtered, None, connectivity)
    }

    /// [`new`](Self::new), also summing the `input` values per region (for
    /// [`MeanOf::Input`]).
    pub(crate) fn with_input(
        labels: &Labels,
        filtered: &Filtered,
        input: Option<&Image>,
        connectivity: super::image::Connectivity,
    ) -> Self {
        let c = filtered.modes.channels;
        let n = labels.count;
        let mut area = vec![0usize; n];
        let mut sum = vec![0f64; n * c];
        let mut value_sum = vec![0f64; if input.is_some() { n * c } else { 0 }];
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
            if let Some(input) = input {
                for (s, &v) in value_sum[l * c..(l + 1) * c].iter_mut().zip(input.pixel(i)) {
                    *s += f64::from(v);
                }
            }
        }
        let adj = Adjacency::compute(labels, connectivity);
        let adjacency = (0..n).map(|r| adj.neighbours(r).to_vec()).collect();
        Self {
            channels: c,
            area,
            sum,
            value_sum,
            scale_sum,
            first_pixel,
            adjacency,
            zeros: Vec::new(),
            origin: (0..n as u32).collect(),
        }
    }

    /// With `params.near_zero` set, counts per region the pixels of `labels` (the labels the
    /// graph was built from) whose mode is near zero (§5.6.2, at the bandwidth `inv_hr`), so
    /// that fusion by means judges a region near zero when most of its pixels are. (A mean
    /// mode would not do after [`RampDissolve`](super::RampDissolve): a shadow given the two
    /// strip columns on its side of a lit edge has a mean mode of several tenths of hr.)
    pub(crate) fn count_near_zero(
        mut self,
        labels: &Labels,
        filtered: &Filtered,
        inv_hr: &[f32],
        params: &MeanShiftParams,
    ) -> Self {
        if let Some(eps) = params.near_zero {
            let mut zeros = vec![0usize; self.len()];
            for (i, &l) in labels.labels.iter().enumerate() {
                if is_near_zero(filtered.modes.pixel(i), inv_hr, filtered.scale(i), eps) {
                    zeros[self.origin[l as usize] as usize] += 1;
                }
            }
            self.zeros = zeros;
        }
        self
    }

    /// Whether region `r` is near zero for fusion by means: most of its pixels are.
    fn near_zero_of(&self, r: usize, params: &MeanShiftParams) -> bool {
        params.near_zero.is_some() && 2 * self.zeros[r] > self.area[r]
    }

    /// Fusion by means reads the near-zero counts: they must have been taken.
    fn assert_near_zero_counted(&self, params: &MeanShiftParams) {
        assert!(
            params.near_zero.is_none() || self.zeros.len() == self.len(),
            "count_near_zero before fusion by means with near_zero"
        );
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

    /// Merges the sets of `sets`; new ids follow the smallest old id of each set. Returns the
    /// new id of every old region.
    fn contract(&mut self, sets: &mut UnionFind) -> Vec<u32> {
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
        let mut value_sum = vec![0f64; if self.value_sum.is_empty() { 0 } else { m * c }];
        let mut scale_sum = vec![0f64; m];
        let mut first_pixel = vec![usize::MAX; m];
        let mut zeros = vec![0usize; if self.zeros.is_empty() { 0 } else { m }];
        let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); m];
        for r in 0..n {
            let t = map[r] as usize;
            area[t] += self.area[r];
            if !zeros.is_empty() {
                zeros[t] += self.zeros[r];
            }
            scale_sum[t] += self.scale_sum[r];
            first_pixel[t] = first_pixel[t].min(self.first_pixel[r]);
            for k in 0..c {
                sum[t * c + k] += self.sum[r * c + k];
            }
            if !value_sum.is_empty() {
                for k in 0..c {
                    value_sum[t * c + k] += self.value_sum[r * c + k];
                }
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
            value_sum,
            scale_sum,
            first_pixel,
            adjacency,
            zeros,
            origin: std::mem::take(&mut self.origin),
        };
        map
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

    /// Mean of the input values of region `r` (needs [`with_input`](Self::with_input)).
    fn input_mean(&self, r: usize) -> Vec<f32> {
        let a = self.area[r].max(1) as f64;
        self.value_sum[r * self.channels..(r + 1) * self.channels]
            .iter()
            .map(|&s| (s / a) as f32)
            .collect()
    }

    /// [`Fusion::Means`] in [`FusionOrder::Passes`](super::FusionOrder::Passes): passes until
    /// no region joins. `noise` is σ̂ per channel.
    pub(crate) fn fuse_by_means(
        &mut self,
        inv_hr: &[f32],
        noise: &[f32],
        fusion: &MeanFusion,
        params: &MeanShiftParams,
    ) {
        self.assert_near_zero_counted(params);
        let unit_var = unit_variance(noise, inv_hr);
        loop {
            let n = self.len();
            let means: Vec<Vec<f32>> = (0..n)
                .map(|r| match fusion.mean_of {
                    MeanOf::Modes => self.mean(r),
                    MeanOf::Input => self.input_mean(r),
                })
                .collect();
            let scales: Vec<f32> = (0..n).map(|r| self.scale(r)).collect();
            // Near-zero is judged on the pixels' modes, as in connecting.
            let nz: Vec<bool> = (0..n).map(|r| self.near_zero_of(r, params)).collect();
            // Larger: more pixels, ties → the earlier first pixel. Ids decide nothing.
            let key = |r: usize| (self.area[r], Reverse(self.first_pixel[r]));
            let mut sets = UnionFind::new(n);
            let mut joined = false;
            for r in 0..n {
                let best = self.adjacency[r]
                    .iter()
                    .map(|&q| q as usize)
                    .filter(|&q| nz[q] == nz[r] && key(q) > key(r))
                    .map(|q| (scaled_dist2(&means[r], &means[q], inv_hr), q))
                    .min_by(|&(da, a), &(db, b)| da.total_cmp(&db).then(key(b).cmp(&key(a))));
                let Some((d2, q)) = best else { continue };
                let se2 = unit_var * (1.0 / self.area[r] as f32 + 1.0 / self.area[q] as f32);
                let scale = 0.5 * (scales[r] + scales[q]);
                let limit = scale * fusion.radius + fusion.z * se2.sqrt();
                let input_ok = || {
                    fusion.input_check.is_none_or(|check| {
                        let radius = check.radius;
                        let limit = scale * radius + fusion.z * se2.sqrt();
                        scaled_dist2(&self.input_mean(r), &self.input_mean(q), inv_hr)
                            < limit * limit
                    })
                };
                if d2 < limit * limit && input_ok() {
                    joined |= sets.union(r as u32, q as u32);
                }
            }
            if !joined {
                return;
            }
            self.contract(&mut sets);
        }
    }

    /// [`FusionOrder::ClosestFirst`](super::FusionOrder::ClosestFirst): one merge at a time,
    /// the pair of neighbours whose means are closest (in units of hr) first, among the pairs
    /// that pass the test of [`fuse_by_means`](Self::fuse_by_means) with the current
    /// statistics; after each merge the merged region's pairs are tested again. A failing pair
    /// can only come to pass when one of its regions changes, and then it is tested again, so
    /// only passing pairs are queued. With `joinable` (one flag per region) only the marked
    /// regions take part. Works on a copy of the graph's sums; the merges are then contracted
    /// in one go.
    pub(crate) fn fuse_by_means_closest_first(
        &mut self,
        inv_hr: &[f32],
        noise: &[f32],
        fusion: &MeanFusion,
        params: &MeanShiftParams,
        joinable: Option<&[bool]>,
    ) {
        let n = self.len();
        let mut state = ClosestFirst::new(self, inv_hr, noise, fusion, params);
        if let Some(j) = joinable {
            assert_eq!(j.len(), n, "one flag per region");
        }
        state.joinable = joinable;
        let mut first_pixel = self.first_pixel.clone();
        let mut adjacency = self.adjacency.clone();
        let mut alive = vec![true; n];
        // The order is the closest passing pair first: (distance, the pair's first pixels, its
        // ids) — the ids only separate pairs, no region id decides between two. The heap holds
        // one entry per region, the key of its best (smallest-key) passing pair with the pair's
        // versions; an entry stays a lower bound of the keys of all its region's pairs that no
        // merge has touched since, and every pair a merge touches is a pair of the merged
        // region, whose entry is recomputed. So the smallest entry, if its pair is unchanged,
        // is the smallest pair; if its pair has changed, its region's entry is recomputed
        // first. A merge re-tests the merged region's neighbours but pushes one entry, not one
        // per neighbour (a background absorbing thousands of fragments made that quadratic in
        // heap traffic).
        type Key = (u32, usize, usize, u32, u32, u32, u32);
        let key = |d2: f32, a: usize, b: usize, fp: &[usize], version: &[u32]| -> Key {
            let (lo, hi) = if fp[a] < fp[b] { (a, b) } else { (b, a) };
            // d2 ≥ 0, so its bits order like the value.
            (
                d2.to_bits(),
                fp[lo],
                fp[hi],
                lo as u32,
                hi as u32,
                version[lo],
                version[hi],
            )
        };
        let best = |r: usize, state: &ClosestFirst, adjacency: &[Vec<u32>], fp: &[usize]| {
            adjacency[r]
                .iter()
                .filter_map(|&x| {
                    let x = x as usize;
                    // With r fixed, the pair keys order like (distance, x's first pixel).
                    state.test(r, x).map(|d2| (d2.to_bits(), fp[x], x))
                })
                .min()
                .map(|(d2, _, x)| key(f32::from_bits(d2), r, x, fp, &state.version))
        };
        // (key, owner, owner's stamp): an entry older than its owner's latest is skipped.
        let mut stamp = vec![0u32; n];
        let mut heap: BinaryHeap<Reverse<(Key, u32, u32)>> = (0..n)
            .filter_map(|r| {
                best(r, &state, &adjacency, &first_pixel).map(|k| Reverse((k, r as u32, 0)))
            })
            .collect();
        let mut sets = UnionFind::new(n);
        let mut joined = false;
        while let Some(Reverse((k, owner, owner_stamp))) = heap.pop() {
            let owner = owner as usize;
            if !alive[owner] || stamp[owner] != owner_stamp {
                continue;
            }
            let (_, _, _, a, b, va, vb) = k;
            let (a, b) = (a as usize, b as usize);
            if !alive[a] || !alive[b] || state.version[a] != va || state.version[b] != vb {
                stamp[owner] += 1;
                if let Some(k) = best(owner, &state, &adjacency, &first_pixel) {
                    heap.push(Reverse((k, owner as u32, stamp[owner])));
                }
                continue;
            }
            joined |= sets.union(a as u32, b as u32);
            // The slot with the longer neighbour list survives (cheaper; ids decide nothing).
            let (keep, gone) = if adjacency[a].len() >= adjacency[b].len() {
                (a, b)
            } else {
                (b, a)
            };
            state.absorb(keep, gone);
            first_pixel[keep] = first_pixel[keep].min(first_pixel[gone]);
            alive[gone] = false;
            merge_adjacency(&mut adjacency, keep, gone);
            stamp[keep] += 1;
            if let Some(k) = best(keep, &state, &adjacency, &first_pixel) {
                heap.push(Reverse((k, keep as u32, stamp[keep])));
            }
        }
        if joined {
            self.contract(&mut sets);
        }
    }

    /// Pruning on the graph (see [`prune_regions`]).
    pub(crate) fn prune(&mut self, inv_hr: &[f32], image_area: usize, params: &MeanShiftParams) {
        let lmax = (0..self.len())
            .map(|r| length(&self.mean(r)))
            .fold(0.0f32, f32::max);
        let rule = Minimum::new(params.min_region, image_area, lmax);
        // Cores start as the regions handed in that are large enough to be one.
        let core: Vec<f32> = (0..self.len())
            .map(|r| rule.core_of(self.area[r], &self.mean(r)))
            .collect();
        match params.prune_order {
            PruneOrder::Passes => self.prune_in_passes(inv_hr, &rule, core),
            PruneOrder::SmallestFirst => self.prune_smallest_first(inv_hr, &rule, core),
        }
    }

    /// The neighbour of a region with mean `m` that it joins: closest in range, ties → the
    /// larger, then the one whose first pixel comes first.
    fn closest_neighbour(
        m: &[f32],
        neighbours: &[u32],
        means: impl Fn(usize) -> Vec<f32>,
        area: &[usize],
        first_pixel: &[usize],
        inv_hr: &[f32],
    ) -> Option<usize> {
        neighbours
            .iter()
            .map(|&q| {
                let q = q as usize;
                (scaled_dist2(m, &means(q), inv_hr), q)
            })
            .min_by(|&(da, a), &(db, b)| {
                da.total_cmp(&db)
                    .then(area[b].cmp(&area[a]))
                    .then(first_pixel[a].cmp(&first_pixel[b]))
            })
            .map(|(_, q)| q)
    }

    /// [`PruneOrder::Passes`]: every small region of a pass chooses from the same statistics.
    fn prune_in_passes(&mut self, inv_hr: &[f32], rule: &Minimum, mut core: Vec<f32>) {
        loop {
            let means: Vec<Vec<f32>> = (0..self.len()).map(|r| self.mean(r)).collect();
            let mut sets = UnionFind::new(self.len());
            let mut joined = false;
            for r in 0..self.len() {
                if !rule.is_small(self.area[r], &means[r], core[r]) {
                    continue;
                }
                let best = Self::closest_neighbour(
                    &means[r],
                    &self.adjacency[r],
                    |q| means[q].clone(),
                    &self.area,
                    &self.first_pixel,
                    inv_hr,
                );
                if let Some(q) = best {
                    joined |= sets.union(r as u32, q as u32);
                }
            }
            if !joined {
                return;
            }
            let map = self.contract(&mut sets);
            let mut merged = vec![0.0f32; self.len()];
            for (r, &t) in map.iter().enumerate() {
                merged[t as usize] = merged[t as usize].max(core[r]);
            }
            for (t, c) in merged.iter_mut().enumerate() {
                *c = c.max(rule.core_of(self.area[t], &self.mean(t)));
            }
            core = merged;
        }
    }

    /// [`PruneOrder::SmallestFirst`]: one merge at a time, smallest small region first, on a
    /// working copy of the graph; the merges are then contracted in one go.
    fn prune_smallest_first(&mut self, inv_hr: &[f32], rule: &Minimum, mut core: Vec<f32>) {
        let n = self.len();
        let c = self.channels;
        let mut area = self.area.clone();
        let mut sum = self.sum.clone();
        let mut first_pixel = self.first_pixel.clone();
        let mut adjacency = self.adjacency.clone();
        let mut alive = vec![true; n];
        let mean = |sum: &[f64], area: &[usize], r: usize| -> Vec<f32> {
            let a = area[r].max(1) as f64;
            sum[r * c..(r + 1) * c]
                .iter()
                .map(|&s| (s / a) as f32)
                .collect()
        };
        // Min-heap on (area, first pixel): a total order that does not involve region ids.
        let mut heap: BinaryHeap<Reverse<(usize, usize, u32)>> = (0..n)
            .filter(|&r| rule.is_small(area[r], &mean(&sum, &area, r), core[r]))
            .map(|r| Reverse((area[r], first_pixel[r], r as u32)))
            .collect();
        let mut sets = UnionFind::new(n);
        let mut joined = false;
        while let Some(Reverse((a, _, r))) = heap.pop() {
            let r = r as usize;
            if !alive[r] || area[r] != a {
                continue; // merged away, or grown since it was queued
            }
            let m = mean(&sum, &area, r);
            if !rule.is_small(a, &m, core[r]) {
                continue;
            }
            let Some(q) = Self::closest_neighbour(
                &m,
                &adjacency[r],
                |q| mean(&sum, &area, q),
                &area,
                &first_pixel,
                inv_hr,
            ) else {
                continue;
            };
            joined |= sets.union(r as u32, q as u32);
            // The slot with the longer neighbour list survives (cheaper; ids decide nothing).
            let (keep, gone) = if adjacency[q].len() >= adjacency[r].len() {
                (q, r)
            } else {
                (r, q)
            };
            area[keep] += area[gone];
            for k in 0..c {
                sum[keep * c + k] += sum[gone * c + k];
            }
            first_pixel[keep] = first_pixel[keep].min(first_pixel[gone]);
            alive[gone] = false;
            merge_adjacency(&mut adjacency, keep, gone);
            let merged_mean = mean(&sum, &area, keep);
            core[keep] = core[keep]
                .max(core[gone])
                .max(rule.core_of(area[keep], &merged_mean));
            if rule.is_small(area[keep], &merged_mean, core[keep]) {
                heap.push(Reverse((area[keep], first_pixel[keep], keep as u32)));
            }
        }
        if joined {
            self.contract(&mut sets);
        }
    }
}

/// The running statistics of [`RegionGraph::fuse_by_means_closest_first`].
struct ClosestFirst<'a> {
    channels: usize,
    inv_hr: &'a [f32],
    fusion: &'a MeanFusion,
    params: &'a MeanShiftParams,
    /// Variance of one pixel's value in units of hr², summed over channels.
    unit_var: f32,
    area: Vec<usize>,
    /// Σ of the values the means are taken over (modes or input).
    sum: Vec<f64>,
    /// Near-zero pixels per region ([`RegionGraph::count_near_zero`]; empty without
    /// `near_zero`).
    zeros: Vec<usize>,
    /// Σ input values, for [`MeanFusion::input_check`] (empty without it).
    input_sum: Vec<f64>,
    scale_sum: Vec<f64>,
    /// Means (`channels` per region, flat: the pair test reads them for every neighbour).
    means: Vec<f32>,
    /// Mean input values, flat like `means` (empty without the input check).
    input_means: Vec<f32>,
    /// Mean bandwidth factor per region.
    scales: Vec<f32>,
    near_zero: Vec<bool>,
    /// Regions that may join (`None`: all).
    joinable: Option<&'a [bool]>,
    /// Bumped at every merge a region takes part in as the survivor.
    version: Vec<u32>,
}

impl<'a> ClosestFirst<'a> {
    /// The statistics of every region of `graph`, none merged yet.
    fn new(
        graph: &RegionGraph,
        inv_hr: &'a [f32],
        noise: &[f32],
        fusion: &'a MeanFusion,
        params: &'a MeanShiftParams,
    ) -> Self {
        graph.assert_near_zero_counted(params);
        let n = graph.len();
        let mut state = ClosestFirst {
            channels: graph.channels,
            inv_hr,
            fusion,
            params,
            unit_var: unit_variance(noise, inv_hr),
            area: graph.area.clone(),
            sum: match fusion.mean_of {
                MeanOf::Modes => graph.sum.clone(),
                MeanOf::Input => graph.value_sum.clone(),
            },
            zeros: graph.zeros.clone(),
            input_sum: if fusion.input_check.is_some() {
                graph.value_sum.clone()
            } else {
                Vec::new()
            },
            scale_sum: graph.scale_sum.clone(),
            means: Vec::new(),
            input_means: Vec::new(),
            scales: Vec::new(),
            near_zero: Vec::new(),
            joinable: None,
            version: vec![0; n],
        };
        state.means = (0..n).flat_map(|r| state.mean(r)).collect();
        state.scales = (0..n).map(|r| state.scale(r)).collect();
        if fusion.input_check.is_some() {
            state.input_means = (0..n)
                .flat_map(|r| state.mean_of(&state.input_sum, r))
                .collect();
        }
        state.near_zero = (0..n).map(|r| state.is_near_zero(r)).collect();
        state
    }
}

impl ClosestFirst<'_> {
    fn mean_of(&self, sum: &[f64], r: usize) -> Vec<f32> {
        let (c, a) = (self.channels, self.area[r].max(1) as f64);
        sum[r * c..(r + 1) * c]
            .iter()
            .map(|&s| (s / a) as f32)
            .collect()
    }

    fn mean(&self, r: usize) -> Vec<f32> {
        self.mean_of(&self.sum, r)
    }

    fn scale(&self, r: usize) -> f32 {
        (self.scale_sum[r] / self.area[r].max(1) as f64) as f32
    }

    /// As [`RegionGraph::near_zero_of`], on the running counts.
    fn is_near_zero(&self, r: usize) -> bool {
        self.params.near_zero.is_some() && 2 * self.zeros[r] > self.area[r]
    }

    fn may_join(&self, r: usize) -> bool {
        self.joinable.is_none_or(|j| j[r])
    }

    /// The squared distance of the means of `a` and `b` (units of hr) when the pair passes
    /// `radius · hr + z · SE`, else `None`.
    fn test(&self, a: usize, b: usize) -> Option<f32> {
        if self.near_zero[a] != self.near_zero[b] || !(self.may_join(a) && self.may_join(b)) {
            return None;
        }
        let c = self.channels;
        let row = |v, r| channels_of(v, r, c);
        let d2 = scaled_dist2(row(&self.means, a), row(&self.means, b), self.inv_hr);
        let se2 = self.unit_var * (1.0 / self.area[a] as f32 + 1.0 / self.area[b] as f32);
        let scale = 0.5 * (self.scales[a] + self.scales[b]);
        let limit = scale * self.fusion.radius + self.fusion.z * se2.sqrt();
        let input_ok = || {
            self.fusion.input_check.is_none_or(|check| {
                let radius = check.radius;
                let limit = scale * radius + self.fusion.z * se2.sqrt();
                let (ma, mb) = (row(&self.input_means, a), row(&self.input_means, b));
                scaled_dist2(ma, mb, self.inv_hr) < limit * limit
            })
        };
        (d2 < limit * limit && input_ok()).then_some(d2)
    }

    /// Adds region `gone`'s sums to `keep`'s and refreshes `keep`'s mean and version.
    fn absorb(&mut self, keep: usize, gone: usize) {
        let c = self.channels;
        self.area[keep] += self.area[gone];
        self.scale_sum[keep] += self.scale_sum[gone];
        if !self.zeros.is_empty() {
            self.zeros[keep] += self.zeros[gone];
        }
        for k in 0..c {
            self.sum[keep * c + k] += self.sum[gone * c + k];
        }
        if !self.input_sum.is_empty() {
            for k in 0..c {
                self.input_sum[keep * c + k] += self.input_sum[gone * c + k];
            }
            let m = self.mean_of(&self.input_sum, keep);
            self.input_means[keep * c..(keep + 1) * c].copy_from_slice(&m);
        }
        let m = self.mean(keep);
        self.means[keep * c..(keep + 1) * c].copy_from_slice(&m);
        self.scales[keep] = self.scale(keep);
        self.near_zero[keep] = self.is_near_zero(keep);
        self.version[keep] += 1;
    }
}

/// Region `r`'s `c` values of a flat per-region array.
fn channels_of(v: &[f32], r: usize, c: usize) -> &[f32] {
    &v[r * c..(r + 1) * c]
}

/// Length of a range vector (the thesis's `L`).
fn length(m: &[f32]) -> f32 {
    m.iter().map(|v| v * v).sum::<f32>().sqrt()
}

/// The minimum-size rule of one pruning run: which regions are small, and which are cores
/// ([`AdaptiveMinRegion::inherit_core`](super::AdaptiveMinRegion::inherit_core)).
struct Minimum {
    rule: MinRegion,
    image_area: usize,
    /// Longest mean mode among the regions handed to pruning, fixed during it.
    lmax: f32,
}

impl Minimum {
    fn new(rule: MinRegion, image_area: usize, lmax: f32) -> Self {
        Self {
            rule,
            image_area,
            lmax,
        }
    }

    /// The core importance a region of `area` pixels and mean `m` contributes: its length when
    /// cores are inherited and it has at least `M_field` pixels, else 0.
    fn core_of(&self, area: usize, m: &[f32]) -> f32 {
        match self.rule {
            MinRegion::Adaptive(a) if a.inherit_core && area as f32 >= a.field(self.image_area) => {
                length(m)
            }
            _ => 0.0,
        }
    }

    /// Whether a region of `area` pixels, mean `m` and core importance `core` is below its
    /// minimum size.
    fn is_small(&self, area: usize, m: &[f32], core: f32) -> bool {
        let minimum = match self.rule {
            MinRegion::None => 0.0,
            MinRegion::Fixed(m) => m as f32,
            MinRegion::Adaptive(a) => a.min_size(self.image_area, length(m).max(core), self.lmax),
        };
        (area as f32) < minimum
    }
}

/// Transitive fusion: neighbouring regions whose mean modes are closer than
/// `fuse_radius · hr` join (respecting the near-zero rule); means are recomputed and the pass
/// repeated until no pair joins. This is [`Fusion::Transitive`](super::Fusion::Transitive)
/// whatever `params.fusion` says; fusion by means needs the input image for its noise estimate
/// and runs inside [`segment_mean_shift`](super::segment_mean_shift).
pub fn fuse_regions(labels: &Labels, filtered: &Filtered, params: &MeanShiftParams) -> Labels {
    let mut graph = RegionGraph::new(labels, filtered, params.connectivity);
    graph.fuse(&filtered.inv_hr(), params);
    graph.relabel(labels)
}

/// Pruning: every region smaller than its minimum size joins its neighbour closest in range
/// (distance between mean modes in units of hr; ties → the larger neighbour, then the one whose
/// first pixel comes first in raster order), until none is small (or it has no neighbour). With
/// [`PruneOrder::Passes`] all small regions of a pass choose from the same statistics; with
/// [`PruneOrder::SmallestFirst`] one region at a time, the smallest first, each choice seeing
/// the merges before it.
///
/// For [`MinRegion::Adaptive`], `Lmax` is the longest mean mode among the regions handed in
/// (after fusion) and stays fixed during pruning, so the thresholds do not drift as regions merge.
pub fn prune_regions(labels: &Labels, filtered: &Filtered, params: &MeanShiftParams) -> Labels {
    let mut graph = RegionGraph::new(labels, filtered, params.connectivity);
    graph.prune(&filtered.inv_hr(), labels.len(), params);
    graph.relabel(labels)
}

/// Region `gone` merged into `keep` in sorted adjacency lists: `gone`'s neighbours now list
/// `keep` instead, and `keep` lists the union of both (neither itself nor `gone`).
fn merge_adjacency(adjacency: &mut [Vec<u32>], keep: usize, gone: usize) {
    let gone_list = std::mem::take(&mut adjacency[gone]);
    for &x in &gone_list {
        let x = x as usize;
        if x == keep {
            continue;
        }
        let list = &mut adjacency[x];
        if let Ok(at) = list.binary_search(&(gone as u32)) {
            list.remove(at);
        }
        if let Err(at) = list.binary_search(&(keep as u32)) {
            list.insert(at, keep as u32);
        }
    }
    // Both lists are sorted: merge them in one pass.
    let keep_list = std::mem::take(&mut adjacency[keep]);
    let mut union = Vec::with_capacity(keep_list.len() + gone_list.len());
    let (mut i, mut j) = (0, 0);
    while i < keep_list.len() || j < gone_list.len() {
        let x = match (keep_list.get(i), gone_list.get(j)) {
            (Some(&p), Some(&q)) if p == q => {
                i += 1;
                j += 1;
                p
            }
            (Some(&p), Some(&q)) if p < q => {
                i += 1;
                p
            }
            (Some(&p), None) => {
                i += 1;
                p
            }
            (_, Some(&q)) => {
                j += 1;
                q
            }
            (None, None) => unreachable!(),
        };
        if x as usize != keep && x as usize != gone {
            union.push(x);
        }
    }
    adjacency[keep] = union;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::filter::{mean_shift_filter_with_noise, resolve_bandwidth};
    use crate::segment::noise::estimate_noise;
    use crate::segment::params::Fusion;
    use crate::segment::synthetic::{self, ShapesSpec};

    /// Closest-first fusion the slow way: after every merge, scan every pair of neighbours
    /// for the passing pair of smallest (distance, first pixels).
    fn closest_first_by_scanning(
        graph: &mut RegionGraph,
        inv_hr: &[f32],
        noise: &[f32],
        fusion: &MeanFusion,
        params: &MeanShiftParams,
    ) -> usize {
        let n = graph.len();
        let mut state = ClosestFirst::new(graph, inv_hr, noise, fusion, params);
        let mut first_pixel = graph.first_pixel.clone();
        let mut adjacency = graph.adjacency.clone();
        let mut alive = vec![true; n];
        let mut sets = UnionFind::new(n);
        let mut merges = 0;
        loop {
            let mut best: Option<(u32, usize, usize, usize, usize)> = None;
            for a in (0..n).filter(|&a| alive[a]) {
                for &b in &adjacency[a] {
                    let b = b as usize;
                    if let Some(d2) = state.test(a, b) {
                        let fp = (
                            first_pixel[a].min(first_pixel[b]),
                            first_pixel[a].max(first_pixel[b]),
                        );
                        let key = (d2.to_bits(), fp.0, fp.1, a, b);
                        if best.is_none_or(|k| key < k) {
                            best = Some(key);
                        }
                    }
                }
            }
            let Some((_, _, _, a, b)) = best else { break };
            sets.union(a as u32, b as u32);
            state.absorb(a, b);
            first_pixel[a] = first_pixel[a].min(first_pixel[b]);
            alive[b] = false;
            merge_adjacency(&mut adjacency, a, b);
            merges += 1;
        }
        graph.contract(&mut sets);
        merges
    }

    /// The heap's lazy keys (one entry per region) merge exactly the pairs the scan merges:
    /// the same partition, sums and all, on images from calm to noisier than their contrast.
    #[test]
    fn closest_first_fusion_matches_a_full_scan_after_every_merge() {
        let params = MeanShiftParams::robust();
        let Fusion::Means(fusion) = params.fusion else {
            panic!("robust fuses by means")
        };
        let mut total_merges = 0;
        for (contrast, sigma, seed) in [
            (0.1, 0.005, 1),
            (0.1, 0.05, 2),
            (0.1, 0.09, 3),
            (0.2, 0.2, 4),
        ] {
            let image = synthetic::shapes(&ShapesSpec {
                width: 64,
                height: 64,
                ..ShapesSpec::one_step(contrast, sigma, seed)
            })
            .image;
            let noise = estimate_noise(&image);
            let filtered = mean_shift_filter_with_noise(&image, &params, Some(&noise));
            let connected = connect_modes(&filtered, &params);
            let inv_hr: Vec<f32> = resolve_bandwidth(&image, &params.bandwidth)
                .1
                .iter()
                .map(|h| 1.0 / h)
                .collect();
            let input = Some(&image);
            let mut heap =
                RegionGraph::with_input(&connected, &filtered, input, params.connectivity);
            let mut scan =
                RegionGraph::with_input(&connected, &filtered, input, params.connectivity);
            heap.fuse_by_means_closest_first(&inv_hr, &noise, &fusion, &params, None);
            total_merges += closest_first_by_scanning(&mut scan, &inv_hr, &noise, &fusion, &params);
            assert_eq!(heap.origin, scan.origin, "σ {sigma}, seed {seed}");
            assert_eq!(heap.area, scan.area);
            assert_eq!(heap.sum, scan.sum);
            assert_eq!(heap.first_pixel, scan.first_pixel);
        }
        assert!(
            total_merges > 100,
            "the images exercise fusion ({total_merges} merges)"
        );
    }
}
