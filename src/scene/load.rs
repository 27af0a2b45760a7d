//! PLACEHOLDER — replaced by the loader work.
use std::path::Path;
use super::Scene;
#[derive(Debug, thiserror::Error)]
pub enum SceneError { #[error("{0}")] Other(String) }
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> { Err(SceneError::Other(format!("{}: loader not built yet", path.display()))) }
pub fn load_scene_from_slice(_b: &[u8], name: &str, _s: &str, _d: Option<&Path>) -> Result<Scene, SceneError> { Err(SceneError::Other(format!("{name}: loader not built yet"))) }
