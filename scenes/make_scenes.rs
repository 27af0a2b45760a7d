//! `make-scenes` — writes glimpse's glTF 2.0 scenes (the thesis's test scenes of §7.2, Fig. 7.3,
//! and small analytic test scenes).
//!
//! Usage: `make-scenes [OUT_DIR] [--tests-dir DIR] [--bunny PATH] [--check]`
//!
//! * `OUT_DIR` (default `<crate>/scenes`) receives the four showcase scenes.
//! * The analytic test scenes go to `--tests-dir` (default `<crate>/tests/scenes`, or
//!   `OUT_DIR/tests` when `OUT_DIR` is given).
//! * The Stanford bunny is read from `--bunny` (default `<crate>/scenes/data/bunny.obj`).
//! * `--check` writes nothing: it regenerates every scene in memory, compares it byte for byte with
//!   the file on disk (reporting stale files), parses each file back with serde_json and validates it
//!   (accessor counts and bounds, index ranges, the material contract of docs/scenes.md, the camera, the
//!   orientation of emitters). Exit status 1 on any problem.
//!
//! Every file is self-contained: one buffer as a base64 `data:` URI, positions (f32), normals where
//! the surface is smooth (flat meshes carry none: glTF then asks for flat normals, i.e. the geometric
//! normal), u32 indices. All geometry is written in world space (mesh nodes carry no transform); the
//! camera and point-light nodes carry a translation (and the camera a rotation from a look-at).
//! Winding is counter-clockwise seen from the front; front = (v1−v0)×(v2−v0). Walls, floors and
//! ceilings face into their room; emitters face down into the room (they are one-sided).
//!
//! Material contract (docs/scenes.md), exactly these rows and nothing else:
//! * diffuse       — pbrMetallicRoughness {baseColorFactor ρ, metallicFactor 0, roughnessFactor 1}
//! * mirror        — metallicFactor 1, roughnessFactor 0
//! * glossy metal  — metallicFactor 1, roughnessFactor r > 0
//! * glass         — KHR_materials_transmission {transmissionFactor 1}, roughness 0, metallic 0,
//!   KHR_materials_ior {ior 1.5}
//! * area emitter  — emissiveFactor `[1,1,1]` × KHR_materials_emissive_strength {s}, black diffuse base
//! * point light   — KHR_lights_punctual {type point, color, intensity in W/sr} on a node
//!
//! (The furnace test scene alone uses a diffuse base *with* emission, on purpose.)
//!
//! Exposure: light intensities are chosen so that directly lit diffuse surfaces have radiance of
//! about 0.3–1.0 (no tone mapping). Reminders: a diffuse surface of albedo ρ at distance d from a
//! point light of intensity I, at normal incidence, has radiance ρ·I/(π d²); under an area light of
//! radiance Le subtending a solid angle Ω (near the normal) it has ≈ ρ·Le·Ω/π.
//!
//! The output is deterministic: same bytes on every run (keys are written sorted, numbers with
//! serde_json's shortest round-trip formatting, geometry computed in f64 and stored as f32).

use glam::{DMat3, DQuat, DVec3};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

// ───────────────────────────────────────────── base64 ─────────────────────────────────────────────

fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[((n >> (18 - 6 * k)) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn unbase64(s: &str) -> Option<Vec<u8>> {
    let val = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    };
    let s = s.as_bytes();
    if !s.len().is_multiple_of(4) {
        return None;
    }
    let mut out = Vec::with_capacity(s.len() / 4 * 3);
    for c in s.chunks(4) {
        let pad = c.iter().rev().take_while(|&&b| b == b'=').count();
        let mut n = 0u32;
        for &b in &c[..4 - pad] {
            n = (n << 6) | val(b)?;
        }
        n <<= 6 * pad as u32;
        let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&bytes[..3 - pad]);
    }
    Some(out)
}

// ───────────────────────────────────────────── meshes ─────────────────────────────────────────────

/// A triangle mesh in world space. `nrm` is empty for flat meshes, else one normal per vertex.
#[derive(Clone, Default)]
struct Mesh {
    pos: Vec<DVec3>,
    nrm: Vec<DVec3>,
    idx: Vec<u32>,
}

impl Mesh {
    fn tris(&self) -> usize {
        self.idx.len() / 3
    }
    fn append(&mut self, o: &Mesh) {
        assert!(
            self.pos.is_empty() || self.nrm.is_empty() == o.nrm.is_empty(),
            "cannot merge flat and smooth meshes"
        );
        let base = self.pos.len() as u32;
        self.pos.extend_from_slice(&o.pos);
        self.nrm.extend_from_slice(&o.nrm);
        self.idx.extend(o.idx.iter().map(|i| i + base));
    }
    fn merged(parts: &[Mesh]) -> Mesh {
        let mut m = Mesh::default();
        for p in parts {
            m.append(p);
        }
        m
    }
}

/// A flat quad through the four points (given in cyclic order), wound so that its front faces
/// `want` (the order is reversed when needed).
fn quad_facing(p: [DVec3; 4], want: DVec3) -> Mesh {
    let n = (p[1] - p[0]).cross(p[2] - p[0]);
    let p = if n.dot(want) >= 0.0 {
        p
    } else {
        [p[3], p[2], p[1], p[0]]
    };
    Mesh {
        pos: p.to_vec(),
        nrm: vec![],
        idx: vec![0, 1, 2, 0, 2, 3],
    }
}

/// Rectangle centred at `c` with half-edge vectors `u`, `v`; front = u × v.
fn rect(c: DVec3, u: DVec3, v: DVec3) -> Mesh {
    quad_facing([c - u - v, c + u - v, c + u + v, c - u + v], u.cross(v))
}

/// Axis-aligned rectangle in the plane `axis = at`, spanning `a` and `b` on the two other axes
/// (in x,y,z order), facing `sign` along `axis`.
fn aa_rect(axis: usize, at: f64, a: (f64, f64), b: (f64, f64), sign: f64) -> Mesh {
    let mk = |s: f64, t: f64| {
        let mut v = [0.0; 3];
        v[axis] = at;
        let (i, j) = [(1, 2), (0, 2), (0, 1)][axis];
        v[i] = s;
        v[j] = t;
        DVec3::from_array(v)
    };
    let mut want = [0.0; 3];
    want[axis] = sign;
    quad_facing(
        [mk(a.0, b.0), mk(a.1, b.0), mk(a.1, b.1), mk(a.0, b.1)],
        DVec3::from_array(want),
    )
}

fn yaw(deg: f64) -> DMat3 {
    DMat3::from_rotation_y(deg.to_radians())
}

/// A flat box with outward faces: centre `c`, half extents `h`, rotated by `rot`.
/// `bottom = false` leaves out the face that stands on the floor.
fn cuboid(c: DVec3, h: DVec3, rot: DMat3, bottom: bool) -> Mesh {
    let (ex, ey, ez) = (
        rot * DVec3::X * h.x,
        rot * DVec3::Y * h.y,
        rot * DVec3::Z * h.z,
    );
    let mut faces = vec![
        rect(c + ex, ey, ez),
        rect(c - ex, ez, ey),
        rect(c + ey, ez, ex),
        rect(c + ez, ex, ey),
        rect(c - ez, ey, ex),
    ];
    if bottom {
        faces.push(rect(c - ey, ex, ez));
    }
    Mesh::merged(&faces)
}

fn ring_dir(i: usize, n: usize) -> DVec3 {
    let a = 2.0 * PI * (i % n) as f64 / n as f64;
    DVec3::new(a.cos(), 0.0, a.sin())
}

/// Smooth open cylinder wall around the vertical axis through `base`, radius `r`, from `base.y`
/// to `base.y + h`, `n` segments; `inward` puts the front (and the normals) towards the axis.
fn cylinder_wall(base: DVec3, r: f64, h: f64, n: usize, inward: bool) -> Mesh {
    let mut m = Mesh::default();
    for i in 0..n {
        let d = ring_dir(i, n);
        let nn = if inward { -d } else { d };
        m.pos.push(base + d * r);
        m.pos.push(base + d * r + DVec3::Y * h);
        m.nrm.push(nn);
        m.nrm.push(nn);
    }
    for i in 0..n as u32 {
        let j = (i + 1) % n as u32;
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        if inward {
            m.idx.extend([b0, t1, t0, b0, b1, t1]);
        } else {
            m.idx.extend([b0, t0, t1, b0, t1, b1]);
        }
    }
    m
}

/// Flat horizontal annulus (ring between radii `ri` < `ro`) around the vertical axis through `c`,
/// facing up (`up = true`) or down. `ri = 0` gives a disk (a triangle fan).
fn annulus(c: DVec3, ri: f64, ro: f64, n: usize, up: bool) -> Mesh {
    let mut m = Mesh::default();
    let want = if up { DVec3::Y } else { DVec3::NEG_Y };
    let orient = |m: &mut Mesh, t: [u32; 3]| {
        let nrm = (m.pos[t[1] as usize] - m.pos[t[0] as usize])
            .cross(m.pos[t[2] as usize] - m.pos[t[0] as usize]);
        if nrm.dot(want) >= 0.0 {
            m.idx.extend(t);
        } else {
            m.idx.extend([t[0], t[2], t[1]]);
        }
    };
    if ri <= 0.0 {
        m.pos.push(c);
        for i in 0..n {
            m.pos.push(c + ring_dir(i, n) * ro);
        }
        for i in 0..n as u32 {
            orient(&mut m, [0, 1 + i, 1 + (i + 1) % n as u32]);
        }
    } else {
        for i in 0..n {
            m.pos.push(c + ring_dir(i, n) * ri);
            m.pos.push(c + ring_dir(i, n) * ro);
        }
        for i in 0..n as u32 {
            let j = (i + 1) % n as u32;
            orient(&mut m, [2 * i, 2 * i + 1, 2 * j + 1]);
            orient(&mut m, [2 * i, 2 * j + 1, 2 * j]);
        }
    }
    m
}

/// Smooth closed UV ellipsoid (watertight: shared seam and single pole vertices), centre `c`, semi
/// axes `r`, `nu` segments around and `nv` rings from pole to pole. `inward` flips the front and
/// the normals towards the centre.
fn ellipsoid(c: DVec3, r: DVec3, nu: usize, nv: usize, inward: bool) -> Mesh {
    let mut m = Mesh::default();
    let s = if inward { -1.0 } else { 1.0 };
    let push = |m: &mut Mesh, unit: DVec3| {
        m.pos.push(c + unit * r);
        m.nrm.push((unit / r).normalize() * s);
    };
    push(&mut m, DVec3::Y);
    for j in 1..nv {
        let th = PI * j as f64 / nv as f64;
        for i in 0..nu {
            let d = ring_dir(i, nu);
            push(&mut m, DVec3::new(th.sin() * d.x, th.cos(), th.sin() * d.z));
        }
    }
    push(&mut m, DVec3::NEG_Y);
    let south = (m.pos.len() - 1) as u32;
    let at = |j: usize, i: usize| -> u32 {
        // ring j in 0..=nv (0 and nv are the poles)
        if j == 0 {
            0
        } else if j == nv {
            south
        } else {
            (1 + (j - 1) * nu + i % nu) as u32
        }
    };
    let tri = |m: &mut Mesh, a: u32, b: u32, c: u32| {
        if inward {
            m.idx.extend([a, c, b]);
        } else {
            m.idx.extend([a, b, c]);
        }
    };
    for j in 0..nv {
        for i in 0..nu {
            let (t0, t1, b0, b1) = (at(j, i), at(j, i + 1), at(j + 1, i), at(j + 1, i + 1));
            // The pole rows have one triangle per segment, the others two.
            if j > 0 {
                tri(&mut m, b0, t0, t1);
            }
            if j + 1 < nv {
                tri(&mut m, b0, t1, b1);
            }
        }
    }
    m
}

/// Area-weighted smooth vertex normals.
fn smooth_normals(m: &mut Mesh) {
    let mut n = vec![DVec3::ZERO; m.pos.len()];
    for t in m.idx.chunks(3) {
        let (a, b, c) = (
            m.pos[t[0] as usize],
            m.pos[t[1] as usize],
            m.pos[t[2] as usize],
        );
        let f = (b - a).cross(c - a); // length = 2 × area: area weighting
        for &i in t {
            n[i as usize] += f;
        }
    }
    m.nrm = n.into_iter().map(|v| v.normalize_or(DVec3::Y)).collect();
}

/// Watertightness report of a closed mesh: (boundary edges, non-manifold edges, edges whose two
/// faces are wound alike, signed volume).
fn topology(m: &Mesh) -> (usize, usize, usize, f64) {
    let mut und: HashMap<(u32, u32), usize> = HashMap::new();
    let mut dir: HashMap<(u32, u32), usize> = HashMap::new();
    let mut vol = 0.0;
    for t in m.idx.chunks(3) {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *und.entry((a.min(b), a.max(b))).or_default() += 1;
            *dir.entry((a, b)).or_default() += 1;
        }
        let (a, b, c) = (
            m.pos[t[0] as usize],
            m.pos[t[1] as usize],
            m.pos[t[2] as usize],
        );
        vol += a.dot(b.cross(c)) / 6.0;
    }
    let boundary = und.values().filter(|&&c| c == 1).count();
    let nonmanifold = und.values().filter(|&&c| c > 2).count();
    let flipped = dir.values().filter(|&&c| c > 1).count();
    (boundary, nonmanifold, flipped, vol)
}

/// Reads a Wavefront OBJ (only `v x y z` and `f a b c ...` lines with 1-based or negative indices;
/// `a/b/c` forms are accepted, polygons are fanned).
fn read_obj(path: &Path) -> Result<Mesh, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut m = Mesh::default();
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.take(3).map(|s| s.parse().unwrap_or(f64::NAN)).collect();
                if c.len() != 3 || c.iter().any(|v| !v.is_finite()) {
                    return Err(format!("{}:{}: bad vertex", path.display(), ln + 1));
                }
                m.pos.push(DVec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let mut f = vec![];
                for s in it {
                    let k: i64 = s
                        .split('/')
                        .next()
                        .unwrap_or("")
                        .parse()
                        .map_err(|_| format!("{}:{}: bad face", path.display(), ln + 1))?;
                    let i = if k < 0 { m.pos.len() as i64 + k } else { k - 1 };
                    if i < 0 || i as usize >= m.pos.len() {
                        return Err(format!(
                            "{}:{}: face index out of range",
                            path.display(),
                            ln + 1
                        ));
                    }
                    f.push(i as u32);
                }
                for k in 1..f.len().saturating_sub(1) {
                    m.idx.extend([f[0], f[k], f[k + 1]]);
                }
            }
            _ => {}
        }
    }
    Ok(m)
}

// ───────────────────────────────────────────── scenes ─────────────────────────────────────────────

#[derive(Clone, Copy)]
enum Mat {
    Diffuse([f64; 3]),
    Mirror([f64; 3]),
    Glossy([f64; 3], f64),
    Glass,
    Emitter(f64),
    /// Test scenes only: a diffuse surface that also emits (the emissive furnace).
    DiffuseEmissive([f64; 3], [f64; 3]),
}

struct Object {
    name: String,
    mesh: Mesh,
    mat: usize,
}

struct PointLight {
    name: String,
    pos: DVec3,
    color: [f64; 3],
    intensity: f64,
}

struct Camera {
    eye: DVec3,
    target: DVec3,
    up: DVec3,
    yfov_deg: f64,
}

struct Scene {
    file: &'static str,
    description: String,
    width: u32,
    height: u32,
    camera: Camera,
    materials: Vec<(String, Mat)>,
    objects: Vec<Object>,
    lights: Vec<PointLight>,
    /// Lines reported by the generator (e.g. the bunny's topology).
    notes: Vec<String>,
}

impl Scene {
    fn new(
        file: &'static str,
        width: u32,
        height: u32,
        camera: Camera,
        description: &str,
    ) -> Scene {
        Scene {
            file,
            description: description.to_string(),
            width,
            height,
            camera,
            materials: vec![],
            objects: vec![],
            lights: vec![],
            notes: vec![],
        }
    }
    fn mat(&mut self, name: &str, m: Mat) -> usize {
        self.materials.push((name.to_string(), m));
        self.materials.len() - 1
    }
    fn obj(&mut self, name: &str, mesh: Mesh, mat: usize) {
        assert!(!mesh.idx.is_empty(), "{name}: empty mesh");
        self.objects.push(Object {
            name: name.to_string(),
            mesh,
            mat,
        });
    }
    fn point(&mut self, name: &str, pos: DVec3, intensity: f64) {
        self.lights.push(PointLight {
            name: name.to_string(),
            pos,
            color: [1.0, 1.0, 1.0],
            intensity,
        });
    }
}

const WHITE: [f64; 3] = [0.7, 0.7, 0.7];
const RED: [f64; 3] = [0.63, 0.065, 0.05];
const GREEN: [f64; 3] = [0.14, 0.45, 0.09];

/// The Cornell box shared by `cornell-bunny` and `glass-egg`: x ∈ \[−1,1\], y ∈ \[0,2\], z ∈ \[−1,1\],
/// open towards +z where the camera stands. Every wall is its own object, facing into the box.
fn cornell_walls(s: &mut Scene) {
    let white = s.mat("white", Mat::Diffuse(WHITE));
    let red = s.mat("red", Mat::Diffuse(RED));
    let green = s.mat("green", Mat::Diffuse(GREEN));
    s.obj(
        "floor",
        aa_rect(1, 0.0, (-1.0, 1.0), (-1.0, 1.0), 1.0),
        white,
    );
    s.obj(
        "ceiling",
        aa_rect(1, 2.0, (-1.0, 1.0), (-1.0, 1.0), -1.0),
        white,
    );
    s.obj(
        "back wall",
        aa_rect(2, -1.0, (-1.0, 1.0), (0.0, 2.0), 1.0),
        white,
    );
    s.obj(
        "left wall",
        aa_rect(0, -1.0, (0.0, 2.0), (-1.0, 1.0), 1.0),
        red,
    );
    s.obj(
        "right wall",
        aa_rect(0, 1.0, (0.0, 2.0), (-1.0, 1.0), -1.0),
        green,
    );
}

/// The classic Cornell-box camera scaled to a box of size 2: eye 2.88 in front of the opening,
/// 39.3° vertical field of view.
fn cornell_camera() -> Camera {
    Camera {
        eye: DVec3::new(0.0, 1.0, 3.88),
        target: DVec3::new(0.0, 1.0, 0.0),
        up: DVec3::Y,
        yfov_deg: 39.3,
    }
}

/// Scene 1 — `cornell-bunny.gltf` (512×512). Intent: the thesis's first test scene (§7.3, Fig. 7.3a)
/// is a large glass object in a Cornell box under an area light; we use the Stanford bunny in glass
/// (ior 1.5) standing on the short block. One large, expensive specular object: geometric
/// components are very unequal, which is what photon-segmented components should fix. The box has
/// the classic red left / green right walls and two white blocks rotated ±17° like the original.
/// The bunny (`scenes/data/bunny.obj`, from the public-domain npm package `bunny` 1.0.1: 1839
/// vertices, 3674 triangles, closed and consistently wound — the generator checks and reports it)
/// is turned 8° about the vertical, centred on the block's top, its lowest point 0.1 mm above it,
/// scaled so its bounding box is 0.56 wide (the top is 0.6 × 0.6), with area-weighted smooth
/// normals. The camera is the classic one, in front of the open side.
/// Light: a 0.47 × 0.38 quad 1 mm under the ceiling, facing down, radiance 60: from the floor centre
/// it subtends Ω ≈ 0.178/2² ≈ 0.045 sr, so the floor's direct radiance is ≈ 0.7·60·0.045/π ≈ 0.6
/// (more with interreflections); the back wall and the blocks' tops get ≈ 0.4–0.8.
fn cornell_bunny(bunny_obj: &Path) -> Result<Scene, String> {
    let mut s = Scene::new(
        "cornell-bunny.gltf",
        512,
        512,
        cornell_camera(),
        "Cornell box with a glass (ior 1.5) Stanford bunny on the short block; one area light \
         (0.47x0.38, radiance 60) 1 mm below the ceiling facing down. Thesis §7.3 / Fig. 7.3(a) \
         (glass dragon) analogue: one large expensive specular object.",
    );
    cornell_walls(&mut s);
    let white = 0; // first material of cornell_walls
    let light = s.mat("ceiling light", Mat::Emitter(60.0));
    let glass = s.mat("glass", Mat::Glass);
    s.obj(
        "ceiling light",
        rect(
            DVec3::new(0.0, 2.0 - 1e-3, 0.0),
            DVec3::new(0.235, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.19),
        ),
        light,
    );

    // Classic block positions mapped from the 555-unit original to our 2-unit box.
    let short_c = DVec3::new(0.33, 0.3, 0.39);
    let short_h = DVec3::splat(0.3);
    let short_rot = yaw(-17.0);
    s.obj(
        "short block",
        cuboid(short_c, short_h, short_rot, false),
        white,
    );
    let tall_c = DVec3::new(-0.33, 0.6, -0.26);
    s.obj(
        "tall block",
        cuboid(tall_c, DVec3::new(0.3, 0.6, 0.3), yaw(17.0), false),
        white,
    );

    // The bunny: centred on the short block's top, scaled so that its footprint fits the top.
    let mut b = read_obj(bunny_obj)?;
    let (bnd, nonman, flip, vol) = topology(&b);
    if vol < 0.0 {
        for t in b.idx.chunks_mut(3) {
            t.swap(1, 2);
        }
    }
    let rot = yaw(-17.0 + 25.0); // turn it a little towards the camera
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for p in &mut b.pos {
        *p = rot * *p;
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let ext = hi - lo;
    let scale = 0.56 / ext.x.max(ext.z); // the top is 0.6 × 0.6
    let top = short_c.y + short_h.y;
    let foot = DVec3::new((lo.x + hi.x) / 2.0, lo.y, (lo.z + hi.z) / 2.0);
    for p in &mut b.pos {
        *p = (*p - foot) * scale + DVec3::new(short_c.x, top + 1e-4, short_c.z);
    }
    smooth_normals(&mut b);
    // Does it stand on the block? The vertices in the lowest 2 % of its height must lie on the top.
    let inv = short_rot.transpose();
    let bh = ext.y * scale;
    let feet: Vec<DVec3> = b
        .pos
        .iter()
        .filter(|p| p.y < top + 0.02 * bh)
        .map(|p| inv * (*p - short_c))
        .collect();
    let on_top = feet
        .iter()
        .filter(|q| q.x.abs() <= short_h.x && q.z.abs() <= short_h.z)
        .count();
    s.notes.push(format!(
        "bunny: {on_top} of its {} lowest vertices lie on the short block's top",
        feet.len()
    ));
    if on_top < feet.len() {
        s.notes
            .push("WARNING: the bunny's feet overhang the block".into());
    }
    s.notes.push(format!(
        "bunny: {} vertices, {} triangles, {} boundary edges, {} non-manifold edges, {} inconsistently wound edges, \
         signed volume {:+.3} (package units){}; scaled ×{:.4} to {:.3}×{:.3}×{:.3}",
        b.pos.len(),
        b.tris(),
        bnd,
        nonman,
        flip,
        vol,
        if vol < 0.0 { ", winding flipped to face outwards" } else { "" },
        scale,
        ext.x * scale,
        ext.y * scale,
        ext.z * scale
    ));
    if bnd > 0 || nonman > 0 || flip > 0 {
        s.notes
            .push("WARNING: the bunny is not watertight; glass needs a closed surface".into());
    }
    s.obj("bunny", b, glass);
    Ok(s)
}

/// Scene 2 — `metal-ring.gltf` (512×512). Intent: thesis §7.4 / Fig. 7.3(b): a metal ring standing
/// in a corner of three light-grey diffuse planes (floor, left wall, back wall). The ring is split
/// into its three faces as in the thesis: "ring outer wall" (glossy metal, roughness 0.3),
/// "ring inner wall" (perfect mirror, smooth normals facing the axis) and "ring top" (glossy annulus).
/// Ring: inner radius 0.6, outer 0.63, height 0.35, 256 segments, centred at the origin.
/// A point light low at the front right (azimuth 45°, ≈ 4.95 m away) skims over the near rim at
/// an elevation of tan e ≈ 0.18 (≈ 10°): the floor inside the ring is entirely in the rim's shadow
/// (the shadow of the rim reaches H/tan e ≈ 2 m), while the far inner mirror wall is lit up to
/// H − 2R·tan e ≈ 0.13 m and focuses the light into a nephroid-like caustic (radius ≈ R/2, with
/// cusps) on the dark interior floor — a long, stretched reflective caustic as in the thesis. The
/// ring throws a long shadow towards the corner. The camera looks down at ≈ 45° from the front
/// right so the middle and far part of the interior floor, where the caustic is, are visible
/// (the near wall hides ≈ 0.35 m of the 1.2 m interior).
/// Light: 200 W/sr at (3.5, 1.13, 3.5). The floor around the ring is lit at ≈ 13° elevation from
/// ≈ 5 m: 0.6·200·0.22/(π·25.8) ≈ 0.33, rising to ≈ 1 nearer the light (the preview's mean over
/// the visible floor is ≈ 0.6); the left and back walls, lit at ≈ 35–45° incidence from 5–6 m,
/// get ≈ 0.7–1.0.
fn metal_ring() -> Scene {
    let eye = DVec3::new(1.05, 2.85, 2.45);
    let target = DVec3::new(-0.1, 0.0, -0.15);
    let mut s = Scene::new(
        "metal-ring.gltf",
        512,
        512,
        Camera {
            eye,
            target,
            up: DVec3::Y,
            yfov_deg: 34.0,
        },
        "A metal ring (glossy outer wall and top, mirror inner wall) in a corner of three grey \
         diffuse planes; a low point light (200 W/sr) at the front right makes the inner wall focus a \
         stretched reflective caustic on the (shadowed) floor inside the ring. Thesis §7.4 / Fig. 7.3(b).",
    );
    let grey = s.mat("light grey", Mat::Diffuse([0.6, 0.6, 0.6]));
    let metal = s.mat("glossy metal", Mat::Glossy([0.9, 0.88, 0.85], 0.3));
    let mirror = s.mat("mirror metal", Mat::Mirror([0.95, 0.93, 0.9]));
    let (w0, w1, h) = (-1.6, 4.0, 2.0);
    s.obj("floor", aa_rect(1, 0.0, (w0, w1), (w0, w1), 1.0), grey);
    s.obj("left wall", aa_rect(0, w0, (0.0, h), (w0, w1), 1.0), grey);
    s.obj("back wall", aa_rect(2, w0, (w0, w1), (0.0, h), 1.0), grey);
    let (ri, ro, rh, n) = (0.6, 0.63, 0.35, 256);
    s.obj(
        "ring outer wall",
        cylinder_wall(DVec3::ZERO, ro, rh, n, false),
        metal,
    );
    s.obj(
        "ring inner wall",
        cylinder_wall(DVec3::ZERO, ri, rh, n, true),
        mirror,
    );
    s.obj("ring top", annulus(DVec3::Y * rh, ri, ro, n, true), metal);
    s.point("point light", DVec3::new(3.5, 1.13, 3.5), 200.0);
    s
}

/// Scene 3 — `glass-egg.gltf` (256×256, the bundled default scene). Intent: thesis §7.5 /
/// Fig. 7.3(c): a glass egg (ellipsoid, semi-axes 0.25 × 0.34 × 0.25, ior 1.5, smooth normals,
/// 96 × 48 UV segments) resting on the floor of a Cornell box (as in scene 1, without the blocks),
/// lit by two point lights high on either side and a little behind it: two large, sharp shadows
/// fanning out towards the camera and two refractive caustics (the egg acts like a ball lens)
/// at its base on the opposite sides, where the camera sees them directly (not through the egg).
/// Lights: 1.8 W/sr each at (±0.55, 1.3, −0.3), elevation ≈ 50° seen from the egg. At the floor
/// centre each gives 0.7·1.8·cos/(π d²) ≈ 0.7·1.8·0.90/(π·2.08) ≈ 0.17, ≈ 0.35 for both plus
/// interreflection (the preview's floor mean is ≈ 0.5); the back wall ≈ 0.5–0.8; the side walls
/// have hot spots (≈ 1.8) nearest the lights, as point lights do.
fn glass_egg() -> Scene {
    let mut s = Scene::new(
        "glass-egg.gltf",
        256,
        256,
        // Closer and a little higher than the classic camera, looking slightly down at the floor
        // where the shadows and caustics are (the floor's front edge stays just out of frame).
        Camera {
            eye: DVec3::new(0.0, 1.1, 2.9),
            target: DVec3::new(0.0, 0.65, 0.0),
            up: DVec3::Y,
            yfov_deg: 40.0,
        },
        "Cornell box with a glass (ior 1.5) egg (ellipsoid 0.25x0.34x0.25) resting on the floor, lit \
         by two point lights (1.8 W/sr each) high on either side: two shadows and two refractive \
         caustics. Thesis §7.5 / Fig. 7.3(c). The bundled default scene.",
    );
    cornell_walls(&mut s);
    let glass = s.mat("glass", Mat::Glass);
    let r = DVec3::new(0.25, 0.34, 0.25);
    s.obj(
        "egg",
        ellipsoid(DVec3::new(0.0, r.y + 1e-4, 0.0), r, 96, 48, false),
        glass,
    );
    s.point("left light", DVec3::new(-0.55, 1.3, -0.3), 1.8);
    s.point("right light", DVec3::new(0.55, 1.3, -0.3), 1.8);
    s
}

/// Scene 4 — `two-rooms.gltf` (512×512). Intent: thesis §7.6 / Fig. 7.3(d) (and the classic
/// "door ajar" of Fig. 2.11): the camera stands in a first room that receives light only through a
/// door ajar in the dividing wall; the second room is directly lit by an area light on its ceiling.
/// The door (one object, as in the thesis) hangs on the left jamb and is swung 45° into the first
/// room, so its second-room face is lit through the gap; a mirror on the first room's right wall
/// ("top right" in the thesis's image) is turned on its vertical axis so it shows that lit face to
/// the camera. Through the gap one sees the second room: a table (top and legs) with a mirror-metal
/// cup (outer wall, inner wall, bottom, rim) and a glass ball (r = 0.2) on the floor that
/// focuses the light into a caustic at its foot, on the side facing the door.
/// Geometry: rooms 3 m wide, 2.5 m high; room 1 is z ∈ [0, 3.6], room 2 z ∈ [−3.5, 0]; the
/// dividing wall is a 0.1 m slab (z ∈ [−0.05, 0.05]) with a 0.9 × 2.0 m doorway at
/// x ∈ [−0.55, 0.35]. Both rooms are closed boxes, so the first room gets light only through the
/// doorway: the door's lit face, a streak of direct light on room 1's floor through the gap, and
/// everything that bounces from them. Room 2's walls are a pale blue-grey (albedo ≈ 0.55) so the
/// view through the gap is not blown out.
/// Light: a 0.6 × 0.6 quad of radiance 100 on room 2's ceiling at (0.3, 2.499, −2.0); from the
/// floor 2.5 m below it subtends 0.36/6.25 ≈ 0.058 sr: floor radiance ≈ 0.55·100·0.058/π ≈ 1.0
/// right below it (the preview's mean over room 2's visible floor is ≈ 0.7); the door's lit face
/// gets ≈ 0.5. Room 1 is lit only indirectly (≈ 0.05–0.1) — the point of the scene.
fn two_rooms() -> Scene {
    let mut s = Scene::new(
        "two-rooms.gltf",
        512,
        512,
        Camera {
            eye: DVec3::new(0.55, 1.45, 3.35),
            target: DVec3::new(0.55, 1.0, 0.0),
            up: DVec3::Y,
            yfov_deg: 55.0,
        },
        "Two closed rooms joined by a doorway with a door ajar (45°); the camera's room is lit only \
         through the doorway, the second room by an area light (0.6x0.6, radiance 100) on its \
         ceiling. A mirror on the first room's right wall shows the lit side of the door; the second \
         room holds a table with a mirror-metal cup and a glass ball casting a caustic. Thesis §7.6 \
         / Fig. 7.3(d).",
    );
    let wall = s.mat("wall white", Mat::Diffuse([0.75, 0.75, 0.72]));
    let wall2 = s.mat("room 2 wall blue-grey", Mat::Diffuse([0.5, 0.55, 0.65]));
    let floor = s.mat("floor", Mat::Diffuse([0.55, 0.45, 0.35]));
    let door_m = s.mat("door", Mat::Diffuse([0.7, 0.55, 0.35]));
    let wood = s.mat("table wood", Mat::Diffuse([0.5, 0.32, 0.18]));
    let mirror = s.mat("mirror", Mat::Mirror([0.95, 0.95, 0.95]));
    let metal = s.mat("cup metal", Mat::Mirror([0.9, 0.85, 0.75]));
    let glass = s.mat("glass", Mat::Glass);
    let light = s.mat("ceiling light", Mat::Emitter(100.0));

    let (w, hc, t) = (1.5, 2.5, 0.05); // half width, ceiling height, half thickness of the divider
    let (z1, z2) = (3.6, -3.5); // far ends of room 1 and room 2
    let (xd0, xd1, hd) = (-0.55, 0.35, 2.0); // doorway
    // Room 1 (camera), z ∈ [0, z1]; the divider's faces cover z ∈ [−t, t].
    s.obj(
        "room 1 floor",
        aa_rect(1, 0.0, (-w, w), (0.0, z1), 1.0),
        floor,
    );
    s.obj(
        "room 1 ceiling",
        aa_rect(1, hc, (-w, w), (0.0, z1), -1.0),
        wall,
    );
    s.obj(
        "room 1 left wall",
        aa_rect(0, -w, (0.0, hc), (0.0, z1), 1.0),
        wall,
    );
    s.obj(
        "room 1 right wall",
        aa_rect(0, w, (0.0, hc), (0.0, z1), -1.0),
        wall,
    );
    s.obj(
        "room 1 back wall",
        aa_rect(2, z1, (-w, w), (0.0, hc), -1.0),
        wall,
    );
    // The dividing wall: a slab with a doorway (both faces, the two jambs and the lintel).
    let mut div = vec![];
    for (z, sgn) in [(t, 1.0), (-t, -1.0)] {
        div.push(aa_rect(2, z, (-w, xd0), (0.0, hc), sgn));
        div.push(aa_rect(2, z, (xd1, w), (0.0, hc), sgn));
        div.push(aa_rect(2, z, (xd0, xd1), (hd, hc), sgn));
    }
    div.push(aa_rect(0, xd0, (0.0, hd), (-t, t), 1.0));
    div.push(aa_rect(0, xd1, (0.0, hd), (-t, t), -1.0));
    div.push(aa_rect(1, hd, (xd0, xd1), (-t, t), -1.0));
    s.obj("dividing wall", Mesh::merged(&div), wall);
    // Room 2 (lit), z ∈ [z2, 0].
    s.obj(
        "room 2 floor",
        aa_rect(1, 0.0, (-w, w), (z2, 0.0), 1.0),
        floor,
    );
    s.obj(
        "room 2 ceiling",
        aa_rect(1, hc, (-w, w), (z2, 0.0), -1.0),
        wall,
    );
    s.obj(
        "room 2 left wall",
        aa_rect(0, -w, (0.0, hc), (z2, 0.0), 1.0),
        wall2,
    );
    s.obj(
        "room 2 right wall",
        aa_rect(0, w, (0.0, hc), (z2, 0.0), -1.0),
        wall2,
    );
    s.obj(
        "room 2 back wall",
        aa_rect(2, z2, (-w, w), (0.0, hc), 1.0),
        wall2,
    );
    let lc = DVec3::new(0.3, hc - 1e-3, -2.0);
    s.obj(
        "ceiling light",
        rect(lc, DVec3::new(0.3, 0.0, 0.0), DVec3::new(0.0, 0.0, 0.3)),
        light,
    );

    // The door: 0.88 × 1.99 × 0.04, hinged at the room-1 face of the left jamb, swung 45° into room 1.
    let theta = 45.0f64;
    let (dw, dh, dt) = (xd1 - xd0 - 0.01, hd - 0.01, 0.04);
    let hinge = DVec3::new(xd0 + 0.005, 0.0, t);
    let rot = yaw(-theta); // +X (the closed door's width direction) turns towards +Z (room 1)
    let door_c = hinge + rot * DVec3::new(dw / 2.0, dh / 2.0, -dt / 2.0);
    let door = cuboid(door_c, DVec3::new(dw / 2.0, dh / 2.0, dt / 2.0), rot, false);
    s.obj("door", door, door_m);
    // The lit (room-2) face of the door: centre and outward normal.
    let lit_c = hinge + rot * DVec3::new(dw / 2.0, dh * 0.55, -dt);
    let lit_n = rot * DVec3::NEG_Z;

    // The mirror: 0.7 wide × 0.9 high, its centre 2 cm off the right wall, turned so that the
    // camera sees the door's lit face in it (its normal bisects the directions to both).
    let m_c0 = DVec3::new(w - 0.2, 1.55, 0.55);
    let to_cam = (s.camera.eye - m_c0).normalize();
    let to_door = (lit_c - m_c0).normalize();
    let mut mn = to_cam + to_door;
    mn.y = 0.0; // keep the mirror vertical
    let mn = mn.normalize();
    let mu = DVec3::Y.cross(mn).normalize() * 0.35; // horizontal half edge
    let mv = mn.cross(mu).normalize() * 0.45; // vertical half edge
    let m_c = DVec3::new(w - 0.01 - mu.x.abs(), m_c0.y, m_c0.z); // its back edge 1 cm off the wall
    s.obj("mirror", rect(m_c, mu, mv), mirror);
    s.notes.push(format!(
        "mirror normal {:.3?} ({:.1}° off the wall normal); the door's lit face normal {:.3?} sees the mirror at {:.1}° off its normal",
        mn,
        mn.dot(DVec3::NEG_X).clamp(-1.0, 1.0).acos().to_degrees(),
        lit_n,
        lit_n.dot((m_c - lit_c).normalize()).clamp(-1.0, 1.0).acos().to_degrees()
    ));

    // The table: top 1.0 × 0.6 × 0.04 at 0.75 m, four 0.05 legs.
    let (tc, th) = (DVec3::new(-0.15, 0.0, -2.2), 0.75);
    let (tx, tz, tt) = (0.5, 0.3, 0.02);
    s.obj(
        "table top",
        cuboid(
            tc + DVec3::Y * (th - tt),
            DVec3::new(tx, tt, tz),
            DMat3::IDENTITY,
            true,
        ),
        wood,
    );
    let mut legs = vec![];
    for (sx, sz) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
        let c = tc + DVec3::new(sx * (tx - 0.06), (th - 2.0 * tt) / 2.0, sz * (tz - 0.06));
        legs.push(cuboid(
            c,
            DVec3::new(0.025, (th - 2.0 * tt) / 2.0, 0.025),
            DMat3::IDENTITY,
            false,
        ));
    }
    s.obj("table legs", Mesh::merged(&legs), wood);
    // The cup: outer radius 0.07, wall 0.006, height 0.13, bottom 0.01 thick; on the table top.
    let cup = tc + DVec3::new(0.1, th, 0.05);
    let (cro, cri, ch, cb, n) = (0.07, 0.064, 0.13, 0.01, 128);
    s.obj(
        "cup outer wall",
        cylinder_wall(cup, cro, ch, n, false),
        metal,
    );
    s.obj(
        "cup inner wall",
        cylinder_wall(cup + DVec3::Y * cb, cri, ch - cb, n, true),
        metal,
    );
    s.obj(
        "cup bottom",
        annulus(cup + DVec3::Y * cb, 0.0, cri, n, true),
        metal,
    );
    s.obj(
        "cup rim",
        annulus(cup + DVec3::Y * ch, cri, cro, n, true),
        metal,
    );
    // The glass ball on the floor, near the light.
    let br = 0.2;
    s.obj(
        "glass ball",
        ellipsoid(
            DVec3::new(0.05, br + 1e-4, -0.6),
            DVec3::splat(br),
            64,
            32,
            false,
        ),
        glass,
    );
    s
}

/// `furnace-emissive.gltf` (32×32): the camera at the centre of a closed sphere of radius 1 whose
/// faces point inward; the material is diffuse, albedo 0.5, and emits 0.5. In a closed furnace
/// with uniform emission Le and albedo ρ the radiance is Le/(1−ρ) = 0.5/0.5 = 1.0 exactly,
/// everywhere and in every direction (whatever the tessellation). 64 × 32 segments.
/// Test scene — `closed-box.gltf` (64×64). Intent: the thesis presets' defects reported on a
/// held-out scene (an emitter halo, a dark bias, speckles in a mirror): a *closed* box
/// x ∈ \[−1,1\], y ∈ \[0,2\], z ∈ \[−1,1.6\] (white walls, red left, green right, a white front
/// wall behind the camera) lit only by a small ceiling light (0.3 × 0.3, radiance 80, 1 mm under
/// the ceiling, facing down) that the camera sees, with a glass sphere (r = 0.3) on the floor on
/// the left and a mirror block turned 25° on the right. Every path stays in the box, so the
/// interreflections carry a large share of the light, and the caustic under the sphere and
/// everything seen in the mirror are paths a path tracer finds only through the light's small
/// area.
fn closed_box() -> Scene {
    let mut s = Scene::new(
        "closed-box.gltf",
        64,
        64,
        Camera {
            eye: DVec3::new(0.0, 1.0, 1.5),
            target: DVec3::new(0.0, 0.95, -1.0),
            up: DVec3::Y,
            yfov_deg: 62.0,
        },
        "Closed Cornell box (front wall behind the camera) lit by a small ceiling light          (0.3x0.3, radiance 80) the camera sees; a glass sphere (r 0.3) and a mirror block.          Test scene for the emitter halo and the dark bias of the thesis presets.",
    );
    let white = s.mat("white", Mat::Diffuse(WHITE));
    let red = s.mat("red", Mat::Diffuse(RED));
    let green = s.mat("green", Mat::Diffuse(GREEN));
    let (z0, z1) = (-1.0, 1.6);
    s.obj("floor", aa_rect(1, 0.0, (-1.0, 1.0), (z0, z1), 1.0), white);
    s.obj(
        "ceiling",
        aa_rect(1, 2.0, (-1.0, 1.0), (z0, z1), -1.0),
        white,
    );
    s.obj(
        "back wall",
        aa_rect(2, z0, (-1.0, 1.0), (0.0, 2.0), 1.0),
        white,
    );
    s.obj(
        "front wall",
        aa_rect(2, z1, (-1.0, 1.0), (0.0, 2.0), -1.0),
        white,
    );
    s.obj(
        "left wall",
        aa_rect(0, -1.0, (0.0, 2.0), (z0, z1), 1.0),
        red,
    );
    s.obj(
        "right wall",
        aa_rect(0, 1.0, (0.0, 2.0), (z0, z1), -1.0),
        green,
    );
    let light = s.mat("ceiling light", Mat::Emitter(80.0));
    s.obj(
        "ceiling light",
        rect(
            DVec3::new(0.0, 1.999, -0.45),
            DVec3::new(0.15, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.15),
        ),
        light,
    );
    let glass = s.mat("glass", Mat::Glass);
    s.obj(
        "glass sphere",
        ellipsoid(
            DVec3::new(-0.4, 0.3 + 1e-4, -0.45),
            DVec3::splat(0.3),
            64,
            32,
            false,
        ),
        glass,
    );
    let mirror = s.mat("mirror", Mat::Mirror([0.9, 0.9, 0.9]));
    s.obj(
        "mirror block",
        cuboid(
            DVec3::new(0.48, 0.4, -0.6),
            DVec3::new(0.22, 0.4, 0.22),
            yaw(25.0),
            false,
        ),
        mirror,
    );
    s
}

fn furnace_emissive() -> Scene {
    let mut s = Scene::new(
        "furnace-emissive.gltf",
        32,
        32,
        Camera {
            eye: DVec3::ZERO,
            target: DVec3::NEG_Z,
            up: DVec3::Y,
            yfov_deg: 90.0,
        },
        "Furnace test: camera at the centre of a closed inward-facing sphere (R = 1), diffuse albedo \
         0.5 emitting 0.5: the exact radiance is 0.5/(1-0.5) = 1.0 in every pixel.",
    );
    let m = s.mat("emissive furnace", Mat::DiffuseEmissive([0.5; 3], [0.5; 3]));
    s.obj(
        "furnace sphere",
        ellipsoid(DVec3::ZERO, DVec3::ONE, 64, 32, true),
        m,
    );
    s
}

/// `furnace-point.gltf` (32×32): the same inward sphere (albedo 0.5, no emission) with a point
/// light of intensity π W/sr at the centre. Direct irradiance on the sphere is I/R² = π, so the
/// direct radiance is ρ·π/π = 0.5; every bounce adds the same fraction: total ρ/(1−ρ) = 1.0
/// everywhere (up to the tessellation: the faces of the 64 × 32 sphere lie between 0.9988 and 1
/// from the centre, ≈ 0.3 % brighter at worst).
fn furnace_point() -> Scene {
    let mut s = Scene::new(
        "furnace-point.gltf",
        32,
        32,
        Camera {
            eye: DVec3::ZERO,
            target: DVec3::NEG_Z,
            up: DVec3::Y,
            yfov_deg: 90.0,
        },
        "Furnace test: closed inward-facing diffuse sphere (R = 1, albedo 0.5) with a point light of \
         intensity pi W/sr at the centre (the camera's position): radiance 1.0 everywhere after \
         infinite bounces (0.5 direct).",
    );
    let m = s.mat("grey 0.5", Mat::Diffuse([0.5; 3]));
    s.obj(
        "furnace sphere",
        ellipsoid(DVec3::ZERO, DVec3::ONE, 64, 32, true),
        m,
    );
    s.point("centre light", DVec3::ZERO, PI);
    s
}

/// `lit-quad.gltf` (32×32): a 2 × 2 diffuse quad (albedo 0.5) in the plane z = 0 facing +z, a point
/// light of intensity 1 W/sr at height h = 1 above its centre, the camera at height 3 above the
/// centre looking straight down (−z), image up = +y. Single bounce only (nothing else in the
/// scene): the irradiance at a point of the quad at distance r from its centre is
/// E(r) = I·h/(h² + r²)^{3/2}, the radiance ρ·E/π = 0.5·(1 + r²)^{−3/2}/π (0.159 at the centre,
/// 0.0306 at the corners r = √2). The field of view (2·atan(1.1/3)) leaves a thin margin around the
/// quad (the background is empty: radiance 0).
fn lit_quad() -> Scene {
    let mut s = Scene::new(
        "lit-quad.gltf",
        32,
        32,
        Camera {
            eye: DVec3::new(0.0, 0.0, 3.0),
            target: DVec3::ZERO,
            up: DVec3::Y,
            yfov_deg: 2.0 * (1.1f64 / 3.0).atan().to_degrees(),
        },
        "Analytic test: 2x2 diffuse quad (albedo 0.5) at z = 0 facing +z, point light of 1 W/sr at \
         (0,0,1), camera at (0,0,3) looking down -z. Radiance at distance r from the centre: \
         0.5*(1+r^2)^(-3/2)/pi.",
    );
    let m = s.mat("grey 0.5", Mat::Diffuse([0.5; 3]));
    s.obj("quad", aa_rect(2, 0.0, (-1.0, 1.0), (-1.0, 1.0), 1.0), m);
    s.point("point light", DVec3::new(0.0, 0.0, 1.0), 1.0);
    s
}

/// Irradiance at a point below the corner of a parallel rectangle a × b at height c, per unit
/// emitted radiance: π × the point-to-rectangle form factor
/// F = 1/(2π)·[X/√(1+X²)·atan(Y/√(1+X²)) + Y/√(1+Y²)·atan(X/√(1+Y²))], X = a/c, Y = b/c.
fn corner_irradiance(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    0.5 * (x / sx * (y / sx).atan() + y / sy * (x / sy).atan())
}

/// `quad-area.gltf` (32×32): a 2 × 2 diffuse floor quad (albedo 0.5) at y = 0 facing up and a
/// 0.5 × 0.5 square area light of radiance 1 facing down, 1 above the floor's centre; the camera
/// is above and in front, at (0, 2.5, 2.5), looking at the floor's centre with a 34° field of view
/// (the floor fills most of the frame; the light's black back face appears beyond the floor's far
/// edge at the top of the image and hides none of the floor). Single
/// bounce only (the emitter's base is black). The irradiance at a floor point is the sum of the
/// corner formula of `corner_irradiance` over the four sub-rectangles the point's normal splits
/// the light into; at the centre E = 4·corner_irradiance(0.25, 0.25, 1) ≈ 0.2311 (radiance
/// ρE/π ≈ 0.03678).
fn quad_area() -> Scene {
    let mut s = Scene::new(
        "quad-area.gltf",
        32,
        32,
        Camera {
            eye: DVec3::new(0.0, 2.5, 2.5),
            target: DVec3::ZERO,
            up: DVec3::Y,
            yfov_deg: 34.0,
        },
        "Analytic test: 2x2 diffuse floor (albedo 0.5) at y = 0 facing +y, 0.5x0.5 area light of \
         radiance 1 at y = 1 facing down; irradiance at the floor centre 4*F(0.25,0.25,1) = 0.2311, \
         radiance 0.03678 (see make_scenes.rs).",
    );
    let m = s.mat("grey 0.5", Mat::Diffuse([0.5; 3]));
    let l = s.mat("area light", Mat::Emitter(1.0));
    s.obj("floor", aa_rect(1, 0.0, (-1.0, 1.0), (-1.0, 1.0), 1.0), m);
    s.obj(
        "area light",
        rect(
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.25, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 0.25),
        ),
        l,
    );
    s.notes.push(format!(
        "floor-centre irradiance {:.5}, radiance {:.5}",
        4.0 * corner_irradiance(0.25, 0.25, 1.0),
        0.5 * 4.0 * corner_irradiance(0.25, 0.25, 1.0) / PI
    ));
    s
}

// ───────────────────────────────────────────── glTF out ───────────────────────────────────────────

fn num(x: f64) -> Value {
    // Nine decimals: exact enough (π as an intensity is off by < 1e-10) and free of
    // 0.30000000000000004-style noise.
    let r = (x * 1e9).round() / 1e9;
    json!(if r == 0.0 { 0.0 } else { r })
}

fn vec_json(v: DVec3) -> Value {
    json!([num(v.x), num(v.y), num(v.z)])
}

fn look_at(eye: DVec3, target: DVec3, up: DVec3) -> DQuat {
    let f = (target - eye).normalize();
    let r = f.cross(up).normalize();
    let u = r.cross(f);
    let q = DQuat::from_mat3(&DMat3::from_cols(r, u, -f)).normalize();
    if q.w < 0.0 { -q } else { q }
}

fn material_json(name: &str, m: Mat) -> Value {
    let rgba = |c: [f64; 3]| json!([num(c[0]), num(c[1]), num(c[2]), 1.0]);
    let pbr = |c: [f64; 3], metal: f64, rough: f64| json!({"baseColorFactor": rgba(c), "metallicFactor": num(metal), "roughnessFactor": num(rough)});
    match m {
        Mat::Diffuse(c) => json!({"name": name, "pbrMetallicRoughness": pbr(c, 0.0, 1.0)}),
        Mat::Mirror(c) => json!({"name": name, "pbrMetallicRoughness": pbr(c, 1.0, 0.0)}),
        Mat::Glossy(c, r) => json!({"name": name, "pbrMetallicRoughness": pbr(c, 1.0, r)}),
        Mat::Glass => json!({"name": name, "pbrMetallicRoughness": pbr([1.0; 3], 0.0, 0.0),
            "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.5}}}),
        Mat::Emitter(s) => json!({"name": name, "pbrMetallicRoughness": pbr([0.0; 3], 0.0, 1.0),
            "emissiveFactor": [1.0, 1.0, 1.0], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": num(s)}}}),
        Mat::DiffuseEmissive(c, e) => {
            json!({"name": name, "pbrMetallicRoughness": pbr(c, 0.0, 1.0),
            "emissiveFactor": [num(e[0]), num(e[1]), num(e[2])], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 1.0}}})
        }
    }
}

fn to_gltf(s: &Scene) -> Value {
    let mut bin: Vec<u8> = vec![];
    let (mut views, mut accessors, mut meshes, mut nodes) = (vec![], vec![], vec![], vec![]);
    let mut view = |bin: &mut Vec<u8>, bytes: Vec<u8>, target: u32| -> usize {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len(), "target": target}));
        bin.extend_from_slice(&bytes);
        views.len() - 1
    };
    for (i, o) in s.objects.iter().enumerate() {
        let p32: Vec<[f32; 3]> = o.mesh.pos.iter().map(|p| p.as_vec3().to_array()).collect();
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in &p32 {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let bytes: Vec<u8> = p32.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
        let v = view(&mut bin, bytes, 34962);
        accessors.push(
            json!({"bufferView": v, "componentType": 5126, "count": p32.len(), "type": "VEC3",
            "min": lo.map(f64::from), "max": hi.map(f64::from)}),
        );
        let mut attrs = json!({"POSITION": accessors.len() - 1});
        if !o.mesh.nrm.is_empty() {
            assert_eq!(o.mesh.nrm.len(), o.mesh.pos.len());
            let bytes: Vec<u8> = o
                .mesh
                .nrm
                .iter()
                .flat_map(|n| n.normalize().as_vec3().to_array())
                .flat_map(|f| f.to_le_bytes())
                .collect();
            let v = view(&mut bin, bytes, 34962);
            accessors.push(json!({"bufferView": v, "componentType": 5126, "count": o.mesh.nrm.len(), "type": "VEC3"}));
            attrs["NORMAL"] = json!(accessors.len() - 1);
        }
        let bytes: Vec<u8> = o.mesh.idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let v = view(&mut bin, bytes, 34963);
        accessors.push(json!({"bufferView": v, "componentType": 5125, "count": o.mesh.idx.len(), "type": "SCALAR"}));
        meshes.push(json!({"name": o.name, "primitives": [{"attributes": attrs, "indices": accessors.len() - 1, "material": o.mat, "mode": 4}]}));
        nodes.push(json!({"name": o.name, "mesh": i}));
    }
    let c = &s.camera;
    let q = look_at(c.eye, c.target, c.up);
    nodes.push(
        json!({"name": "camera", "camera": 0, "translation": vec_json(c.eye),
        "rotation": [num(q.x), num(q.y), num(q.z), num(q.w)]}),
    );
    let mut lights = vec![];
    for (i, l) in s.lights.iter().enumerate() {
        lights.push(json!({"name": l.name, "type": "point", "color": l.color.map(num), "intensity": num(l.intensity)}));
        nodes.push(json!({"name": l.name, "translation": vec_json(l.pos), "extensions": {"KHR_lights_punctual": {"light": i}}}));
    }
    let mut used = vec![];
    let has = |f: &dyn Fn(&Mat) -> bool| s.materials.iter().any(|(_, m)| f(m));
    if has(&|m| matches!(m, Mat::Emitter(_) | Mat::DiffuseEmissive(..))) {
        used.push("KHR_materials_emissive_strength");
    }
    if has(&|m| matches!(m, Mat::Glass)) {
        used.push("KHR_materials_ior");
        used.push("KHR_materials_transmission");
    }
    if !lights.is_empty() {
        used.push("KHR_lights_punctual");
    }
    used.sort();
    let mut root = json!({
        "asset": {"version": "2.0", "generator": "glimpse make-scenes", "extras": {"description": s.description}},
        "scene": 0,
        "scenes": [{"name": s.file.trim_end_matches(".gltf"), "nodes": (0..nodes.len()).collect::<Vec<_>>(),
            "extras": {"width": s.width, "height": s.height}}],
        "nodes": nodes,
        "cameras": [{"name": "camera", "type": "perspective", "perspective": {
            "aspectRatio": num(f64::from(s.width) / f64::from(s.height)), "yfov": num(c.yfov_deg.to_radians()),
            "znear": 0.001, "zfar": 100.0}}],
        "meshes": meshes,
        "materials": s.materials.iter().map(|(n, m)| material_json(n, *m)).collect::<Vec<_>>(),
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len(), "uri": format!("data:application/octet-stream;base64,{}", base64(&bin))}],
    });
    if !used.is_empty() {
        root["extensionsUsed"] = json!(used);
    }
    if !lights.is_empty() {
        root["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
    }
    root
}

/// JSON with sorted keys (independent of serde_json's `preserve_order` feature), two-space indents,
/// short arrays of numbers on one line.
fn write_json(v: &Value, ind: usize, out: &mut String) {
    let pad = |n: usize| "  ".repeat(n);
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push_str("{\n");
            for (i, k) in keys.iter().enumerate() {
                let _ = write!(out, "{}{}: ", pad(ind + 1), Value::String((*k).clone()));
                write_json(&m[k.as_str()], ind + 1, out);
                out.push_str(if i + 1 < keys.len() { ",\n" } else { "\n" });
            }
            out.push_str(&pad(ind));
            out.push('}');
        }
        Value::Array(a) if a.iter().all(|x| x.is_number() || x.is_string()) && a.len() <= 16 => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push_str(", ");
                }
                out.push_str(&x.to_string());
            }
            out.push(']');
        }
        Value::Array(a) => {
            out.push_str("[\n");
            for (i, x) in a.iter().enumerate() {
                out.push_str(&pad(ind + 1));
                write_json(x, ind + 1, out);
                out.push_str(if i + 1 < a.len() { ",\n" } else { "\n" });
            }
            out.push_str(&pad(ind));
            out.push(']');
        }
        _ => out.push_str(&v.to_string()),
    }
}

fn render(s: &Scene) -> String {
    let mut out = String::new();
    write_json(&to_gltf(s), 0, &mut out);
    out.push('\n');
    out
}

// ───────────────────────────────────────────── check ──────────────────────────────────────────────

/// Parses a written file back and validates it; returns a one-line summary.
fn check_file(text: &str) -> Result<String, String> {
    let g: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let arr = |v: &Value, k: &str| -> Vec<Value> {
        v.get(k)
            .and_then(Value::as_array)
            .cloned()
            .unwrap_or_default()
    };
    let f = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let u = |v: &Value| v.as_u64().map(|x| x as usize);
    if g["asset"]["version"] != "2.0" || g["asset"]["generator"] != "glimpse make-scenes" {
        return Err("bad asset".into());
    }
    let buffers = arr(&g, "buffers");
    if buffers.len() != 1 {
        return Err("expected exactly one buffer".into());
    }
    let uri = buffers[0]["uri"].as_str().ok_or("buffer without uri")?;
    let b64 = uri
        .strip_prefix("data:application/octet-stream;base64,")
        .ok_or("buffer uri is not a base64 data URI")?;
    let bin = unbase64(b64).ok_or("bad base64")?;
    if Some(bin.len()) != u(&buffers[0]["byteLength"]) {
        return Err("buffer byteLength mismatch".into());
    }
    let views = arr(&g, "bufferViews");
    let accessors = arr(&g, "accessors");
    // Decodes an accessor into f32 (VEC3) or u32 (SCALAR) values after checking its view.
    let read = |ai: usize| -> Result<(Vec<[f32; 3]>, Vec<u32>), String> {
        let a = accessors.get(ai).ok_or(format!("accessor {ai} missing"))?;
        let v = views
            .get(u(&a["bufferView"]).ok_or("accessor without bufferView")?)
            .ok_or("bufferView missing")?;
        let (off, len) = (
            u(&v["byteOffset"]).unwrap_or(0) + u(&a["byteOffset"]).unwrap_or(0),
            u(&v["byteLength"]).ok_or("view without length")?,
        );
        let count = u(&a["count"]).ok_or("accessor without count")?;
        let (ct, ty) = (u(&a["componentType"]), a["type"].as_str());
        let need = match (ct, ty) {
            (Some(5126), Some("VEC3")) => 12 * count,
            (Some(5125), Some("SCALAR")) => 4 * count,
            _ => return Err(format!("accessor {ai}: unexpected type {ct:?} {ty:?}")),
        };
        if need > len || off + len > bin.len() || off % 4 != 0 {
            return Err(format!(
                "accessor {ai}: count {count} does not fit its view"
            ));
        }
        let word = |k: usize| {
            [
                bin[off + 4 * k],
                bin[off + 4 * k + 1],
                bin[off + 4 * k + 2],
                bin[off + 4 * k + 3],
            ]
        };
        if ty == Some("VEC3") {
            Ok((
                (0..count)
                    .map(|i| [0, 1, 2].map(|c| f32::from_le_bytes(word(3 * i + c))))
                    .collect(),
                vec![],
            ))
        } else {
            Ok((
                vec![],
                (0..count).map(|i| u32::from_le_bytes(word(i))).collect(),
            ))
        }
    };
    let materials = arr(&g, "materials");
    let mut kinds = vec![];
    let mut emitter_mats = vec![];
    for (i, m) in materials.iter().enumerate() {
        let p = &m["pbrMetallicRoughness"];
        let (metal, rough) = (f(&p["metallicFactor"]), f(&p["roughnessFactor"]));
        let base: Vec<f64> = arr(p, "baseColorFactor").iter().map(f).collect();
        let ext = &m["extensions"];
        let emissive: Vec<f64> = arr(m, "emissiveFactor").iter().map(f).collect();
        let strength = ext["KHR_materials_emissive_strength"]["emissiveStrength"]
            .as_f64()
            .unwrap_or(1.0);
        let trans = ext["KHR_materials_transmission"]["transmissionFactor"].as_f64();
        let ior = ext["KHR_materials_ior"]["ior"].as_f64();
        let name = m["name"].as_str().unwrap_or("?");
        if base.len() != 4
            || m.get("normalTexture").is_some()
            || p.get("baseColorTexture").is_some()
        {
            return Err(format!(
                "material {name}: needs a baseColorFactor and no textures"
            ));
        }
        let lit = emissive.iter().any(|&e| e > 0.0);
        let kind = if lit {
            if emissive == [1.0, 1.0, 1.0]
                && base[..3] == [0.0, 0.0, 0.0]
                && metal == 0.0
                && trans.is_none()
                && strength > 0.0
            {
                "emitter"
            } else if metal == 0.0 && rough == 1.0 && trans.is_none() && strength == 1.0 {
                "diffuse+emissive (test scene)"
            } else {
                return Err(format!("material {name}: emissive outside the contract"));
            }
        } else if let Some(t) = trans {
            if t == 1.0 && rough == 0.0 && metal == 0.0 && ior == Some(1.5) {
                "glass"
            } else {
                return Err(format!(
                    "material {name}: transmission outside the contract"
                ));
            }
        } else if metal == 0.0 && rough == 1.0 && ior.is_none() {
            "diffuse"
        } else if metal == 1.0 && rough == 0.0 {
            "mirror"
        } else if metal == 1.0 && rough > 0.0 && rough <= 1.0 {
            "glossy"
        } else {
            return Err(format!(
                "material {name}: metallic {metal} roughness {rough} is no contract row"
            ));
        };
        if lit {
            emitter_mats.push(i);
        }
        kinds.push(kind);
    }
    let nodes = arr(&g, "nodes");
    let meshes = arr(&g, "meshes");
    let (mut objects, mut tris, mut cams, mut emitter_tris) = (0, 0, 0, 0);
    let mut names = std::collections::BTreeSet::new();
    for n in &nodes {
        if n.get("camera").is_some() {
            cams += 1;
            let c = &arr(&g, "cameras")[u(&n["camera"]).ok_or("bad camera index")?];
            if c["type"] != "perspective"
                || f(&c["perspective"]["yfov"]).partial_cmp(&0.0)
                    != Some(std::cmp::Ordering::Greater)
            {
                return Err("camera is not a perspective camera with a yfov".into());
            }
            let ext = &g["scenes"][0]["extras"];
            let (w, h) = (f(&ext["width"]), f(&ext["height"]));
            if !(w > 0.0 && h > 0.0) || (f(&c["perspective"]["aspectRatio"]) - w / h).abs() > 1e-6 {
                return Err(
                    "scenes[0].extras width/height missing or aspect ratio mismatch".into(),
                );
            }
            let q: Vec<f64> = arr(n, "rotation").iter().map(f).collect();
            if q.len() != 4 || ((q.iter().map(|x| x * x).sum::<f64>()).sqrt() - 1.0).abs() > 1e-4 {
                return Err("camera rotation is not a unit quaternion".into());
            }
        }
        let Some(mi) = u(&n["mesh"]) else { continue };
        let name = n["name"].as_str().unwrap_or("");
        if name.is_empty() || !names.insert(name.to_string()) {
            return Err(format!("mesh node without a unique name: {name:?}"));
        }
        if n.get("matrix").is_some() || n.get("rotation").is_some() || n.get("scale").is_some() {
            return Err(format!("{name}: mesh nodes are expected in world space"));
        }
        objects += 1;
        for prim in arr(&meshes[mi], "primitives") {
            let (pos, _) = read(u(&prim["attributes"]["POSITION"]).ok_or("no POSITION")?)?;
            let pa = &accessors[u(&prim["attributes"]["POSITION"]).unwrap()];
            for k in 0..3 {
                let lo = pos.iter().map(|p| p[k]).fold(f32::MAX, f32::min);
                let hi = pos.iter().map(|p| p[k]).fold(f32::MIN, f32::max);
                // (serde_json's default float parser may be 1 ulp off in f64: compare in f32)
                if f(&pa["min"][k]) as f32 != lo || f(&pa["max"][k]) as f32 != hi {
                    return Err(format!("{name}: POSITION min/max do not match the data"));
                }
            }
            if let Some(na) = u(&prim["attributes"]["NORMAL"]) {
                let (nrm, _) = read(na)?;
                if nrm.len() != pos.len()
                    || nrm.iter().any(|n| {
                        ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() > 1e-3
                    })
                {
                    return Err(format!("{name}: NORMAL count or length wrong"));
                }
            }
            let (_, idx) = read(u(&prim["indices"]).ok_or("no indices")?)?;
            if idx.len() % 3 != 0 || idx.iter().any(|&i| i as usize >= pos.len()) {
                return Err(format!("{name}: indices out of range or not triangles"));
            }
            if prim.get("mode").and_then(Value::as_u64).unwrap_or(4) != 4 {
                return Err(format!("{name}: not a triangle list"));
            }
            let mat = u(&prim["material"]).ok_or(format!("{name}: no material"))?;
            if mat >= materials.len() {
                return Err(format!("{name}: material index out of range"));
            }
            tris += idx.len() / 3;
            if emitter_mats.contains(&mat) && kinds[mat] == "emitter" {
                // Ceiling lights must face down into the room.
                for t in idx.chunks(3) {
                    let v = |i: u32| glam::Vec3::from_array(pos[i as usize]);
                    let nrm = (v(t[1]) - v(t[0])).cross(v(t[2]) - v(t[0]));
                    if nrm.dot(glam::Vec3::NEG_Y) <= 0.0 {
                        return Err(format!("{name}: emitter triangle does not face down"));
                    }
                    emitter_tris += 1;
                }
            }
        }
    }
    if cams != 1 {
        return Err(format!("{cams} camera nodes"));
    }
    let lights = arr(&g["extensions"]["KHR_lights_punctual"], "lights");
    for l in &lights {
        if l["type"] != "point"
            || f(&l["intensity"]).partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            return Err("a punctual light is not a point light with a positive intensity".into());
        }
    }
    let mut used: Vec<String> = arr(&g, "extensionsUsed")
        .iter()
        .filter_map(|v| v.as_str().map(String::from))
        .collect();
    used.sort();
    let mut need: Vec<String> = vec![];
    let text_has = |k: &str| materials.iter().any(|m| m["extensions"].get(k).is_some());
    for k in [
        "KHR_materials_emissive_strength",
        "KHR_materials_ior",
        "KHR_materials_transmission",
    ] {
        if text_has(k) {
            need.push(k.into());
        }
    }
    if !lights.is_empty() {
        need.push("KHR_lights_punctual".into());
    }
    need.sort();
    if used != need {
        return Err(format!("extensionsUsed {used:?} should be {need:?}"));
    }
    let mut kc: Vec<&str> = kinds.clone();
    kc.sort();
    kc.dedup();
    let ext = &g["scenes"][0]["extras"];
    Ok(format!(
        "{}x{}, {} objects, {} triangles, {} point light(s) {:?}, {} emitter triangle(s), materials: {}",
        ext["width"],
        ext["height"],
        objects,
        tris,
        lights.len(),
        lights
            .iter()
            .map(|l| f(&l["intensity"]))
            .collect::<Vec<_>>(),
        emitter_tris,
        kc.join(", ")
    ))
}

// ───────────────────────────────────────────── main ───────────────────────────────────────────────

fn main() {
    let manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut out_dir: Option<PathBuf> = None;
    let mut tests_dir: Option<PathBuf> = None;
    let mut bunny = manifest.join("scenes/data/bunny.obj");
    let mut check = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--check" => check = true,
            "--tests-dir" => tests_dir = args.next().map(PathBuf::from),
            "--bunny" => bunny = args.next().map(PathBuf::from).unwrap_or(bunny),
            "-h" | "--help" => {
                println!("usage: make-scenes [OUT_DIR] [--tests-dir DIR] [--bunny PATH] [--check]");
                return;
            }
            _ if out_dir.is_none() && !a.starts_with('-') => out_dir = Some(PathBuf::from(a)),
            _ => {
                eprintln!("make-scenes: unexpected argument {a:?}");
                std::process::exit(2);
            }
        }
    }
    let tests_dir = tests_dir.unwrap_or_else(|| match &out_dir {
        Some(d) => d.join("tests"),
        None => manifest.join("tests/scenes"),
    });
    let out_dir = out_dir.unwrap_or_else(|| manifest.join("scenes"));

    let main_scenes = match cornell_bunny(&bunny) {
        Ok(b) => vec![b, metal_ring(), glass_egg(), two_rooms()],
        Err(e) => {
            eprintln!("make-scenes: cannot read the bunny: {e}");
            std::process::exit(1);
        }
    };
    let test_scenes = vec![
        furnace_emissive(),
        furnace_point(),
        lit_quad(),
        quad_area(),
        closed_box(),
    ];
    let mut failed = false;
    let mut total = 0;
    for (dir, scenes) in [(&out_dir, &main_scenes), (&tests_dir, &test_scenes)] {
        if !check && let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("make-scenes: {}: {e}", dir.display());
            std::process::exit(1);
        }
        for s in scenes.iter() {
            let path = dir.join(s.file);
            let text = render(s);
            total += text.len();
            if check {
                match std::fs::read_to_string(&path) {
                    Ok(disk) if disk == text => {}
                    Ok(_) => {
                        failed = true;
                        println!(
                            "STALE  {} (differs from what make-scenes generates)",
                            path.display()
                        );
                    }
                    Err(e) => {
                        failed = true;
                        println!("MISSING {}: {e}", path.display());
                        continue;
                    }
                }
            } else if let Err(e) = std::fs::write(&path, &text) {
                eprintln!("make-scenes: {}: {e}", path.display());
                std::process::exit(1);
            }
            let written = std::fs::read_to_string(&path).unwrap_or_default();
            match check_file(&written) {
                Ok(summary) => println!("{:<24} {:>9} bytes  {summary}", s.file, written.len()),
                Err(e) => {
                    failed = true;
                    println!("{:<24} INVALID: {e}", s.file);
                }
            }
            for n in &s.notes {
                println!("    {n}");
            }
        }
    }
    println!("total {:.2} MB", total as f64 / 1e6);
    if failed {
        std::process::exit(1);
    }
}
