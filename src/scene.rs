//! The scene model: what a glTF file becomes once it has been mapped onto the material contract
//! of docs/scenes.md. Everything downstream (BVH, lights, integrators, photon shooting) reads this.
//!
//! Triangles are stored flat: triangle `i` has vertices `positions[3i..3i+3]` and shading normals
//! `normals[3i..3i+3]` (the geometric normal replicated when the glTF mesh has no normals).
//! Winding is glTF's: counter-clockwise seen from the front, so the geometric normal
//! `(v1 - v0) × (v2 - v0)` points to the front. One-sided emitters emit towards the front.

use glam::{Mat4, Vec3};

use crate::render::bsdf::Bsdf;

pub mod bundled;
pub mod info;
pub mod load;

pub use crate::render::bsdf::SurfaceKind;

/// A glTF material mapped onto the contract.
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    pub bsdf: Bsdf,
    /// Emitted radiance (emissiveFactor × emissive_strength); zero for non-emitters.
    pub emission: Vec3,
}

impl Material {
    pub fn is_emitter(&self) -> bool {
        self.emission.max_element() > 0.0
    }
}

/// One mesh node of the glTF file: the unit geometric segmentation sees.
#[derive(Clone, Debug)]
pub struct Object {
    pub name: String,
    pub material: u32,
    /// Index of the glTF node this object came from.
    pub node: usize,
    pub first_triangle: u32,
    pub triangle_count: u32,
    /// Total surface area of the kept triangles (world space).
    pub area: f32,
}

/// A KHR_lights_punctual point light.
#[derive(Clone, Debug)]
pub struct PointLight {
    pub name: String,
    pub position: Vec3,
    /// Radiant intensity in W/sr (colour × intensity).
    pub intensity: Vec3,
}

/// A pinhole perspective camera.
#[derive(Clone, Debug)]
pub struct Camera {
    pub name: String,
    /// Camera-to-world transform; the camera looks down its local −Z with +Y up (glTF).
    pub world_from_camera: Mat4,
    /// Vertical field of view in radians.
    pub yfov: f32,
    /// Aspect ratio from the glTF file, if it gave one (width / height).
    pub aspect_ratio: Option<f32>,
}

/// Counters of what loading skipped or changed.
#[derive(Clone, Debug, Default)]
pub struct LoadReport {
    /// Zero-area or degenerate triangles skipped.
    pub degenerate_triangles: usize,
    /// Human-readable warnings (material mappings, no lights, ...), each naming file and element.
    pub warnings: Vec<String>,
}

/// A loaded scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Short name (file stem), e.g. `glass-egg`.
    pub name: String,
    /// Where it was loaded from (a path, or `<embedded>/name`).
    pub source: String,
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    /// Object index of every triangle.
    pub triangle_object: Vec<u32>,
    pub objects: Vec<Object>,
    pub materials: Vec<Material>,
    pub point_lights: Vec<PointLight>,
    pub camera: Camera,
    /// `extras.width/height` of the scene (root `scene` extras), if present.
    pub default_resolution: Option<(u32, u32)>,
    pub bounds_min: Vec3,
    pub bounds_max: Vec3,
    pub report: LoadReport,
}

impl Scene {
    pub fn triangle_count(&self) -> usize {
        self.triangle_object.len()
    }

    /// The three vertices of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        [
            self.positions[3 * i],
            self.positions[3 * i + 1],
            self.positions[3 * i + 2],
        ]
    }

    /// The material of triangle `i`.
    #[inline]
    pub fn triangle_material(&self, i: usize) -> &Material {
        &self.materials[self.objects[self.triangle_object[i] as usize].material as usize]
    }

    /// Length of the bounding-box diagonal.
    pub fn diagonal(&self) -> f32 {
        (self.bounds_max - self.bounds_min).length()
    }
}
