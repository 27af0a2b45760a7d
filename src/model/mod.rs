//! The ECS data model: components (on pixel entities) and resources shared by the systems.

use std::{
    path::PathBuf,
    sync::{
        Arc,
        atomic::{AtomicBool, Ordering},
    },
    time::{Duration, Instant},
};

pub mod progress;
pub mod stages;

use bevy_ecs::prelude::*;
use glam::Vec3;

use crate::{
    render::accel::Accel, render::camera::RasterCamera, render::integrator::PathParams,
    render::lights::Lights, scene::Scene,
};

/// A pixel of the image. Pixels are entities so later stages can hang estimates, segment ids
/// and sample statistics on them.
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pixel {
    pub x: u32,
    pub y: u32,
}

/// The scene being rendered and what is derived from it once.
#[derive(Resource, Clone)]
pub struct SceneData {
    pub scene: Arc<Scene>,
    pub accel: Arc<Accel>,
    pub lights: Arc<Lights>,
}

impl SceneData {
    /// What photon shooting reads: the prepared scene and the light path types.
    pub fn photon_context<'a>(
        &'a self,
        lpt: &'a crate::analysis::lpt::LptSet,
    ) -> crate::analysis::photon::PhotonContext<'a> {
        crate::analysis::photon::PhotonContext {
            scene: &self.scene,
            accel: &self.accel,
            lights: &self.lights,
            lpt,
        }
    }
}

/// The image being produced.
#[derive(Resource, Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub camera: RasterCamera,
}

impl Film {
    pub fn pixel_count(&self) -> usize {
        (self.width * self.height) as usize
    }
}

/// The rendering method (`--method`): `pt`, or an incremental preset `om`, `vb`, `vc`, each
/// optionally `+ab` (the adaptive grid estimate).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Progressive unidirectional path tracing (the reference).
    Pt,
    /// Component-by-component incremental rendering (docs/method.md, Components table).
    Incremental(Preset),
}

/// The incremental presets of docs/method.md, Components (thesis Table 6.1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Preset {
    pub kind: PresetKind,
    /// `+ab`: the adaptive grid estimate.
    pub adaptive: bool,
}

/// Which components, approximation and priorities a preset uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PresetKind {
    /// DD05: geometric components and approximation, priorities against the rectangular pyramid.
    Om,
    /// Geometric components, photon-segment approximation, priorities against the photon segments.
    Vb,
    /// Photon-segment components and approximation, mean-luminance priorities.
    Vc,
}

impl Method {
    /// The default of `glimpse render`: incremental `vc+ab`.
    pub const DEFAULT: Method = Method::Incremental(Preset {
        kind: PresetKind::Vc,
        adaptive: true,
    });

    pub fn name(self) -> String {
        match self {
            Method::Pt => "pt".into(),
            Method::Incremental(p) => {
                let k = match p.kind {
                    PresetKind::Om => "om",
                    PresetKind::Vb => "vb",
                    PresetKind::Vc => "vc",
                };
                if p.adaptive {
                    format!("{k}+ab")
                } else {
                    k.into()
                }
            }
        }
    }

    pub fn is_incremental(self) -> bool {
        matches!(self, Method::Incremental(_))
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let lower = s.trim().to_ascii_lowercase();
        let (base, adaptive) = match lower.strip_suffix("+ab") {
            Some(b) => (b, true),
            None => (lower.as_str(), false),
        };
        let kind = match base {
            "pt" if !adaptive => return Ok(Method::Pt),
            "om" => PresetKind::Om,
            "vb" => PresetKind::Vb,
            "vc" => PresetKind::Vc,
            _ => {
                return Err(format!(
                    "unknown method '{s}': use pt, om, vb or vc, the last three optionally with +ab (e.g. vc+ab)"
                ));
            }
        };
        Ok(Method::Incremental(Preset { kind, adaptive }))
    }
}

/// When to stop and when to write intermediates.
#[derive(Resource, Clone, Debug)]
pub struct RenderSettings {
    pub method: Method,
    /// Stop after this many samples per pixel.
    pub spp: u32,
    /// Stop after this much wall time (checked between passes).
    pub time_limit: Option<Duration>,
    /// Write an intermediate every this many seconds instead of at doubling sample counts.
    pub every: Option<Duration>,
    pub seed: u64,
    pub path: PathParams,
}

impl RenderSettings {
    /// `method` to `spp` samples per pixel (for `pt`) with `seed`: no time limit, intermediates
    /// at doubling sample counts, default path depth.
    pub fn new(method: Method, spp: u32, seed: u64) -> Self {
        Self {
            method,
            spp,
            time_limit: None,
            every: None,
            seed,
            path: PathParams::default(),
        }
    }
}

/// Why rendering stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    SampleCount,
    TimeLimit,
    Interrupted,
    /// Incremental rendering: every component rendered.
    AllComponents,
}

impl StopReason {
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::SampleCount => "reached the sample count",
            StopReason::TimeLimit => "reached the time limit",
            StopReason::Interrupted => "interrupted",
            StopReason::AllComponents => "rendered every component",
        }
    }
}

/// Progress of the progressive render.
#[derive(Resource, Debug)]
pub struct Progress {
    pub started: Instant,
    /// Passes completed.
    pub pass: u32,
    /// Samples per pixel completed.
    pub spp_done: u32,
    /// Samples per pixel the pass being run adds.
    pub pass_spp: u32,
    pub stop: Option<StopReason>,
    /// Time spent measuring images against a reference (`--reference`) and streaming them to
    /// the live view (`--tev`), left out of [`Progress::elapsed`] so neither changes the
    /// logged times or `--time`.
    pub excluded: Duration,
}

impl Progress {
    pub fn new() -> Self {
        Self {
            started: Instant::now(),
            pass: 0,
            spp_done: 0,
            pass_spp: 0,
            stop: None,
            excluded: Duration::ZERO,
        }
    }
    /// Rendering time so far: wall time since the start less the time spent measuring.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed().saturating_sub(self.excluded)
    }
}

impl Default for Progress {
    fn default() -> Self {
        Self::new()
    }
}

/// Set from the Ctrl-C handler; the render stops after the current pass.
#[derive(Resource, Clone, Default)]
pub struct Interrupt(pub Arc<AtomicBool>);

impl Interrupt {
    pub fn is_set(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// Where and when images are written.
#[derive(Resource, Clone, Debug)]
pub struct OutputPlan {
    /// Final EXR path; the PNG, CSV log and intermediates sit beside it.
    pub final_exr: PathBuf,
    /// Next sample count at which an intermediate is written (doubling schedule).
    pub next_spp: u32,
    /// Next elapsed time at which an intermediate is written (`--every`).
    pub next_time: Option<Duration>,
    /// Intermediates written so far.
    pub step: u32,
    /// Rows of the CSV log.
    pub log: Vec<LogRow>,
    /// Write intermediates at all.
    pub intermediates: bool,
    /// The final image's logged time and error against the reference (the log's `final` row).
    pub final_row: (f64, crate::evaluation::metrics::ImageError),
    /// How the PNGs show the radiance (`--exposure`, `--tone-map`); the EXRs stay linear.
    pub display: crate::image::Display,
}

/// One row of the CSV log.
#[derive(Clone, Debug)]
pub struct LogRow {
    pub step: u32,
    pub pass: u32,
    pub spp: u32,
    pub seconds: f64,
    pub file: String,
    /// Incremental rendering: the component this step rendered (empty for `pt`).
    pub component: String,
    /// Error against the reference (`--reference`; empty fields without one).
    pub error: crate::evaluation::metrics::ImageError,
}

impl OutputPlan {
    pub fn new(final_exr: PathBuf, every: Option<Duration>, intermediates: bool) -> Self {
        Self {
            final_exr,
            next_spp: 1,
            next_time: every,
            step: 0,
            log: Vec::new(),
            intermediates,
            final_row: Default::default(),
            display: Default::default(),
        }
    }

    /// `<dir>/<stem>.<ext>` beside the final image.
    pub fn sibling(&self, ext: &str) -> PathBuf {
        self.final_exr.with_extension(ext)
    }

    /// `<stem>.<step:04>.<ext>`.
    pub fn step_path(&self, step: u32, ext: &str) -> PathBuf {
        self.final_exr.with_extension(format!("{step:04}.{ext}"))
    }
}

/// Counters reported with `--stats`.
#[derive(Resource, Clone, Debug, Default)]
pub struct RenderCounters {
    pub samples: u64,
    pub invalid_samples: u64,
}

/// The light path types of the run (docs/method.md, light path types): photons carry states of its automaton, the
/// estimate and the per-type path-tracer output are indexed by its types.
#[derive(Resource, Clone)]
pub struct LptTypes(pub Arc<crate::analysis::lpt::LptSet>);

/// Photon-map parameters (`--photons`, `--k`, `--radius`). Present only when a run needs the
/// photon map: its absence leaves photon shooting and the estimate out.
#[derive(Resource, Clone, Copy, Debug)]
pub struct PhotonSettings {
    /// Stored D/G photons.
    pub photons: usize,
    /// Photons gathered per estimate.
    pub k: usize,
    /// Maximum gather radius (world units).
    pub radius: f32,
    pub seed: u64,
}

impl PhotonSettings {
    /// Default number of stored photons (thesis §5.1).
    pub const DEFAULT_PHOTONS: usize = 160_000;
    /// Default photons per estimate (thesis §5.1).
    pub const DEFAULT_K: usize = 160;
    /// Default maximum radius as a fraction of the scene's bounding-box diagonal. With k = 160
    /// the k-th photon is usually much closer; the maximum matters only where photons are
    /// sparse, and there a radius of 5% of the scene keeps the blur local.
    pub const DEFAULT_RADIUS_FRACTION: f32 = 0.05;

    /// The defaults for `scene`.
    pub fn for_scene(scene: &Scene, seed: u64) -> Self {
        Self {
            photons: Self::DEFAULT_PHOTONS,
            k: Self::DEFAULT_K,
            radius: Self::default_radius(scene),
            seed,
        }
    }

    /// `DEFAULT_RADIUS_FRACTION` × the bounding-box diagonal (1 if the scene is degenerate).
    pub fn default_radius(scene: &Scene) -> f32 {
        let d = scene.diagonal();
        if d.is_finite() && d > 0.0 {
            Self::DEFAULT_RADIUS_FRACTION * d
        } else {
            1.0
        }
    }
}

/// Marker resource: the path tracer classifies its contributions by light path type
/// ([`LptTypes`]) into per-pixel [`LptStats`], written as `lpt.<name>.R/G/B` layers.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct LptOutput;

/// Marker resource: an incremental render writes its composite's per-type layers (each type's
/// rendered components where rendered, its blurred approximation elsewhere; they sum to the
/// image) as `lpt.<name>.R/G/B` in the final EXR.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct CompositeLptOutput;

/// The incremental methods' per-pixel sums over the rendered components, per light path type
/// (index = type of [`LptTypes`]): what the rendered components covering the pixel add (their
/// samples' value, its variance) and how many of them there are. The Blur stage sums a type
/// anew from its components' samples whenever one of them was rendered, and composes the
/// image from these sums.
#[derive(Component, Clone, Debug, Default)]
pub struct PixelLayers {
    pub rendered: Vec<Vec3>,
    pub variance: Vec<f32>,
    pub covered: Vec<u8>,
}

impl PixelLayers {
    pub fn new(types: usize) -> Self {
        Self {
            rendered: vec![Vec3::ZERO; types],
            variance: vec![0.0; types],
            covered: vec![0; types],
        }
    }

    /// Forgets type `t`'s rendered components.
    pub fn reset(&mut self, t: usize) {
        self.rendered[t] = Vec3::ZERO;
        self.variance[t] = 0.0;
        self.covered[t] = 0;
    }

    /// Adds one rendered component's value and variance at this pixel to type `t`.
    #[inline]
    pub fn add(&mut self, t: usize, value: Vec3, variance: f32) {
        self.rendered[t] += value;
        self.variance[t] += variance;
        self.covered[t] = self.covered[t].saturating_add(1);
    }
}

/// Per-pixel sums of the path tracer's samples split by light path type (index = type of
/// [`LptTypes`]); divided by [`SampleStats::count`] they are the per-type means, and their sum
/// over types is the pixel's mean.
#[derive(Component, Clone, Debug, Default)]
pub struct LptStats {
    pub sums: Vec<[f64; 3]>,
}

impl LptStats {
    pub fn new(types: usize) -> Self {
        Self {
            sums: vec![[0.0; 3]; types],
        }
    }

    /// Adds one sample's per-type values.
    #[inline]
    pub fn add(&mut self, per_type: &[Vec3]) {
        for (s, v) in self.sums.iter_mut().zip(per_type) {
            for c in 0..3 {
                s[c] += v[c] as f64;
            }
        }
    }

    /// Mean of type `t` over `count` samples.
    pub fn mean(&self, t: usize, count: u32) -> Vec3 {
        if count == 0 {
            return Vec3::ZERO;
        }
        let n = count as f64;
        let s = self.sums[t];
        Vec3::new((s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32)
    }
}

/// How the per-pixel estimate is computed (`--estimate`).
#[derive(Resource, Clone, Copy, Debug, PartialEq, Default)]
pub enum EstimateMethod {
    /// Every pixel from the photon map.
    #[default]
    Full,
    /// The adaptive grid (docs/method.md, Estimate AB): corners estimated, smooth rectangles interpolated.
    Adaptive(crate::analysis::adaptive::GridParams),
}

/// A geometric segment (docs/method.md, Segment, thesis §3.3.2): the pixels whose primary hit is on `object`
/// (`None`: the pixels that see nothing), grown by one pixel (4-neighbours), so pixels on a
/// border belong to the segments on both sides.
#[derive(Component, Clone, Debug, PartialEq, Eq)]
pub struct Segment {
    pub object: Option<u32>,
    /// Row-major pixel indices, ascending.
    pub pixels: Vec<u32>,
}

/// The object of a pixel's primary hit through its centre (`None`: background).
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PrimaryObject(pub Option<u32>);

/// The photon segmentation's method and parameters (`--segment`, `--hs`, `--hr`, …). Absent:
/// [`Segmenter::default`](crate::segment::Segmenter::default), mean shift with the `glimpse()`
/// preset.
#[derive(Resource, Clone, Copy, Debug, PartialEq, Default)]
pub struct SegmentSettings(pub crate::segment::Segmenter);

/// A photon segment (docs/method.md, Segment, thesis §5.3–§5.7, §6.1): one region of the segmentation of light
/// path type `lpt`'s relative contribution Y_lpt / ΣY. The segments of one type partition the
/// image; a type whose estimate is zero at every pixel has no segments.
#[derive(Component, Clone, Debug, PartialEq)]
pub struct LptSegment {
    /// Index of the light path type in [`LptTypes`].
    pub lpt: usize,
    /// Row-major pixel indices, ascending.
    pub pixels: Vec<u32>,
    /// Pixel count (`pixels.len()`).
    pub area: usize,
    /// Mean radiance (RGB) of the type over the segment's pixels.
    pub mean: Vec3,
}
