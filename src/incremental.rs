//! Rendering one component to perceptual convergence, and composing the image from rendered
//! components and approximations (SPEC §6–§7, thesis §3.7, §6.3, §6.4).
//!
//! **Convergence (§3.7.1), made stable.** A component renders in rounds (4 samples per pixel,
//! then doubling). After each round from `min_spp` on, a pixel counts as converged when the
//! standard error of its luminance — taken at an *upper bound* of the variance, the estimate
//! plus two standard deviations of the estimate itself (the variance-of-variance guard, from
//! the fourth moment) — is at most the threshold map's value there. The component is
//! converged once `fraction` of its pixels are, in two consecutive rounds. The thesis's
//! runaway components (§7.4.3, §7.5.3: 60× longer than expected) are bounded by caps on the
//! samples per pixel and the seconds per component; every cap hit is reported.
//!
//! **Composition.** Per light path type, a pixel shows its rendered value once every component
//! of that type covering it is rendered (geometric components share border pixels, each
//! counting the samples on its own object), else the approximation; the approximated pixels
//! are then blurred with the masked partitioned blur over the approximation's cells (rendered
//! pixels never change) or, with `seam_free`, its seam-corrected variant. The image is the sum
//! over types.

use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::{
    component::ComponentDef,
    components::{SampleStats, luminance},
    integrator::{Only, RenderContext},
    lpt::LptSet,
    sampling::hash4,
};

/// Convergence test and caps of one component's render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvergenceParams {
    /// Fraction of a component's pixels that must be under threshold.
    pub fraction: f32,
    /// No test before this many samples per pixel.
    pub min_spp: u32,
    /// Cap: samples per pixel.
    pub max_spp: u32,
    /// Cap: seconds per component (checked between rounds).
    pub max_seconds: f64,
    /// Consecutive rounds the test must pass.
    pub stable_rounds: u32,
}

impl Default for ConvergenceParams {
    fn default() -> Self {
        Self {
            fraction: 0.95,
            min_spp: 8,
            max_spp: 1024,
            max_seconds: 30.0,
            stable_rounds: 2,
        }
    }
}

/// Per-pixel sums of one component's samples: the path tracer's [`SampleStats`] plus the third
/// and fourth luminance moments the variance-of-variance guard needs.
#[derive(Clone, Copy, Debug, Default)]
pub struct PixelSums {
    pub stats: SampleStats,
    /// Σ y³ and Σ y⁴ of the valid samples' luminance y.
    pub y3: f64,
    pub y4: f64,
}

impl PixelSums {
    #[inline]
    pub fn add(&mut self, v: Vec3) {
        self.stats.add(v);
        if v.is_finite() {
            let y = f64::from(luminance(v));
            let y3 = y * y * y;
            self.y3 += y3;
            self.y4 += y3 * y;
        }
    }

    pub fn mean(&self) -> Vec3 {
        self.stats.mean()
    }

    /// Variance of the mean luminance (unbiased sample variance / n; ∞ below 2 samples).
    pub fn variance_of_mean(&self) -> f64 {
        f64::from(self.stats.variance_of_mean())
    }

    /// Upper bound of the variance of the mean: the sample variance plus two standard
    /// deviations of its own estimate, `Var(s²) ≈ (μ₄ − σ⁴·(n−3)/(n−1)) / n`, divided by n.
    pub fn guarded_variance_of_mean(&self) -> f64 {
        let s = &self.stats;
        let n = f64::from(s.count);
        if n < 4.0 {
            return f64::INFINITY;
        }
        let (e1, e2, e3, e4) = (s.sum_y / n, s.sum_y_sq / n, self.y3 / n, self.y4 / n);
        let var = ((e2 - e1 * e1) * n / (n - 1.0)).max(0.0);
        // Fourth central moment from the raw moments.
        let mu4 = (e4 - 4.0 * e1 * e3 + 6.0 * e1 * e1 * e2 - 3.0 * e1.powi(4)).max(0.0);
        let var_of_var = ((mu4 - var * var * (n - 3.0) / (n - 1.0)) / n).max(0.0);
        (var + 2.0 * var_of_var.sqrt()) / n
    }
}

/// Which caps a render hit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CapHits {
    pub samples: bool,
    pub time: bool,
    pub interrupted: bool,
}

impl CapHits {
    pub fn any(&self) -> bool {
        self.samples || self.time || self.interrupted
    }
}

/// The outcome of rendering one component.
#[derive(Clone, Debug)]
pub struct ComponentRender {
    /// Per pixel of the component (same order as its `pixels`).
    pub sums: Vec<PixelSums>,
    pub spp: u32,
    pub rounds: u32,
    pub seconds: f64,
    pub converged: bool,
    /// Fraction of the pixels under threshold at the last test.
    pub fraction_converged: f32,
    pub caps: CapHits,
}

impl ComponentRender {
    pub fn pixel_samples(&self) -> u64 {
        self.sums
            .iter()
            .map(|s| u64::from(s.stats.count + s.stats.invalid))
            .sum()
    }
    pub fn invalid(&self) -> u64 {
        self.sums.iter().map(|s| u64::from(s.stats.invalid)).sum()
    }
}

/// The seed of a component's sample streams: the run's seed hashed with the component's type,
/// object and first pixel ([`hash4`]), so each component is deterministic on its own.
pub fn component_seed(seed: u64, c: &ComponentDef) -> u64 {
    let (t, o) = (c.lpt as u32, c.object.unwrap_or(u32::MAX));
    let first = c.pixels.first().copied().unwrap_or(0);
    (u64::from(hash4(t, o, first, seed)) << 32) | u64::from(hash4(t, o, first, !seed))
}

/// Renders component `c` until converged against `threshold` (per image pixel, luminance
/// units) or a cap; `stop` is polled between rounds (Ctrl-C). Deterministic: the samples of
/// each pixel depend only on (pixel, sample index, component seed), and the rounds do not
/// depend on timing unless the time cap is hit.
pub fn render_component(
    ctx: &RenderContext,
    lpt: &LptSet,
    c: &ComponentDef,
    threshold: &[f32],
    params: &ConvergenceParams,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> ComponentRender {
    let t0 = Instant::now();
    let seed = component_seed(seed, c);
    let width = ctx.camera.width;
    let only = Only {
        lpt,
        ty: c.lpt,
        object: c.object,
    };
    let mut sums = vec![PixelSums::default(); c.pixels.len()];
    let (mut spp, mut rounds, mut stable) = (0u32, 0u32, 0u32);
    let mut caps = CapHits::default();
    let mut fraction = 0.0f32;
    let mut converged = false;
    let mut n = 4u32.min(params.max_spp.max(1));
    loop {
        let first = spp;
        sums.par_chunks_mut(64)
            .zip(c.pixels.par_chunks(64))
            .for_each(|(s, px)| {
                for (s, &i) in s.iter_mut().zip(px) {
                    let (x, y) = (i % width, i / width);
                    for k in first..first + n {
                        s.add(ctx.sample_component(x, y, k, seed, only));
                    }
                }
            });
        spp += n;
        rounds += 1;
        if spp >= params.min_spp {
            let under = sums
                .iter()
                .zip(&c.pixels)
                .filter(|(s, i)| {
                    let t = f64::from(threshold[**i as usize]);
                    s.guarded_variance_of_mean() <= t * t
                })
                .count();
            fraction = under as f32 / sums.len().max(1) as f32;
            stable = if fraction >= params.fraction {
                stable + 1
            } else {
                0
            };
            if stable >= params.stable_rounds.max(1) {
                converged = true;
                break;
            }
        }
        if spp >= params.max_spp {
            caps.samples = true;
            break;
        }
        if t0.elapsed().as_secs_f64() >= params.max_seconds {
            caps.time = true;
            break;
        }
        if stop() {
            caps.interrupted = true;
            break;
        }
        n = spp.min(params.max_spp - spp);
    }
    ComponentRender {
        sums,
        spp,
        rounds,
        seconds: t0.elapsed().as_secs_f64(),
        converged,
        fraction_converged: fraction,
        caps,
    }
}

/// How approximated pixels are blurred in the composite.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BlurMode {
    /// No blur.
    None,
    /// Masked partitioned blur (§6.4.2).
    Masked,
    /// Masked partitioned blur with the seam correction of §8.2.1.
    SeamFree,
}

/// The image being built: per type the approximation, the rendered sums and coverage.
#[derive(Clone, Debug)]
pub struct Composite {
    pub width: usize,
    pub height: usize,
    /// Per type: the approximation per pixel.
    pub approx: Vec<Vec<Vec3>>,
    /// Per type: the approximation's cells (the blur's partition).
    pub cells: Vec<Vec<u32>>,
    /// Per type: components covering each pixel, and how many of them are rendered.
    needed: Vec<Vec<u8>>,
    covered: Vec<Vec<u8>>,
    /// Per type: sum of the rendered components' means and variances per pixel.
    rendered: Vec<Vec<Vec3>>,
    variance: Vec<Vec<f32>>,
    /// Per type: the composed (blurred) layer, recomputed when the type changed.
    layers: Vec<Option<Vec<Vec3>>>,
    pub blur: BlurMode,
    pub blur_passes: usize,
}

impl Composite {
    /// `approx[t]` and `cells[t]` per type; `components` decide which pixels each type's
    /// rendered value needs.
    pub fn new(
        width: usize,
        height: usize,
        approx: Vec<Vec<Vec3>>,
        cells: Vec<Vec<u32>>,
        components: &[ComponentDef],
        blur: BlurMode,
        blur_passes: usize,
    ) -> Self {
        let types = approx.len();
        let n = width * height;
        let mut needed = vec![vec![0u8; n]; types];
        for c in components {
            for &i in &c.pixels {
                needed[c.lpt][i as usize] = needed[c.lpt][i as usize].saturating_add(1);
            }
        }
        Self {
            width,
            height,
            approx,
            cells,
            needed,
            covered: vec![vec![0; n]; types],
            rendered: vec![vec![Vec3::ZERO; n]; types],
            variance: vec![vec![0.0; n]; types],
            layers: vec![None; types],
            blur,
            blur_passes,
        }
    }

    /// Adds a rendered component. With `blend` (a time-constrained component out of time),
    /// each pixel mixes the render R and the approximation A by R's variance:
    /// `w = τ² / (τ² + σ²_R)` on R, τ the pixel's threshold (SPEC §7).
    pub fn add(&mut self, c: &ComponentDef, render: &ComponentRender, blend: Option<&[f32]>) {
        let t = c.lpt;
        for (s, &i) in render.sums.iter().zip(&c.pixels) {
            let i = i as usize;
            let mut v = s.mean();
            let mut var = s.variance_of_mean();
            if !var.is_finite() {
                var = 0.0;
            }
            if let Some(tau) = blend {
                let tau2 = f64::from(tau[i]).powi(2);
                let w = if tau2 + var > 0.0 {
                    tau2 / (tau2 + var)
                } else {
                    1.0
                };
                let own_share = 1.0 / f32::from(self.needed[t][i].max(1));
                v = v * w as f32 + self.approx[t][i] * (1.0 - w as f32) * own_share;
                var *= w * w;
            }
            self.rendered[t][i] += v;
            self.variance[t][i] += var as f32;
            self.covered[t][i] = self.covered[t][i].saturating_add(1);
        }
        self.layers[t] = None;
    }

    /// Adds a component whose values are known without noise (rendered from the photon map).
    pub fn add_values(&mut self, c: &ComponentDef, values: &[Vec3]) {
        let t = c.lpt;
        for (&v, &i) in values.iter().zip(&c.pixels) {
            let i = i as usize;
            // Shared border pixels: each component brings its share of the pixel's value.
            self.rendered[t][i] += v / f32::from(self.needed[t][i].max(1));
            self.covered[t][i] = self.covered[t][i].saturating_add(1);
        }
        self.layers[t] = None;
    }

    /// Number of components (over all types) covering pixel `i`.
    pub fn components_at(&self, i: usize) -> usize {
        self.needed.iter().map(|n| usize::from(n[i])).sum()
    }

    /// Whether pixel `i` of type `t` shows rendered values.
    pub fn is_rendered(&self, t: usize, i: usize) -> bool {
        self.needed[t][i] > 0 && self.covered[t][i] >= self.needed[t][i]
    }

    fn layer(&self, t: usize) -> Vec<Vec3> {
        let n = self.width * self.height;
        let mask: Vec<bool> = (0..n).map(|i| self.is_rendered(t, i)).collect();
        let raw: Vec<Vec3> = (0..n)
            .map(|i| {
                if mask[i] {
                    self.rendered[t][i]
                } else {
                    self.approx[t][i]
                }
            })
            .collect();
        let (w, h, passes) = (self.width, self.height, self.blur_passes);
        match self.blur {
            BlurMode::None => raw,
            BlurMode::Masked => {
                crate::blur::masked_partitioned_blur(&raw, &self.cells[t], &mask, w, h, passes)
            }
            BlurMode::SeamFree => crate::blur::seam_free_blur(
                &raw,
                &self.cells[t],
                &mask,
                w,
                h,
                &crate::blur::SeamFreeParams {
                    passes,
                    ..Default::default()
                },
            ),
        }
    }

    /// The composed image (sum over types) and the variance of each pixel's rendered part.
    pub fn image(&mut self) -> (Vec<Vec3>, Vec<f32>) {
        for t in 0..self.approx.len() {
            if self.layers[t].is_none() {
                self.layers[t] = Some(self.layer(t));
            }
        }
        let n = self.width * self.height;
        let mut rgb = vec![Vec3::ZERO; n];
        let mut var = vec![0.0f32; n];
        for t in 0..self.approx.len() {
            let layer = self.layers[t].as_ref().expect("composed above");
            for i in 0..n {
                rgb[i] += layer[i];
                if self.is_rendered(t, i) {
                    var[i] += self.variance[t][i];
                }
            }
        }
        (rgb, var)
    }

    /// Fraction of (pixel, type) pairs with energy that show rendered values.
    pub fn rendered_fraction(&self) -> f64 {
        let (mut all, mut done) = (0usize, 0usize);
        for t in 0..self.approx.len() {
            for i in 0..self.width * self.height {
                if self.needed[t][i] > 0 {
                    all += 1;
                    done += self.is_rendered(t, i) as usize;
                }
            }
        }
        if all == 0 {
            1.0
        } else {
            done as f64 / all as f64
        }
    }
}
