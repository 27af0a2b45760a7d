//! What a run tells whoever watches it (the progress bar of `glimpse render`): when its clock
//! started, which stage of the analysis it is in, the components it formed, the component it
//! is rendering and every pass it finished. The pipeline sends these [`ProgressEvent`]s to the
//! job's [`ProgressSink`]; nothing in the render reads anything back, so a run with a sink
//! renders the same images as one without.

use std::{
    sync::Arc,
    time::{Duration, Instant},
};

use bevy_ecs::prelude::*;

use super::{StopReason, stages::PipelineSystems};

/// A component as the progress bar needs it: its id, light path type and size.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentInfo {
    pub id: u32,
    /// Index of its light path type.
    pub lpt: usize,
    /// The type's name (`caustic`, `direct`, …).
    pub lpt_name: String,
    pub pixels: usize,
}

/// The end of a pass.
#[derive(Clone, Debug, PartialEq)]
pub struct PassReport {
    /// Passes done: `pt` rounds of samples, incremental components rendered.
    pub pass: u32,
    /// Samples per pixel: `pt` of the whole image; incremental the most any component took.
    pub spp: u32,
    /// The run's time so far ([`crate::model::Progress::elapsed`]).
    pub elapsed: Duration,
    /// Time left out of `elapsed` so far (measuring against `--reference`, `--tev`).
    pub excluded: Duration,
    /// Why the run stops, once it does.
    pub stop: Option<StopReason>,
}

/// What the pipeline reports as it runs.
#[derive(Clone, Debug, PartialEq)]
pub enum ProgressEvent {
    /// The run's clock started: its elapsed time counts from `started`, less what it leaves
    /// out (reported with every pass). The incremental methods start it before the analysis,
    /// `pt` after the pixels are spawned.
    Clock { started: Instant },
    /// A stage of the startup schedule begins: the analysis, the components, their
    /// approximation and step 0 (only in runs that shoot photons).
    Stage(PipelineSystems),
    /// The incremental methods formed their components (in id order); `cap_seconds` is the
    /// most one may take (`--max-seconds`).
    Formed {
        components: Vec<ComponentInfo>,
        cap_seconds: f64,
    },
    /// Component number `step` (1-based, in rendering order) starts rendering.
    Component { step: u32, info: ComponentInfo },
    /// Component `id` is rendered: in `seconds`, of them `light_seconds` light tracing
    /// (`light_traced`: light traced at all — the run's light tracing is shared, the batches
    /// the first such component traces serve the later ones).
    Rendered {
        id: u32,
        seconds: f64,
        light_seconds: f64,
        light_traced: bool,
    },
    /// A pass ended.
    Pass(PassReport),
}

/// Where a run's [`ProgressEvent`]s go (a job's `progress`). Called on the render's threads
/// (the pipeline's systems, the driver between passes), so it must be quick: record and
/// return.
#[derive(Resource, Clone)]
pub struct ProgressSink(pub Arc<dyn Fn(&ProgressEvent) + Send + Sync>);

impl ProgressSink {
    pub fn new(f: impl Fn(&ProgressEvent) + Send + Sync + 'static) -> Self {
        Self(Arc::new(f))
    }

    pub fn send(&self, event: &ProgressEvent) {
        (self.0)(event)
    }
}

impl std::fmt::Debug for ProgressSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("ProgressSink")
    }
}

impl PipelineSystems {
    /// What the run is doing in this stage, as the progress bar says it.
    pub fn doing(self) -> &'static str {
        match self {
            Self::Prepare => "preparing the pixels",
            Self::ShootPhotons => "analysis: shooting photons",
            Self::Estimate => "analysis: estimating the light path types per pixel",
            Self::Segment => "analysis: segmenting",
            Self::MeanShift => "analysis: segmenting (mean shift)",
            Self::Connect => "analysis: segmenting (connecting regions)",
            Self::Merge => "analysis: segmenting (merging regions)",
            Self::Boundaries => "analysis: segmenting (refining boundaries)",
            Self::Round => "analysis: segmenting (rounding)",
            Self::Refine => "analysis: segmenting (refining by geometry)",
            Self::Components => "forming the components",
            Self::Approximate => "approximating the components",
            Self::Prioritise => "prioritising the components",
            Self::Render => "rendering",
            Self::Blur => "composing the image",
            Self::Output => "writing the image",
        }
    }
}
