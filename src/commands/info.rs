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

/// `glimpse info`: one line per bundled scene (name, size, objects, lights, resolution).
pub fn bundled_list() -> Result<String> {
    use crate::scene::bundled::{BUNDLED, DEFAULT_SCENE};
    let mut out = String::from(
        "bundled scenes (glimpse info NAME describes one; area: emissive objects, point: point lights):\n",
    );
    out += &format!(
        "  {:<14} {:>9} {:>8} {:>6} {:>6}  {}\n",
        "name", "triangles", "objects", "area", "point", "resolution"
    );
    for name in BUNDLED {
        let scene = crate::scene::bundled::load(Some(name))?;
        let res = scene
            .default_resolution
            .map_or("512 × 512".to_string(), |(w, h)| format!("{w} × {h}"));
        let default = if name == DEFAULT_SCENE {
            "  (default)"
        } else {
            ""
        };
        out += &format!(
            "  {:<14} {:>9} {:>8} {:>6} {:>6}  {res}{default}\n",
            name,
            scene.triangle_count(),
            scene.objects.len(),
            scene
                .objects
                .iter()
                .filter(|o| scene.materials[o.material as usize].is_emitter())
                .count(),
            scene.point_lights.len(),
        );
    }
    Ok(out)
}

/// `glimpse info [SCENE]`: prints the description, or the bundled scenes without one.
pub fn run(scene: Option<&str>) -> Result<()> {
    match scene {
        Some(scene) => print!("{}", text(scene)?),
        None => print!("{}", bundled_list()?),
    }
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

    #[test]
    fn without_a_scene_every_bundled_scene_is_listed_with_its_counts() {
        let list = bundled_list().unwrap();
        for name in crate::scene::bundled::BUNDLED {
            let scene = crate::scene::bundled::load(Some(name)).unwrap();
            let line = list
                .lines()
                .find(|l| l.split_whitespace().next() == Some(name))
                .unwrap_or_else(|| panic!("{name} missing from\n{list}"));
            let fields: Vec<&str> = line.split_whitespace().collect();
            assert_eq!(fields[1], scene.triangle_count().to_string(), "{line}");
            assert_eq!(fields[4], scene.point_lights.len().to_string(), "{line}");
        }
        assert!(list.contains("(default)"));
    }
}
