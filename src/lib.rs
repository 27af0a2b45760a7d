//! glimpse — an incremental physically based renderer after Dumont & Dutré's *Light Transport
//! Component Analysis & Rendering* (2005) and the KU Leuven thesis that refines it.
//!
//! `src/` holds the data model (components, resources), scene loading, the ray-tracing and
//! sampling kernels, image files, the CLI and each command's work ([`commands`]); `systems/`
//! holds the pipeline's systems, one file per family; [`pipeline`] chains them into schedules.

pub mod accel;
pub mod adaptive;
pub mod approx;
pub mod bench;
pub mod blur;
pub mod bsdf;
pub mod camera;
pub mod chart;
pub mod cli;
pub mod commands;
pub mod component;
pub mod components;
pub mod estimate;
pub mod features;
pub mod geometry;
pub mod image;
pub mod incremental;
pub mod integrator;
pub mod knn;
pub mod lights;
pub mod lighttrace;
pub mod lpt;
pub mod measure;
pub mod metrics;
pub mod perception;
pub mod photon;
pub mod pictures;
pub mod pipeline;
pub mod report;
pub mod sampling;
pub mod scene;
pub mod scenes;
pub mod segment;
pub mod timing;

#[path = "../systems/mod.rs"]
pub mod systems;
