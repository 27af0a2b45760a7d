//! Light tracing: particles from the lights, connected to the pinhole camera at every D/G hit,
//! for the light paths the path tracer cannot sample, or samples only by rare hits (issue 5).
//!
//! **The split between the two tracers.** The path tracer builds a path from the eye and
//! closes it either by next-event estimation at a D/G vertex (the vertex after the light is
//! then D/G) or by a BSDF-sampled ray hitting an area light. A path whose first hit after the
//! light is specular (`L S…`) is closed only by such a hit — never for a *delta* (point) light,
//! rarely for a small area light (a caustic through glass: the speckles of a path-traced
//! cornell-bunny). With [`Paths::Split`] the light tracer books exactly the paths whose first
//! hit after the light, any light, is specular ([`split_to_light`]); the path tracer, with
//! [`PathParams::caustics_by_light`], drops the area-light ones it would book (those whose
//! primary hit is D/G, the ones the light tracer can connect to the camera), so path tracing +
//! light tracing count every path once. Paths `L S … S E` (their last vertex before the eye
//! specular, e.g. a caustic seen in a mirror) stay with the path tracer for area lights and are
//! out of both for point lights: light tracing connects to the camera only at D/G vertices.
//!
//! **Emission.** [`Paths::All`] emits as photon paths do ([`photon::emit`](crate::analysis::photon::emit)). [`Paths::Split`]
//! emits only into the bounding cones of the specular objects (the cone of directions from the
//! emitting point that meet the object's bounding sphere): no split path starts outside them.
//! A point light's cones are fixed; an emissive triangle's are those of a point sampled
//! uniformly on it, and its emission weight is `L cos θ A / (pmf · pdf(ω))` (zero behind its
//! front face). A light is picked with probability ∝ its flux into the cones (point: mean
//! intensity × the cones' solid angles; triangle: mean radiance × area × the solid angles seen
//! from its centroid), a cone by its solid angle, a direction uniformly inside it, so the
//! direction pdf is `Σ_{cones c ∋ ω} 1 / Σ_c Ω_c` (overlapping cones are a mixture). A point
//! inside a bounding sphere emits over the whole sphere. Particles whose first hit is not S are
//! dropped. Bounces follow [`photon::scatter`](crate::analysis::photon::scatter) (importance transport, Russian roulette).
//!
//! **The splat (camera importance).** A pixel of the path tracer averages radiance over its
//! box on the image plane at distance 1, so its importance per unit solid angle is
//! `W = 1 / (A_pixel cos³θ)` (θ to the view axis; `dω = cos³θ dA_plane`) — pbrt's pinhole
//! `We = 1 / (A_film cos⁴θ)` with the pixel filter folded in and without the lens-side cosine.
//! A particle of power β arriving at `x` from `ω_l` adds
//! `β · f(ω_c, ω_l) · |cos θ_x| / d² · W` to the pixel `x` projects into, `ω_c` towards the
//! camera at distance d, when `x` sees the camera. On smooth-shaded surfaces `|cos θ_x|` is
//! `|ω_c·n_s|` times Veach's adjoint correction, `|ω_c·n_g| |ω_l·n_s| / |ω_l·n_g|`; the
//! bounces apply it too ([`scatter`]), so the light tracer estimates the path tracer's integral
//! with shading normals.
//!
//! **Determinism.** Particle `i` draws its numbers from `SampleRng::new(i, i >> 32, seed ^
//! LIGHT_SALT)`; particles are traced in fixed chunks in parallel and their splats summed in
//! particle order, so images are bit-identical whatever the thread count. Batches of equal size
//! give each pixel independent estimates: the mean and the variance of the mean come from the
//! batch means.

use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::{
    analysis::lpt::{LptSet, Symbol},
    analysis::photon::{Emission, ShadingNormals, emit, scatter},
    method::component::ComponentDef,
    method::incremental::{
        ComponentRender, ConvergenceParams, PixelSums, component_seed, render_rounds,
        render_rounds_from,
    },
    render::accel::{Accel, offset_ray_origin},
    render::bsdf::TransportMode,
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::integrator::SampleStats,
    render::integrator::{PathParams, Shading},
    render::lights::{LightRef, Lights},
    render::sampling::{Distribution1D, Frame, SampleRng, square_to_uniform_triangle},
    scene::{Scene, SurfaceKind},
};

/// Mixed into the seed of light-traced particles ("lighttrc"): their numbers are never those
/// of photons or eye samples.
pub const LIGHT_SALT: u64 = 0x6c69_6768_7474_7263;

/// Particles traced per parallel work item; fixed so the split does not depend on the thread
/// count.
const CHUNK: u64 = 1024;

/// Longest particle path (surface hits), as for photons.
const MAX_VERTICES: u32 = 64;

/// Connection rays stop this fraction short of the camera.
const SHADOW_EPSILON: f32 = 1e-4;

/// Particles per batch of a light-traced component (`--light-batch`).
pub const DEFAULT_BATCH: u64 = 1 << 16;

/// Whether [`Paths::Split`] books a path whose first hit after the light is of kind `first`:
/// a specular hit, whatever the light (see the module docs).
#[inline]
pub fn split_to_light(first: SurfaceKind) -> bool {
    first == SurfaceKind::Specular
}

/// Which paths a light tracer books.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Paths {
    /// The light tracer's share of a split with the path tracer: the paths whose first hit
    /// after the light is specular ([`split_to_light`]; emission into the specular cones).
    Split,
    /// Every path whose last vertex before the eye is D/G (emission as photons): for checks.
    All,
}

/// One contribution of a particle to the image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Splat {
    /// Image pixel (row-major).
    pub pixel: u32,
    /// Light path type of the whole path (`u32::MAX` if it matches none).
    pub ty: u32,
    /// Object of the vertex the camera sees.
    pub object: u32,
    /// Pixel value this particle adds (already divided by nothing: the estimate of a batch of N
    /// particles is the sum of its splats / N).
    pub value: Vec3,
}

/// A cone of directions from a point light.
#[derive(Clone, Copy, Debug)]
struct Cone {
    axis: Vec3,
    cos_max: f32,
    solid_angle: f32,
}

/// The lights' emission into the specular cones under [`Paths::Split`] (and, point lights
/// only, the photons of [`crate::render::gather`]).
#[derive(Clone, Debug)]
pub(crate) struct ConeEmitter {
    /// Bounding spheres of the specular objects.
    spheres: Vec<(Vec3, f32)>,
    /// Light entries ([`Lights::entries`]) that can emit into some cone, picked by `pick`.
    lights: Vec<usize>,
    pick: Option<Distribution1D>,
}

/// The cones from `p` to `spheres` (one full sphere when `p` is inside one), and their total
/// solid angle.
fn cones_from(p: Vec3, spheres: &[(Vec3, f32)]) -> (Vec<Cone>, f32) {
    let mut cones = Vec::with_capacity(spheres.len());
    for &(c, r) in spheres {
        let d = c - p;
        let dist = d.length();
        if dist <= r {
            let all = Cone {
                axis: Vec3::Z,
                cos_max: -1.0,
                solid_angle: 4.0 * std::f32::consts::PI,
            };
            return (vec![all], all.solid_angle);
        }
        let sin = r / dist;
        let cos_max = (1.0 - sin * sin).max(0.0).sqrt();
        cones.push(Cone {
            axis: d / dist,
            cos_max,
            solid_angle: 2.0 * std::f32::consts::PI * (1.0 - cos_max),
        });
    }
    let total = cones.iter().map(|c| c.solid_angle).sum();
    (cones, total)
}

/// A direction from the cone mixture `cones` (total solid angle `total`) and its pdf.
#[inline]
fn sample_cones(cones: &[Cone], total: f32, rng: &mut SampleRng) -> (Vec3, f32) {
    // A cone by solid angle, a direction uniformly in it.
    let u = rng.next_f32() * total;
    let mut acc = 0.0;
    let mut cone = cones[cones.len() - 1];
    for c in cones {
        acc += c.solid_angle;
        if u < acc {
            cone = *c;
            break;
        }
    }
    let u = rng.next_2d();
    let cos = 1.0 - u.x * (1.0 - cone.cos_max);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = 2.0 * std::f32::consts::PI * u.y;
    let dir = Frame::from_normal(cone.axis)
        .to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos))
        .normalize();
    // The mixture pdf: every cone containing the direction contributes.
    let inside = cones
        .iter()
        .filter(|c| c.cos_max <= -1.0 || dir.dot(c.axis) >= c.cos_max)
        .count()
        .max(1);
    (dir, inside as f32 / total)
}

/// An emissive triangle's vertices, unit normal (its emitting side) and area.
fn triangle_frame(scene: &Scene, t: u32) -> ([Vec3; 3], Vec3, f32) {
    let tri = scene.triangle(t as usize);
    let c = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
    (tri, c.normalize_or_zero(), 0.5 * c.length())
}

impl ConeEmitter {
    /// Every light's emission into the cones.
    fn new(scene: &Scene, lights: &Lights) -> Self {
        Self::of(scene, lights, false)
    }

    /// The point lights' emission into the cones (the paths no other estimator closes).
    pub(crate) fn points(scene: &Scene, lights: &Lights) -> Self {
        Self::of(scene, lights, true)
    }

    /// Whether any light emits into a cone.
    pub(crate) fn can_emit(&self) -> bool {
        self.pick.is_some()
    }

    fn of(scene: &Scene, lights: &Lights, points_only: bool) -> Self {
        let spheres = specular_spheres(scene);
        let mut out = Vec::new();
        let mut weights = Vec::new();
        if !spheres.is_empty() {
            for (entry, l) in lights.entries().iter().enumerate() {
                // Flux into the cones: mean intensity × solid angle.
                let w = match *l {
                    LightRef::Point(i) => {
                        let light = &scene.point_lights[i as usize];
                        light.intensity.element_sum() / 3.0 * cones_from(light.position, &spheres).1
                    }
                    LightRef::Triangle(_) if points_only => 0.0,
                    LightRef::Triangle(t) => {
                        let (tri, _, area) = triangle_frame(scene, t);
                        let centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
                        let radiance = scene.triangle_material(t as usize).emission;
                        radiance.element_sum() / 3.0 * area * cones_from(centroid, &spheres).1
                    }
                };
                if w > 0.0 && w.is_finite() {
                    out.push(entry);
                    weights.push(w);
                }
            }
        }
        Self {
            spheres,
            pick: Distribution1D::new(&weights),
            lights: out,
        }
    }

    /// A particle leaving a light into its cones (`None`: it carries nothing, e.g. a direction
    /// behind an emissive triangle).
    #[inline]
    pub(crate) fn emit(
        &self,
        scene: &Scene,
        lights: &Lights,
        rng: &mut SampleRng,
    ) -> Option<Emission> {
        let (k, pmf, _) = self.pick.as_ref()?.sample(rng.next_f32());
        let entry = self.lights[k];
        match lights.entries()[entry] {
            LightRef::Point(i) => {
                let light = &scene.point_lights[i as usize];
                let (cones, total) = cones_from(light.position, &self.spheres);
                let (dir, pdf) = sample_cones(&cones, total, rng);
                Some(Emission {
                    entry,
                    power: light.intensity / (pmf * pdf),
                    origin: light.position,
                    dir,
                })
            }
            LightRef::Triangle(t) => {
                let (tri, n, area) = triangle_frame(scene, t);
                let b = square_to_uniform_triangle(rng.next_2d());
                let q = tri[0] * (1.0 - b.x - b.y) + tri[1] * b.x + tri[2] * b.y;
                let (cones, total) = cones_from(q, &self.spheres);
                let (dir, pdf) = sample_cones(&cones, total, rng);
                let cos = dir.dot(n);
                if cos <= 0.0 {
                    return None;
                }
                let radiance = scene.triangle_material(t as usize).emission;
                Some(Emission {
                    entry,
                    power: radiance * (cos * area / (pmf * pdf)),
                    origin: offset_ray_origin(q, n),
                    dir,
                })
            }
        }
    }
}

/// Bounding spheres (centre, radius) of the specular objects.
fn specular_spheres(scene: &Scene) -> Vec<(Vec3, f32)> {
    scene
        .objects
        .iter()
        .filter(|o| scene.materials[o.material as usize].bsdf.kind() == SurfaceKind::Specular)
        .filter(|o| o.triangle_count > 0)
        .map(|o| {
            let tris = o.first_triangle as usize..(o.first_triangle + o.triangle_count) as usize;
            let (lo, hi) = tris.clone().flat_map(|t| scene.triangle(t)).fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), p| (lo.min(p), hi.max(p)),
            );
            let c = 0.5 * (lo + hi);
            let r = tris
                .flat_map(|t| scene.triangle(t))
                .map(|p| (p - c).length())
                .fold(0.0f32, f32::max);
            // A little margin for rounding.
            (c, r * (1.0 + 1e-4) + 1e-6)
        })
        .collect()
}

/// Everything a light tracer reads; cheap to share between threads.
pub struct LightTracer<'a> {
    pub scene: &'a Scene,
    pub accel: &'a Accel,
    pub lights: &'a Lights,
    pub camera: &'a RasterCamera,
    pub lpt: &'a LptSet,
    pub params: PathParams,
    pub paths: Paths,
    cones: ConeEmitter,
    /// Area of one pixel on the image plane at distance 1.
    pixel_area: f32,
}

/// The light-traced image of [`LightTracer::render_image`].
#[derive(Clone, Debug)]
pub struct LightImage {
    pub width: u32,
    pub height: u32,
    /// Per pixel, the mean over batches.
    pub rgb: Vec<Vec3>,
    /// Per pixel, the variance of the mean luminance (from the batch means).
    pub variance: Vec<f32>,
    /// Per light path type, the mean contribution (sums to `rgb` when every path has a type).
    pub per_type: Vec<Vec<Vec3>>,
    pub particles: u64,
    pub batches: u32,
    pub seconds: f64,
}

impl<'a> LightTracer<'a> {
    pub fn new(
        scene: &'a Scene,
        accel: &'a Accel,
        lights: &'a Lights,
        camera: &'a RasterCamera,
        lpt: &'a LptSet,
        params: PathParams,
        paths: Paths,
    ) -> Self {
        let film_area = 4.0 * camera.right.length() * camera.up.length();
        Self {
            scene,
            accel,
            lights,
            camera,
            lpt,
            params,
            paths,
            cones: ConeEmitter::new(scene, lights),
            pixel_area: film_area / (camera.width as f32 * camera.height as f32),
        }
    }

    /// Whether any particle can contribute (with [`Paths::Split`]: a point light and a
    /// specular object).
    pub fn can_contribute(&self) -> bool {
        match self.paths {
            Paths::All => !self.lights.is_empty(),
            Paths::Split => self.cones.pick.is_some(),
        }
    }

    /// Traces particle `index` and calls `splat` for every contribution it books.
    pub fn trace(&self, index: u64, seed: u64, splat: &mut impl FnMut(Splat)) {
        let scene = self.scene;
        let lpt = self.lpt;
        let mut rng = SampleRng::new(index as u32, (index >> 32) as u32, seed ^ LIGHT_SALT);
        let emission = match self.paths {
            Paths::All => emit(scene, self.lights, &mut rng),
            Paths::Split => self.cones.emit(scene, self.lights, &mut rng),
        };
        let Some(Emission {
            entry,
            power,
            mut origin,
            mut dir,
        }) = emission
        else {
            return;
        };
        let mut beta = power;
        let mut state = lpt.step(lpt.start(), Symbol::light(self.lights.light_id(entry)));
        // Segments from the camera: a vertex k connects with k + 1 segments.
        let max_segments = if self.params.max_depth < 0 {
            u32::MAX
        } else {
            self.params.max_depth as u32
        };
        let mut counted = self.paths == Paths::All;
        for k in 1..=MAX_VERTICES {
            if k.saturating_add(1) > max_segments {
                break;
            }
            let Some(hit) = self.accel.intersect(origin, dir, f32::INFINITY) else {
                break;
            };
            let sp = SurfacePoint::from_hit(scene, &hit, origin, dir);
            let bsdf = scene.materials[sp.material as usize].bsdf;
            let kind = bsdf.kind();
            if k == 1 && split_to_light(kind) {
                counted = true;
            }
            if !counted {
                break; // reachable by the path tracer, whatever follows
            }
            state = lpt.step(state, Symbol::surface(kind, sp.object));
            let wo = -dir;
            let sh = Shading::new(&bsdf, &sp, wo);
            if !bsdf.is_delta()
                && let Some((pixel, value)) = self.connect(&bsdf, &sh, &sp, beta)
            {
                let ty = lpt.matched(lpt.step(state, Symbol::EYE));
                splat(Splat {
                    pixel,
                    ty: ty.map_or(u32::MAX, |t| t as u32),
                    object: sp.object,
                    value,
                });
            }
            let Some((weight, o, d)) = scatter(&bsdf, &sh, sp.p, k, self.normals(), &mut rng)
            else {
                break;
            };
            beta *= weight;
            if beta.max_element() <= 0.0 || !beta.is_finite() {
                break;
            }
            origin = o;
            dir = d;
        }
    }

    /// How the bounces treat shading normals (`PathParams::adjoint`).
    fn normals(&self) -> ShadingNormals {
        if self.params.adjoint {
            ShadingNormals::Adjoint
        } else {
            ShadingNormals::Uncorrected
        }
    }

    /// The connection of a particle (power `beta`) at a non-delta hit to the camera: the pixel
    /// and the value it adds, if the camera sees the point.
    #[inline]
    fn connect(
        &self,
        bsdf: &crate::render::bsdf::Bsdf,
        sh: &Shading,
        sp: &SurfacePoint,
        beta: Vec3,
    ) -> Option<(u32, Vec3)> {
        let cam = self.camera;
        let to_cam = cam.origin - sp.p;
        let dist2 = to_cam.length_squared();
        if dist2 <= 0.0 {
            return None;
        }
        let wc = to_cam / dist2.sqrt();
        let cos_cam = -wc.dot(cam.forward);
        if cos_cam <= 0.0 {
            return None;
        }
        // Where the ray from the camera through the point meets the image plane.
        let on_plane = -wc / cos_cam;
        let sx = on_plane.dot(cam.right) / cam.right.length_squared();
        let sy = on_plane.dot(cam.up) / cam.up.length_squared();
        let x = (sx + 1.0) * 0.5 * cam.width as f32;
        let y = (1.0 - sy) * 0.5 * cam.height as f32;
        if !(x >= 0.0 && y >= 0.0 && x < cam.width as f32 && y < cam.height as f32) {
            return None;
        }
        let (px, py) = (
            (x as u32).min(cam.width - 1),
            (y as u32).min(cam.height - 1),
        );
        // The camera must be on the side the particle arrived from (D/G only reflect).
        let side = wc.dot(sh.ng);
        if side * sh.wo_side <= 0.0 {
            return None;
        }
        let wc_local = sh.frame.to_local(wc);
        let f = bsdf.eval(wc_local, sh.wo_local, TransportMode::Radiance);
        if f.max_element() <= 0.0 {
            return None;
        }
        let o = sh.spawn(sp.p, side);
        let d = cam.origin - o;
        let dist = d.length();
        if self
            .accel
            .occluded(o, d / dist, dist * (1.0 - SHADOW_EPSILON))
        {
            return None;
        }
        let importance = 1.0 / (self.pixel_area * cos_cam * cos_cam * cos_cam);
        // |wc·ns|, times the adjoint correction: |wc·ng| |wo·ns| / |wo·ng|.
        let cos = if self.params.adjoint {
            wc_local.z.abs() * sh.adjoint(wc, side)
        } else {
            wc_local.z.abs()
        };
        let value = beta * f * (cos / dist2 * importance);
        Some((py * cam.width + px, value))
    }

    /// The splats of particles `first..first + n`, in particle order (traced in parallel).
    pub fn splats(&self, first: u64, n: u64, seed: u64) -> Vec<Splat> {
        let chunks: Vec<u64> = (first..first + n).step_by(CHUNK as usize).collect();
        let traced: Vec<Vec<Splat>> = chunks
            .par_iter()
            .map(|&c| {
                let mut out = Vec::new();
                for i in c..(c + CHUNK).min(first + n) {
                    self.trace(i, seed, &mut |s| out.push(s));
                }
                out
            })
            .collect();
        traced.into_iter().flatten().collect()
    }

    /// The whole image from `batches` batches of `per_batch` particles (a reference's light
    /// part); `stop` is polled between batches (the batches done so far are kept).
    pub fn render_image(
        &self,
        per_batch: u64,
        batches: u32,
        seed: u64,
        stop: &dyn Fn() -> bool,
    ) -> LightImage {
        let t0 = Instant::now();
        let (w, h) = (self.camera.width, self.camera.height);
        let n = (w * h) as usize;
        let types = self.lpt.len();
        let mut stats = vec![SampleStats::default(); n];
        let mut per_type = vec![vec![DVec3::ZERO; n]; types];
        let mut batch = vec![DVec3::ZERO; n];
        let mut done = 0u32;
        let per_batch = per_batch.max(1);
        while done < batches && self.can_contribute() {
            let first = u64::from(done) * per_batch;
            batch.fill(DVec3::ZERO);
            for s in self.splats(first, per_batch, seed) {
                let v = s.value.as_dvec3();
                batch[s.pixel as usize] += v;
                if let Some(t) = per_type.get_mut(s.ty as usize) {
                    t[s.pixel as usize] += v;
                }
            }
            let scale = 1.0 / per_batch as f64;
            stats
                .par_iter_mut()
                .zip(&batch)
                .for_each(|(s, b)| s.add((*b * scale).as_vec3()));
            done += 1;
            if stop() {
                break;
            }
        }
        let total = (u64::from(done) * per_batch).max(1) as f64;
        LightImage {
            width: w,
            height: h,
            rgb: stats.iter().map(SampleStats::mean).collect(),
            variance: stats
                .iter()
                .map(SampleStats::finite_variance_of_mean)
                .collect(),
            per_type: per_type
                .into_iter()
                .map(|l| l.into_iter().map(|v| (v / total).as_vec3()).collect())
                .collect(),
            particles: u64::from(done) * per_batch,
            batches: done,
            seconds: t0.elapsed().as_secs_f64(),
        }
    }

    /// Renders component `c` (its type and pixels only; its object when given) by light
    /// tracing in batches of `per_batch` particles: every batch is one "sample" of each of the
    /// component's pixels, and the rounds, the convergence test and the caps are those of
    /// [`crate::method::incremental::render_component`] with batches in place of samples per pixel.
    #[allow(clippy::too_many_arguments)] // the component render's inputs plus the batch size
    pub fn render_component(
        &self,
        c: &ComponentDef,
        threshold: &[f32],
        params: &ConvergenceParams,
        seed: u64,
        per_batch: u64,
        stop: &dyn Fn() -> bool,
    ) -> ComponentRender {
        let seed = component_seed(seed, c);
        let n = (self.camera.width * self.camera.height) as usize;
        let mut slot = vec![u32::MAX; n];
        for (k, &i) in c.pixels.iter().enumerate() {
            slot[i as usize] = k as u32;
        }
        let per_batch = per_batch.max(1);
        let mut batch = vec![DVec3::ZERO; c.pixels.len()];
        let ty = c.lpt as u32;
        render_rounds(
            c,
            threshold,
            params,
            stop,
            |first: u32, count: u32, sums: &mut [PixelSums]| {
                for b in first..first + count {
                    batch.fill(DVec3::ZERO);
                    let start = u64::from(b) * per_batch;
                    for s in self.splats(start, per_batch, seed) {
                        let k = slot[s.pixel as usize];
                        if k != u32::MAX && s.ty == ty && c.object.is_none_or(|o| o == s.object) {
                            batch[k as usize] += s.value.as_dvec3();
                        }
                    }
                    let scale = 1.0 / per_batch as f64;
                    sums.par_iter_mut()
                        .zip(&batch)
                        .for_each(|(s, v)| s.add((*v * scale).as_vec3()));
                }
            },
        )
    }
}

/// Shared light tracing of a run's out-of-reach components. Rendering a light-traced component
/// on its own wastes nearly every particle: a batch covers the whole image, the component is a
/// few of its pixels. The bank traces one sequence of batches for the whole run and books every
/// batch into every registered component not yet rendered, so when a component's turn comes it
/// already holds the batches traced so far ([`render_rounds_from`]) and traces more only if its
/// convergence test asks; those help the components still waiting. A component's samples are
/// batches `0..n` of the shared sequence (seeded by the run, not the component), one sample per
/// pixel per batch as in [`LightTracer::render_component`]; the particles of different
/// components are shared, their pixels are disjoint per (type, object), so each estimate stays
/// unbiased. Deterministic: batches are traced and booked in order, and what a component holds
/// depends only on the order components are rendered in.
pub struct LightBank {
    seed: u64,
    per_batch: u64,
    /// Batches traced so far.
    batches: u32,
    entries: Vec<BankEntry>,
    /// Per image pixel, the `(entry, slot)` pairs of the registered components covering it
    /// (CSR: `owners[owner_start[i]..owner_start[i + 1]]`).
    owner_start: Vec<u32>,
    owners: Vec<(u32, u32)>,
}

struct BankEntry {
    id: u32,
    ty: u32,
    object: Option<u32>,
    sums: Vec<PixelSums>,
    /// This batch's splat sums per pixel (reused from batch to batch).
    batch: Vec<DVec3>,
    /// `sums` when the bank last reached a power-of-two batch count, and at the one before
    /// (the rounds a component rendered alone would have tested).
    at_power: Option<(u32, Vec<PixelSums>)>,
    at_previous_power: Option<(u32, Vec<PixelSums>)>,
    /// Still booking batches (registered and not yet rendered).
    waiting: bool,
}

impl LightBank {
    /// A bank for `components` (`(id, definition)`, every component that will be light traced)
    /// on a `pixel_count`-pixel image.
    pub fn new(
        seed: u64,
        per_batch: u64,
        pixel_count: usize,
        components: &[(u32, &ComponentDef)],
    ) -> Self {
        let mut count = vec![0u32; pixel_count + 1];
        for (_, c) in components {
            for &i in &c.pixels {
                count[i as usize + 1] += 1;
            }
        }
        for i in 0..pixel_count {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut owners = vec![(0u32, 0u32); count[pixel_count] as usize];
        for (e, (_, c)) in components.iter().enumerate() {
            for (k, &i) in c.pixels.iter().enumerate() {
                owners[fill[i as usize] as usize] = (e as u32, k as u32);
                fill[i as usize] += 1;
            }
        }
        let entries = components
            .iter()
            .map(|(id, c)| BankEntry {
                id: *id,
                ty: c.lpt as u32,
                object: c.object,
                sums: vec![PixelSums::default(); c.pixels.len()],
                batch: vec![DVec3::ZERO; c.pixels.len()],
                at_power: None,
                at_previous_power: None,
                waiting: true,
            })
            .collect();
        Self {
            seed: Self::particle_seed(seed),
            per_batch: per_batch.max(1),
            batches: 0,
            entries,
            owner_start: count,
            owners,
        }
    }

    /// The particle seed of the bank of a run seeded `run_seed`: its batches are those of
    /// [`LightTracer::render_image`] with this seed.
    pub fn particle_seed(run_seed: u64) -> u64 {
        run_seed ^ BANK_SALT
    }

    /// Batches traced so far.
    pub fn batches(&self) -> u32 {
        self.batches
    }

    /// Renders registered component `id` (definition `c`): its booked batches, then more
    /// until its convergence test passes or a cap, as [`LightTracer::render_component`] does
    /// on its own — which is what a component the bank does not know gets (with `run_seed`).
    #[allow(clippy::too_many_arguments)] // the component render's inputs plus the run's seed
    pub fn render_component(
        &mut self,
        tracer: &LightTracer,
        id: u32,
        c: &ComponentDef,
        threshold: &[f32],
        params: &ConvergenceParams,
        run_seed: u64,
        stop: &dyn Fn() -> bool,
    ) -> ComponentRender {
        let Some(current) = self.entries.iter().position(|e| e.id == id && e.waiting) else {
            return tracer.render_component(c, threshold, params, run_seed, self.per_batch, stop);
        };
        let start = self.batches;
        let e = &mut self.entries[current];
        e.waiting = false;
        let sums = std::mem::take(&mut e.sums);
        // The latest banked state before `start` the convergence test would have seen.
        let (power, previous) = (e.at_power.take(), e.at_previous_power.take());
        let earlier = match power {
            Some((n, _)) if n < start => power,
            _ => previous,
        };
        render_rounds_from(
            c,
            threshold,
            params,
            stop,
            sums,
            start,
            earlier,
            |first, n, sums| {
                for b in first..first + n {
                    debug_assert_eq!(b, self.batches, "a component continues the shared sequence");
                    // The component rendering and those still waiting book this batch.
                    let booking = |e: &BankEntry, i: usize| i == current || e.waiting;
                    for (i, e) in self.entries.iter_mut().enumerate() {
                        if booking(e, i) {
                            e.batch.fill(DVec3::ZERO);
                        }
                    }
                    let splats =
                        tracer.splats(u64::from(b) * self.per_batch, self.per_batch, self.seed);
                    for s in &splats {
                        let p = s.pixel as usize;
                        let (a, z) = (
                            self.owner_start[p] as usize,
                            self.owner_start[p + 1] as usize,
                        );
                        for &(e, k) in &self.owners[a..z] {
                            let en = &mut self.entries[e as usize];
                            if booking(en, e as usize)
                                && en.ty == s.ty
                                && en.object.is_none_or(|o| o == s.object)
                            {
                                en.batch[k as usize] += s.value.as_dvec3();
                            }
                        }
                    }
                    let scale = 1.0 / self.per_batch as f64;
                    let add = |sums: &mut [PixelSums], batch: &[DVec3]| {
                        for (s, v) in sums.iter_mut().zip(batch) {
                            s.add((*v * scale).as_vec3());
                        }
                    };
                    add(sums, &self.entries[current].batch);
                    self.entries
                        .par_iter_mut()
                        .filter(|e| e.waiting)
                        .for_each(|e| add(&mut e.sums, &e.batch));
                    self.batches += 1;
                    let batches = self.batches;
                    if batches.is_power_of_two() {
                        self.entries
                            .par_iter_mut()
                            .filter(|e| e.waiting)
                            .for_each(|e| {
                                e.at_previous_power = e.at_power.take();
                                e.at_power = Some((batches, e.sums.clone()));
                            });
                    }
                }
            },
        )
    }
}

/// Mixed into the seed of a run's shared light-tracing batches ("lightbnk").
const BANK_SALT: u64 = 0x6c69_6768_7462_6e6b;
