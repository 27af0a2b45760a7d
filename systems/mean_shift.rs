//! The photon segmentation's mean-shift stages as systems (docs/method.md, Mean shift–§5.7): one system per
//! stage — filter, connect, merge (fuse, prune), boundaries, round, refine — each over every
//! light path type at once (rayon over the types, each type's work deterministic), so the
//! timing table and the trace show every stage as its own row.
//!
//! [`prepare_photon_segmentation`](super::segmentation::prepare_photon_segmentation) fills the
//! [`PhotonSegmentation`] resource with one [`TypeSegmentation`] per type; these systems advance
//! the mean-shift ones; `spawn_photon_segments` turns the result into
//! [`LptSegment`](crate::model::LptSegment) entities.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    model::stages::PipelineSystems,
    segment::{Image, Labels, MeanShiftStages},
};

/// One light path type's photon segmentation in progress.
pub enum TypeSegmentation {
    /// The type has no energy anywhere: no segments.
    Unlit,
    /// Its relative contribution, waiting for a segmenter other than mean shift.
    Waiting(Image),
    /// Mean shift, stage by stage.
    MeanShift(Box<MeanShiftStages>),
    /// Final regions (contiguous ids).
    Done(Labels),
}

impl TypeSegmentation {
    /// The regions so far (`None` before mean shift's merge, or for an unlit type).
    pub fn labels(&self) -> Option<&Labels> {
        match self {
            Self::MeanShift(s) => s.current_labels(),
            Self::Done(l) => Some(l),
            Self::Unlit | Self::Waiting(_) => None,
        }
    }
}

/// The photon segmentation of every type, between the stage systems.
#[derive(Resource)]
pub struct PhotonSegmentation {
    pub width: usize,
    pub height: usize,
    /// Per pixel, `types` radiances (row-major): the segments' mean values.
    pub rgb: Vec<glam::Vec3>,
    /// The geometric label map the segmenters' rounding and refinement read.
    pub geometry: Labels,
    pub per_type: Vec<TypeSegmentation>,
}

/// What each stage left, per type: `(stage, type, regions, label hash)` — the record the
/// stage snapshot tests read. Kept after the segments are spawned.
#[derive(Resource, Clone, Debug, Default)]
pub struct SegmentationRecord(pub Vec<(&'static str, usize, usize, u64)>);

impl SegmentationRecord {
    /// Notes the regions `pick` reads off every type still in mean shift.
    fn note(
        &mut self,
        stage: &'static str,
        work: &PhotonSegmentation,
        pick: impl Fn(&MeanShiftStages) -> Option<&Labels>,
    ) {
        for (t, s) in work.per_type.iter().enumerate() {
            if let TypeSegmentation::MeanShift(m) = s
                && let Some(l) = pick(m)
            {
                self.0.push((stage, t, l.count, label_hash(l)));
            }
        }
    }

    /// Notes a type's final regions.
    pub fn note_final(&mut self, t: usize, labels: &Labels) {
        self.0.push(("final", t, labels.count, label_hash(labels)));
    }
}

/// FNV-1a of a label map's ids.
pub fn label_hash(labels: &Labels) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &l in &labels.labels {
        for b in l.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

pub fn add_systems(schedule: &mut Schedule) {
    let exists = resource_exists::<PhotonSegmentation>;
    schedule.add_systems((
        mean_shift_filter
            .run_if(exists)
            .in_set(PipelineSystems::MeanShift),
        connect_modes
            .run_if(exists)
            .in_set(PipelineSystems::Connect),
        merge_regions.run_if(exists).in_set(PipelineSystems::Merge),
        refine_boundaries
            .run_if(exists)
            .in_set(PipelineSystems::Boundaries),
        round_regions.run_if(exists).in_set(PipelineSystems::Round),
        refine_by_geometry
            .run_if(exists)
            .in_set(PipelineSystems::Refine),
    ));
}

/// Runs `stage` on every type still in mean shift, in parallel.
fn each_type(work: &mut PhotonSegmentation, stage: impl Fn(&mut MeanShiftStages) + Sync) {
    work.per_type.par_iter_mut().for_each(|s| {
        if let TypeSegmentation::MeanShift(m) = s {
            stage(m);
        }
    });
}

/// Mean-shift filtering (with the noise estimate σ̂ when a later stage needs it).
pub fn mean_shift_filter(mut work: ResMut<PhotonSegmentation>) {
    each_type(&mut work, MeanShiftStages::filter);
}

/// Connected regions of close modes, soft-edge strips dissolved.
pub fn connect_modes(mut work: ResMut<PhotonSegmentation>, mut record: ResMut<SegmentationRecord>) {
    each_type(&mut work, MeanShiftStages::connect);
    record.note("connect", &work, MeanShiftStages::connected_labels);
}

/// Merging: fusion of neighbouring regions, then pruning of small ones.
pub fn merge_regions(mut work: ResMut<PhotonSegmentation>, mut record: ResMut<SegmentationRecord>) {
    each_type(&mut work, MeanShiftStages::merge);
    record.note("merge", &work, MeanShiftStages::current_labels);
}

/// Boundary refinement (when the parameters ask for it).
pub fn refine_boundaries(
    mut work: ResMut<PhotonSegmentation>,
    mut record: ResMut<SegmentationRecord>,
) {
    each_type(&mut work, MeanShiftStages::refine_boundaries);
    record.note("boundaries", &work, MeanShiftStages::current_labels);
}

/// Rounding (§5.7).
pub fn round_regions(mut work: ResMut<PhotonSegmentation>, mut record: ResMut<SegmentationRecord>) {
    each_type(&mut work, MeanShiftStages::round);
    record.note("round", &work, MeanShiftStages::current_labels);
}

/// Refinement by the geometric segmentation; the type's segmentation is then done.
pub fn refine_by_geometry(mut work: ResMut<PhotonSegmentation>) {
    each_type(&mut work, MeanShiftStages::refine_with_geometry);
    for s in &mut work.per_type {
        if matches!(s, TypeSegmentation::MeanShift(_)) {
            let TypeSegmentation::MeanShift(m) = std::mem::replace(s, TypeSegmentation::Unlit)
            else {
                unreachable!("matched above")
            };
            let t = m.timings();
            tracing::debug!(
                "mean shift: filter {:.1} ms, connect {:.1} ms, fuse {:.1} ms, prune {:.1} ms, boundaries {:.1} ms, round {:.1} ms, refine {:.1} ms",
                t.filter.as_secs_f64() * 1e3,
                t.connect.as_secs_f64() * 1e3,
                t.fuse.as_secs_f64() * 1e3,
                t.prune.as_secs_f64() * 1e3,
                t.boundaries.as_secs_f64() * 1e3,
                t.round.as_secs_f64() * 1e3,
                t.refine.as_secs_f64() * 1e3,
            );
            *s = TypeSegmentation::Done(m.finish().labels);
        }
    }
}
