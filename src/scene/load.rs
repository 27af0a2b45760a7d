//! glTF 2.0 → [`Scene`]: geometry flattened into world space, materials mapped onto the material
//! contract of docs/scenes.md, every problem reported with the file and the element it is in.
//!
//! # What is read, and how
//!
//! * **Scene and nodes.** The default scene (`scene`), else scene 0. Its node trees are walked
//!   depth first in file order with world transforms (`matrix`, else translation · rotation ·
//!   scale). The hierarchy must be a set of trees, as glTF requires: a node that is its own
//!   ancestor is [`SceneError::NodeCycle`], a node reached from two parents (or listed twice as a
//!   root) is [`SceneError::SharedNode`]. The walk uses an explicit stack, so deep chains cannot
//!   overflow the call stack.
//! * **Objects.** Each node with a mesh is one [`Object`] named after the node, else the mesh,
//!   else `node N`. If all primitives of the mesh use the same material they are merged into that
//!   one object; otherwise every primitive becomes its own object named `name/primitive k`
//!   (an object has exactly one material). An object left without triangles (all degenerate) is
//!   dropped with a warning.
//! * **Triangles.** Only `TRIANGLES` primitives ([`SceneError::UnsupportedPrimitiveMode`]
//!   otherwise), indexed or not. Positions are transformed by the world matrix, normals by its
//!   inverse transpose (computed as the cofactor matrix, so singular matrices do not produce
//!   NaNs) and normalised. When the matrix mirrors (det < 0) the winding is swapped, so that the
//!   geometric normal `(v1 − v0) × (v2 − v0)` still points to the front the shading normals
//!   point to. A triangle whose area is below `1e-12 · diagonal²` of the scene's bounding box (or
//!   NaN) is skipped and counted in [`LoadReport::degenerate_triangles`]. A primitive without
//!   normals gets the geometric normal on all three corners; a NaN or zero normal is replaced by
//!   the geometric normal and counted in a warning. NaN or infinite positions are
//!   [`SceneError::NonFiniteVertex`]. Accessors are decoded here, not by the gltf crate's reader,
//!   so every out-of-bounds read is an error naming the accessor rather than a silent `None` or a
//!   panic. Sparse accessors are supported. POSITION and NORMAL must be `VEC3` of `FLOAT` and
//!   indices unsigned integers (no KHR_mesh_quantization): [`SceneError::AccessorFormat`].
//! * **Buffers.** base64 `data:` URIs, files relative to the glTF file (or `file:` URIs), and the
//!   BIN chunk of a `.glb`. An embedded scene (no base directory) can only use `data:` URIs.
//!
//! # Material mapping (docs/scenes.md)
//!
//! Factors are read; textures are ignored with a warning (the factor is used). In order:
//!
//! | glTF                                                   | result                                   |
//! |--------------------------------------------------------|------------------------------------------|
//! | metallic ≥ ½ (metallic 1), roughness 0                 | `Mirror { reflectance: baseColor }`      |
//! | metallic ≥ ½ (metallic 1), roughness r > 0             | `Conductor { alpha: r², f0: baseColor }` |
//! | metallic < ½, transmission ≥ ½ (1), roughness 0        | `Dielectric { ior }` (KHR_materials_ior, default 1.5) |
//! | metallic < ½, transmission ≥ ½ (1), roughness > 0      | [`SceneError::RoughTransmission`]        |
//! | metallic < ½ (metallic 0), transmission < ½ (none)     | `Diffuse { albedo: baseColor }`          |
//!
//! * metallic strictly between 0 and 1 is mapped to the nearer of 0 and 1 (½ counts as 1), with a
//!   warning naming the material and the choice. The same rule and warning apply to
//!   `transmissionFactor` strictly between 0 and 1.
//! * A metallic material with transmission stays a metal, Mirror or Conductor (glTF metals do
//!   not transmit); warning. A dielectric ignores its baseColor tint (the contract's dielectric is clear);
//!   warning when baseColor is not white.
//! * Emission = emissiveFactor × emissive_strength (default 1): a one-sided emitter towards the
//!   front face. An emitter reflects with the BSDF its base maps to (normally `Diffuse` with the
//!   baseColor albedo).
//! * Alpha (`alphaMode` MASK/BLEND or baseColor alpha < 1) is ignored: the surface is opaque;
//!   warning. Material extensions other than transmission, ior and emissive_strength are ignored
//!   with a warning. Factors outside [0, 1] are clamped with a warning, except an emissiveFactor
//!   above 1, which is used as is (with a warning: emissive_strength is the glTF way);
//!   non-finite factors and an IOR below 1 on a dielectric are [`SceneError::InvalidMaterial`].
//! * A primitive without a material gets glTF's default material as white `Diffuse` (albedo 1),
//!   named `default material`, with a warning. (glTF's default is nominally metallic 1,
//!   roughness 1; "no material" is shown as white diffuse, as viewers do.) An explicit material
//!   without `pbrMetallicRoughness` keeps glTF's defaults and so is a rough white conductor.
//! * Only materials that the scene's objects use are mapped (and can fail).
//!
//! # Lights, camera, resolution
//!
//! * KHR_lights_punctual `point` → [`PointLight`] at the node's world origin with intensity
//!   colour × intensity (W/sr); `range` is ignored (inverse-square falloff) with a warning, and a
//!   light of zero intensity is dropped with a warning. `spot` and `directional` lights are
//!   [`SceneError::UnsupportedLight`]: dropping a light would render a different picture than
//!   the file describes, and converting it would be a guess. A scene without point lights and
//!   without emissive objects loads with the warning that the image will be black.
//! * The camera is the first node with a camera in traversal order. It must be perspective
//!   ([`SceneError::OrthographicCamera`]); none at all is [`SceneError::NoCamera`]. Later cameras
//!   are ignored with a warning. `world_from_camera` is the node's world matrix as it is.
//! * `default_resolution` comes from the extras `{"width": W, "height": H}` of the scene that is
//!   loaded, else of `asset`. Malformed values are ignored with a warning (the CLI can still set
//!   the size).
//! * Animations, skins and morph targets are ignored (rest pose) with a warning.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::{Mat3, Mat4, Quat, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::json;
use gltf::mesh::Mode;
use gltf::{Document, Semantic};

use super::{Camera, LoadReport, Material, Object, PointLight, Scene};
use crate::render::bsdf::Bsdf;

/// Why a scene could not be loaded. Every message names the file and the element (buffer, mesh
/// primitive, node, material, light, camera) and says what to change.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file itself is missing or unreadable.
    #[error("{file}: cannot read the scene file: {error}; check the path and its permissions")]
    Io {
        file: String,
        #[source]
        error: std::io::Error,
    },
    /// Not JSON, not a glTF document, or a broken `.glb` container.
    #[error(
        "{file}: {element}: cannot parse: {message}; the file must be glTF 2.0 (.gltf JSON or .glb)"
    )]
    Parse {
        file: String,
        /// `JSON` or `GLB container`.
        element: String,
        message: String,
    },
    /// The gltf crate's validation failed (the message lists the JSON paths).
    #[error(
        "{file}: {message}; fix the listed elements (the Khronos glTF-Validator explains each)"
    )]
    Validation { file: String, message: String },
    /// A buffer's bytes cannot be obtained (file absent, bad URI, bad base64, no BIN chunk).
    #[error("{file}: {buffer}: {reason}")]
    BufferUnavailable {
        file: String,
        buffer: String,
        reason: String,
    },
    /// A buffer has fewer bytes than its `byteLength`.
    #[error(
        "{file}: {buffer}: has {actual} bytes but its byteLength is {expected}; re-export the buffer or fix byteLength"
    )]
    BufferTooShort {
        file: String,
        buffer: String,
        expected: usize,
        actual: usize,
    },
    /// An accessor (or its buffer view) reads past the data it points into.
    #[error(
        "{file}: {element}: {accessor} is out of bounds: {detail}; fix the accessor's count/byteOffset or the bufferView"
    )]
    AccessorOutOfBounds {
        file: String,
        element: String,
        accessor: String,
        detail: String,
    },
    /// An accessor has a component type or shape this loader cannot use for its role.
    #[error(
        "{file}: {element}: {accessor} is {found}, but {expected} is needed; re-export the mesh without quantization or compression"
    )]
    AccessorFormat {
        file: String,
        element: String,
        accessor: String,
        found: String,
        expected: String,
    },
    /// An index refers past the end of the vertex attributes.
    #[error(
        "{file}: {element}: index {index} out of range (accessor has {vertex_count} vertices); fix the index buffer or the POSITION count"
    )]
    IndexOutOfRange {
        file: String,
        element: String,
        index: u32,
        vertex_count: usize,
    },
    /// A NaN or infinite vertex position (in the file, or after the node transform).
    #[error(
        "{file}: {element}: vertex {vertex} {detail}; fix the vertex data or the node transform"
    )]
    NonFiniteVertex {
        file: String,
        element: String,
        vertex: usize,
        detail: String,
    },
    /// A primitive that is not a triangle list.
    #[error(
        "{file}: {element}: mode {mode} is not supported, only triangle lists (mode 4, TRIANGLES); triangulate the mesh on export"
    )]
    UnsupportedPrimitiveMode {
        file: String,
        element: String,
        mode: String,
    },
    /// A triangle primitive whose attributes do not fit together.
    #[error("{file}: {element}: {problem}")]
    InvalidPrimitive {
        file: String,
        element: String,
        problem: String,
    },
    /// A node transform that is not finite or not usable.
    #[error("{file}: {node}: {problem}")]
    InvalidTransform {
        file: String,
        node: String,
        problem: String,
    },
    /// The scene has no camera node.
    #[error("{file}: {scene}: no camera: add a perspective camera node")]
    NoCamera { file: String, scene: String },
    /// The first camera is orthographic.
    #[error(
        "{file}: {camera}: orthographic cameras are not supported: make it a perspective camera (yfov, aspectRatio)"
    )]
    OrthographicCamera { file: String, camera: String },
    /// A perspective camera with unusable parameters.
    #[error("{file}: {camera}: {problem}")]
    InvalidCamera {
        file: String,
        camera: String,
        problem: String,
    },
    /// A node that is its own ancestor.
    #[error(
        "{file}: {node} is its own ancestor (cycle: {cycle}); the node hierarchy must be a tree: remove the child reference that closes the loop"
    )]
    NodeCycle {
        file: String,
        node: String,
        cycle: String,
    },
    /// A node reached twice (two parents, or twice a root): glTF requires disjoint trees.
    #[error(
        "{file}: {node} is reached twice (from {first} and from {second}); glTF node hierarchies are trees: give each parent its own copy of the node"
    )]
    SharedNode {
        file: String,
        node: String,
        first: String,
        second: String,
    },
    /// A transmissive material with roughness > 0.
    #[error(
        "{file}: {material}: rough transmission is not supported: set roughnessFactor 0 or remove KHR_materials_transmission (roughnessFactor is {roughness})"
    )]
    RoughTransmission {
        file: String,
        material: String,
        roughness: f32,
    },
    /// A material with values that cannot be mapped (non-finite factors, IOR below 1).
    #[error("{file}: {material}: {problem}")]
    InvalidMaterial {
        file: String,
        material: String,
        problem: String,
    },
    /// A spot or directional light.
    #[error(
        "{file}: {light}: {kind} lights are not supported: replace it with a point light or an emissive mesh"
    )]
    UnsupportedLight {
        file: String,
        light: String,
        kind: String,
    },
    /// A light with non-finite or negative colour or intensity.
    #[error("{file}: {light}: {problem}")]
    InvalidLight {
        file: String,
        light: String,
        problem: String,
    },
    /// No scene, or no triangle left to render.
    #[error("{file}: {scene}: {problem}")]
    EmptyScene {
        file: String,
        scene: String,
        problem: String,
    },
}

type Result<T, E = SceneError> = std::result::Result<T, E>;

/// Loads a `.gltf` or `.glb` file. External buffers are resolved relative to the file's folder;
/// the scene's name is the file stem and its source the path as given.
pub fn load_scene(path: &Path) -> Result<Scene> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|error| SceneError::Io {
        file: file.clone(),
        error,
    })?;
    let name = path
        .file_stem()
        .map(|stem| stem.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.clone());
    let base_dir = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent.to_path_buf(),
        _ => PathBuf::from("."),
    };
    load_scene_from_slice(&bytes, &name, &file, Some(&base_dir))
}

/// Loads a scene from the bytes of a `.gltf` or `.glb`. `source` is what messages call the file
/// (e.g. `<embedded>/cornell-box`); without `base_dir` only `data:` URI and GLB buffers resolve.
pub fn load_scene_from_slice(
    bytes: &[u8],
    name: &str,
    source: &str,
    base_dir: Option<&Path>,
) -> Result<Scene> {
    let (json_bytes, blob) = split_container(bytes).map_err(|message| SceneError::Parse {
        file: source.to_owned(),
        element: "GLB container".to_owned(),
        message,
    })?;
    let json_bytes = json_bytes
        .strip_prefix(b"\xEF\xBB\xBF")
        .unwrap_or(json_bytes);
    let parse_error = |error: serde_json::Error| SceneError::Parse {
        file: source.to_owned(),
        element: "JSON".to_owned(),
        message: error.to_string(),
    };
    let root: json::Root = json::deserialize::from_slice(json_bytes).map_err(parse_error)?;
    // Kept for what the typed model drops: the extension names of materials.
    let raw: serde_json::Value = serde_json::from_slice(json_bytes).map_err(parse_error)?;
    check_position_indices(&root).map_err(|message| SceneError::Validation {
        file: source.to_owned(),
        message,
    })?;
    let document = Document::from_json(root).map_err(|error| SceneError::Validation {
        file: source.to_owned(),
        message: error.to_string().trim_end_matches(';').to_owned(),
    })?;

    let mut loader = Loader {
        file: source,
        document: &document,
        raw: &raw,
        buffers: Vec::new(),
        warnings: Vec::new(),
    };
    loader.load_buffers(base_dir, blob)?;
    loader.load(name)
}

/// Splits a `.glb` into its JSON and BIN chunks; anything else is taken to be JSON. The gltf
/// crate's GLB reader subtracts before it checks the header length, so it is not used.
fn split_container(bytes: &[u8]) -> Result<(&[u8], Option<&[u8]>), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok((bytes, None));
    }
    let word = |at: usize| -> Option<u32> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let (Some(version), Some(length)) = (word(4), word(8)) else {
        return Err("the 12-byte GLB header is truncated".to_owned());
    };
    if version != 2 {
        return Err(format!(
            "GLB version {version} is not supported (glTF 2.0 is version 2)"
        ));
    }
    let length = length as usize;
    if length < 12 || length > bytes.len() {
        return Err(format!(
            "the GLB header gives a length of {length} bytes but the file has {}",
            bytes.len()
        ));
    }
    let mut at = 12;
    let mut json = None;
    let mut bin = None;
    while at < length {
        let (Some(chunk_length), Some(kind)) = (word(at), word(at + 4)) else {
            return Err(format!("chunk header at byte {at} is truncated"));
        };
        let start = at + 8;
        let end = start
            .checked_add(chunk_length as usize)
            .filter(|&end| end <= length)
            .ok_or_else(|| {
                format!("chunk at byte {at} claims {chunk_length} bytes, past the end of the file")
            })?;
        let data = &bytes[start..end];
        match &kind.to_le_bytes() {
            b"JSON" if json.is_none() && at == 12 => json = Some(data),
            b"BIN\0" if json.is_some() && bin.is_none() => bin = Some(data),
            b"JSON" | b"BIN\0" => return Err(format!("unexpected chunk at byte {at}")),
            // glTF: chunks of unknown types must be ignored.
            _ => {}
        }
        at = end;
    }
    json.map(|json| (json, bin))
        .ok_or_else(|| "the first chunk is not JSON".to_owned())
}

/// gltf-json's validation indexes `accessors[POSITION]` without a bounds check; catch that case
/// first with the message the validation would give.
fn check_position_indices(root: &json::Root) -> Result<(), String> {
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let position = json::validation::Checked::Valid(Semantic::Positions);
            if let Some(index) = primitive.attributes.get(&position)
                && index.value() >= root.accessors.len()
            {
                return Err(format!(
                    "invalid glTF: meshes[{m}].primitives[{p}].attributes[\"POSITION\"]: Index out of bounds (accessor {} of {})",
                    index.value(),
                    root.accessors.len()
                ));
            }
        }
    }
    Ok(())
}

/// `kind 'name' (kind index)`, or `kind index` for unnamed elements.
fn label(kind: &str, name: Option<&str>, index: usize) -> String {
    match name {
        Some(name) if !name.is_empty() => format!("{kind} '{name}' ({kind} {index})"),
        _ => format!("{kind} {index}"),
    }
}

fn node_label(node: &gltf::Node) -> String {
    label("node", node.name(), node.index())
}

fn material_label(material: &gltf::Material) -> String {
    match material.index() {
        Some(index) => label("material", material.name(), index),
        None => "default material".to_owned(),
    }
}

fn fmt_vec3(v: Vec3) -> String {
    format!("({}, {}, {})", v.x, v.y, v.z)
}

/// One triangle in world space, winding already fixed.
#[derive(Clone, Copy)]
struct Triangle {
    positions: [Vec3; 3],
    normals: [Vec3; 3],
}

impl Triangle {
    fn area(&self) -> f32 {
        let [a, b, c] = self.positions;
        0.5 * (b - a).cross(c - a).length()
    }
}

/// An object before degenerate triangles are removed and its material is mapped.
struct PendingObject<'a> {
    name: String,
    node: usize,
    material: gltf::Material<'a>,
    triangles: Vec<Triangle>,
}

struct Loader<'a> {
    file: &'a str,
    document: &'a Document,
    raw: &'a serde_json::Value,
    buffers: Vec<Vec<u8>>,
    warnings: Vec<String>,
}

/// What the node walk collects.
#[derive(Default)]
struct Collected<'a> {
    objects: Vec<PendingObject<'a>>,
    point_lights: Vec<PointLight>,
    camera: Option<Camera>,
    ignored_cameras: Vec<String>,
}

impl<'a> Loader<'a> {
    fn warn(&mut self, element: &str, message: impl std::fmt::Display) {
        self.warnings
            .push(format!("{}: {element}: {message}", self.file));
    }

    /// A dielectric's inside is the back of its triangles (the side their winding's normal
    /// points away from): a closed glass mesh wound inward would render with its IOR inverted
    /// (light bending the wrong way, total internal reflection outside). Warns, naming the
    /// mesh, when a closed dielectric object's signed volume is negative, or when its winding
    /// is not consistent (then no side is reliably its inside).
    fn warn_inverted_dielectrics(&mut self, scene: &Scene) {
        for object in &scene.objects {
            if !matches!(
                scene.materials[object.material as usize].bsdf,
                crate::render::bsdf::Bsdf::Dielectric { .. }
            ) {
                continue;
            }
            let first = object.first_triangle as usize;
            let triangles: Vec<[Vec3; 3]> = (first..first + object.triangle_count as usize)
                .map(|t| scene.triangle(t))
                .collect();
            let element = format!("object '{}' (dielectric)", object.name);
            match winding(&triangles) {
                Winding::Inward(v) => self.warn(
                    &element,
                    format!(
                        "its triangles are wound inward (signed volume {v:.3e}): the renderer takes the front of a dielectric's triangles as its outside, so this glass would have its IOR inverted; flip its faces (reverse the winding) in the modelling tool"
                    ),
                ),
                Winding::Mixed => self.warn(
                    &element,
                    "the mesh is closed but its triangles are not wound consistently: the renderer takes the front of a dielectric's triangles as its outside, so parts of it would have their IOR inverted; recalculate its normals outside (make the winding consistent) in the modelling tool",
                ),
                Winding::Open | Winding::Outward(_) => {}
            }
        }
    }

    fn load_buffers(&mut self, base_dir: Option<&Path>, blob: Option<&[u8]>) -> Result<()> {
        for buffer in self.document.buffers() {
            let buffer_label = match (buffer.source(), buffer.name()) {
                (gltf::buffer::Source::Uri(uri), name) if !uri.starts_with("data:") => match name {
                    Some(name) if !name.is_empty() => {
                        format!("buffer '{name}' (buffer {}, uri '{uri}')", buffer.index())
                    }
                    _ => format!("buffer {} (uri '{uri}')", buffer.index()),
                },
                (_, name) => label("buffer", name, buffer.index()),
            };
            let unavailable = |reason: String| SceneError::BufferUnavailable {
                file: self.file.to_owned(),
                buffer: buffer_label.clone(),
                reason,
            };
            let data = match buffer.source() {
                gltf::buffer::Source::Bin => blob.map(<[u8]>::to_vec).ok_or_else(|| {
                    unavailable(
                        "has no uri but the file has no GLB BIN chunk; give the buffer a uri or save as .glb"
                            .to_owned(),
                    )
                })?,
                gltf::buffer::Source::Uri(uri) => read_uri(uri, base_dir).map_err(unavailable)?,
            };
            if data.len() < buffer.length() {
                return Err(SceneError::BufferTooShort {
                    file: self.file.to_owned(),
                    buffer: buffer_label,
                    expected: buffer.length(),
                    actual: data.len(),
                });
            }
            self.buffers.push(data);
        }
        Ok(())
    }

    fn load(mut self, name: &str) -> Result<Scene> {
        let document = self.document;
        let Some(gltf_scene) = document
            .default_scene()
            .or_else(|| document.scenes().next())
        else {
            return Err(SceneError::EmptyScene {
                file: self.file.to_owned(),
                scene: "document".to_owned(),
                problem: "the file has no scene: add a `scenes` entry listing the root nodes"
                    .to_owned(),
            });
        };
        let scene_label = label("scene", gltf_scene.name(), gltf_scene.index());
        let other_scenes = document.scenes().len() - 1;
        if other_scenes > 0 {
            self.warn(
                &scene_label,
                format!("loaded; the {other_scenes} other scene(s) are ignored"),
            );
        }
        if document.animations().len() > 0 {
            self.warn(
                "animations",
                "ignored: the scene is loaded in its rest pose",
            );
        }

        let collected = self.walk(&gltf_scene)?;
        for ignored in &collected.ignored_cameras {
            self.warn(
                ignored,
                "ignored: only the first camera in the node order is used",
            );
        }

        let mut scene = Scene {
            name: name.to_owned(),
            source: self.file.to_owned(),
            positions: Vec::new(),
            normals: Vec::new(),
            triangle_object: Vec::new(),
            objects: Vec::new(),
            materials: Vec::new(),
            point_lights: collected.point_lights,
            camera: Camera {
                name: String::new(),
                world_from_camera: Mat4::IDENTITY,
                yfov: 1.0,
                aspect_ratio: None,
            },
            default_resolution: None,
            bounds_min: Vec3::splat(f32::INFINITY),
            bounds_max: Vec3::splat(f32::NEG_INFINITY),
            report: LoadReport::default(),
        };
        self.add_objects(&mut scene, collected.objects)?;
        if scene.triangle_object.is_empty() {
            return Err(SceneError::EmptyScene {
                file: self.file.to_owned(),
                scene: scene_label,
                problem: format!(
                    "no triangles to render ({} degenerate triangles skipped): add a mesh node to the scene",
                    scene.report.degenerate_triangles
                ),
            });
        }
        scene.camera = collected.camera.ok_or_else(|| SceneError::NoCamera {
            file: self.file.to_owned(),
            scene: scene_label.clone(),
        })?;
        let has_emitter = scene
            .objects
            .iter()
            .any(|o| scene.materials[o.material as usize].is_emitter());
        if scene.point_lights.is_empty() && !has_emitter {
            self.warn(
                &scene_label,
                "no lights (no KHR_lights_punctual point light, no emissive material): the image will be black",
            );
        }
        self.warn_inverted_dielectrics(&scene);
        scene.default_resolution = self.default_resolution(&gltf_scene, &scene_label);
        self.warn_unsupported_extensions();
        scene.report.warnings = self.warnings;
        Ok(scene)
    }

    /// Drops degenerate triangles, maps the materials the objects use and appends the objects'
    /// triangles to `scene` (bounds included).
    fn add_objects(&mut self, scene: &mut Scene, objects: Vec<PendingObject<'a>>) -> Result<()> {
        // Scene scale for the degenerate-triangle test: all vertices, before anything is skipped.
        let mut all_min = Vec3::splat(f32::INFINITY);
        let mut all_max = Vec3::splat(f32::NEG_INFINITY);
        for triangle in objects.iter().flat_map(|o| &o.triangles) {
            for &p in &triangle.positions {
                all_min = all_min.min(p);
                all_max = all_max.max(p);
            }
        }
        let scale2 = (all_max - all_min).length_squared();
        let min_area = 1e-12 * if scale2.is_finite() { scale2 } else { 0.0 };

        let mut material_slots: HashMap<Option<usize>, u32> = HashMap::new();
        for object in objects {
            let total = object.triangles.len();
            let kept: Vec<Triangle> = object
                .triangles
                .into_iter()
                .filter(|t| {
                    let area = t.area();
                    area > 0.0 && area >= min_area
                })
                .collect();
            scene.report.degenerate_triangles += total - kept.len();
            if kept.is_empty() {
                self.warn(
                    &format!("object '{}'", object.name),
                    format!("dropped: none of its {total} triangles has a non-zero area"),
                );
                continue;
            }
            let material = match material_slots.get(&object.material.index()) {
                Some(&slot) => slot,
                None => {
                    let mapped = self.map_material(&object.material)?;
                    let slot = scene.materials.len() as u32;
                    scene.materials.push(mapped);
                    material_slots.insert(object.material.index(), slot);
                    slot
                }
            };
            if object.material.index().is_none() {
                self.warn(
                    &format!("object '{}'", object.name),
                    "has no material: glTF's default material (white diffuse, albedo 1.0) is used",
                );
            }
            let object_index = scene.objects.len() as u32;
            let first_triangle = scene.triangle_object.len() as u32;
            let mut area = 0.0;
            for triangle in &kept {
                area += triangle.area();
                for &p in &triangle.positions {
                    scene.bounds_min = scene.bounds_min.min(p);
                    scene.bounds_max = scene.bounds_max.max(p);
                }
                scene.positions.extend_from_slice(&triangle.positions);
                scene.normals.extend_from_slice(&triangle.normals);
                scene.triangle_object.push(object_index);
            }
            scene.objects.push(Object {
                name: object.name,
                material,
                node: object.node,
                first_triangle,
                triangle_count: kept.len() as u32,
                area,
            });
        }

        Ok(())
    }

    /// Depth-first walk of the scene's node trees in file order.
    fn walk(&mut self, gltf_scene: &gltf::Scene<'a>) -> Result<Collected<'a>> {
        enum Step<'n> {
            Enter(gltf::Node<'n>, Option<usize>),
            Exit,
        }
        let nodes: Vec<gltf::Node<'a>> = self.document.nodes().collect();
        let scene_label = label("scene", gltf_scene.name(), gltf_scene.index());
        let parent_label = |parent: Option<usize>| match parent {
            Some(p) => node_label(&nodes[p]),
            None => format!("the root list of {scene_label}"),
        };
        // The parent each node was reached from (None inside: a root), to catch a second one.
        let mut reached_from: Vec<Option<Option<usize>>> = vec![None; nodes.len()];
        let mut on_path = vec![false; nodes.len()];
        let mut path: Vec<(usize, Mat4)> = Vec::new();
        let mut collected = Collected::default();

        let roots: Vec<gltf::Node<'a>> = gltf_scene.nodes().collect();
        let mut stack: Vec<Step> = roots
            .into_iter()
            .rev()
            .map(|n| Step::Enter(n, None))
            .collect();
        while let Some(step) = stack.pop() {
            let (node, parent) = match step {
                Step::Exit => {
                    if let Some((index, _)) = path.pop() {
                        on_path[index] = false;
                    }
                    continue;
                }
                Step::Enter(node, parent) => (node, parent),
            };
            let index = node.index();
            if on_path[index] {
                let start = path.iter().position(|&(n, _)| n == index).unwrap_or(0);
                let cycle: Vec<String> = path[start..]
                    .iter()
                    .map(|&(n, _)| node_label(&nodes[n]))
                    .chain(std::iter::once(node_label(&node)))
                    .collect();
                return Err(SceneError::NodeCycle {
                    file: self.file.to_owned(),
                    node: node_label(&node),
                    cycle: cycle.join(" → "),
                });
            }
            if let Some(first) = reached_from[index] {
                return Err(SceneError::SharedNode {
                    file: self.file.to_owned(),
                    node: node_label(&node),
                    first: parent_label(first),
                    second: parent_label(parent),
                });
            }
            reached_from[index] = Some(parent);

            let parent_world = path.last().map_or(Mat4::IDENTITY, |&(_, world)| world);
            let world = parent_world * self.local_transform(&node)?;
            if !world.is_finite() {
                return Err(SceneError::InvalidTransform {
                    file: self.file.to_owned(),
                    node: node_label(&node),
                    problem: "its world transform overflows to infinity: scale the scene down"
                        .to_owned(),
                });
            }
            self.visit(&node, world, &mut collected)?;

            on_path[index] = true;
            path.push((index, world));
            stack.push(Step::Exit);
            let children: Vec<_> = node.children().collect();
            stack.extend(
                children
                    .into_iter()
                    .rev()
                    .map(|child| Step::Enter(child, Some(index))),
            );
        }
        Ok(collected)
    }

    fn local_transform(&self, node: &gltf::Node) -> Result<Mat4> {
        let invalid = |problem: String| SceneError::InvalidTransform {
            file: self.file.to_owned(),
            node: node_label(node),
            problem,
        };
        match node.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                let m = Mat4::from_cols_array_2d(&matrix);
                if !m.is_finite() {
                    return Err(invalid("its matrix is not finite".to_owned()));
                }
                Ok(m)
            }
            gltf::scene::Transform::Decomposed {
                translation,
                rotation,
                scale,
            } => {
                let (t, r, s) = (
                    Vec3::from(translation),
                    Quat::from_array(rotation),
                    Vec3::from(scale),
                );
                if !(t.is_finite() && r.is_finite() && s.is_finite()) {
                    return Err(invalid(
                        "its translation, rotation or scale is not finite".to_owned(),
                    ));
                }
                let length = r.length();
                if length < 1e-6 {
                    return Err(invalid(
                        "its rotation quaternion has length 0: use a unit quaternion, e.g. [0, 0, 0, 1]"
                            .to_owned(),
                    ));
                }
                Ok(Mat4::from_scale_rotation_translation(s, r / length, t))
            }
        }
    }

    /// Collects what one node carries: a mesh, a camera, a light.
    fn visit(
        &mut self,
        node: &gltf::Node<'a>,
        world: Mat4,
        collected: &mut Collected<'a>,
    ) -> Result<()> {
        if node.skin().is_some() {
            self.warn(
                &node_label(node),
                "skin ignored: the mesh is used in its bind pose",
            );
        }
        if let Some(mesh) = node.mesh() {
            self.visit_mesh(node, &mesh, world, collected)?;
        }
        if let Some(camera) = node.camera() {
            if collected.camera.is_none() {
                collected.camera = Some(self.camera(node, &camera, world)?);
            } else {
                collected.ignored_cameras.push(format!(
                    "{} with {}",
                    node_label(node),
                    label("camera", camera.name(), camera.index())
                ));
            }
        }
        if let Some(light) = node.light()
            && let Some(point) = self.point_light(node, &light, world)?
        {
            collected.point_lights.push(point);
        }
        Ok(())
    }

    fn visit_mesh(
        &mut self,
        node: &gltf::Node<'a>,
        mesh: &gltf::Mesh<'a>,
        world: Mat4,
        collected: &mut Collected<'a>,
    ) -> Result<()> {
        let mesh_label = label("mesh", mesh.name(), mesh.index());
        let base_name = node
            .name()
            .or(mesh.name())
            .filter(|name| !name.is_empty())
            .map_or_else(|| format!("node {}", node.index()), str::to_owned);
        let primitives: Vec<gltf::Primitive<'a>> = mesh.primitives().collect();
        let Some(first) = primitives.first() else {
            self.warn(&mesh_label, "has no primitives");
            return Ok(());
        };
        let first_material = first.material().index();
        let shared = primitives
            .iter()
            .all(|p| p.material().index() == first_material);
        if mesh.weights().is_some() || primitives.iter().any(|p| p.morph_targets().len() > 0) {
            self.warn(&mesh_label, "morph targets ignored: the base shape is used");
        }
        if shared {
            let mut triangles = Vec::new();
            for primitive in &primitives {
                let element = format!("{mesh_label} primitive {}", primitive.index());
                triangles.extend(self.read_primitive(primitive, &element, node, world)?);
            }
            collected.objects.push(PendingObject {
                name: base_name,
                node: node.index(),
                material: first.material(),
                triangles,
            });
        } else {
            // An object has one material, so differing primitives become objects of their own.
            for primitive in &primitives {
                let element = format!("{mesh_label} primitive {}", primitive.index());
                collected.objects.push(PendingObject {
                    name: format!("{base_name}/primitive {}", primitive.index()),
                    node: node.index(),
                    material: primitive.material(),
                    triangles: self.read_primitive(primitive, &element, node, world)?,
                });
            }
        }
        Ok(())
    }

    fn read_primitive(
        &mut self,
        primitive: &gltf::Primitive,
        element: &str,
        node: &gltf::Node,
        world: Mat4,
    ) -> Result<Vec<Triangle>> {
        let invalid = |problem: String| SceneError::InvalidPrimitive {
            file: self.file.to_owned(),
            element: element.to_owned(),
            problem,
        };
        let mode = primitive.mode();
        if mode != Mode::Triangles {
            return Err(SceneError::UnsupportedPrimitiveMode {
                file: self.file.to_owned(),
                element: element.to_owned(),
                mode: format!("{} ({mode:?})", mode.as_gl_enum()),
            });
        }
        let position_accessor = primitive
            .get(&Semantic::Positions)
            .ok_or_else(|| invalid("has no POSITION attribute: add one".to_owned()))?;
        let positions = self.read_vec3(&position_accessor, element, "POSITION")?;
        if let Some((vertex, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(SceneError::NonFiniteVertex {
                file: self.file.to_owned(),
                element: element.to_owned(),
                vertex,
                detail: format!("has the non-finite position {}", fmt_vec3(*p)),
            });
        }
        let normals = match primitive.get(&Semantic::Normals) {
            Some(accessor) => {
                let normals = self.read_vec3(&accessor, element, "NORMAL")?;
                if normals.len() != positions.len() {
                    return Err(invalid(format!(
                        "NORMAL has {} entries but POSITION has {}: they must match",
                        normals.len(),
                        positions.len()
                    )));
                }
                Some(normals)
            }
            None => None,
        };
        let indices = match primitive.indices() {
            Some(accessor) => self.read_indices(&accessor, element)?,
            None => (0..positions.len() as u32).collect(),
        };
        if !indices.len().is_multiple_of(3) {
            return Err(invalid(format!(
                "has {} {}, not a multiple of 3: a triangle list needs three per triangle",
                indices.len(),
                if primitive.indices().is_some() {
                    "indices"
                } else {
                    "vertices"
                }
            )));
        }
        if let Some(&index) = indices.iter().find(|&&i| i as usize >= positions.len()) {
            return Err(SceneError::IndexOutOfRange {
                file: self.file.to_owned(),
                element: element.to_owned(),
                index,
                vertex_count: positions.len(),
            });
        }

        let world_positions: Vec<Vec3> = positions
            .iter()
            .map(|&p| world.transform_point3(p))
            .collect();
        if let Some(vertex) = world_positions.iter().position(|p| !p.is_finite()) {
            return Err(SceneError::NonFiniteVertex {
                file: self.file.to_owned(),
                element: element.to_owned(),
                vertex,
                detail: format!(
                    "at {} becomes non-finite under the transform of {}",
                    fmt_vec3(positions[vertex]),
                    node_label(node)
                ),
            });
        }
        // cofactor(M) = det(M) · M⁻ᵀ: the inverse transpose up to scale, defined for singular M.
        let m = Mat3::from_mat4(world);
        let cofactor = Mat3::from_cols(
            m.y_axis.cross(m.z_axis),
            m.z_axis.cross(m.x_axis),
            m.x_axis.cross(m.y_axis),
        );
        let mirrored = m.determinant() < 0.0;
        let normal_matrix = if mirrored { -cofactor } else { cofactor };
        let mut bad_normals = 0usize;
        let world_normals: Option<Vec<Option<Vec3>>> = normals.map(|normals| {
            normals
                .iter()
                .map(|&n| {
                    let world_normal = n
                        .try_normalize()
                        .and_then(|n| (normal_matrix * n).try_normalize());
                    bad_normals += usize::from(world_normal.is_none());
                    world_normal
                })
                .collect()
        });
        if bad_normals > 0 {
            self.warn(
                element,
                format!("{bad_normals} vertex normal(s) are NaN or zero: the geometric normal is used there"),
            );
        }

        let triangles = indices
            .chunks_exact(3)
            .map(|tri| {
                // A mirroring transform reverses the winding; swap two corners to keep the front.
                let corners = if mirrored {
                    [tri[0], tri[2], tri[1]]
                } else {
                    [tri[0], tri[1], tri[2]]
                }
                .map(|i| i as usize);
                let positions = corners.map(|i| world_positions[i]);
                let geometric = (positions[1] - positions[0])
                    .cross(positions[2] - positions[0])
                    .try_normalize()
                    .unwrap_or(Vec3::Z);
                let normals = corners.map(|i| {
                    world_normals
                        .as_ref()
                        .and_then(|normals| normals[i])
                        .unwrap_or(geometric)
                });
                Triangle { positions, normals }
            })
            .collect();
        Ok(triangles)
    }

    /// The bytes of a buffer view, checked against its buffer.
    fn view_bytes(
        &self,
        view: &gltf::buffer::View,
        element: &str,
        accessor: &str,
    ) -> Result<&[u8]> {
        let buffer = view.buffer();
        let data: &[u8] = &self.buffers[buffer.index()];
        let data = &data[..buffer.length().min(data.len())];
        let start = view.offset();
        match start
            .checked_add(view.length())
            .filter(|&end| end <= data.len())
        {
            Some(end) => Ok(&data[start..end]),
            None => Err(SceneError::AccessorOutOfBounds {
                file: self.file.to_owned(),
                element: element.to_owned(),
                accessor: accessor.to_owned(),
                detail: format!(
                    "{} spans bytes {start}..{} of {}, which has {} bytes",
                    label("bufferView", view.name(), view.index()),
                    start as u128 + view.length() as u128,
                    label("buffer", buffer.name(), buffer.index()),
                    data.len()
                ),
            }),
        }
    }

    /// Decodes `accessor` (dense part, then sparse substitutions) with every read bounds-checked.
    /// `size` is the byte size of one element, `decode` reads one element from `size` bytes.
    fn read_accessor<T: Copy + Default>(
        &self,
        accessor: &gltf::Accessor,
        element: &str,
        accessor_label: &str,
        size: usize,
        decode: impl Fn(&[u8]) -> T,
    ) -> Result<Vec<T>> {
        let out_of_bounds = |detail: String| SceneError::AccessorOutOfBounds {
            file: self.file.to_owned(),
            element: element.to_owned(),
            accessor: accessor_label.to_owned(),
            detail,
        };
        let count = accessor.count();
        let mut values = match accessor.view() {
            Some(view) => {
                let bytes = self.view_bytes(&view, element, accessor_label)?;
                let stride = view.stride().unwrap_or(size);
                if stride < size {
                    return Err(out_of_bounds(format!(
                        "byteStride {stride} of {} is smaller than one element ({size} bytes)",
                        label("bufferView", view.name(), view.index())
                    )));
                }
                let offset = accessor.offset();
                let needed = match count {
                    0 => Some(0),
                    _ => (count - 1)
                        .checked_mul(stride)
                        .and_then(|n| n.checked_add(size))
                        .and_then(|n| n.checked_add(offset)),
                };
                match needed {
                    Some(needed) if needed <= bytes.len() => {}
                    _ => {
                        return Err(out_of_bounds(format!(
                            "{count} elements of {size} bytes (stride {stride}) from byteOffset {offset} need {} bytes, but {} has {}",
                            needed.map_or_else(|| "more than 2^64".to_owned(), |n| n.to_string()),
                            label("bufferView", view.name(), view.index()),
                            bytes.len()
                        )));
                    }
                }
                (0..count)
                    .map(|i| decode(&bytes[offset + i * stride..offset + i * stride + size]))
                    .collect()
            }
            None => {
                // No data bounds the count here, so bound it before allocating.
                if count > MAX_VIEWLESS_COUNT {
                    return Err(out_of_bounds(format!(
                        "it has no bufferView and a count of {count} (at most {MAX_VIEWLESS_COUNT} are read without data)"
                    )));
                }
                vec![T::default(); count]
            }
        };
        if let Some(sparse) = accessor.sparse() {
            let n = sparse.count();
            if n > count {
                return Err(out_of_bounds(format!(
                    "its sparse count {n} exceeds its count {count}"
                )));
            }
            let indices = sparse.indices();
            let index_size = match indices.index_type() {
                gltf::accessor::sparse::IndexType::U8 => 1,
                gltf::accessor::sparse::IndexType::U16 => 2,
                gltf::accessor::sparse::IndexType::U32 => 4,
            };
            let index_bytes = self.view_bytes(&indices.view(), element, accessor_label)?;
            let index_offset = indices.offset();
            let value_bytes = self.view_bytes(&sparse.values().view(), element, accessor_label)?;
            let value_offset = sparse.values().offset();
            // Sparse data is tightly packed; n ≤ count, which the dense part (or the cap) bounds.
            if index_offset.saturating_add(n * index_size) > index_bytes.len() {
                return Err(out_of_bounds(format!(
                    "its {n} sparse indices from byteOffset {index_offset} run past the end of their bufferView ({} bytes)",
                    index_bytes.len()
                )));
            }
            if value_offset.saturating_add(n * size) > value_bytes.len() {
                return Err(out_of_bounds(format!(
                    "its {n} sparse values from byteOffset {value_offset} run past the end of their bufferView ({} bytes)",
                    value_bytes.len()
                )));
            }
            for k in 0..n {
                let at = index_offset + k * index_size;
                let index = le_uint(&index_bytes[at..at + index_size]) as usize;
                if index >= count {
                    return Err(out_of_bounds(format!(
                        "sparse index {index} is not below its count {count}"
                    )));
                }
                let at = value_offset + k * size;
                values[index] = decode(&value_bytes[at..at + size]);
            }
        }
        Ok(values)
    }

    fn read_vec3(&self, accessor: &gltf::Accessor, element: &str, role: &str) -> Result<Vec<Vec3>> {
        let accessor_label = format!(
            "{} ({role})",
            label("accessor", accessor.name(), accessor.index())
        );
        if accessor.data_type() != DataType::F32 || accessor.dimensions() != Dimensions::Vec3 {
            return Err(SceneError::AccessorFormat {
                file: self.file.to_owned(),
                element: element.to_owned(),
                accessor: accessor_label,
                found: accessor_format(accessor),
                expected: "VEC3 of FLOAT".to_owned(),
            });
        }
        self.read_accessor(accessor, element, &accessor_label, 12, |b| {
            let f = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
            Vec3::new(f(0), f(4), f(8))
        })
    }

    fn read_indices(&self, accessor: &gltf::Accessor, element: &str) -> Result<Vec<u32>> {
        let accessor_label = format!(
            "{} (indices)",
            label("accessor", accessor.name(), accessor.index())
        );
        let size = match (accessor.dimensions(), accessor.data_type()) {
            (Dimensions::Scalar, DataType::U8) => 1,
            (Dimensions::Scalar, DataType::U16) => 2,
            (Dimensions::Scalar, DataType::U32) => 4,
            _ => {
                return Err(SceneError::AccessorFormat {
                    file: self.file.to_owned(),
                    element: element.to_owned(),
                    accessor: accessor_label,
                    found: accessor_format(accessor),
                    expected: "SCALAR of UNSIGNED_BYTE, UNSIGNED_SHORT or UNSIGNED_INT".to_owned(),
                });
            }
        };
        self.read_accessor(accessor, element, &accessor_label, size, le_uint)
    }

    fn camera(&self, node: &gltf::Node, camera: &gltf::Camera, world: Mat4) -> Result<Camera> {
        let camera_label = format!(
            "{} on {}",
            label("camera", camera.name(), camera.index()),
            node_label(node)
        );
        let invalid = |problem: String| SceneError::InvalidCamera {
            file: self.file.to_owned(),
            camera: camera_label.clone(),
            problem,
        };
        let perspective = match camera.projection() {
            gltf::camera::Projection::Perspective(perspective) => perspective,
            gltf::camera::Projection::Orthographic(_) => {
                return Err(SceneError::OrthographicCamera {
                    file: self.file.to_owned(),
                    camera: camera_label,
                });
            }
        };
        let yfov = perspective.yfov();
        if !(yfov.is_finite() && yfov > 0.0 && yfov < std::f32::consts::PI) {
            return Err(invalid(format!(
                "yfov {yfov} is not between 0 and π: give the vertical field of view in radians"
            )));
        }
        let aspect_ratio = perspective.aspect_ratio();
        if let Some(aspect) = aspect_ratio
            && !(aspect.is_finite() && aspect > 0.0)
        {
            return Err(invalid(format!(
                "aspectRatio {aspect} is not positive: give width / height, or leave it out"
            )));
        }
        let det = Mat3::from_mat4(world).determinant();
        if det.is_nan() || det.abs() <= 1e-12 {
            return Err(invalid(
                "its node's world transform is singular (a scale of 0): the camera has no orientation"
                    .to_owned(),
            ));
        }
        let name = node
            .name()
            .or(camera.name())
            .filter(|name| !name.is_empty())
            .map_or_else(|| format!("node {}", node.index()), str::to_owned);
        Ok(Camera {
            name,
            world_from_camera: world,
            yfov,
            aspect_ratio,
        })
    }

    fn point_light(
        &mut self,
        node: &gltf::Node,
        light: &gltf::khr_lights_punctual::Light,
        world: Mat4,
    ) -> Result<Option<PointLight>> {
        let light_label = format!(
            "{} on {}",
            label("light", light.name(), light.index()),
            node_label(node)
        );
        let kind = match light.kind() {
            gltf::khr_lights_punctual::Kind::Point => None,
            gltf::khr_lights_punctual::Kind::Spot { .. } => Some("spot"),
            gltf::khr_lights_punctual::Kind::Directional => Some("directional"),
        };
        if let Some(kind) = kind {
            return Err(SceneError::UnsupportedLight {
                file: self.file.to_owned(),
                light: light_label,
                kind: kind.to_owned(),
            });
        }
        let invalid = |problem: &str| SceneError::InvalidLight {
            file: self.file.to_owned(),
            light: light_label.clone(),
            problem: problem.to_owned(),
        };
        let color = Vec3::from(light.color());
        let intensity = light.intensity();
        if !(color.is_finite() && intensity.is_finite()) {
            return Err(invalid(
                "its color or intensity is not finite: use finite values",
            ));
        }
        if color.min_element() < 0.0 || intensity < 0.0 {
            return Err(invalid(
                "its color or intensity is negative: use values ≥ 0",
            ));
        }
        if light.range().is_some() {
            self.warn(
                &light_label,
                "range ignored: the light falls off with the inverse square of the distance",
            );
        }
        let radiant_intensity = color * intensity;
        if radiant_intensity.max_element() <= 0.0 {
            self.warn(&light_label, "has zero intensity: ignored");
            return Ok(None);
        }
        let name = node
            .name()
            .or(light.name())
            .filter(|name| !name.is_empty())
            .map_or_else(|| format!("node {}", node.index()), str::to_owned);
        Ok(Some(PointLight {
            name,
            position: world.transform_point3(Vec3::ZERO),
            intensity: radiant_intensity,
        }))
    }

    /// docs/scenes.md: one glTF material → one BSDF (+ emission). See the module docs for the table.
    fn map_material(&mut self, material: &gltf::Material) -> Result<Material> {
        let material_label = material_label(material);
        let name = match material.index() {
            Some(index) => material
                .name()
                .filter(|name| !name.is_empty())
                .map_or_else(|| format!("material {index}"), str::to_owned),
            None => "default material".to_owned(),
        };
        let invalid = |problem: String| SceneError::InvalidMaterial {
            file: self.file.to_owned(),
            material: material_label.clone(),
            problem,
        };
        let pbr = material.pbr_metallic_roughness();
        let [r, g, b, alpha] = pbr.base_color_factor();
        let metallic = pbr.metallic_factor();
        let roughness = pbr.roughness_factor();
        let transmission = material
            .transmission()
            .map_or(0.0, |t| t.transmission_factor());
        let emissive = Vec3::from(material.emissive_factor());
        let strength = material.emissive_strength().unwrap_or(1.0);
        let factors = [
            (
                "baseColorFactor",
                [r, g, b, alpha].iter().all(|v| v.is_finite()),
            ),
            ("metallicFactor", metallic.is_finite()),
            ("roughnessFactor", roughness.is_finite()),
            ("transmissionFactor", transmission.is_finite()),
            ("emissiveFactor", emissive.is_finite()),
            ("emissiveStrength", strength.is_finite()),
        ];
        if let Some((factor, _)) = factors.iter().find(|(_, finite)| !finite) {
            return Err(invalid(format!(
                "{factor} is not finite: use finite values"
            )));
        }

        let base = Vec3::new(r, g, b);
        let base = self.clamped(
            &material_label,
            "baseColorFactor",
            base,
            Vec3::ZERO,
            Vec3::ONE,
        );
        let metallic = self.clamped_scalar(&material_label, "metallicFactor", metallic);
        let roughness = self.clamped_scalar(&material_label, "roughnessFactor", roughness);
        let transmission = self.clamped_scalar(&material_label, "transmissionFactor", transmission);
        let emissive = self.clamped(
            &material_label,
            "emissiveFactor",
            emissive,
            Vec3::ZERO,
            Vec3::INFINITY,
        );
        if emissive.max_element() > 1.0 {
            // Out of glTF's range, but the intent is unambiguous: keep it.
            self.warn(
                &material_label,
                format!(
                    "emissiveFactor {} exceeds glTF's [0, 1]: used as is (KHR_materials_emissive_strength is the standard way to go brighter)",
                    fmt_vec3(emissive)
                ),
            );
        }
        let strength = if strength < 0.0 {
            self.warn(
                &material_label,
                format!("emissiveStrength {strength} clamped to 0"),
            );
            0.0
        } else {
            strength
        };

        let mut textures = Vec::new();
        if pbr.base_color_texture().is_some() {
            textures.push("baseColorTexture");
        }
        if pbr.metallic_roughness_texture().is_some() {
            textures.push("metallicRoughnessTexture");
        }
        if material.normal_texture().is_some() {
            textures.push("normalTexture");
        }
        if material.occlusion_texture().is_some() {
            textures.push("occlusionTexture");
        }
        if material.emissive_texture().is_some() {
            textures.push("emissiveTexture");
        }
        if material
            .transmission()
            .and_then(|t| t.transmission_texture())
            .is_some()
        {
            textures.push("transmissionTexture");
        }
        if !textures.is_empty() {
            self.warn(
                &material_label,
                format!(
                    "textures ignored ({}): the factors are used",
                    textures.join(", ")
                ),
            );
        }
        if material.alpha_mode() != gltf::material::AlphaMode::Opaque || alpha < 1.0 {
            self.warn(
                &material_label,
                format!(
                    "alpha ignored (alphaMode {:?}, baseColorFactor alpha {alpha}): the surface is opaque",
                    material.alpha_mode()
                ),
            );
        }
        if let Some(index) = material.index() {
            let extensions = self
                .raw
                .get("materials")
                .and_then(|materials| materials.get(index))
                .and_then(|m| m.get("extensions"))
                .and_then(serde_json::Value::as_object);
            for extension in extensions.into_iter().flat_map(|e| e.keys()) {
                if !SUPPORTED_EXTENSIONS.contains(&extension.as_str()) {
                    self.warn(&material_label, format!("extension {extension} ignored"));
                }
            }
        }

        let is_metal = metallic >= 0.5;
        if metallic > 0.0 && metallic < 1.0 {
            self.warn(
                &material_label,
                format!(
                    "metallicFactor {metallic} is between 0 and 1: mapped to {} ({})",
                    u8::from(is_metal),
                    if is_metal { "metal" } else { "non-metal" }
                ),
            );
        }
        let transmits = transmission >= 0.5;
        if transmission > 0.0 && transmission < 1.0 {
            self.warn(
                &material_label,
                format!(
                    "transmissionFactor {transmission} is between 0 and 1: mapped to {} ({})",
                    u8::from(transmits),
                    if transmits {
                        "smooth dielectric"
                    } else {
                        "opaque"
                    }
                ),
            );
        }

        let bsdf = if material.index().is_none() {
            // glTF's default material is nominally a rough white metal; the contract asks for
            // white diffuse, which is what a viewer shows for "no material".
            Bsdf::Diffuse { albedo: Vec3::ONE }
        } else if is_metal {
            if transmits {
                self.warn(
                    &material_label,
                    "transmission ignored: the material is metallic and glTF metals do not transmit",
                );
            }
            if roughness == 0.0 {
                Bsdf::Mirror { reflectance: base }
            } else {
                Bsdf::Conductor {
                    alpha: roughness * roughness,
                    f0: base,
                }
            }
        } else if transmits {
            if roughness > 0.0 {
                return Err(SceneError::RoughTransmission {
                    file: self.file.to_owned(),
                    material: material_label,
                    roughness,
                });
            }
            let ior = material.ior().unwrap_or(1.5);
            if !(ior.is_finite() && ior >= 1.0) {
                return Err(invalid(format!(
                    "KHR_materials_ior ior {ior} is below 1: a dielectric needs ior ≥ 1 (glass ≈ 1.5)"
                )));
            }
            if base != Vec3::ONE {
                self.warn(
                    &material_label,
                    format!(
                        "baseColorFactor tint {} ignored: the smooth dielectric is clear",
                        fmt_vec3(base)
                    ),
                );
            }
            Bsdf::Dielectric { ior }
        } else {
            Bsdf::Diffuse { albedo: base }
        };
        Ok(Material {
            name,
            bsdf,
            emission: emissive * strength,
        })
    }

    fn clamped(&mut self, element: &str, factor: &str, v: Vec3, lo: Vec3, hi: Vec3) -> Vec3 {
        let c = v.clamp(lo, hi);
        if c != v {
            self.warn(
                element,
                format!("{factor} {} clamped to {}", fmt_vec3(v), fmt_vec3(c)),
            );
        }
        c
    }

    fn clamped_scalar(&mut self, element: &str, factor: &str, v: f32) -> f32 {
        let c = v.clamp(0.0, 1.0);
        if c != v {
            self.warn(element, format!("{factor} {v} clamped to {c}"));
        }
        c
    }

    /// `extras.width/height` of the loaded scene, else of `asset`.
    fn default_resolution(
        &mut self,
        gltf_scene: &gltf::Scene,
        scene_label: &str,
    ) -> Option<(u32, u32)> {
        let sources = [
            (gltf_scene.extras(), format!("{scene_label} extras")),
            (
                &self.document.as_json().asset.extras,
                "asset extras".to_owned(),
            ),
        ];
        for (extras, element) in sources {
            let Some(raw) = extras else { continue };
            match parse_resolution(raw.get()) {
                Ok(Some(resolution)) => return Some(resolution),
                Ok(None) => {}
                Err(problem) => self.warn(
                    &element,
                    format!("{problem}: ignored (the image size comes from the command line)"),
                ),
            }
        }
        None
    }

    fn warn_unsupported_extensions(&mut self) {
        let document = self.document;
        for extension in document.extensions_used() {
            if !SUPPORTED_EXTENSIONS.contains(&extension) {
                let already = self
                    .warnings
                    .iter()
                    .any(|w| w.ends_with(&format!("extension {extension} ignored")));
                if !already {
                    self.warn("extensionsUsed", format!("extension {extension} ignored"));
                }
            }
        }
    }
}

/// The extensions this loader reads; others are ignored with a warning.
const SUPPORTED_EXTENSIONS: [&str; 4] = [
    "KHR_lights_punctual",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_emissive_strength",
];

/// Largest element count read from an accessor without a bufferView (zeros plus sparse values).
const MAX_VIEWLESS_COUNT: usize = 1 << 24;

fn le_uint(bytes: &[u8]) -> u32 {
    bytes
        .iter()
        .rev()
        .fold(0, |acc, &b| (acc << 8) | u32::from(b))
}

fn accessor_format(accessor: &gltf::Accessor) -> String {
    let dimensions = match accessor.dimensions() {
        Dimensions::Scalar => "SCALAR",
        Dimensions::Vec2 => "VEC2",
        Dimensions::Vec3 => "VEC3",
        Dimensions::Vec4 => "VEC4",
        Dimensions::Mat2 => "MAT2",
        Dimensions::Mat3 => "MAT3",
        Dimensions::Mat4 => "MAT4",
    };
    let component = match accessor.data_type() {
        DataType::I8 => "BYTE",
        DataType::U8 => "UNSIGNED_BYTE",
        DataType::I16 => "SHORT",
        DataType::U16 => "UNSIGNED_SHORT",
        DataType::U32 => "UNSIGNED_INT",
        DataType::F32 => "FLOAT",
    };
    let normalized = if accessor.normalized() {
        " (normalized)"
    } else {
        ""
    };
    format!("{dimensions} of {component}{normalized}")
}

/// `{"width": W, "height": H}` → `Some((W, H))`; neither key → `None`; anything else → why not.
fn parse_resolution(text: &str) -> Result<Option<(u32, u32)>, String> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let Some(object) = value.as_object() else {
        return Ok(None);
    };
    let dimension = |key: &str| -> Result<u32, String> {
        let v = &object[key];
        v.as_u64()
            .or_else(|| {
                v.as_f64()
                    .filter(|f| f.fract() == 0.0 && *f >= 0.0)
                    .map(|f| f as u64)
            })
            .filter(|&n| n > 0 && n <= u64::from(u32::MAX))
            .map(|n| n as u32)
            .ok_or_else(|| format!("{key} {v} is not a positive integer"))
    };
    match (object.contains_key("width"), object.contains_key("height")) {
        (false, false) => Ok(None),
        (true, true) => Ok(Some((dimension("width")?, dimension("height")?))),
        _ => Err("width and height must be given together".to_owned()),
    }
}

/// The bytes behind a buffer URI: base64 `data:`, `file:` or a path relative to `base_dir`.
fn read_uri(uri: &str, base_dir: Option<&Path>) -> Result<Vec<u8>, String> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((header, data)) = rest.split_once(',') else {
            return Err(
                "its data: URI has no ',': expected data:application/octet-stream;base64,<data>"
                    .to_owned(),
            );
        };
        if !header.ends_with(";base64") {
            return Err("its data: URI is not base64 (only ';base64,' data URIs are supported): re-encode it as base64".to_owned());
        }
        return decode_base64(data).map_err(|problem| {
            format!("its data: URI is not valid base64 ({problem}): re-encode the buffer")
        });
    }
    let path = if let Some(rest) = uri.strip_prefix("file://") {
        rest
    } else if let Some(rest) = uri.strip_prefix("file:") {
        rest
    } else if has_scheme(uri) {
        return Err(
            "its URI scheme is not supported: use a relative path or a base64 data: URI".to_owned(),
        );
    } else {
        uri
    };
    let path = percent_decode(path).ok_or_else(|| {
        "its uri is not valid UTF-8 after percent-decoding: fix the uri".to_owned()
    })?;
    let Some(base_dir) = base_dir else {
        return Err("an external buffer cannot be resolved for a scene loaded from memory: embed it as a base64 data: URI".to_owned());
    };
    let path = base_dir.join(path);
    std::fs::read(&path).map_err(|error| {
        format!(
            "cannot read {}: {error}; put the file next to the glTF file or fix the uri",
            path.display()
        )
    })
}

/// RFC 3986 scheme (`http:`, `urn:` …); a single letter is taken to be a drive (`C:`).
fn has_scheme(uri: &str) -> bool {
    match uri.split_once(':') {
        Some((scheme, _)) => {
            scheme.len() > 1
                && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        }
        None => false,
    }
}

fn percent_decode(text: &str) -> Option<String> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        match (
            bytes[i],
            bytes.get(i + 1).copied().and_then(hex),
            bytes.get(i + 2).copied().and_then(hex),
        ) {
            (b'%', Some(hi), Some(lo)) => {
                out.push((hi * 16 + lo) as u8);
                i += 3;
            }
            (b, _, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8(out).ok()
}

/// Standard (or URL-safe) base64, padding optional.
fn decode_base64(text: &str) -> Result<Vec<u8>, String> {
    let data = text.as_bytes();
    let data = data
        .strip_suffix(b"==")
        .or_else(|| data.strip_suffix(b"="))
        .unwrap_or(data);
    if data.len() % 4 == 1 {
        return Err(format!(
            "{} characters cannot be complete base64",
            data.len()
        ));
    }
    let mut out = Vec::with_capacity(data.len() / 4 * 3 + 2);
    let (mut acc, mut bits) = (0u32, 0u32);
    for (at, &c) in data.iter().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => {
                return Err(format!(
                    "byte {c:#04x} at offset {at} is not a base64 character"
                ));
            }
        };
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Ok(out)
}

/// How a mesh's triangles are wound, read from its edges (vertices welded by exact position).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Winding {
    /// Some edge is not shared by exactly two triangles: no inside to speak of.
    Open,
    /// Closed, but some edge is walked the same way by both its triangles.
    Mixed,
    /// Closed and consistent, the winding's normals pointing out (signed volume > 0).
    Outward(f64),
    /// Closed and consistent, the normals pointing in (signed volume ≤ 0).
    Inward(f64),
}

/// The winding of a triangle mesh (see [`Winding`]); the signed volume is
/// `Σ a·(b × c) / 6` over the triangles `(a, b, c)`.
pub fn winding(triangles: &[[Vec3; 3]]) -> Winding {
    let key = |p: Vec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    let mut id = |p: Vec3| {
        let n = ids.len() as u32;
        *ids.entry(key(p)).or_insert(n)
    };
    // Directed edge → times walked.
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    let mut volume = 0.0f64;
    for t in triangles {
        let v = [id(t[0]), id(t[1]), id(t[2])];
        for k in 0..3 {
            *edges.entry((v[k], v[(k + 1) % 3])).or_insert(0) += 1;
        }
        let [a, b, c] = t.map(|p| p.as_dvec3());
        volume += a.dot(b.cross(c)) / 6.0;
    }
    let mut mixed = false;
    for (&(a, b), &n) in &edges {
        let back = edges.get(&(b, a)).copied().unwrap_or(0);
        match (n, back) {
            (1, 1) => {}
            (2, 0) | (0, 2) => mixed = true,
            _ => return Winding::Open,
        }
    }
    if mixed {
        Winding::Mixed
    } else if volume > 0.0 {
        Winding::Outward(volume)
    } else {
        Winding::Inward(volume)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_known_vectors() {
        assert_eq!(decode_base64("").unwrap(), b"");
        assert_eq!(decode_base64("Zg==").unwrap(), b"f");
        assert_eq!(decode_base64("Zm8=").unwrap(), b"fo");
        assert_eq!(decode_base64("Zm9v").unwrap(), b"foo");
        assert_eq!(decode_base64("Zm9vYg").unwrap(), b"foob");
        assert_eq!(decode_base64("Zm9vYmFy").unwrap(), b"foobar");
        assert!(decode_base64("Zm9vY").is_err());
        assert!(decode_base64("Zm9v!A==").is_err());
    }

    #[test]
    fn percent_decoding_and_schemes() {
        assert_eq!(percent_decode("a%20b.bin").as_deref(), Some("a b.bin"));
        assert_eq!(percent_decode("100%").as_deref(), Some("100%"));
        assert_eq!(percent_decode("%FF"), None);
        assert!(has_scheme("http://x/y.bin"));
        assert!(!has_scheme("C:/x.bin"));
        assert!(!has_scheme("meshes/x.bin"));
    }

    #[test]
    fn glb_headers_that_lie_are_errors() {
        assert!(split_container(b"glTF\x02\0\0\0").is_err());
        assert!(split_container(b"glTF\x02\0\0\0\x04\0\0\0").is_err());
        assert!(split_container(b"glTF\x02\0\0\0\xff\0\0\0").is_err());
        assert!(split_container(b"glTF\x01\0\0\0\x0c\0\0\0").is_err());
        // A header alone has no JSON chunk.
        assert!(split_container(b"glTF\x02\0\0\0\x0c\0\0\0").is_err());
        let mut glb = b"glTF\x02\0\0\0\x18\0\0\0\x04\0\0\0JSON{}  ".to_vec();
        assert_eq!(split_container(&glb).unwrap(), (&b"{}  "[..], None));
        glb[8] = 0x20;
        glb.extend_from_slice(b"\x00\x01\0\0BIN\0");
        assert!(
            split_container(&glb).is_err(),
            "BIN chunk longer than the file"
        );
    }

    /// The cube's winding read from its edges: outward, all reversed, one face reversed, one
    /// face missing.
    #[test]
    fn winding_of_closed_open_and_mixed_meshes() {
        let c = |i: usize| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32);
        let faces = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let cube: Vec<[Vec3; 3]> = faces
            .iter()
            .flat_map(|&[a, b, cc, d]| [[c(a), c(b), c(cc)], [c(a), c(cc), c(d)]])
            .collect();
        let flip = |t: &[Vec3; 3]| [t[0], t[2], t[1]];
        assert!(matches!(winding(&cube), Winding::Outward(v) if (v - 1.0).abs() < 1e-9));
        let reversed: Vec<_> = cube.iter().map(flip).collect();
        assert!(matches!(winding(&reversed), Winding::Inward(v) if (v + 1.0).abs() < 1e-9));
        let mut one_flipped = cube.clone();
        one_flipped[0] = flip(&one_flipped[0]);
        one_flipped[1] = flip(&one_flipped[1]);
        assert_eq!(winding(&one_flipped), Winding::Mixed);
        assert_eq!(winding(&cube[2..]), Winding::Open);
    }

    #[test]
    fn resolution_extras() {
        assert_eq!(
            parse_resolution(r#"{"width": 64, "height": 48}"#),
            Ok(Some((64, 48)))
        );
        assert_eq!(
            parse_resolution(r#"{"width": 64.0, "height": 48}"#),
            Ok(Some((64, 48)))
        );
        assert_eq!(parse_resolution(r#"{"note": 1}"#), Ok(None));
        assert!(parse_resolution(r#"{"width": 64}"#).is_err());
        assert!(parse_resolution(r#"{"width": -1, "height": 2}"#).is_err());
        assert!(parse_resolution(r#"{"width": 1.5, "height": 2}"#).is_err());
    }
}
