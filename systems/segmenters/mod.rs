//! The photon segmentation's segmenters (docs/method.md, Segment, the `--segment` choice), each as systems of
//! its own: mean shift stage by stage ([`crate::systems::mean_shift`]: filter, connect, merge,
//! boundaries, round, refine), DD05's rectangular pyramid ([`pyramid`]) and edge detection
//! ([`edges`]). They advance the per-type work of
//! [`PhotonSegmentation`](crate::systems::mean_shift::PhotonSegmentation) that
//! [`prepare_photon_segmentation`](super::segmentation::prepare_photon_segmentation) sets up;
//! [`spawn_photon_segments`](super::segmentation::spawn_photon_segments) spawns the result.
//!
//! A new segmenter is a variant of [`Segmenter`](crate::segment::Segmenter) (and of the
//! command line's `--segment`), one file here with its systems, and one line in
//! [`segmenters`]; a test fails when a `--segment` value has no line, and a run whose segmenter
//! left a type unsegmented stops with an error naming it.

pub mod edges;
pub mod pyramid;

use bevy_ecs::prelude::*;

/// A segmenter's `--segment` name and the function that adds its systems.
pub struct SegmenterSystems {
    pub name: &'static str,
    pub add: fn(&mut Schedule),
}

/// Every segmenter, one line each (names as [`Segmenter::name`](crate::segment::Segmenter::name)).
pub fn segmenters() -> Vec<SegmenterSystems> {
    vec![
        SegmenterSystems {
            name: "meanshift",
            add: super::mean_shift::add_systems,
        },
        SegmenterSystems {
            name: "pyramid",
            add: pyramid::add_systems,
        },
        SegmenterSystems {
            name: "edges",
            add: edges::add_systems,
        },
    ]
}

/// Adds every segmenter's systems (each runs only for its own [`Segmenter`](crate::segment::Segmenter)).
pub fn add_systems(schedule: &mut Schedule) {
    for s in segmenters() {
        (s.add)(schedule);
    }
}
