//! The glTF loader against small documents built here: the material contract of docs/scenes.md row by
//! row, transforms and winding, degenerate triangles, and every kind of broken input, each
//! expected to fail with its own error variant naming the file and the element.

use glam::Vec3;
use glimpse::render::bsdf::Bsdf;
use glimpse::scene::Scene;
use glimpse::scene::info::describe;
use glimpse::scene::load::{SceneError, load_scene, load_scene_from_slice};
use serde_json::{Value, json};

const FILE: &str = "tests/quad.gltf";

fn base64(data: &[u8]) -> String {
    const TABLE: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for chunk in data.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &b)| n | u32::from(b) << (16 - 8 * i));
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(TABLE[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A glTF document under construction: one binary buffer, accessors appended to it.
struct Doc {
    bin: Vec<u8>,
    json: Value,
}

impl Doc {
    fn empty() -> Doc {
        Doc {
            bin: Vec::new(),
            json: json!({
                "asset": {"version": "2.0"},
                "scene": 0,
                "scenes": [{"name": "Main", "nodes": []}],
                "nodes": [], "meshes": [], "materials": [], "accessors": [], "bufferViews": [],
                "cameras": [],
                "extensionsUsed": ["KHR_lights_punctual"],
                "extensions": {"KHR_lights_punctual": {"lights": []}}
            }),
        }
    }

    fn push(&mut self, key: &str, value: Value) -> usize {
        let array = self.json[key].as_array_mut().unwrap();
        array.push(value);
        array.len() - 1
    }

    fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.push(
            "bufferViews",
            json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()}),
        )
    }

    fn vec3s(&mut self, values: &[[f32; 3]]) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let view = self.view(&bytes);
        let finite = values.iter().flatten().all(|v| v.is_finite());
        let (min, max) = if finite {
            let min = (0..3).map(|k| values.iter().map(|v| v[k]).fold(f32::INFINITY, f32::min));
            let max = (0..3).map(|k| {
                values
                    .iter()
                    .map(|v| v[k])
                    .fold(f32::NEG_INFINITY, f32::max)
            });
            (min.collect::<Vec<_>>(), max.collect::<Vec<_>>())
        } else {
            (vec![0.0; 3], vec![0.0; 3])
        };
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5126, "count": values.len(), "type": "VEC3",
                   "min": min, "max": max}),
        )
    }

    fn indices(&mut self, values: &[u16]) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.view(&bytes);
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5123, "count": values.len(), "type": "SCALAR"}),
        )
    }

    fn material(&mut self, material: Value) -> usize {
        self.push("materials", material)
    }

    /// A mesh of one quad primitive per material (None = no material), quad k shifted by 3k in x.
    fn quad_mesh(&mut self, name: &str, materials: &[Option<usize>]) -> usize {
        let mut primitives = Vec::new();
        for (k, material) in materials.iter().enumerate() {
            let x = 3.0 * k as f32;
            let positions = self.vec3s(&[
                [x - 1.0, -1.0, 0.0],
                [x + 1.0, -1.0, 0.0],
                [x + 1.0, 1.0, 0.0],
                [x - 1.0, 1.0, 0.0],
            ]);
            let normals = self.vec3s(&[[0.0, 0.0, 1.0]; 4]);
            let indices = self.indices(&[0, 1, 2, 0, 2, 3]);
            let mut primitive = json!({"attributes": {"POSITION": positions, "NORMAL": normals}, "indices": indices});
            if let Some(material) = material {
                primitive["material"] = json!(material);
            }
            primitives.push(primitive);
        }
        self.push("meshes", json!({"name": name, "primitives": primitives}))
    }

    /// A closed unit cube (8 shared vertices, 12 triangles), wound outward or, with
    /// `inward`, every triangle reversed.
    fn cube_mesh(&mut self, name: &str, material: usize, inward: bool) -> usize {
        let corners: Vec<[f32; 3]> = (0..8)
            .map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32])
            .collect();
        let positions = self.vec3s(&corners);
        // Each face's quad, counter-clockwise seen from outside.
        let faces: [[u16; 4]; 6] = [
            [0, 2, 3, 1], // z = 0
            [4, 5, 7, 6], // z = 1
            [0, 1, 5, 4], // y = 0
            [2, 6, 7, 3], // y = 1
            [0, 4, 6, 2], // x = 0
            [1, 3, 7, 5], // x = 1
        ];
        let mut idx = Vec::new();
        for [a, b, c, d] in faces {
            let tris = [[a, b, c], [a, c, d]];
            for t in tris {
                if inward {
                    idx.extend([t[0], t[2], t[1]]);
                } else {
                    idx.extend(t);
                }
            }
        }
        let indices = self.indices(&idx);
        self.push(
            "meshes",
            json!({"name": name, "primitives": [
                {"attributes": {"POSITION": positions}, "indices": indices, "material": material}]}),
        )
    }

    fn node(&mut self, node: Value) -> usize {
        self.push("nodes", node)
    }

    fn root(&mut self, node: usize) {
        self.json["scenes"][0]["nodes"]
            .as_array_mut()
            .unwrap()
            .push(json!(node));
    }

    fn camera(&mut self) -> usize {
        let camera = self.push(
            "cameras",
            json!({"name": "Lens", "type": "perspective",
                   "perspective": {"yfov": 0.8, "aspectRatio": 1.5, "znear": 0.01}}),
        );
        let node =
            self.node(json!({"name": "Cam", "camera": camera, "translation": [0.0, 0.0, 5.0]}));
        self.root(node);
        node
    }

    fn point_light(&mut self, translation: [f32; 3]) -> usize {
        let lights = self.json["extensions"]["KHR_lights_punctual"]["lights"]
            .as_array_mut()
            .unwrap();
        lights.push(
            json!({"name": "Lamp", "type": "point", "color": [1.0, 0.5, 0.25], "intensity": 10.0}),
        );
        let light = lights.len() - 1;
        self.node(json!({"name": "Bulb", "translation": translation,
                         "extensions": {"KHR_lights_punctual": {"light": light}}}))
    }

    /// The standard test scene: a white quad node, a camera and a point light under a parent.
    fn standard() -> Doc {
        let mut doc = Doc::empty();
        let white = doc.material(json!({"name": "White",
            "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}}));
        let mesh = doc.quad_mesh("QuadMesh", &[Some(white)]);
        let quad = doc.node(json!({"name": "Quad", "mesh": mesh}));
        doc.root(quad);
        doc.camera();
        let bulb = doc.point_light([0.0, 3.0, 0.0]);
        let holder =
            doc.node(json!({"name": "Holder", "translation": [1.0, 0.0, 0.0], "children": [bulb]}));
        doc.root(holder);
        doc
    }

    /// The material of the standard quad replaced by `material`.
    fn with_material(material: Value) -> Doc {
        let mut doc = Doc::standard();
        doc.json["materials"][0] = material;
        doc
    }

    fn finish(&self, uri: Option<&str>) -> Value {
        let mut json = self.json.clone();
        let uri = uri.map_or_else(
            || format!("data:application/octet-stream;base64,{}", base64(&self.bin)),
            str::to_owned,
        );
        json["buffers"] = json!([{"name": "geometry", "byteLength": self.bin.len(), "uri": uri}]);
        json
    }

    fn bytes(&self) -> Vec<u8> {
        serde_json::to_vec_pretty(&self.finish(None)).unwrap()
    }

    fn glb(&self) -> Vec<u8> {
        let mut json = self.json.clone();
        json["buffers"] = json!([{"byteLength": self.bin.len()}]);
        let mut json = serde_json::to_vec(&json).unwrap();
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let mut bin = self.bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::new();
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&json);
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
        out
    }

    fn load(&self) -> Result<Scene, SceneError> {
        load_json(&self.finish(None))
    }
}

fn load_json(json: &Value) -> Result<Scene, SceneError> {
    load_scene_from_slice(&serde_json::to_vec(json).unwrap(), "quad", FILE, None)
}

/// The error, checked to name the file and every one of `elements`.
fn error_of(result: Result<Scene, SceneError>, file: &str, elements: &[&str]) -> SceneError {
    let error = match result {
        Ok(_) => panic!("loaded, but an error naming {elements:?} was expected"),
        Err(error) => error,
    };
    let message = error.to_string();
    assert!(
        message.contains(file),
        "{message:?} does not name the file {file}"
    );
    for element in elements {
        assert!(
            message.contains(element),
            "{message:?} does not name {element:?}"
        );
    }
    error
}

fn has_warning(scene: &Scene, parts: &[&str]) -> bool {
    scene
        .report
        .warnings
        .iter()
        .any(|w| parts.iter().all(|p| w.contains(p)))
}

fn assert_close(a: Vec3, b: Vec3) {
    assert!((a - b).abs().max_element() < 1e-5, "{a} != {b}");
}

// --- the valid scene -------------------------------------------------------------------------

#[test]
fn standard_scene_loads_geometry_material_light_and_camera() {
    let mut doc = Doc::standard();
    doc.json["nodes"][0]["translation"] = json!([0.0, 0.0, -2.0]);
    doc.json["nodes"][0]["scale"] = json!([2.0, 2.0, 2.0]);
    doc.json["scenes"][0]["extras"] = json!({"width": 64, "height": 48});
    let scene = doc.load().unwrap();

    assert_eq!(scene.name, "quad");
    assert_eq!(scene.source, FILE);
    assert_eq!(scene.triangle_count(), 2);
    assert_eq!(scene.objects.len(), 1);
    let object = &scene.objects[0];
    assert_eq!(
        (object.name.as_str(), object.node, object.triangle_count),
        ("Quad", 0, 2)
    );
    assert!((object.area - 16.0).abs() < 1e-4, "area {}", object.area);
    // Vertices (±1, ±1, 0) scaled by 2 and moved to z = −2, glTF's counter-clockwise order kept.
    assert_eq!(
        scene.triangle(0),
        [
            Vec3::new(-2.0, -2.0, -2.0),
            Vec3::new(2.0, -2.0, -2.0),
            Vec3::new(2.0, 2.0, -2.0)
        ]
    );
    assert_close(scene.normals[0], Vec3::Z);
    assert_close(scene.bounds_min, Vec3::new(-2.0, -2.0, -2.0));
    assert_close(scene.bounds_max, Vec3::new(2.0, 2.0, -2.0));

    let material = scene.triangle_material(1);
    assert_eq!(material.name, "White");
    assert_eq!(
        material.bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.8)
        }
    );
    assert!(!material.is_emitter());

    assert_eq!(scene.point_lights.len(), 1);
    let light = &scene.point_lights[0];
    assert_eq!(light.name, "Bulb");
    assert_close(light.position, Vec3::new(1.0, 3.0, 0.0));
    assert_close(light.intensity, Vec3::new(10.0, 5.0, 2.5));

    assert_eq!(scene.camera.name, "Cam");
    assert_eq!(scene.camera.yfov, 0.8);
    assert_eq!(scene.camera.aspect_ratio, Some(1.5));
    assert_close(
        scene.camera.world_from_camera.transform_point3(Vec3::ZERO),
        Vec3::new(0.0, 0.0, 5.0),
    );
    assert_eq!(scene.default_resolution, Some((64, 48)));
    assert_eq!(scene.report.degenerate_triangles, 0);
    assert!(
        scene.report.warnings.is_empty(),
        "{:?}",
        scene.report.warnings
    );
}

#[test]
fn load_scene_reads_a_file_with_an_external_bin_and_names_it_after_the_stem() {
    let dir = tempfile::tempdir().unwrap();
    let doc = Doc::standard();
    std::fs::write(dir.path().join("quad geometry.bin"), &doc.bin).unwrap();
    let path = dir.path().join("lit-quad.gltf");
    std::fs::write(
        &path,
        serde_json::to_vec(&doc.finish(Some("quad%20geometry.bin"))).unwrap(),
    )
    .unwrap();
    let scene = load_scene(&path).unwrap();
    assert_eq!(scene.name, "lit-quad");
    assert_eq!(scene.source, path.display().to_string());
    assert_eq!(scene.triangle_count(), 2);
}

#[test]
fn glb_with_a_bin_chunk_loads() {
    let scene = load_scene_from_slice(&Doc::standard().glb(), "quad", "quad.glb", None).unwrap();
    assert_eq!(scene.triangle_count(), 2);
    assert_eq!(scene.point_lights.len(), 1);
}

#[test]
fn default_resolution_also_comes_from_asset_extras() {
    let mut doc = Doc::standard();
    doc.json["asset"]["extras"] = json!({"width": 32, "height": 16});
    assert_eq!(doc.load().unwrap().default_resolution, Some((32, 16)));
    doc.json["scenes"][0]["extras"] = json!({"width": 8});
    let scene = doc.load().unwrap();
    assert_eq!(
        scene.default_resolution,
        Some((32, 16)),
        "malformed scene extras fall back"
    );
    assert!(has_warning(
        &scene,
        &["scene 'Main'", "width and height must be given together"]
    ));
}

// --- docs/scenes.md, row by row ---------------------------------------------------------------------

fn mapped(material: Value) -> Scene {
    Doc::with_material(material).load().unwrap()
}

#[test]
fn metallic_0_is_lambertian_with_the_base_colour() {
    let scene = mapped(json!({"name": "Paint", "pbrMetallicRoughness":
        {"baseColorFactor": [0.2, 0.4, 0.6, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.7}}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::new(0.2, 0.4, 0.6)
        }
    );
    assert!(
        scene.report.warnings.is_empty(),
        "{:?}",
        scene.report.warnings
    );
}

#[test]
fn metallic_1_roughness_0_is_a_mirror() {
    let scene = mapped(json!({"name": "Chrome", "pbrMetallicRoughness":
        {"baseColorFactor": [0.9, 0.9, 0.8, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Mirror {
            reflectance: Vec3::new(0.9, 0.9, 0.8)
        }
    );
}

#[test]
fn metallic_1_rough_is_a_ggx_conductor_with_alpha_r_squared() {
    let scene = mapped(json!({"name": "Gold", "pbrMetallicRoughness":
        {"baseColorFactor": [1.0, 0.8, 0.3, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.5}}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Conductor {
            alpha: 0.25,
            f0: Vec3::new(1.0, 0.8, 0.3)
        }
    );
    // glTF's default metallic and roughness are both 1.
    let scene = mapped(json!({"name": "Default metal"}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Conductor {
            alpha: 1.0,
            f0: Vec3::ONE
        }
    );
}

#[test]
fn transmission_1_roughness_0_is_a_smooth_dielectric_with_ior() {
    let glass = |extensions: Value| {
        json!({"name": "Glass", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
               "extensions": extensions})
    };
    let scene = mapped(glass(
        json!({"KHR_materials_transmission": {"transmissionFactor": 1.0}}),
    ));
    assert_eq!(scene.materials[0].bsdf, Bsdf::Dielectric { ior: 1.5 });
    let scene = mapped(glass(
        json!({"KHR_materials_transmission": {"transmissionFactor": 1.0},
                                    "KHR_materials_ior": {"ior": 1.33}}),
    ));
    assert_eq!(scene.materials[0].bsdf, Bsdf::Dielectric { ior: 1.33 });
    assert!(
        scene.report.warnings.is_empty(),
        "{:?}",
        scene.report.warnings
    );
}

/// A dielectric's inside is the back of its triangles: a closed glass mesh wound inward is
/// named in a warning (its IOR would be inverted), one wound outward loads silently.
#[test]
fn an_inward_wound_closed_glass_mesh_is_named_in_a_warning() {
    let load = |inward: bool| {
        let mut doc = Doc::standard();
        let glass = doc.material(json!({"name": "Glass",
            "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
            "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}}));
        let mesh = doc.cube_mesh("Ice", glass, inward);
        let node = doc.node(json!({"name": "IceCube", "mesh": mesh}));
        doc.root(node);
        doc.load().unwrap()
    };
    let outward = load(false);
    assert!(
        outward.report.warnings.is_empty(),
        "{:?}",
        outward.report.warnings
    );
    let inward = load(true);
    assert!(
        has_warning(&inward, &["(dielectric)", "wound inward", "flip its faces"]),
        "{:?}",
        inward.report.warnings
    );
    assert_eq!(
        inward.report.warnings.len(),
        1,
        "{:?}",
        inward.report.warnings
    );
}

#[test]
fn emission_is_factor_times_strength_on_the_diffuse_base() {
    let scene = mapped(
        json!({"name": "Lamp shade", "emissiveFactor": [1.0, 0.5, 0.25],
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0},
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 8.0}}}),
    );
    let material = &scene.materials[0];
    assert!(material.is_emitter());
    assert_close(material.emission, Vec3::new(8.0, 4.0, 2.0));
    assert_eq!(
        material.bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5)
        }
    );
}

#[test]
fn point_light_intensity_is_colour_times_intensity() {
    let scene = Doc::standard().load().unwrap();
    assert_close(
        scene.point_lights[0].intensity,
        Vec3::new(1.0, 0.5, 0.25) * 10.0,
    );
}

#[test]
fn metallic_between_0_and_1_maps_to_the_nearer_end_with_a_warning() {
    let scene = mapped(json!({"name": "Half", "pbrMetallicRoughness":
        {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "metallicFactor": 0.3, "roughnessFactor": 0.2}}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::splat(0.5)
        }
    );
    assert!(has_warning(
        &scene,
        &[FILE, "material 'Half'", "metallicFactor 0.3", "mapped to 0"]
    ));
    let scene = mapped(json!({"name": "Mostly", "pbrMetallicRoughness":
        {"metallicFactor": 0.7, "roughnessFactor": 0.2}}));
    assert!(matches!(scene.materials[0].bsdf, Bsdf::Conductor { .. }));
    assert!(has_warning(
        &scene,
        &["material 'Mostly'", "metallicFactor 0.7", "mapped to 1"]
    ));
}

#[test]
fn transmission_between_0_and_1_maps_to_the_nearer_end_with_a_warning() {
    let glass = |t: f32| {
        json!({"name": "Frosted", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
               "extensions": {"KHR_materials_transmission": {"transmissionFactor": t}}})
    };
    let scene = mapped(glass(0.6));
    assert_eq!(scene.materials[0].bsdf, Bsdf::Dielectric { ior: 1.5 });
    assert!(has_warning(
        &scene,
        &[
            "material 'Frosted'",
            "transmissionFactor 0.6",
            "mapped to 1"
        ]
    ));
    let scene = mapped(glass(0.2));
    assert!(matches!(scene.materials[0].bsdf, Bsdf::Diffuse { .. }));
    assert!(has_warning(
        &scene,
        &[
            "material 'Frosted'",
            "transmissionFactor 0.2",
            "mapped to 0"
        ]
    ));
}

#[test]
fn rough_transmission_is_an_error() {
    let doc = Doc::with_material(json!({"name": "Frosted glass",
        "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.3},
        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}}));
    let error = error_of(
        doc.load(),
        FILE,
        &[
            "material 'Frosted glass' (material 0)",
            "rough transmission is not supported: set roughnessFactor 0 or remove KHR_materials_transmission",
        ],
    );
    assert!(matches!(error, SceneError::RoughTransmission { .. }));
}

#[test]
fn an_ior_below_1_is_an_error() {
    let doc = Doc::with_material(json!({"name": "Odd",
        "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                       "KHR_materials_ior": {"ior": 0.5}}}));
    let error = error_of(doc.load(), FILE, &["material 'Odd'", "ior 0.5"]);
    assert!(matches!(error, SceneError::InvalidMaterial { .. }));
}

#[test]
fn textures_alpha_and_unknown_extensions_are_ignored_with_warnings() {
    let mut doc = Doc::with_material(json!({"name": "Wood", "alphaMode": "BLEND",
        "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0},
        "normalTexture": {"index": 0},
        "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1.0}}}));
    doc.json["images"] = json!([{"uri": "wood.png"}]);
    doc.json["textures"] = json!([{"source": 0}]);
    doc.json["extensionsUsed"] = json!([
        "KHR_lights_punctual",
        "KHR_materials_clearcoat",
        "KHR_texture_transform"
    ]);
    let scene = doc.load().unwrap();
    assert_eq!(scene.materials[0].bsdf, Bsdf::Diffuse { albedo: Vec3::ONE });
    assert!(has_warning(
        &scene,
        &[
            "material 'Wood'",
            "textures ignored (baseColorTexture, normalTexture)"
        ]
    ));
    assert!(has_warning(&scene, &["material 'Wood'", "alpha ignored"]));
    assert!(has_warning(
        &scene,
        &[
            "material 'Wood'",
            "extension KHR_materials_clearcoat ignored"
        ]
    ));
    assert!(has_warning(
        &scene,
        &["extensionsUsed", "KHR_texture_transform"]
    ));
    assert_eq!(
        scene
            .report
            .warnings
            .iter()
            .filter(|w| w.contains("KHR_materials_clearcoat"))
            .count(),
        1,
        "one warning per extension: {:?}",
        scene.report.warnings
    );
}

#[test]
fn out_of_range_factors_are_clamped_except_bright_emission() {
    let scene = mapped(json!({"name": "Hot", "emissiveFactor": [5.0, 0.0, -1.0],
        "pbrMetallicRoughness": {"baseColorFactor": [1.5, 0.5, 0.5, 1.0], "metallicFactor": 0.0}}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Diffuse {
            albedo: Vec3::new(1.0, 0.5, 0.5)
        }
    );
    assert_close(scene.materials[0].emission, Vec3::new(5.0, 0.0, 0.0));
    assert!(has_warning(
        &scene,
        &["material 'Hot'", "baseColorFactor (1.5, 0.5, 0.5) clamped"]
    ));
    assert!(has_warning(
        &scene,
        &["material 'Hot'", "emissiveFactor (5, 0, -1) clamped"]
    ));
    assert!(has_warning(
        &scene,
        &["material 'Hot'", "exceeds glTF's [0, 1]: used as is"]
    ));
}

#[test]
fn a_transmissive_metal_stays_a_metal_with_a_warning() {
    let scene = mapped(json!({"name": "Odd metal",
        "pbrMetallicRoughness": {"metallicFactor": 1.0, "roughnessFactor": 0.0},
        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}}));
    assert_eq!(
        scene.materials[0].bsdf,
        Bsdf::Mirror {
            reflectance: Vec3::ONE
        }
    );
    assert!(has_warning(
        &scene,
        &["material 'Odd metal'", "transmission ignored"]
    ));
}

#[test]
fn materials_no_object_uses_are_not_mapped() {
    let mut doc = Doc::standard();
    doc.material(json!({"name": "Unused frosted glass",
        "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.5},
        "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}}));
    let scene = doc.load().unwrap();
    assert_eq!(scene.materials.len(), 1);
}

#[test]
fn a_primitive_without_material_gets_the_white_default_with_a_warning() {
    let mut doc = Doc::standard();
    doc.json["meshes"][0]["primitives"][0]
        .as_object_mut()
        .unwrap()
        .remove("material");
    let scene = doc.load().unwrap();
    assert_eq!(scene.materials[0].bsdf, Bsdf::Diffuse { albedo: Vec3::ONE });
    assert_eq!(scene.materials[0].name, "default material");
    assert!(has_warning(
        &scene,
        &[FILE, "object 'Quad'", "default material"]
    ));
}

// --- geometry --------------------------------------------------------------------------------

#[test]
fn degenerate_triangles_are_counted_and_skipped() {
    let mut doc = Doc::standard();
    // Triangle 2 repeats a vertex, triangle 3 has three collinear vertices (0, 1 and their
    // midpoint 4).
    let positions = doc.vec3s(&[
        [-1.0, -1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 1.0, 0.0],
        [-1.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
    ]);
    let indices = doc.indices(&[0, 1, 2, 0, 2, 3, 0, 0, 1, 0, 4, 1]);
    doc.json["meshes"][0]["primitives"][0] =
        json!({"attributes": {"POSITION": positions}, "indices": indices, "material": 0});
    let scene = doc.load().unwrap();
    assert_eq!(scene.report.degenerate_triangles, 2);
    assert_eq!(scene.triangle_count(), 2);
    assert!((scene.objects[0].area - 4.0).abs() < 1e-5);
    // No NORMAL: every corner carries the geometric normal.
    assert!(scene.normals.iter().all(|&n| (n - Vec3::Z).length() < 1e-6));
}

#[test]
fn nan_or_zero_normals_fall_back_to_the_geometric_normal_with_a_count() {
    let mut doc = Doc::standard();
    let positions = doc.vec3s(&[[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]]);
    let normals = doc.vec3s(&[[f32::NAN, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    doc.json["meshes"][0]["primitives"][0] =
        json!({"attributes": {"POSITION": positions, "NORMAL": normals}, "material": 0});
    let scene = doc.load().unwrap();
    assert_eq!(
        scene.triangle_count(),
        1,
        "non-indexed primitives are allowed"
    );
    assert_close(scene.normals[0], Vec3::Z);
    assert_close(scene.normals[1], Vec3::Z);
    assert_close(scene.normals[2], Vec3::Y);
    assert!(has_warning(
        &scene,
        &["mesh 'QuadMesh' (mesh 0) primitive 0", "2 vertex normal(s)"]
    ));
}

/// The geometric normal `(v1 − v0) × (v2 − v0)` of triangle `i`.
fn geometric_normal(scene: &Scene, i: usize) -> Vec3 {
    let [a, b, c] = scene.triangle(i);
    (b - a).cross(c - a).normalize()
}

#[test]
fn a_mirroring_node_swaps_the_winding_so_the_front_stays_the_front() {
    // Mirroring in x keeps a z-facing quad facing +z ...
    let mut doc = Doc::standard();
    doc.json["nodes"][0]["scale"] = json!([-1.0, 1.0, 1.0]);
    let scene = doc.load().unwrap();
    for i in 0..scene.triangle_count() {
        assert_close(geometric_normal(&scene, i), Vec3::Z);
        for k in 0..3 {
            assert_close(scene.normals[3 * i + k], Vec3::Z);
        }
    }
    // ... mirroring in z turns it around, geometric and shading normal together.
    doc.json["nodes"][0]["scale"] = json!([1.0, 1.0, -1.0]);
    let scene = doc.load().unwrap();
    for i in 0..scene.triangle_count() {
        assert_close(geometric_normal(&scene, i), Vec3::NEG_Z);
        assert_close(scene.normals[3 * i], Vec3::NEG_Z);
    }
    // Under a rotation and a non-uniform scale, normals follow the inverse transpose.
    doc.json["nodes"][0]["scale"] = json!([2.0, 1.0, 1.0]);
    doc.json["nodes"][0]["rotation"] = json!([0.0, 0.38268343, 0.0, 0.9238795]); // 45° about y
    let scene = doc.load().unwrap();
    for i in 0..scene.triangle_count() {
        assert_close(geometric_normal(&scene, i), scene.normals[3 * i]);
    }
}

#[test]
fn primitives_sharing_a_material_merge_into_one_object_others_split() {
    let mut doc = Doc::standard();
    let red = doc.material(json!({"name": "Red", "pbrMetallicRoughness": {"metallicFactor": 0.0}}));
    let shared = doc.quad_mesh("Pair", &[Some(0), Some(0)]);
    let split = doc.quad_mesh("Mixed", &[Some(0), Some(red)]);
    let a = doc.node(json!({"name": "Merged", "mesh": shared}));
    let b = doc.node(json!({"mesh": split}));
    doc.root(a);
    doc.root(b);
    let scene = doc.load().unwrap();
    let names: Vec<_> = scene
        .objects
        .iter()
        .map(|o| (o.name.as_str(), o.triangle_count))
        .collect();
    assert_eq!(
        names,
        [
            ("Quad", 2),
            ("Merged", 4),
            ("Mixed/primitive 0", 2),
            ("Mixed/primitive 1", 2)
        ]
    );
    assert_eq!(
        scene.materials[scene.objects[3].material as usize].name,
        "Red"
    );
    assert_eq!(scene.triangle_object[2..6], [1, 1, 1, 1]);
}

#[test]
fn sparse_accessors_substitute_values() {
    let mut doc = Doc::standard();
    // The quad's vertex 2 moved to (1, 2, 0) by a sparse substitution.
    let index_view = doc.view(&2u16.to_le_bytes());
    let value_bytes: Vec<u8> = [1.0f32, 2.0, 0.0]
        .iter()
        .flat_map(|f| f.to_le_bytes())
        .collect();
    let value_view = doc.view(&value_bytes);
    let position = doc.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
        .as_u64()
        .unwrap();
    doc.json["accessors"][position as usize]["sparse"] = json!({"count": 1,
        "indices": {"bufferView": index_view, "componentType": 5123},
        "values": {"bufferView": value_view}});
    let scene = doc.load().unwrap();
    assert_close(scene.triangle(0)[2], Vec3::new(1.0, 2.0, 0.0));
}

#[test]
fn a_scene_without_lights_warns_that_the_image_will_be_black() {
    let mut doc = Doc::standard();
    doc.json["scenes"][0]["nodes"] = json!([0, 1]); // quad and camera, not the light holder
    let scene = doc.load().unwrap();
    assert!(scene.point_lights.is_empty());
    assert!(has_warning(&scene, &[FILE, "the image will be black"]));
}

// --- broken input: one variant each, naming file and element ---------------------------------

#[test]
fn a_missing_file_is_io() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nowhere.gltf");
    let error = error_of(
        load_scene(&path),
        &path.display().to_string(),
        &["cannot read"],
    );
    assert!(matches!(error, SceneError::Io { .. }));
}

#[test]
fn invalid_json_is_parse() {
    let result = load_scene_from_slice(b"{\"asset\": ", "x", FILE, None);
    assert!(matches!(
        error_of(result, FILE, &["JSON"]),
        SceneError::Parse { .. }
    ));
    let result = load_scene_from_slice(b"{\"asset\": {\"version\": 2}}", "x", FILE, None);
    assert!(matches!(
        error_of(result, FILE, &["JSON"]),
        SceneError::Parse { .. }
    ));
    let mut glb = Doc::standard().glb();
    glb.truncate(glb.len() - 10);
    let result = load_scene_from_slice(&glb, "x", "quad.glb", None);
    assert!(matches!(
        error_of(result, "quad.glb", &["GLB container"]),
        SceneError::Parse { .. }
    ));
}

#[test]
fn invalid_gltf_passes_the_validation_message_through() {
    let mut doc = Doc::standard();
    doc.json["nodes"][0]["mesh"] = json!(7);
    let error = error_of(doc.load(), FILE, &["nodes[0].mesh"]);
    assert!(matches!(error, SceneError::Validation { .. }));
    // gltf-json's own validation would index out of bounds here; it must be an error, not a panic.
    let mut doc = Doc::standard();
    doc.json["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99);
    let error = error_of(doc.load(), FILE, &["meshes[0].primitives[0]", "POSITION"]);
    assert!(matches!(error, SceneError::Validation { .. }));
}

#[test]
fn an_absent_external_bin_is_buffer_unavailable() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("quad.gltf");
    std::fs::write(
        &path,
        serde_json::to_vec(&Doc::standard().finish(Some("missing.bin"))).unwrap(),
    )
    .unwrap();
    let file = path.display().to_string();
    let error = error_of(
        load_scene(&path),
        &file,
        &["buffer 'geometry' (buffer 0, uri 'missing.bin')"],
    );
    assert!(matches!(error, SceneError::BufferUnavailable { .. }));
    // An embedded scene has nowhere to look for files.
    let error = error_of(
        load_json(&Doc::standard().finish(Some("geometry.bin"))),
        FILE,
        &["buffer 'geometry'", "data: URI"],
    );
    assert!(matches!(error, SceneError::BufferUnavailable { .. }));
}

#[test]
fn a_bad_or_short_data_uri_is_reported_on_its_buffer() {
    let doc = Doc::standard();
    let mut json = doc.finish(None);
    json["buffers"][0]["byteLength"] = json!(doc.bin.len() + 64);
    let error = error_of(
        load_json(&json),
        FILE,
        &["buffer 'geometry' (buffer 0)", "byteLength"],
    );
    assert!(matches!(error, SceneError::BufferTooShort { .. }));
    let json = doc.finish(Some("data:application/octet-stream;base64,@@@@"));
    let error = error_of(load_json(&json), FILE, &["buffer 'geometry'", "base64"]);
    assert!(matches!(error, SceneError::BufferUnavailable { .. }));
}

#[test]
fn an_accessor_reading_past_its_view_is_out_of_bounds() {
    let mut doc = Doc::standard();
    doc.json["accessors"][0]["count"] = json!(400);
    let error = error_of(
        doc.load(),
        FILE,
        &[
            "mesh 'QuadMesh' (mesh 0) primitive 0",
            "accessor 0 (POSITION)",
        ],
    );
    assert!(matches!(error, SceneError::AccessorOutOfBounds { .. }));
    let mut doc = Doc::standard();
    doc.json["bufferViews"][1]["byteLength"] = json!(100_000);
    let error = error_of(doc.load(), FILE, &["accessor 1 (NORMAL)", "bufferView 1"]);
    assert!(matches!(error, SceneError::AccessorOutOfBounds { .. }));
}

#[test]
fn positions_that_are_not_float_vec3_are_accessor_format() {
    let mut doc = Doc::standard();
    doc.json["accessors"][0]["componentType"] = json!(5123);
    let error = error_of(
        doc.load(),
        FILE,
        &["accessor 0 (POSITION)", "VEC3 of UNSIGNED_SHORT"],
    );
    assert!(matches!(error, SceneError::AccessorFormat { .. }));
}

#[test]
fn an_index_past_the_vertices_is_index_out_of_range() {
    let mut doc = Doc::standard();
    let indices = doc.indices(&[0, 1, 9]);
    doc.json["meshes"][0]["primitives"][0]["indices"] = json!(indices);
    let error = error_of(
        doc.load(),
        FILE,
        &["mesh 'QuadMesh' (mesh 0) primitive 0: index 9 out of range (accessor has 4 vertices)"],
    );
    assert!(matches!(
        error,
        SceneError::IndexOutOfRange {
            index: 9,
            vertex_count: 4,
            ..
        }
    ));
}

#[test]
fn a_nan_or_infinite_position_is_non_finite_vertex() {
    for bad in [f32::NAN, f32::INFINITY] {
        let mut doc = Doc::standard();
        let positions = doc.vec3s(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, bad, 0.0]]);
        doc.json["meshes"][0]["primitives"][0] =
            json!({"attributes": {"POSITION": positions}, "material": 0});
        let error = error_of(
            doc.load(),
            FILE,
            &["mesh 'QuadMesh' (mesh 0) primitive 0", "vertex 2"],
        );
        assert!(matches!(
            error,
            SceneError::NonFiniteVertex { vertex: 2, .. }
        ));
    }
}

#[test]
fn a_non_triangle_mode_is_unsupported_primitive_mode() {
    let mut doc = Doc::standard();
    doc.json["meshes"][0]["primitives"][0]["mode"] = json!(1);
    let error = error_of(
        doc.load(),
        FILE,
        &["mesh 'QuadMesh' (mesh 0) primitive 0", "mode 1"],
    );
    assert!(matches!(error, SceneError::UnsupportedPrimitiveMode { .. }));
}

#[test]
fn a_scene_without_camera_is_no_camera() {
    let mut doc = Doc::standard();
    doc.json["scenes"][0]["nodes"] = json!([0, 3]);
    let error = error_of(
        doc.load(),
        FILE,
        &["scene 'Main'", "no camera: add a perspective camera node"],
    );
    assert!(matches!(error, SceneError::NoCamera { .. }));
}

#[test]
fn an_orthographic_camera_is_an_error() {
    let mut doc = Doc::standard();
    doc.json["cameras"][0] = json!({"name": "Flat", "type": "orthographic",
        "orthographic": {"xmag": 1.0, "ymag": 1.0, "znear": 0.1, "zfar": 10.0}});
    let error = error_of(
        doc.load(),
        FILE,
        &[
            "camera 'Flat' (camera 0) on node 'Cam' (node 1)",
            "orthographic",
        ],
    );
    assert!(matches!(error, SceneError::OrthographicCamera { .. }));
}

#[test]
fn spot_and_directional_lights_are_unsupported() {
    for kind in ["spot", "directional"] {
        let mut doc = Doc::standard();
        let light = &mut doc.json["extensions"]["KHR_lights_punctual"]["lights"][0];
        light["type"] = json!(kind);
        if kind == "spot" {
            light["spot"] = json!({});
        }
        let error = error_of(
            doc.load(),
            FILE,
            &["light 'Lamp' (light 0) on node 'Bulb' (node 2)", kind],
        );
        assert!(matches!(error, SceneError::UnsupportedLight { .. }));
    }
}

#[test]
fn a_node_that_is_its_own_ancestor_is_node_cycle() {
    let mut doc = Doc::standard();
    // Holder → Bulb → Holder.
    doc.json["nodes"][2]["children"] = json!([3]);
    let error = error_of(
        doc.load(),
        FILE,
        &["node 'Holder' (node 3)", "node 'Bulb' (node 2)"],
    );
    assert!(matches!(error, SceneError::NodeCycle { .. }));
    // A node that is its own child.
    let mut doc = Doc::standard();
    doc.json["nodes"][0]["children"] = json!([0]);
    let error = error_of(doc.load(), FILE, &["node 'Quad' (node 0)"]);
    assert!(matches!(error, SceneError::NodeCycle { .. }));
}

#[test]
fn a_node_with_two_parents_is_shared_node() {
    let mut doc = Doc::standard();
    doc.json["nodes"][1]["children"] = json!([0]); // the quad is a root and the camera's child
    let error = error_of(
        doc.load(),
        FILE,
        &["node 'Quad' (node 0)", "node 'Cam' (node 1)"],
    );
    assert!(matches!(error, SceneError::SharedNode { .. }));
}

#[test]
fn a_scene_without_triangles_is_empty_scene() {
    let mut doc = Doc::standard();
    doc.json["scenes"][0]["nodes"] = json!([1, 3]);
    let error = error_of(doc.load(), FILE, &["scene 'Main'", "no triangles"]);
    assert!(matches!(error, SceneError::EmptyScene { .. }));
    // Only degenerate triangles: empty too, and the count says why.
    let mut doc = Doc::standard();
    doc.json["nodes"][0]["scale"] = json!([1.0, 0.0, 1.0]);
    let error = error_of(doc.load(), FILE, &["2 degenerate triangles skipped"]);
    assert!(matches!(error, SceneError::EmptyScene { .. }));
    let mut json = Doc::standard().finish(None);
    json.as_object_mut().unwrap().remove("scene");
    json["scenes"] = json!([]);
    let error = error_of(load_json(&json), FILE, &["no scene"]);
    assert!(matches!(error, SceneError::EmptyScene { .. }));
}

/// Every single-byte corruption of a small GLB and every digit of its JSON raised to 9: the
/// loader answers each with a scene or an error, never a panic.
#[test]
fn corrupted_files_never_panic() {
    let glb = Doc::standard().glb();
    for i in 0..glb.len() {
        let mut bytes = glb.clone();
        bytes[i] ^= 0xff;
        let _ = load_scene_from_slice(&bytes, "x", "x.glb", None);
    }
    let text = String::from_utf8(Doc::standard().bytes()).unwrap();
    let json_end = text.find("\"buffers\"").unwrap_or(text.len());
    for (i, c) in text.char_indices().take_while(|&(i, _)| i < json_end) {
        if c.is_ascii_digit() {
            let mut bytes = text.clone().into_bytes();
            bytes[i] = b'9';
            let _ = load_scene_from_slice(&bytes, "x", FILE, None);
        }
    }
}

// --- glimpse info ----------------------------------------------------------------------------

#[test]
fn describe_reports_objects_lights_camera_and_is_deterministic() {
    let mut doc = Doc::standard();
    let lamp = doc.material(json!({"name": "Glow", "emissiveFactor": [1.0, 1.0, 1.0],
        "pbrMetallicRoughness": {"metallicFactor": 0.0}}));
    let mesh = doc.quad_mesh("Panel", &[Some(lamp)]);
    let panel = doc.node(json!({"name": "Panel", "mesh": mesh, "translation": [0.0, 0.0, -1.0]}));
    doc.root(panel);
    let scene = doc.load().unwrap();
    let text = describe(&scene);
    assert_eq!(text, describe(&scene));
    for line in [
        "scene       quad",
        "source      tests/quad.gltf",
        "triangles   4 in 2 objects, 2 materials",
        "  0  Quad   ",
        "  1  Panel  ",
        "DL  ",
        // Φ = π · 1 · 4 per channel.
        "Panel: L (1.0000, 1.0000, 1.0000)  A 4.0000  Φ (12.5664, 12.5664, 12.5664) W  Y(Φ) 12.5664 W",
        // Φ = 4π · (10, 5, 2.5).
        "Bulb: position (1.0000, 3.0000, 0.0000)  I (10.0000, 5.0000, 2.5000) W/sr  Φ (125.6637, 62.8319, 31.4159) W",
        "camera      Cam",
        "  position  (0.0000, 0.0000, 5.0000)",
        "  look      (0.0000, 0.0000, -1.0000)",
        "  yfov      45.8366°",
        "  aspect    1.5000",
        "degenerate triangles skipped  0",
        "warnings (0)",
    ] {
        assert!(text.contains(line), "missing {line:?} in\n{text}");
    }
}

#[test]
fn load_scene_on_a_directory_is_io() {
    let dir = tempfile::tempdir().unwrap();
    let error = error_of(
        load_scene(dir.path()),
        &dir.path().display().to_string(),
        &[],
    );
    assert!(matches!(error, SceneError::Io { .. }));
}
