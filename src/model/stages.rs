//! The stages of the method and the schedules that run them: the pipeline's vocabulary, which
//! every system names and [`crate::pipeline`] assembles.

use bevy_ecs::{prelude::*, schedule::ScheduleLabel};

/// The stages of the method, in order. Set enums end in `Systems` (bevy's convention). Every
/// schedule runs its systems in this chain; each stage is a row of the timing table.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PipelineSystems {
    /// Creates the per-pixel entities.
    Prepare,
    /// Shoots photons: photon entities and the photon map (docs/method.md, ShootPhotons).
    ShootPhotons,
    /// The per-pixel, per-light-path-type estimate from the photon map (docs/method.md, Estimate).
    Estimate,
    /// The geometric segmentation, the per-type images the photon segmentation works on, the
    /// segmenters other than mean shift, DD05's finer pyramid (docs/method.md, Segment).
    Segment,
    /// Mean-shift filtering of every type's relative contribution (§5.5).
    MeanShift,
    /// Connected regions of close modes (§5.5).
    Connect,
    /// Merging: fusion of neighbouring regions and pruning of small ones (§5.6).
    Merge,
    /// Boundary refinement, when the segmenter's parameters ask for it.
    Boundaries,
    /// Rounding (§5.7).
    Round,
    /// Refinement by the geometric segmentation; the photon segments are spawned.
    Refine,
    /// Forms the components (docs/method.md, Components).
    Components,
    /// The components' approximations and the composite image they start (§3.5, §6.3).
    Approximate,
    /// Gives every component a [`Priority`](crate::systems::components::Priority); a user's priority
    /// is one more system in this set.
    Prioritise,
    /// Adds samples to pixels.
    Render,
    /// Composes the image: blurs the approximated pixels of every changed layer (§6.4.2), and
    /// at the end measures the seam and adds the light-traced part.
    Blur,
    /// Writes images and logs.
    Output,
}

impl PipelineSystems {
    pub const ALL: [PipelineSystems; 16] = [
        PipelineSystems::Prepare,
        PipelineSystems::ShootPhotons,
        PipelineSystems::Estimate,
        PipelineSystems::Segment,
        PipelineSystems::MeanShift,
        PipelineSystems::Connect,
        PipelineSystems::Merge,
        PipelineSystems::Boundaries,
        PipelineSystems::Round,
        PipelineSystems::Refine,
        PipelineSystems::Components,
        PipelineSystems::Approximate,
        PipelineSystems::Prioritise,
        PipelineSystems::Render,
        PipelineSystems::Blur,
        PipelineSystems::Output,
    ];
}

#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Startup;
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Pass;
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
pub struct Finish;

/// Errors raised inside output systems, reported by the driver after the schedule ran.
#[derive(Resource, Default, Debug)]
pub struct OutputErrors(pub Vec<String>);

/// The method in order: every schedule runs its systems in this chain of stages.
pub fn configure_stages(schedule: &mut Schedule) {
    let [a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p] = PipelineSystems::ALL;
    schedule.configure_sets((a, b, c, d, e, f, g, h, i, j, k, l, m, n, o, p).chain());
}
