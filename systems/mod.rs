//! The pipeline's systems, one file per family, in the order of the
//! [`PipelineSystems`](crate::model::stages::PipelineSystems) stages they run in. Each file exposes
//! its systems and an `add_systems(schedule)` that places them in their set.
//!
//! | stage | file |
//! |---|---|
//! | Prepare | [`pixels`] |
//! | ShootPhotons | [`photon_shooting`] |
//! | Estimate | [`estimation`] |
//! | Segment | [`segmentation`] (and DD05's finer pyramid in [`components`]) |
//! | MeanShift, Connect, Merge, Boundaries, Round, Refine | [`mean_shift`] (the other segmenters in [`segmenters`], in Segment) |
//! | Components | [`components`] |
//! | Approximate | [`approximation`] |
//! | Prioritise | [`priorities`] |
//! | Render | [`path_tracing`], [`component_render`], [`light_tracing`] |
//! | Blur | [`composite`] (with a kernel of [`blurs`]) |
//! | Output | [`output`], [`step_output`], [`live_view`] (`--tev`), [`writer`] (the intermediates' writer thread), [`csv_log`] (the log, a row per image) |
//!
//! [`progress`] reports the startup schedule's stages, and the components formed, to the
//! progress bar from between the stages.

pub mod approximation;
pub mod blurs;
pub mod component_render;
pub mod components;
pub mod composite;
pub mod csv_log;
pub mod estimation;
pub mod light_tracing;
pub mod live_view;
pub mod mean_shift;
pub mod output;
pub mod path_tracing;
pub mod photon_shooting;
pub mod pixels;
pub mod priorities;
pub mod progress;
pub mod segmentation;
pub mod segmenters;
pub mod step_output;
pub mod writer;
