//! glimpse — an incremental physically based renderer after Dumont & Dutré's *Light Transport
//! Component Analysis & Rendering* (2005) and the KU Leuven thesis that refines it.
//!
//! The crate is laid out by concern, each layer importing only those below it:
//!
//! | module | what |
//! |---|---|
//! | [`image`] | colour (luminance), image files (EXR, PNG) — imports nothing of the method |
//! | [`scene`] | the scene model, the glTF loader, the bundled scenes |
//! | [`render`] | ray tracing and light transport: BVH, BSDFs, sampling, lights, the path and light tracers |
//! | [`analysis`] | light path types, photons, the per-pixel estimate and its adaptive grid |
//! | [`segment`] | segmentation kernels (mean shift and its stages, pyramid, edges) |
//! | [`method`] | components, approximations, perception, blur, incremental rendering |
//! | [`evaluation`] | references and errors, metrics, features, charts, pictures, benchmarks, reports |
//! | [`model`] | the ECS data model (components, resources) and the pipeline's stages |
//! | `systems` | the pipeline's systems, one family per file, per stage |
//! | [`pipeline`] | the schedules assembled from the systems, and a render run through them |
//! | [`cli`], [`commands`] | the command line and each command's work |
//! | [`timing`] | per-system timings from tracing spans |

pub mod analysis;
pub mod cli;
pub mod commands;
pub mod evaluation;
pub mod image;
pub mod method;
pub mod model;
pub mod pipeline;
pub mod render;
pub mod scene;
pub mod segment;
pub mod timing;

#[path = "../systems/mod.rs"]
pub mod systems;
