//! DD05's rectangular pyramid (thesis §3.6.1) as the photon segmentation: every lit type's
//! relative contribution split into the quadtree's rectangles. It ignores the geometry, as DD05
//! had it.

use bevy_ecs::prelude::*;
use rayon::prelude::*;

use crate::{
    model::{SegmentSettings, stages::PipelineSystems},
    segment::{Segmenter, pyramid_segment},
    systems::{
        mean_shift::{PhotonSegmentation, TypeSegmentation},
        segmentation::prepare_photon_segmentation,
    },
};

pub fn add_systems(schedule: &mut Schedule) {
    schedule.add_systems(
        segment_pyramid
            .run_if(resource_exists::<PhotonSegmentation>)
            .after(prepare_photon_segmentation)
            .in_set(PipelineSystems::Segment),
    );
}

/// Segments every waiting type with the pyramid, when the run's segmenter is the pyramid.
pub fn segment_pyramid(
    settings: Option<Res<SegmentSettings>>,
    mut work: ResMut<PhotonSegmentation>,
) {
    let Some(Segmenter::Pyramid(params)) = settings.map(|s| s.0) else {
        return;
    };
    work.per_type.par_iter_mut().for_each(|s| {
        if let TypeSegmentation::Waiting(image) = s {
            *s = TypeSegmentation::Done(pyramid_segment(image, &params).labels);
        }
    });
}
