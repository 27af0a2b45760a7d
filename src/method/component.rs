//! Components — (image region, light path type) pairs — their approximations and priorities
//! (docs/method.md, Components, thesis §3.3, §3.5, §3.6, §6). Pure functions over per-pixel arrays; the ECS
//! systems in `systems/components.rs` build on them.
//!
//! **Forms.** DD05's product ([`geometric_components`]): every geometric segment (an object's
//! pixels, grown by one pixel so border pixels belong to two segments) × every type; such a
//! component only counts samples whose primary hit lies on its object, so the components
//! sharing a pixel add up to it. The thesis's dependent form ([`cell_components`]): per type,
//! the cells of that type's own segmentation, a partition of the pixels (no object filter).
//! Components whose type carries no energy over their pixels are not formed.
//!
//! **Approximation.** Uniform (§3.5): per *approximation cell* (a geometric object for OM,
//! a photon segment for VB and VC) the mean of the type's estimate over the cell's pixels.
//!
//! **Priorities.** [`priority_dd05`] (§3.6.2, variance of the component's mean against a finer
//! segmentation), [`priority_mean_luminance`] (§6.4.1) and the thesis's proposed
//! contribution per predicted second (§8.2.3, [`CostModel`]).

use glam::Vec3;

use crate::image::luminance;

/// One component: its light path type, the object its samples' primary hits must lie on (for
/// geometric components), and its pixels (row-major indices, ascending).
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDef {
    pub lpt: usize,
    pub object: Option<u32>,
    pub pixels: Vec<u32>,
    /// Mean estimated radiance of the type over the component's own pixels.
    pub mean: Vec3,
    /// Sum of the estimate's luminance of the type over its own pixels (its energy).
    pub energy: f64,
    /// The estimate's luminance of the type at each of `pixels` (same order); the convergence
    /// test spreads the pooled variance over the pixels by it. Empty: spread evenly.
    pub estimate: Vec<f32>,
}

/// The pixels of a geometric component that are its *own* (primary object = its object);
/// the others are the one-pixel border it shares with a neighbour.
fn own(objects: &[Option<u32>], object: Option<u32>, i: u32) -> bool {
    objects[i as usize] == object
}

/// Mean of `layer` (one type's estimate) over `pixels`, and the luminance sum.
pub(crate) fn mean_over(layer: &[Vec3], pixels: impl Iterator<Item = u32>) -> (Vec3, f64, usize) {
    let mut sum = [0.0f64; 3];
    let mut lum = 0.0f64;
    let mut n = 0usize;
    for i in pixels {
        let c = layer[i as usize];
        sum[0] += f64::from(c.x);
        sum[1] += f64::from(c.y);
        sum[2] += f64::from(c.z);
        lum += f64::from(luminance(c));
        n += 1;
    }
    let k = 1.0 / n.max(1) as f64;
    (
        Vec3::new(
            (sum[0] * k) as f32,
            (sum[1] * k) as f32,
            (sum[2] * k) as f32,
        ),
        lum,
        n,
    )
}

/// The luminance of `layer` at `pixels`.
fn luminance_at(layer: &[Vec3], pixels: &[u32]) -> Vec<f32> {
    pixels
        .iter()
        .map(|&i| luminance(layer[i as usize]))
        .collect()
}

/// DD05's product: `segments` are `(object, pixels)` (grown geometric segments), `layers[t]`
/// the estimate of type `t` per pixel, `objects` the primary object per pixel. A component's
/// mean and energy are taken over its own pixels; components with zero energy are dropped.
/// Order: by type, then by segment.
pub fn geometric_components(
    segments: &[(Option<u32>, Vec<u32>)],
    layers: &[Vec<Vec3>],
    objects: &[Option<u32>],
) -> Vec<ComponentDef> {
    let mut out = Vec::new();
    for (t, layer) in layers.iter().enumerate() {
        for (object, pixels) in segments {
            let (mean, energy, n) = mean_over(
                layer,
                pixels.iter().copied().filter(|&i| own(objects, *object, i)),
            );
            if n == 0 || energy <= 0.0 || object.is_none() {
                continue;
            }
            out.push(ComponentDef {
                lpt: t,
                object: *object,
                estimate: luminance_at(layer, pixels),
                pixels: pixels.clone(),
                mean,
                energy,
            });
        }
    }
    out
}

/// The pixels of each cell of a label image, cells in label order.
pub fn cells(labels: &[u32]) -> Vec<Vec<u32>> {
    let count = labels.iter().map(|&l| l as usize + 1).max().unwrap_or(0);
    let mut out = vec![Vec::new(); count];
    for (i, &l) in labels.iter().enumerate() {
        out[l as usize].push(i as u32);
    }
    out
}

/// The dependent form: per type `t`, one component per cell of `labels[t]` (a partition of the
/// pixels) whose type carries energy. Order: by type, then by label.
pub fn cell_components(labels: &[Vec<u32>], layers: &[Vec<Vec3>]) -> Vec<ComponentDef> {
    let mut out = Vec::new();
    for (t, (labels, layer)) in labels.iter().zip(layers).enumerate() {
        for pixels in cells(labels) {
            let (mean, energy, n) = mean_over(layer, pixels.iter().copied());
            if n == 0 || energy <= 0.0 {
                continue;
            }
            out.push(ComponentDef {
                lpt: t,
                object: None,
                estimate: luminance_at(layer, &pixels),
                pixels,
                mean,
                energy,
            });
        }
    }
    out
}

/// The uniform approximation of one type: every pixel takes the mean of `layer` over its cell.
pub fn uniform_approximation(layer: &[Vec3], labels: &[u32]) -> Vec<Vec3> {
    let cells = cells(labels);
    let means: Vec<Vec3> = cells
        .iter()
        .map(|p| mean_over(layer, p.iter().copied()).0)
        .collect();
    labels.iter().map(|&l| means[l as usize]).collect()
}

/// Labels from the primary objects: background 0, object `o` → `o + 1`.
pub fn object_labels(objects: &[Option<u32>]) -> Vec<u32> {
    objects.iter().map(|o| o.map_or(0, |o| o + 1)).collect()
}

/// Mean luminance of the component's approximation (§6.4.1): brighter first.
pub fn priority_mean_luminance(c: &ComponentDef) -> f32 {
    luminance(c.mean)
}

/// DD05's priority (§3.6.2): `Σ_i A_i (L_C − L_i)² / Σ_i A_i` over the cells `i` of a finer
/// segmentation (`finer` labels) that overlap the component, `A_i` the overlap in pixels,
/// `L_i` the mean luminance of the component's type (`layer`) over the overlap and `L_C` over
/// the whole component: how badly one uniform value represents the component.
pub fn priority_dd05(c: &ComponentDef, layer: &[Vec3], finer: &[u32]) -> f32 {
    use std::collections::BTreeMap;
    let mut parts: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
    let mut total = 0.0f64;
    for &i in &c.pixels {
        let y = f64::from(luminance(layer[i as usize]));
        let e = parts.entry(finer[i as usize]).or_default();
        e.0 += y;
        e.1 += 1;
        total += y;
    }
    let n = c.pixels.len().max(1) as f64;
    let lc = total / n;
    let num: f64 = parts
        .values()
        .map(|&(s, a)| a as f64 * (lc - s / a as f64).powi(2))
        .sum();
    (num / n) as f32
}

/// The cost model of §8.2.3: seconds per pixel-sample, learned per light path type from the
/// components rendered so far in this run (falling back to the mean over all types, then to a
/// prior), times the samples a component is expected to need.
#[derive(Clone, Debug)]
pub struct CostModel {
    /// Per type: (seconds, pixel-samples) of the components rendered.
    seen: Vec<(f64, f64)>,
    /// Seconds per pixel-sample before anything was rendered.
    pub prior: f64,
}

impl CostModel {
    pub fn new(types: usize) -> Self {
        Self {
            seen: vec![(0.0, 0.0); types],
            prior: 1e-6,
        }
    }

    /// Books a rendered component.
    pub fn observe(&mut self, lpt: usize, seconds: f64, pixel_samples: u64) {
        if let Some(s) = self.seen.get_mut(lpt) {
            s.0 += seconds;
            s.1 += pixel_samples as f64;
        }
    }

    /// Seconds per pixel-sample of type `lpt`.
    pub fn rate(&self, lpt: usize) -> f64 {
        match self.seen.get(lpt) {
            Some(&(t, n)) if n > 0.0 => t / n,
            _ => {
                let (t, n) = self
                    .seen
                    .iter()
                    .fold((0.0, 0.0), |a, &(t, n)| (a.0 + t, a.1 + n));
                if n > 0.0 { t / n } else { self.prior }
            }
        }
    }

    /// Predicted seconds to render `c` at `spp` samples per pixel.
    pub fn predict(&self, c: &ComponentDef, spp: f64) -> f64 {
        self.rate(c.lpt) * c.pixels.len() as f64 * spp
    }

    /// Expected contribution per predicted second.
    pub fn priority(&self, c: &ComponentDef, spp: f64) -> f32 {
        let t = self.predict(c, spp);
        if t > 0.0 { (c.energy / t) as f32 } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn comp(pixels: Vec<u32>, mean: f32) -> ComponentDef {
        ComponentDef {
            lpt: 0,
            object: None,
            energy: mean as f64 * pixels.len() as f64,
            pixels,
            mean: Vec3::splat(mean),
            estimate: Vec::new(),
        }
    }

    /// A component whose finer cells all have its mean has DD05 priority 0; splitting it into
    /// halves of luminance a and b gives ((a − b)/2)²; a larger contrast ranks first.
    #[test]
    fn dd05_priority_is_the_variance_against_the_finer_cells() {
        let layer: Vec<Vec3> = (0..8)
            .map(|i| Vec3::splat(if i < 4 { 1.0 } else { 3.0 }))
            .collect();
        let c = comp((0..8).collect(), 2.0);
        let one_cell = vec![0u32; 8];
        assert_eq!(priority_dd05(&c, &layer, &one_cell), 0.0);
        let halves: Vec<u32> = (0..8).map(|i| (i >= 4) as u32).collect();
        let p = priority_dd05(&c, &layer, &halves);
        assert!((p - 1.0).abs() < 1e-6, "{p}");
        let strong: Vec<Vec3> = (0..8)
            .map(|i| Vec3::splat(if i < 4 { 0.0 } else { 4.0 }))
            .collect();
        assert!(priority_dd05(&c, &strong, &halves) > p);
    }

    /// Hand-made components in a known order: brighter mean luminance first; with a cost model,
    /// a component of a cheap type beats an equally bright one of an expensive type.
    #[test]
    fn priorities_order_hand_made_components() {
        let a = comp(vec![0, 1], 0.5);
        let b = comp(vec![2, 3], 2.0);
        let c = comp(vec![4, 5], 1.0);
        let mut v = [&a, &b, &c];
        v.sort_by(|x, y| priority_mean_luminance(y).total_cmp(&priority_mean_luminance(x)));
        assert_eq!(v.map(|c| c.pixels[0]), [2, 4, 0]);
        let mut model = CostModel::new(2);
        model.observe(0, 1.0, 1000);
        model.observe(1, 10.0, 1000);
        let cheap = comp(vec![0, 1], 1.0);
        let mut dear = comp(vec![2, 3], 1.0);
        dear.lpt = 1;
        assert!(model.priority(&cheap, 16.0) > 5.0 * model.priority(&dear, 16.0));
        // Unseen types use the mean rate.
        let fresh = CostModel::new(3);
        assert_eq!(fresh.rate(2), fresh.prior);
        assert!((model.rate(5) - 11.0 / 2000.0).abs() < 1e-12);
    }

    /// Geometric components: own pixels define mean and energy; types with no energy and the
    /// background get none; border pixels stay in both segments.
    #[test]
    fn geometric_components_skip_empty_types() {
        // 4 pixels: objects 0, 0, 1, 1; segments grown: object 0 = {0,1,2}, object 1 = {1,2,3}.
        let objects = [Some(0), Some(0), Some(1), Some(1)];
        let segments = vec![(Some(0), vec![0, 1, 2]), (Some(1), vec![1, 2, 3])];
        let lit = vec![Vec3::ONE, Vec3::ONE, Vec3::splat(3.0), Vec3::splat(3.0)];
        let dark = vec![Vec3::ZERO; 4];
        let c = geometric_components(&segments, &[lit, dark], &objects);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].mean, Vec3::ONE);
        assert_eq!(c[1].mean, Vec3::splat(3.0));
        assert_eq!(c[1].pixels, vec![1, 2, 3]);
        assert!(c.iter().all(|c| c.lpt == 0));
    }

    #[test]
    fn uniform_approximation_is_the_cell_mean() {
        let layer = vec![Vec3::ONE, Vec3::splat(3.0), Vec3::splat(5.0), Vec3::ZERO];
        let a = uniform_approximation(&layer, &[0, 0, 1, 1]);
        assert_eq!(
            a,
            vec![
                Vec3::splat(2.0),
                Vec3::splat(2.0),
                Vec3::splat(2.5),
                Vec3::splat(2.5)
            ]
        );
        let comps = cell_components(&[vec![0, 0, 1, 1]], &[layer]);
        assert_eq!(comps.len(), 2);
        assert_eq!(comps[1].pixels, vec![2, 3]);
    }
}
