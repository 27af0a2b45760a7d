//! Finding scenes: a path, a bundled scene name, or the scene embedded in the binary.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};

use crate::scene::{Scene, load};

/// The default scene, embedded so `glimpse render` works with no files around.
pub const DEFAULT_SCENE: &str = "glass-egg";
const EMBEDDED_DEFAULT: &[u8] = include_bytes!("../../scenes/glass-egg.gltf");

/// Scenes that ship in `scenes/`.
pub const BUNDLED: [&str; 4] = ["glass-egg", "cornell-bunny", "metal-ring", "two-rooms"];

/// The repository's `scenes/` directory (where bundled scenes live in a checkout).
pub fn bundled_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// Loads `spec`: an existing file path; else a bundled scene name (from `scenes/` in the
/// checkout or the working directory); the default scene falls back to the embedded copy.
pub fn load(spec: Option<&str>) -> Result<Scene> {
    let spec = spec.unwrap_or(DEFAULT_SCENE);
    let path = Path::new(spec);
    // A file is loaded as given; a directory of a bundled scene's name (a user's folder of
    // runs, say) does not hide the bundled scene.
    if path.is_file() {
        return Ok(load::load_scene(path)?);
    }
    let name = spec.strip_suffix(".gltf").unwrap_or(spec);
    if path.is_dir() && !BUNDLED.contains(&name) {
        bail!(
            "{spec}: is a directory, not a scene: give a .gltf/.glb file or one of the bundled scenes ({})",
            BUNDLED.join(", ")
        );
    }
    if BUNDLED.contains(&name) {
        for dir in [PathBuf::from("scenes"), bundled_dir()] {
            let p = dir.join(format!("{name}.gltf"));
            if p.exists() {
                return Ok(load::load_scene(&p)?);
            }
        }
        if name == DEFAULT_SCENE {
            return Ok(load::load_scene_from_slice(
                EMBEDDED_DEFAULT,
                name,
                &format!("<embedded>/{name}.gltf"),
                None,
            )?);
        }
    }
    bail!(
        "scene '{spec}' not found: give a path to a .gltf/.glb file or one of the bundled scenes ({})",
        BUNDLED.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The copy embedded in the binary is the bundled file, and it loads on its own (no files).
    #[test]
    fn embedded_default_scene_is_the_bundled_file_and_loads() {
        let on_disk = std::fs::read(bundled_dir().join("glass-egg.gltf")).unwrap();
        assert!(
            on_disk == EMBEDDED_DEFAULT,
            "rebuild: the embedded glass-egg differs from scenes/glass-egg.gltf"
        );
        let scene =
            load::load_scene_from_slice(EMBEDDED_DEFAULT, DEFAULT_SCENE, "<embedded>", None)
                .unwrap();
        assert_eq!(scene.point_lights.len(), 2);
        assert!(scene.triangle_count() > 1000);
    }

    /// A folder that is not a bundled scene's name is a clear error, not "Is a directory"
    /// (`tests/cli.rs` checks that a folder named like a bundled scene does not hide it).
    #[test]
    fn a_directory_is_not_a_scene() {
        let dir = tempfile::tempdir().unwrap();
        let e = load(Some(dir.path().to_str().unwrap()))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a directory, not a scene"), "{e}");
    }

    #[test]
    fn unknown_scene_names_list_the_bundled_ones() {
        let e = load(Some("no-such-scene")).unwrap_err().to_string();
        assert!(
            e.contains("no-such-scene") && e.contains("cornell-bunny"),
            "{e}"
        );
    }
}
