//! `glimpse info`: a description of a scene.

use anyhow::Result;

use super::common::load_scene;
use crate::{cli::SceneArgs, scene::info::describe};

/// `glimpse info SCENE`: what [`describe`] says of the scene.
pub fn text(scene: &str) -> Result<String> {
    let scene = load_scene(&SceneArgs {
        scene: Some(scene.to_string()),
        resolution: None,
        threads: None,
    })?;
    Ok(describe(&scene))
}

/// `glimpse info SCENE`: prints the description.
pub fn run(scene: &str) -> Result<()> {
    print!("{}", text(scene)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bundled_scene_is_described_and_an_unknown_one_is_an_error() {
        let egg = text("glass-egg").unwrap();
        assert_eq!(
            egg,
            describe(&crate::scene::bundled::load(Some("glass-egg")).unwrap())
        );
        assert!(!egg.is_empty());
        let e = text("no-such-scene-xyz").unwrap_err().to_string();
        assert!(e.starts_with("scene 'no-such-scene-xyz' not found"), "{e}");
    }
}
