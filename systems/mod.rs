//! The pipeline's systems, one file per family. Each file exposes its systems and an
//! `add_systems(schedule)` that places them in their [`PipelineSystems`](crate::pipeline::PipelineSystems) set.

pub mod components;
pub mod estimation;
pub mod light_tracing;
pub mod output;
pub mod path_tracing;
pub mod photon_shooting;
pub mod pixels;
pub mod segmentation;
