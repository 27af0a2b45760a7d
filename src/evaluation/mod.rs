//! Evaluation: references and per-image errors, HDR-FLIP and relMSE, shadow and caustic
//! features, pictures, charts, benchmark tables and the HTML/Markdown report.

pub mod bench;
pub mod chart;
pub mod features;
pub mod knn;
pub mod magma;
pub mod measure;
pub mod metrics;
pub mod pictures;
pub mod report;
