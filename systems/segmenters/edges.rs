//! Edge detection and flood fill (thesis §5.4) as the photon segmentation, kept to show its
//! leak. It ignores the geometry.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    model::{SegmentSettings, stages::PipelineSystems},
    segment::{Segmenter, edge_segment},
    systems::{
        mean_shift::{PhotonSegmentation, TypeSegmentation},
        segmentation::prepare_photon_segmentation,
    },
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        segment_edges
            .run_if(resource_exists::<PhotonSegmentation>)
            .after(prepare_photon_segmentation)
            .in_set(PipelineSystems::Segment),
    );
}

/// Segments every waiting type by its edges, when the run's segmenter is edge detection.
pub fn segment_edges(settings: Option<Res<SegmentSettings>>, mut work: ResMut<PhotonSegmentation>) {
    let Some(Segmenter::Edges(params)) = settings.map(|s| s.0) else {
        return;
    };
    work.per_type.par_iter_mut().for_each(|s| {
        if let TypeSegmentation::Waiting(image) = s {
            *s = TypeSegmentation::Done(edge_segment(image, &params).labels);
        }
    });
}
