//! Rendering one component to perceptual convergence, and composing the image from rendered
//! components and approximations (docs/method.md, Components–§7, thesis §3.7, §6.3, §6.4).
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
    analysis::lpt::LptSet,
    image::luminance,
    method::component::ComponentDef,
    render::integrator::SampleStats,
    render::integrator::{Only, RenderContext},
    render::sampling::hash4,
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
    /// Judge each pixel by at least its share of the component's pooled per-sample variance
    /// (the mean of its pixels' sample variances, spread by [`pooled_spread`]), not by its own
    /// alone: a rare bright path (a caustic found by a BSDF-sampled hit on a small light)
    /// leaves most pixels with only zero samples and so a zero variance, which would pass them
    /// after `min_spp`.
    pub pooled_variance: bool,
}

impl Default for ConvergenceParams {
    fn default() -> Self {
        Self {
            fraction: 0.99,
            min_spp: 8,
            max_spp: 1024,
            max_seconds: 30.0,
            stable_rounds: 2,
            pooled_variance: true,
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

    /// Unbiased sample variance of the luminance of one sample (0 below 2 samples).
    pub fn sample_variance(&self) -> f64 {
        let s = &self.stats;
        if s.count < 2 {
            return 0.0;
        }
        let n = f64::from(s.count);
        let mean = s.sum_y / n;
        ((s.sum_y_sq - n * mean * mean) / (n - 1.0)).max(0.0)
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

/// How a component's render ended: the one name the log, the warnings and the summary use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ComponentStatus {
    /// The convergence test passed in `stable_rounds` consecutive rounds.
    Converged,
    /// Stopped by the samples-per-pixel cap before the test passed stably — even when the
    /// capped round itself passed (one passing round is not a stable pass).
    CappedSpp,
    /// Stopped by the per-component time cap (or, with `--budget`, its share of the budget).
    CappedTime,
    /// Stopped by Ctrl-C (or the run's stop flag).
    Interrupted,
    /// Rendered from the photon map (no path-tracer samples, no test).
    PhotonMap,
}

impl ComponentStatus {
    /// Status from the render's outcome: converged wins (the test passed stably before any cap
    /// was checked); otherwise the cap that stopped it.
    pub fn of(converged: bool, caps: CapHits) -> Self {
        if converged {
            Self::Converged
        } else if caps.interrupted {
            Self::Interrupted
        } else if caps.time {
            Self::CappedTime
        } else if caps.samples {
            Self::CappedSpp
        } else {
            // No cap and no stable pass cannot end a render; reported as the sample cap.
            Self::CappedSpp
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::CappedSpp => "capped-spp",
            Self::CappedTime => "capped-time",
            Self::Interrupted => "interrupted",
            Self::PhotonMap => "photon-map",
        }
    }

    /// Whether the render ended as it should (converged, or exact from the photon map).
    pub fn is_finished(self) -> bool {
        matches!(self, Self::Converged | Self::PhotonMap)
    }
}

impl std::fmt::Display for ComponentStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The time-constrained blend's weight on the render R (docs/method.md, Render): `w = τ² / (τ² + σ²_R)`, τ the
/// pixel's threshold and σ²_R the variance of R's mean. 1 when both are 0 (nothing to blend);
/// 0 for an infinite or NaN variance (fewer than two samples: nothing known about R).
pub fn blend_weight(tau: f64, variance: f64) -> f64 {
    let tau2 = tau * tau;
    if !variance.is_finite() {
        return 0.0;
    }
    if tau2 + variance > 0.0 {
        tau2 / (tau2 + variance)
    } else {
        1.0
    }
}

/// How [`Composite::add`] blends a time-constrained component out of time with its
/// approximation.
#[derive(Clone, Copy, Debug)]
pub struct Blend<'a> {
    /// The threshold map τ (per image pixel) the component was rendered to.
    pub threshold: &'a [f32],
    /// Whether the convergence test pooled the component's variance
    /// ([`ConvergenceParams::pooled_variance`]); the blend judges R's variance the same way.
    pub pooled_variance: bool,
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
    /// Consecutive passing rounds at the end (≥ `stable_rounds` when converged; 1 when only
    /// the round a cap stopped passed).
    pub passing_rounds: u32,
    pub caps: CapHits,
    /// A light-traced second part of the same pixels (a type partly out of the path tracer's
    /// reach: its `L S…` paths), an independent estimate added to `sums`' means.
    pub light_part: Option<Box<ComponentRender>>,
    /// Per pixel, the photon-gathered part of the component's type (point-light paths seen
    /// through a specular surface, out of both tracers' reach: [`crate::render::gather`]),
    /// added to the means without noise.
    pub gathered: Option<Vec<Vec3>>,
}

impl ComponentRender {
    /// Per pixel (order of the component's pixels): the mean and the variance of the mean
    /// luminance (∞ below two samples), the light part's and the gathered part's added.
    pub fn pixel_values(&self) -> Vec<(Vec3, f64)> {
        let mut v: Vec<(Vec3, f64)> = self
            .sums
            .iter()
            .map(|s| (s.mean(), s.variance_of_mean()))
            .collect();
        if let Some(l) = &self.light_part {
            for ((m, var), s) in v.iter_mut().zip(&l.sums) {
                *m += s.mean();
                *var += s.variance_of_mean();
            }
        }
        if let Some(g) = &self.gathered {
            for ((m, _), a) in v.iter_mut().zip(g) {
                *m += *a;
            }
        }
        v
    }

    /// Per pixel (order of `def`'s pixels): the variance of the mean the convergence test
    /// judges — the guarded variance and, with `pooled`, at least the pixel's share of the
    /// component's pooled variance — the light part's added. ∞ below four samples.
    pub fn judged_variances(&self, def: &ComponentDef, pooled: bool) -> Vec<f64> {
        let spread = pooled_spread(&def.estimate);
        let mut v: Vec<f64> = judged(&self.sums, spread.as_deref(), pooled).collect();
        if let Some(l) = &self.light_part {
            for (a, b) in v.iter_mut().zip(judged(&l.sums, spread.as_deref(), pooled)) {
                *a += b;
            }
        }
        v
    }

    /// Joins a path-traced render and a light-traced one of the same pixels: converged when
    /// both are, the caps of either, the seconds of both; `spp`, `rounds` and the samples are
    /// the path tracer's.
    pub fn with_light_part(mut self, light: ComponentRender) -> Self {
        self.converged &= light.converged;
        self.fraction_converged = self.fraction_converged.min(light.fraction_converged);
        self.passing_rounds = self.passing_rounds.min(light.passing_rounds);
        self.caps = CapHits {
            samples: self.caps.samples || light.caps.samples,
            time: self.caps.time || light.caps.time,
            interrupted: self.caps.interrupted || light.caps.interrupted,
        };
        self.seconds += light.seconds;
        self.light_part = Some(Box::new(light));
        self
    }

    /// How the render ended.
    pub fn status(&self) -> ComponentStatus {
        ComponentStatus::of(self.converged, self.caps)
    }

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
/// depend on timing unless the time cap is near: a round that would outlast it at the rate seen
/// so far is shortened to what fits ([`samples_that_fit`]).
pub fn render_component(
    ctx: &RenderContext,
    lpt: &LptSet,
    c: &ComponentDef,
    threshold: &[f32],
    params: &ConvergenceParams,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> ComponentRender {
    let seed = component_seed(seed, c);
    let width = ctx.camera.width;
    let only = Only {
        lpt,
        ty: c.lpt,
        object: c.object,
    };
    render_rounds(c, threshold, params, stop, |first, n, sums| {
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
    })
}

/// The rounds of a component's render, whatever makes its samples: `add(first, n, sums)` adds
/// samples `first..first + n` to every pixel's sums (same order as `c.pixels`). Rounds of 4
/// samples, then doubling; the convergence test from `min_spp` on; the caps between rounds.
pub fn render_rounds(
    c: &ComponentDef,
    threshold: &[f32],
    params: &ConvergenceParams,
    stop: &dyn Fn() -> bool,
    add: impl FnMut(u32, u32, &mut [PixelSums]),
) -> ComponentRender {
    let sums = vec![PixelSums::default(); c.pixels.len()];
    render_rounds_from(c, threshold, params, stop, sums, 0, None, add)
}

/// [`render_rounds`] continuing from `sums` that already hold samples `0..start` (a shared
/// light-tracing bank's batches): the first round tests those without adding any — after a
/// test of `earlier` (the same pixels' sums at an earlier sample count, so that banked samples
/// face the same consecutive-rounds rule as rendered ones) — then the rounds double as usual.
/// `start = 0` is [`render_rounds`].
#[allow(clippy::too_many_arguments)] // render_rounds' inputs plus the banked state
pub fn render_rounds_from(
    c: &ComponentDef,
    threshold: &[f32],
    params: &ConvergenceParams,
    stop: &dyn Fn() -> bool,
    mut sums: Vec<PixelSums>,
    start: u32,
    earlier: Option<(u32, Vec<PixelSums>)>,
    mut add: impl FnMut(u32, u32, &mut [PixelSums]),
) -> ComponentRender {
    let t0 = Instant::now();
    assert_eq!(sums.len(), c.pixels.len(), "one sum per pixel");
    // Per pixel, its share of the pooled variance (by the estimate, mean ≥ 1).
    let spread = pooled_spread(&c.estimate);
    debug_assert!(spread.as_ref().is_none_or(|w| w.len() == c.pixels.len()));
    // The fraction of the pixels under threshold.
    let test = |sums: &[PixelSums]| {
        let under = judged(sums, spread.as_deref(), params.pooled_variance)
            .zip(&c.pixels)
            .filter(|(v, i)| {
                let t = f64::from(threshold[**i as usize]);
                *v <= t * t
            })
            .count();
        under as f32 / sums.len().max(1) as f32
    };
    let (mut spp, mut rounds, mut stable) = (start, 0u32, 0u32);
    let mut caps = CapHits::default();
    let mut fraction = 0.0f32;
    let mut converged = false;
    if let Some((count, e)) = &earlier
        && *count >= params.min_spp
        && *count < start
    {
        rounds += 1;
        stable = u32::from(test(e) >= params.fraction);
    }
    let mut n = if start == 0 {
        4u32.min(params.max_spp.max(1))
    } else {
        0
    };
    loop {
        if n > 0 {
            add(spp, n, &mut sums);
            spp += n;
        }
        rounds += 1;
        if spp >= params.min_spp {
            fraction = test(&sums);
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
        n = n.min(samples_that_fit(
            t0.elapsed().as_secs_f64(),
            spp - start,
            params.max_seconds,
        ));
    }
    ComponentRender {
        sums,
        spp,
        rounds,
        seconds: t0.elapsed().as_secs_f64(),
        converged,
        fraction_converged: fraction,
        passing_rounds: stable,
        caps,
        light_part: None,
        gathered: None,
    }
}

/// Per pixel (order of `sums`), the variance of the mean the convergence test judges it by:
/// its own guarded variance of the mean, and with `pooled` at least its share (`spread`, by
/// the estimate) of the pooled per-sample variance / n.
fn judged<'a>(
    sums: &'a [PixelSums],
    spread: Option<&'a [f64]>,
    pooled: bool,
) -> impl Iterator<Item = f64> + 'a {
    let pooled = if pooled {
        pooled_sample_variance(sums)
    } else {
        0.0
    };
    sums.iter().enumerate().map(move |(k, s)| {
        let n = f64::from(s.stats.count.max(1));
        let share = spread.map_or(1.0, |w| w[k]);
        s.guarded_variance_of_mean().max(pooled * share / n)
    })
}

/// How many more samples fit in a render that has taken `elapsed` seconds for its first
/// `rendered` samples, before its time cap `max_seconds`, at the rate seen so far — at least
/// one, so that the cap, not a zero-sample round, ends the render. Doubling rounds alone
/// would overshoot the cap by up to the whole render's time (a round is as long as all before
/// it). Unbounded (`u32::MAX`) before any sample's time is known.
pub fn samples_that_fit(elapsed: f64, rendered: u32, max_seconds: f64) -> u32 {
    if rendered == 0 || !elapsed.is_finite() || elapsed <= 0.0 || !max_seconds.is_finite() {
        return u32::MAX;
    }
    let per_sample = elapsed / f64::from(rendered);
    let fit = ((max_seconds - elapsed) / per_sample).floor();
    if fit >= f64::from(u32::MAX) {
        u32::MAX
    } else {
        (fit as u32).max(1)
    }
}

/// The mean over `sums` of the pixels' sample variances (per sample): the variance a pixel of
/// the component shows on average, rare events included at their true frequency. Summed in
/// order, so it does not depend on the thread count.
pub fn pooled_sample_variance(sums: &[PixelSums]) -> f64 {
    if sums.is_empty() {
        return 0.0;
    }
    sums.iter().map(PixelSums::sample_variance).sum::<f64>() / sums.len() as f64
}

/// How the pooled variance is spread over a component's pixels, from the estimate's luminance
/// `e` at each: `e² / mean(e²)`, so that brighter pixels are expected to be noisier (Monte
/// Carlo noise grows with the value, and so does the threshold map), floored at 1/16 so that
/// no pixel the estimate finds dark is trusted on its own zeros. `None` (spread evenly) without
/// an estimate or when it is zero throughout.
pub fn pooled_spread(estimate: &[f32]) -> Option<Vec<f64>> {
    if estimate.is_empty() {
        return None;
    }
    let mean_sq =
        estimate.iter().map(|&e| f64::from(e).powi(2)).sum::<f64>() / estimate.len() as f64;
    if !(mean_sq > 0.0 && mean_sq.is_finite()) {
        return None;
    }
    Some(
        estimate
            .iter()
            .map(|&e| (f64::from(e).powi(2) / mean_sq).max(1.0 / 16.0))
            .collect(),
    )
}

/// The seam of a composite ([`Composite::seam_step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeamStep {
    /// Mean absolute luminance step across the rendered/approximated pairs.
    pub mean: f32,
    /// Mean over the pairs of |their cell's mean signed step| (the systematic part).
    pub offset: f32,
    /// Number of such 4-neighbour pairs (over all types).
    pub pairs: u64,
    pub blur: BlurMode,
}

impl BlurMode {
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Masked => "masked",
            Self::SeamFree => "seam-free",
        }
    }
}

/// What a blur reads: one type's layer before blurring — rendered values where `mask` is set,
/// the approximation elsewhere — with the cells that partition it.
pub struct BlurInput<'a> {
    pub raw: &'a [Vec3],
    pub cells: &'a [u32],
    /// Pixels that show rendered values.
    pub mask: &'a [bool],
    pub width: usize,
    pub height: usize,
    pub passes: usize,
}

/// A blur kernel: the composed layer of its input.
pub type BlurFn = fn(&BlurInput) -> Vec<Vec3>;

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

/// What one rendered component adds to its type's layer, per pixel of the component (in the
/// order of its pixels): the value (its share at border pixels shared with other components)
/// and the variance of that value. It lives on the component's entity; the Blur stage sums
/// the rendered components of a changed type into the [`Composite`].
#[derive(bevy_ecs::component::Component, Clone, Debug, Default, PartialEq)]
pub struct ComponentSamples {
    pub values: Vec<Vec3>,
    pub variance: Vec<f32>,
}

/// A type's blur partition: its `cells`, with the pixels no component of the type covers
/// (`needed` 0) split off each cell into a cell of their own. Those pixels stay approximated
/// for good; blurred together with the rendered pixels of their cell they would take on what
/// the components beside them rendered — at an emitter's edge, the emitter's radiance, spread
/// over the surface around it as a halo. No seam runs between them and their cell's covered
/// pixels either.
fn settled_apart(cells: &[u32], needed: &[u8]) -> Vec<u32> {
    let Some(&top) = cells.iter().max() else {
        return Vec::new();
    };
    let apart = top.saturating_add(1);
    cells
        .iter()
        .zip(needed)
        .map(|(&c, &n)| if n == 0 { c.saturating_add(apart) } else { c })
        .collect()
}

/// The image being built: per type the approximation and, summed from the rendered
/// components' [`ComponentSamples`], the rendered values, their variance and coverage.
#[derive(Clone, Debug)]
pub struct Composite {
    pub width: usize,
    pub height: usize,
    /// Per type: the approximation per pixel.
    pub approx: Vec<Vec<Vec3>>,
    /// Per type: the blur's partition — the approximation's cells, with the pixels no
    /// component of the type covers split off each cell into a cell of their own
    /// ([`settled_apart`]).
    pub cells: Vec<Vec<u32>>,
    /// Per type: components covering each pixel, and how many of them are rendered.
    needed: Vec<Vec<u8>>,
    covered: Vec<Vec<u8>>,
    /// Per type: sum of the rendered components' means and variances per pixel.
    rendered: Vec<Vec<Vec3>>,
    variance: Vec<Vec<f32>>,
    /// Per type: the composed (blurred) layer, recomputed when the type changed.
    layers: Vec<Option<Vec<Vec3>>>,
    /// Per type: whether the sums wait for a rebuild from the rendered components.
    stale: Vec<bool>,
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
            cells: cells
                .iter()
                .zip(&needed)
                .map(|(c, n)| settled_apart(c, n))
                .collect(),
            needed,
            covered: vec![vec![0; n]; types],
            rendered: vec![vec![Vec3::ZERO; n]; types],
            variance: vec![vec![0.0; n]; types],
            layers: vec![None; types],
            stale: vec![false; types],
            blur,
            blur_passes,
        }
    }

    /// What a rendered component adds to its type's layer. With `blend` (a time-constrained
    /// component out of time), each pixel mixes the render R and the approximation A by R's
    /// variance: `w = τ² / (τ² + σ²_R)` on R, τ the pixel's threshold (docs/method.md, Render), σ²_R the
    /// variance the convergence test judges the pixel by
    /// ([`ComponentRender::judged_variances`]): a pixel that has seen only zeros of a component
    /// lit by rare paths is not trusted on them.
    pub fn samples(
        &self,
        c: &ComponentDef,
        render: &ComponentRender,
        blend: Option<Blend<'_>>,
    ) -> ComponentSamples {
        let t = c.lpt;
        let judged = blend.map(|b| render.judged_variances(c, b.pooled_variance));
        let mut out = ComponentSamples::default();
        for (k, ((mean, raw), &i)) in render.pixel_values().into_iter().zip(&c.pixels).enumerate() {
            let i = i as usize;
            let mut v = mean;
            let mut var = if raw.is_finite() { raw } else { 0.0 };
            if let (Some(b), Some(judged)) = (blend, &judged) {
                let w = blend_weight(f64::from(b.threshold[i]), judged[k]);
                let own_share = 1.0 / f32::from(self.needed[t][i].max(1));
                v = v * w as f32 + self.approx[t][i] * (1.0 - w as f32) * own_share;
                var *= w * w;
            }
            out.values.push(v);
            out.variance.push(var as f32);
        }
        out
    }

    /// What a component whose values are known without noise (rendered from the photon map)
    /// adds: at shared border pixels, each component brings its share of the pixel's value.
    pub fn photon_samples(&self, c: &ComponentDef, values: &[Vec3]) -> ComponentSamples {
        let needed = &self.needed[c.lpt];
        ComponentSamples {
            values: values
                .iter()
                .zip(&c.pixels)
                .map(|(&v, &i)| v / f32::from(needed[i as usize].max(1)))
                .collect(),
            variance: vec![0.0; values.len()],
        }
    }

    /// Adds a rendered component's samples to its type's sums (the layer is recomposed): the
    /// kernel tests' way to build a composite without the pipeline, which sums the samples on
    /// the pixel entities and [`load`](Self::load)s them.
    #[cfg(test)]
    pub fn add(&mut self, c: &ComponentDef, samples: &ComponentSamples) {
        let t = c.lpt;
        for ((&v, &var), &i) in samples.values.iter().zip(&samples.variance).zip(&c.pixels) {
            let i = i as usize;
            self.rendered[t][i] += v;
            self.variance[t][i] += var;
            self.covered[t][i] = self.covered[t][i].saturating_add(1);
        }
        self.layers[t] = None;
    }

    /// Type `t`'s rendered components changed: its sums are stale until [`load`](Self::load).
    pub fn mark_changed(&mut self, t: usize) {
        self.stale[t] = true;
        self.layers[t] = None;
    }

    /// Whether type `t`'s sums wait for [`load`](Self::load).
    pub fn is_stale(&self, t: usize) -> bool {
        self.stale[t]
    }

    /// Type `t`'s sums, gathered per pixel (row-major) from the pixels' own sums over its
    /// rendered components ([`PixelLayers`](crate::model::PixelLayers)).
    pub fn load(&mut self, t: usize, pixels: impl IntoIterator<Item = (Vec3, f32, u8)>) {
        let n = self.width * self.height;
        let (rendered, (variance, covered)): (Vec<Vec3>, (Vec<f32>, Vec<u8>)) =
            pixels.into_iter().map(|(v, var, c)| (v, (var, c))).unzip();
        assert_eq!(rendered.len(), n, "one entry per pixel of the image");
        self.rendered[t] = rendered;
        self.variance[t] = variance;
        self.covered[t] = covered;
        self.layers[t] = None;
        self.stale[t] = false;
    }

    /// Type `t`'s per-pixel variance of the rendered parts (0 where nothing is rendered).
    pub fn rendered_variance(&self, t: usize) -> &[f32] {
        &self.variance[t]
    }

    /// Number of components (over all types) covering pixel `i`.
    pub fn components_at(&self, i: usize) -> usize {
        self.needed.iter().map(|n| usize::from(n[i])).sum()
    }

    /// Whether pixel `i` of type `t` shows rendered values.
    pub fn is_rendered(&self, t: usize, i: usize) -> bool {
        self.needed[t][i] > 0 && self.covered[t][i] >= self.needed[t][i]
    }

    fn layer(&self, t: usize, blur: BlurFn) -> Vec<Vec3> {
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
        blur(&BlurInput {
            raw: &raw,
            cells: &self.cells[t],
            mask: &mask,
            width: self.width,
            height: self.height,
            passes: self.blur_passes,
        })
    }

    /// Blurs the approximated pixels of every layer that changed since it was last composed
    /// (the pipeline's Blur stage; every reader of the image runs after it).
    /// `blur` is the kernel of [`Composite::blur`] (the pipeline looks it up in
    /// `systems::blurs`).
    pub fn compose(&mut self, blur: BlurFn) {
        assert!(
            !self.stale.iter().any(|&s| s),
            "a type's sums are rebuilt from its components before it is composed"
        );
        for t in 0..self.approx.len() {
            if self.layers[t].is_none() {
                self.layers[t] = Some(self.layer(t, blur));
            }
        }
    }

    /// Whether every layer is composed ([`compose`](Self::compose) ran since the last change).
    pub fn is_composed(&self) -> bool {
        self.layers.iter().all(Option::is_some)
    }

    /// Type `t`'s composed (blurred) layer. Needs [`compose`](Self::compose) after the last
    /// change.
    pub fn composed(&self, t: usize) -> &[Vec3] {
        self.layers[t]
            .as_deref()
            .expect("the composite is read after the Blur stage composed it")
    }

    /// The composed image (sum over types) and the variance of each pixel's rendered part.
    /// Needs [`compose`](Self::compose) after the last change.
    pub fn image(&self) -> (Vec<Vec3>, Vec<f32>) {
        let n = self.width * self.height;
        let mut rgb = vec![Vec3::ZERO; n];
        let mut var = vec![0.0f32; n];
        for t in 0..self.approx.len() {
            let layer = self.composed(t);
            for i in 0..n {
                rgb[i] += layer[i];
                if self.is_rendered(t, i) {
                    var[i] += self.variance[t][i];
                }
            }
        }
        (rgb, var)
    }

    /// Changes how approximated pixels are blurred (every layer is recomposed).
    pub fn set_blur(&mut self, blur: BlurMode) {
        if blur != self.blur {
            self.blur = blur;
            self.layers.iter_mut().for_each(|l| *l = None);
        }
    }

    /// The seam between the rendered and the approximated parts (docs/method.md, Components): per type, the
    /// luminance step of its composed layer across 4-neighbour pairs of one approximation cell
    /// where one pixel shows rendered values and the other the approximation
    /// ([`crate::method::blur::seam_sums`]), pooled over the types: the mean absolute step, and the
    /// mean per-cell offset (signed steps averaged per (type, cell), so the rendered pixels'
    /// noise cancels). Only pixels some component covers count (the others are approximated
    /// for good). `None` when there is no such pair (nothing or everything rendered, or
    /// components that are whole cells, as in VC).
    /// Needs [`compose`](Self::compose) after the last change.
    pub fn seam_step(&self) -> Option<SeamStep> {
        let n = self.width * self.height;
        let (mut abs, mut offset, mut pairs) = (0.0f64, 0.0f64, 0u64);
        for t in 0..self.approx.len() {
            let mask: Vec<bool> = (0..n).map(|i| self.is_rendered(t, i)).collect();
            if !mask.iter().any(|&m| m) {
                continue;
            }
            let layer = self.composed(t);
            // Pixels no component covers are a cell of their own (the blur's partition): no
            // pair between them and rendered pixels counts.
            let s = crate::method::blur::seam_sums(
                layer,
                &mask,
                &self.cells[t],
                self.width,
                self.height,
            );
            abs += s.abs_sum;
            offset += s.offset() * s.pairs as f64;
            pairs += s.pairs;
        }
        (pairs > 0).then(|| SeamStep {
            mean: (abs / pairs as f64) as f32,
            offset: (offset / pairs as f64) as f32,
            pairs,
            blur: self.blur,
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_weight_known_answers() {
        // σ = 0: all weight on the render; σ = τ: half; σ → ∞: none.
        assert_eq!(blend_weight(0.1, 0.0), 1.0);
        assert_eq!(blend_weight(0.1, 0.01), 0.5);
        assert_eq!(blend_weight(2.0, 4.0), 0.5);
        assert!(blend_weight(0.1, 1e12) < 1e-13);
        assert_eq!(blend_weight(0.1, f64::INFINITY), 0.0);
        assert_eq!(blend_weight(0.1, f64::NAN), 0.0);
        // σ = 3τ: τ²/(τ² + 9τ²) = 1/10.
        assert!((blend_weight(0.5, 9.0 * 0.25) - 0.1).abs() < 1e-15);
        // Nothing to go by: keep the render.
        assert_eq!(blend_weight(0.0, 0.0), 1.0);
        assert_eq!(blend_weight(0.0, 1.0), 0.0);
    }

    /// One pixel whose samples are grey `m ± d` alternately, `n` of them.
    fn sums(m: f32, d: f32, n: u32) -> PixelSums {
        let mut s = PixelSums::default();
        for k in 0..n {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            s.add(Vec3::splat(m + sign * d));
        }
        s
    }

    /// A 16-spp render of `sums` that did not converge, stopped by `caps`.
    fn unconverged_render(sums: Vec<PixelSums>, caps: CapHits) -> ComponentRender {
        ComponentRender {
            sums,
            spp: 16,
            rounds: 3,
            seconds: 1.0,
            converged: false,
            fraction_converged: 0.0,
            passing_rounds: 0,
            caps,
            light_part: None,
            gathered: None,
        }
    }

    /// The composite of one 1×1 type with approximation `a` after adding a render whose
    /// single pixel has samples `m ± d` (16 of them), stopped by `caps`, blended with threshold
    /// `tau` when given (the time-constrained strategy) and taken as is otherwise.
    fn composed(a: f32, m: f32, d: f32, caps: CapHits, tau: Option<f32>) -> (f32, f32) {
        let def = ComponentDef {
            lpt: 0,
            object: None,
            pixels: vec![0],
            mean: Vec3::splat(a),
            energy: 1.0,
            estimate: Vec::new(),
        };
        let mut comp = Composite::new(
            1,
            1,
            vec![vec![Vec3::splat(a)]],
            vec![vec![0]],
            std::slice::from_ref(&def),
            BlurMode::None,
            0,
        );
        let render = unconverged_render(vec![sums(m, d, 16)], caps);
        let blend = tau.as_ref().map(|t| Blend {
            threshold: std::slice::from_ref(t),
            pooled_variance: true,
        });
        let samples = comp.samples(&def, &render, blend);
        comp.add(&def, &samples);
        comp.compose(|b| b.raw.to_vec());
        let (img, var) = comp.image();
        (img[0].x, var[0])
    }

    /// [`composed`] for a component out of its time budget, blended with threshold `tau`.
    fn blended(a: f32, m: f32, d: f32, tau: f32) -> (f32, f32) {
        let caps = CapHits {
            time: true,
            ..Default::default()
        };
        composed(a, m, d, caps, Some(tau))
    }

    #[test]
    fn the_time_constrained_blend_moves_from_the_render_to_the_approximation_with_its_variance() {
        let (a, m) = (2.0f32, 6.0f32);
        // σ = 0 (all samples equal): the rendered value, with no variance.
        let (v, var) = blended(a, m, 0.0, 0.1);
        assert_eq!((v, var), (m, 0.0));
        // σ = τ: the midpoint, the variance of the mean scaled by w² = ¼. σ is the variance
        // the convergence test judges (guarded: the sample variance plus two standard
        // deviations of it); samples m ± d, n = 16: the unbiased sample variance is d²·16/15,
        // the variance of the mean d²/15.
        let d = 0.3f32;
        let var_of_mean = sums(m, d, 16).variance_of_mean();
        let expected = f64::from(d) * f64::from(d) / 15.0;
        assert!(
            (var_of_mean - expected).abs() < 1e-4 * expected,
            "{var_of_mean} vs {expected}"
        );
        let guarded = sums(m, d, 16).guarded_variance_of_mean();
        assert!(guarded >= var_of_mean);
        let sigma = guarded.sqrt() as f32;
        let (v, var) = blended(a, m, d, sigma);
        assert!((v - 0.5 * (a + m)).abs() < 1e-4, "{v}");
        assert!((var - 0.25 * var_of_mean as f32).abs() < 1e-6, "{var}");
        // σ ≫ τ: the approximation.
        let (v, _) = blended(a, m, 1e4, 1e-3);
        assert!((v - a).abs() < 1e-3, "{v}");
        // Without the blend the render is taken as is, whatever its variance.
        let (v, _) = composed(a, m, 1e4, CapHits::default(), None);
        assert!((v - m).abs() < 1e-2);
    }

    /// The time-constrained blend judges the render's variance as the convergence test does:
    /// in a component lit by rare bright paths, a pixel that has seen only zeros (σ² = 0 on its
    /// own) keeps its approximation by the pooled variance, instead of being replaced by its
    /// zeros — which darkened a 102,457-px two-rooms component cut at 5 spp (HDR-FLIP 0.25 →
    /// 0.35 at the end of a 40 s run).
    #[test]
    fn a_pixel_that_saw_only_zeros_is_blended_by_the_pooled_variance() {
        let a = 0.5f32;
        let def = ComponentDef {
            lpt: 0,
            object: None,
            pixels: vec![0, 1],
            mean: Vec3::splat(a),
            energy: 1.0,
            estimate: Vec::new(),
        };
        // Pixel 0: 15 zeros and one 8 (mean 0.5, sample variance 4); pixel 1: 16 zeros.
        let mut lit = PixelSums::default();
        for k in 0..16 {
            lit.add(Vec3::splat(if k == 7 { 8.0 } else { 0.0 }));
        }
        let mut dark = PixelSums::default();
        for _ in 0..16 {
            dark.add(Vec3::ZERO);
        }
        let caps = CapHits {
            time: true,
            ..Default::default()
        };
        let render = unconverged_render(vec![lit, dark], caps);
        let tau = [0.05f32, 0.05];
        let dark_value = |pooled_variance| {
            let mut comp = Composite::new(
                2,
                1,
                vec![vec![Vec3::splat(a); 2]],
                vec![vec![0, 1]],
                std::slice::from_ref(&def),
                BlurMode::None,
                0,
            );
            let blend = Blend {
                threshold: &tau,
                pooled_variance,
            };
            let samples = comp.samples(&def, &render, Some(blend));
            comp.add(&def, &samples);
            comp.compose(|b| b.raw.to_vec());
            comp.image().0[1].x
        };
        // Pooled: 2 (the mean of 4 and 0) / 16 samples → w = 0.0025 / 0.1275.
        let w = 0.0025 / (0.0025 + 2.0 / 16.0);
        assert!(
            (dark_value(true) - (1.0 - w) * a).abs() < 1e-4,
            "{}",
            dark_value(true)
        );
        // Judged on its own zeros, the pixel takes them.
        assert_eq!(dark_value(false), 0.0);
    }

    #[test]
    fn status_names_are_unambiguous() {
        let caps = |samples, time, interrupted| CapHits {
            samples,
            time,
            interrupted,
        };
        assert_eq!(
            ComponentStatus::of(true, caps(false, false, false)).name(),
            "converged"
        );
        assert_eq!(
            ComponentStatus::of(false, caps(true, false, false)).name(),
            "capped-spp"
        );
        assert_eq!(
            ComponentStatus::of(false, caps(false, true, false)).name(),
            "capped-time"
        );
        assert_eq!(
            ComponentStatus::of(false, caps(true, false, true)).name(),
            "interrupted"
        );
        let all = [
            ComponentStatus::Converged,
            ComponentStatus::CappedSpp,
            ComponentStatus::CappedTime,
            ComponentStatus::Interrupted,
            ComponentStatus::PhotonMap,
        ];
        let mut names: Vec<&str> = all.iter().map(|s| s.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), all.len());
        assert!(
            ComponentStatus::Converged.is_finished() && ComponentStatus::PhotonMap.is_finished()
        );
        assert!(
            !ComponentStatus::CappedSpp.is_finished() && !ComponentStatus::CappedTime.is_finished()
        );
    }

    #[test]
    fn the_seam_step_counts_rendered_and_approximated_pairs_inside_a_cell() {
        // 5×1, one cell, two components of one type: pixels {0, 1} and {2, 3}; pixel 4 has
        // no component (approximated for good).
        let defs: Vec<ComponentDef> = [[0u32, 1], [2, 3]]
            .iter()
            .map(|p| ComponentDef {
                lpt: 0,
                object: None,
                pixels: p.to_vec(),
                mean: Vec3::ONE,
                energy: 1.0,
                estimate: Vec::new(),
            })
            .collect();
        let mut comp = Composite::new(
            5,
            1,
            vec![vec![Vec3::ONE; 5]],
            vec![vec![0; 5]],
            &defs,
            BlurMode::None,
            0,
        );
        assert_eq!(comp.seam_step(), None, "nothing rendered");
        let s0 = comp.photon_samples(&defs[0], &[Vec3::splat(3.0); 2]);
        comp.add(&defs[0], &s0);
        comp.compose(|b| b.raw.to_vec());
        let s = comp.seam_step().unwrap();
        // One pair (1, 2): |3 − 1|.
        assert_eq!(
            (s.mean, s.offset, s.pairs, s.blur),
            (2.0, 2.0, 1, BlurMode::None)
        );
        let s1 = comp.photon_samples(&defs[1], &[Vec3::splat(3.0); 2]);
        comp.add(&defs[1], &s1);
        comp.compose(|b| b.raw.to_vec());
        assert_eq!(
            comp.seam_step(),
            None,
            "everything covered is rendered: (3, 4) is no seam"
        );
    }

    /// An emitter's edge (the om/vb+ab halo): one cell of 16×16 pixels, one component of
    /// one type covering its left 3 columns and rendered at radiance 80 there; the rest
    /// of the cell no component covers, approximated at 0.25 for good. Whatever the blur,
    /// the uncovered pixels keep their approximation exactly, and nothing of the 80 reaches
    /// them.
    #[test]
    fn pixels_no_component_covers_keep_their_approximation_beside_a_rendered_emitter() {
        let (w, h) = (16usize, 16usize);
        let edge: Vec<u32> = (0..h)
            .flat_map(|y| (0..3).map(move |x| (y * w + x) as u32))
            .collect();
        let def = ComponentDef {
            lpt: 0,
            object: None,
            pixels: edge.clone(),
            mean: Vec3::splat(80.0),
            energy: 1.0,
            estimate: Vec::new(),
        };
        use crate::method::blur::{SeamFreeParams, masked_partitioned_blur, seam_free_blur};
        let masked: BlurFn =
            |b| masked_partitioned_blur(b.raw, b.cells, b.mask, b.width, b.height, b.passes);
        let seam_free: BlurFn = |b| {
            let params = SeamFreeParams {
                passes: b.passes,
                ..Default::default()
            };
            seam_free_blur(b.raw, b.cells, b.mask, b.width, b.height, &params)
        };
        for (blur, kernel) in [(BlurMode::Masked, masked), (BlurMode::SeamFree, seam_free)] {
            let mut comp = Composite::new(
                w,
                h,
                vec![vec![Vec3::splat(0.25); w * h]],
                vec![vec![0; w * h]],
                std::slice::from_ref(&def),
                blur,
                20,
            );
            let samples = comp.photon_samples(&def, &vec![Vec3::splat(80.0); edge.len()]);
            comp.add(&def, &samples);
            comp.compose(kernel);
            let layer = comp.composed(0);
            for (i, v) in layer.iter().enumerate() {
                let want = if i % w < 3 { 80.0 } else { 0.25 };
                assert_eq!(*v, Vec3::splat(want), "{blur:?}: pixel {i}");
            }
        }
    }
}
