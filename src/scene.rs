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

    /// A scene with a camera and nothing else (objects come from [`Self::push_object`]).
    pub fn empty(name: &str, camera: Camera) -> Scene {
        Scene {
            name: name.into(),
            source: "<code>".into(),
            positions: Vec::new(),
            normals: Vec::new(),
            triangle_object: Vec::new(),
            objects: Vec::new(),
            materials: Vec::new(),
            point_lights: Vec::new(),
            camera,
            default_resolution: None,
            bounds_min: Vec3::splat(f32::INFINITY),
            bounds_max: Vec3::splat(f32::NEG_INFINITY),
            report: LoadReport::default(),
        }
    }

    /// Appends one object of a new material: `positions` and `normals` three per triangle
    /// (front by the winding), its area summed, the bounds grown.
    pub fn push_object(
        &mut self,
        name: &str,
        positions: &[Vec3],
        normals: &[Vec3],
        material: Material,
    ) {
        let first = (self.positions.len() / 3) as u32;
        let count = (positions.len() / 3) as u32;
        let object = self.objects.len() as u32;
        self.positions.extend_from_slice(positions);
        self.normals.extend_from_slice(normals);
        self.triangle_object
            .extend(std::iter::repeat_n(object, count as usize));
        let area = positions
            .chunks(3)
            .map(|t| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length())
            .sum();
        self.objects.push(Object {
            name: name.into(),
            material: self.materials.len() as u32,
            node: object as usize,
            first_triangle: first,
            triangle_count: count,
            area,
        });
        self.materials.push(material);
        for p in positions {
            self.bounds_min = self.bounds_min.min(*p);
            self.bounds_max = self.bounds_max.max(*p);
        }
    }

    /// This scene with every point light replaced by an emissive sphere of `radius` around its
    /// position (an icosphere of 320 facets, black, of radiance `I / (area / 4)`: its mean
    /// intensity is the light's in every direction), which the path tracer can sample. A
    /// uniformly bright sphere lights an unoccluded point exactly as a point light at its
    /// centre does, so the two differ at shadow edges and by the facets only.
    pub fn with_sphere_lights(&self, radius: f32) -> Scene {
        let mut out = self.clone();
        out.point_lights.clear();
        for light in &self.point_lights {
            let (p, n) = icosphere(2, radius, light.position);
            let area: f32 = p
                .chunks(3)
                .map(|t| 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length())
                .sum();
            out.push_object(
                &format!("{} (sphere)", light.name),
                &p,
                &n,
                Material {
                    name: format!("{} (sphere)", light.name),
                    bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
                    emission: light.intensity / (area / 4.0),
                },
            );
        }
        out
    }
}

/// An icosphere of `level` subdivisions (20·4^level triangles) of radius `r` around `centre`,
/// wound outward, with smooth normals (the sphere's, per vertex; a coarse one has shading
/// normals far from its facets' geometric ones): positions and normals, three per triangle.
pub fn icosphere(level: u32, r: f32, centre: Vec3) -> (Vec<Vec3>, Vec<Vec3>) {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid = std::collections::HashMap::new();
        let mut split = |a: usize, b: usize, v: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push((v[a] + v[b]).normalize());
                v.len() - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let (ab, bc, ca) = (
                split(a, b, &mut v),
                split(b, c, &mut v),
                split(c, a, &mut v),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let mut positions = Vec::with_capacity(faces.len() * 3);
    let mut normals = Vec::with_capacity(faces.len() * 3);
    for f in faces {
        let mut tri = f.map(|i| v[i]);
        if (tri[1] - tri[0]).cross(tri[2] - tri[0]).dot(tri[0]) < 0.0 {
            tri.swap(1, 2);
        }
        positions.extend(tri.map(|p| centre + p * r));
        normals.extend(tri);
    }
    (positions, normals)
}
