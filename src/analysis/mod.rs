//! The analysis before rendering (docs/method.md, light path types–§4): light path types as one automaton, the photon
//! map with path bookkeeping, the k-nearest-neighbour search, the per-pixel per-type estimate
//! and its adaptive grid.

pub mod adaptive;
pub mod estimate;
pub mod knn;
pub mod lpt;
pub mod photon;
