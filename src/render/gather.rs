//! Progressive photon gathering of the paths no other estimator closes: light from a *point*
//! light whose first hit is specular, seen through a specular chain — `L S … [DG] S+ E`, a
//! caustic seen through the glass egg or in metal-ring's mirror wall. The path tracer cannot
//! end a path on a point light after a specular vertex, and the light tracer connects to the
//! camera only at D/G vertices, so these paths are in neither.
//!
//! **Every path counted once.** With a reference's light-traced part ([`super::lighttrace`])
//! and this gather, each path of the scene has exactly one estimator:
//!
//! | path (read from the light)                                  | estimator                         |
//! |-------------------------------------------------------------|-----------------------------------|
//! | the light seen, through specular surfaces only (`L S* E`)    | path tracer (BSDF-sampled hits)   |
//! | first hit after the light D/G (`L [DG] …`)                  | path tracer (next-event estimation) |
//! | area light, first hit S, primary hit S (`L S … S E`)         | path tracer (BSDF-sampled hits)   |
//! | area light, first hit S, primary hit D/G (`L S … [DG] E`)    | light tracer (the plain path tracer without one) |
//! | point light, first hit S, last vertex before the eye D/G     | light tracer                      |
//! | point light, first hit S, last vertex before the eye S       | this gather                       |
//!
//! **Algorithm** (stochastic progressive photon mapping, Hachisuka & Jensen 2009). Every
//! iteration: (1) each pixel traces an eye path (jittered in the pixel, the dielectrics' lobes
//! drawn) through its specular chain to its first D/G vertex `x`; a path with at least one
//! specular vertex before `x` makes a *visible point* (`x`, the chain's throughput β, the shading
//! at `x`, the eye path read backwards for the light path type). (2) `photons` particles leave the
//! point lights into the bounding cones of the specular objects (as the light tracer's do); those
//! whose first hit is specular deposit at every D/G hit they reach, carrying the adjoint
//! correction for shading normals. (3) Each visible point sums `β f(ω_o, ω_p) Φ_p |ω_p·n_s| /
//! |ω_p·n_g|` over the deposits within its pixel's radius `R` (same side, normals within
//! [`MIN_NORMAL_COS`], path length within `max_depth`), booked in the type of the joined path, and
//! the pixel's statistics shrink: `N' = N + αM`, `R' = R √(N' / (N + M))`, `τ' = (τ + φ)(R'/R)²`,
//! `M` the deposits found. After `I` iterations the estimate is `τ / (I · photons · π R²)`. The
//! radius shrinks to zero as the iterations grow, and the bias with it.
//!
//! **Variance.** `chains` independent runs (seeds of their own) share the iterations; the image is
//! their mean and its variance the variance of the mean of their luminances — the noise, not the
//! bias of the finite radius (`tests/gather.rs` measures that against a sphere light's limit).
//!
//! **Determinism.** Photons are traced in fixed chunks and concatenated in index order, the
//! deposits are bucketed by a counting sort that keeps that order, and each pixel sums its own
//! deposits in it: images are bit-identical whatever the thread count.

use std::time::Instant;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::{
    analysis::estimate::{MAX_SPECULAR_BOUNCES, MIN_NORMAL_COS},
    analysis::lpt::{LptRevState, LptSet, LptState, Symbol},
    analysis::photon::{Emission, ShadingNormals, scatter},
    render::accel::Accel,
    render::bsdf::{Bsdf, TransportMode},
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::integrator::{PathParams, SampleStats, Scattered, Shading},
    render::lights::Lights,
    render::lighttrace::{ConeEmitter, LightImage},
    render::sampling::{Frame, SampleRng},
    scene::{Scene, SurfaceKind},
};

/// Mixed into the seed of the gather's photons ("ppmphotn").
const PHOTON_SALT: u64 = 0x7070_6d70_686f_746e;
/// Mixed into the seed of its eye paths ("ppmeyeps").
const EYE_SALT: u64 = 0x7070_6d65_7965_7073;

/// Photons traced per parallel work item (fixed: the split does not depend on the threads).
const CHUNK: u64 = 1024;

/// Longest photon path (surface hits).
const MAX_VERTICES: u32 = 64;

/// How much to gather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GatherParams {
    /// Photons per iteration (all chains together).
    pub photons: u64,
    /// Iterations of each chain.
    pub iterations: u32,
    /// Independent chains (at least 2 for a variance).
    pub chains: u32,
    /// Initial gather radius as a fraction of the scene's bounding-box diagonal.
    pub radius: f32,
    /// SPPM's α: the share of new photons kept in the count (the radius shrinks as `i^{-(1-α)/2}`).
    pub alpha: f32,
}

impl Default for GatherParams {
    fn default() -> Self {
        Self {
            photons: 1 << 18,
            iterations: 64,
            chains: 4,
            radius: 2e-3,
            alpha: 2.0 / 3.0,
        }
    }
}

/// A photon's stay at a D/G hit after a specular first hit.
#[derive(Clone, Copy, Debug)]
struct Deposit {
    p: Vec3,
    /// Towards where the photon came from.
    wi: Vec3,
    /// Geometric normal of the hit (as modelled).
    normal: Vec3,
    power: Vec3,
    /// Forward light path type state of `L … x`.
    state: LptState,
    /// Segments from the light to here.
    segments: u32,
}

/// An eye path's first D/G vertex after its specular chain.
#[derive(Clone, Copy, Debug)]
struct Visible {
    p: Vec3,
    ng: Vec3,
    wo_side: f32,
    frame: Frame,
    wo_local: Vec3,
    bsdf: Bsdf,
    beta: Vec3,
    /// The eye path `E S+` read backwards (without `x`).
    rev: LptRevState,
    /// Segments from the camera to `x`.
    segments: u32,
    /// Object of the primary hit (the first specular vertex).
    object: u32,
}

/// One pixel's progressive statistics in one chain.
#[derive(Clone, Debug)]
struct PixelState {
    radius: f32,
    n: f32,
    tau: DVec3,
    /// Per (light path type, object of the primary hit) met so far.
    tau_typed: Vec<(u32, u32, DVec3)>,
}

/// What a pixel gathered, per light path type and object of its primary hit: the share of
/// a component whose samples must start on that object.
pub type Typed = Vec<(u32, u32, Vec3)>;

/// The gathered image ([`CausticGather::render_image`]): as a reference part, and per pixel
/// by (type, primary object) for the incremental methods' components.
#[derive(Clone, Debug)]
pub struct Gathered {
    pub image: LightImage,
    /// Per pixel, the chains' mean by (type, object of the primary hit).
    pub typed: Vec<Typed>,
}

impl Gathered {
    /// What pixel `i` gathered of type `ty` with its primary hit on `object` (any object
    /// when `None`).
    pub fn value(&self, i: usize, ty: usize, object: Option<u32>) -> Vec3 {
        self.typed[i]
            .iter()
            .filter(|(t, o, _)| *t as usize == ty && object.is_none_or(|x| x == *o))
            .map(|e| e.2)
            .sum()
    }
}

/// The deposits of one iteration bucketed on a grid of cells of side `cell` (hashed).
struct Grid {
    lo: Vec3,
    cell: f32,
    /// `items[start[b]..start[b + 1]]`: the deposits of bucket `b`, in deposit order.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl Grid {
    fn cell_of(&self, p: Vec3) -> [i32; 3] {
        let c = ((p - self.lo) / self.cell).floor();
        [c.x as i32, c.y as i32, c.z as i32]
    }

    fn bucket(&self, c: [i32; 3]) -> usize {
        let h = (c[0] as u32).wrapping_mul(73_856_093)
            ^ (c[1] as u32).wrapping_mul(19_349_663)
            ^ (c[2] as u32).wrapping_mul(83_492_791);
        h as usize % (self.start.len() - 1)
    }

    fn new(deposits: &[Deposit], cell: f32) -> Self {
        let lo = deposits
            .iter()
            .fold(Vec3::splat(f32::INFINITY), |a, d| a.min(d.p));
        let buckets = (2 * deposits.len()).max(1);
        let mut grid = Self {
            lo,
            cell,
            start: vec![0; buckets + 1],
            items: vec![0; deposits.len()],
        };
        let keys: Vec<usize> = deposits
            .iter()
            .map(|d| grid.bucket(grid.cell_of(d.p)))
            .collect();
        for &k in &keys {
            grid.start[k + 1] += 1;
        }
        for b in 0..buckets {
            grid.start[b + 1] += grid.start[b];
        }
        let mut fill = grid.start.clone();
        for (i, &k) in keys.iter().enumerate() {
            grid.items[fill[k] as usize] = i as u32;
            fill[k] += 1;
        }
        grid
    }

    /// Calls `f` with every deposit within `r` of `p` (each once), in deposit order per cell.
    fn within(&self, deposits: &[Deposit], p: Vec3, r: f32, mut f: impl FnMut(&Deposit)) {
        let (a, b) = (
            self.cell_of(p - Vec3::splat(r)),
            self.cell_of(p + Vec3::splat(r)),
        );
        let r2 = r * r;
        for x in a[0]..=b[0] {
            for y in a[1]..=b[1] {
                for z in a[2]..=b[2] {
                    let c = [x, y, z];
                    let k = self.bucket(c);
                    for &i in &self.items[self.start[k] as usize..self.start[k + 1] as usize] {
                        let d = &deposits[i as usize];
                        // A bucket is shared by hashed cells: keep this cell's own.
                        if self.cell_of(d.p) == c && (d.p - p).length_squared() <= r2 {
                            f(d);
                        }
                    }
                }
            }
        }
    }
}

/// The gather of a scene's `L S … [DG] S+ E` point-light paths (see the module docs).
pub struct CausticGather<'a> {
    pub scene: &'a Scene,
    pub accel: &'a Accel,
    pub lights: &'a Lights,
    pub camera: &'a RasterCamera,
    pub lpt: &'a LptSet,
    pub params: PathParams,
    emitter: ConeEmitter,
}

impl<'a> CausticGather<'a> {
    pub fn new(
        scene: &'a Scene,
        accel: &'a Accel,
        lights: &'a Lights,
        camera: &'a RasterCamera,
        lpt: &'a LptSet,
        params: PathParams,
    ) -> Self {
        Self {
            scene,
            accel,
            lights,
            camera,
            lpt,
            params,
            emitter: ConeEmitter::points(scene, lights),
        }
    }

    /// Whether any path can be gathered: a point light and a specular object.
    pub fn can_contribute(&self) -> bool {
        self.emitter.can_emit()
    }

    fn max_segments(&self) -> u32 {
        if self.params.max_depth < 0 {
            u32::MAX
        } else {
            self.params.max_depth as u32
        }
    }

    /// Pixel `pixel`'s visible point of iteration `iteration` (`None`: no specular chain, or
    /// it ends nowhere).
    fn visible(&self, pixel: u32, iteration: u32, seed: u64) -> Option<Visible> {
        let (w, scene, lpt) = (self.camera.width, self.scene, self.lpt);
        let mut rng = SampleRng::new(pixel, iteration, seed ^ EYE_SALT);
        let mut dir = self
            .camera
            .ray_direction(pixel % w, pixel / w, rng.next_2d());
        let mut origin = self.camera.origin;
        let mut rev = lpt.step_rev(lpt.start_rev(), Symbol::EYE);
        let mut beta = Vec3::ONE;
        let mut object = u32::MAX;
        for depth in 1..=MAX_SPECULAR_BOUNCES + 1 {
            if depth > self.max_segments() {
                return None;
            }
            let hit = self.accel.intersect(origin, dir, f32::INFINITY)?;
            let sp = SurfacePoint::from_hit(scene, &hit, origin, dir);
            let bsdf = scene.materials[sp.material as usize].bsdf;
            let wo = -dir;
            let sh = Shading::new(&bsdf, &sp, wo);
            if bsdf.kind() != SurfaceKind::Specular {
                return (depth > 1).then_some(Visible {
                    p: sp.p,
                    ng: sh.ng,
                    wo_side: sh.wo_side,
                    frame: sh.frame,
                    wo_local: sh.wo_local,
                    bsdf,
                    beta,
                    rev,
                    segments: depth,
                    object,
                });
            }
            if depth == 1 {
                object = sp.object;
            }
            rev = lpt.step_rev(rev, Symbol::surface(bsdf.kind(), sp.object));
            let u_lobe = rng.next_f32();
            let u = rng.next_2d();
            let Scattered { bs, wi, side, .. } =
                sh.sample(&bsdf, u_lobe, u, TransportMode::Radiance)?;
            beta *= bs.weight;
            if beta.max_element() <= 0.0 || !beta.is_finite() {
                return None;
            }
            origin = sh.spawn(sp.p, side);
            dir = wi;
        }
        None
    }

    /// The deposits of photon `index`.
    fn trace_photon(&self, index: u64, seed: u64, out: &mut Vec<Deposit>) {
        let (scene, lpt) = (self.scene, self.lpt);
        let mut rng = SampleRng::new(index as u32, (index >> 32) as u32, seed ^ PHOTON_SALT);
        let Some(Emission {
            entry,
            power,
            mut origin,
            mut dir,
        }) = self.emitter.emit(scene, self.lights, &mut rng)
        else {
            return;
        };
        let mut beta = power;
        let mut state = lpt.step(lpt.start(), Symbol::light(self.lights.light_id(entry)));
        for k in 1..=MAX_VERTICES {
            // A deposit at vertex k closes a path of k + 1 segments at least.
            if k.saturating_add(1) > self.max_segments() {
                break;
            }
            let Some(hit) = self.accel.intersect(origin, dir, f32::INFINITY) else {
                break;
            };
            let sp = SurfacePoint::from_hit(scene, &hit, origin, dir);
            let bsdf = scene.materials[sp.material as usize].bsdf;
            let kind = bsdf.kind();
            if k == 1 && kind != SurfaceKind::Specular {
                break; // the path tracer's and the light tracer's
            }
            state = lpt.step(state, Symbol::surface(kind, sp.object));
            let wo = -dir;
            if kind != SurfaceKind::Specular {
                out.push(Deposit {
                    p: sp.p,
                    wi: wo,
                    normal: sp.ng,
                    power: beta,
                    state,
                    segments: k,
                });
            }
            let sh = Shading::new(&bsdf, &sp, wo);
            let Some((weight, o, d)) =
                scatter(&bsdf, &sh, sp.p, k, ShadingNormals::Adjoint, &mut rng)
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

    /// The deposits of photons `first..first + n`, in photon order.
    fn deposits(&self, first: u64, n: u64, seed: u64) -> Vec<Deposit> {
        let chunks: Vec<u64> = (first..first + n).step_by(CHUNK as usize).collect();
        chunks
            .par_iter()
            .map(|&c| {
                let mut out = Vec::new();
                for i in c..(c + CHUNK).min(first + n) {
                    self.trace_photon(i, seed, &mut out);
                }
                out
            })
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .collect()
    }

    /// What a visible point gathers from `deposits` within `radius`: the sum over all types,
    /// per type (added to `per_type`), and the count of deposits found.
    fn gather(
        &self,
        v: &Visible,
        grid: &Grid,
        deposits: &[Deposit],
        radius: f32,
        per_type: &mut [DVec3],
    ) -> (DVec3, u32) {
        let (mut sum, mut found) = (DVec3::ZERO, 0u32);
        let max = self.max_segments();
        grid.within(deposits, v.p, radius, |d| {
            if d.wi.dot(v.ng) * v.wo_side <= 0.0 || d.normal.dot(v.ng).abs() < MIN_NORMAL_COS {
                return;
            }
            found += 1;
            if d.segments.saturating_add(v.segments) > max {
                return;
            }
            let f = v
                .bsdf
                .eval(v.wo_local, v.frame.to_local(d.wi), TransportMode::Radiance);
            let adjoint = d.wi.dot(v.frame.n).abs() / d.wi.dot(v.ng).abs();
            let c = (v.beta * f * d.power * adjoint).as_dvec3();
            if !c.is_finite() {
                return;
            }
            sum += c;
            if let Some(t) = self.lpt.join(d.state, v.rev) {
                per_type[t] += c;
            }
        });
        (sum, found)
    }

    /// One chain: `params.iterations` iterations of `photons` photons each, seeded `seed`;
    /// returns its per-pixel radiance and what each pixel gathered by (type, primary object).
    /// `stop` is polled between
    /// iterations (the iterations done so far count).
    fn chain(
        &self,
        gp: &GatherParams,
        photons: u64,
        seed: u64,
        stop: &dyn Fn() -> bool,
    ) -> (Vec<Vec3>, Vec<Typed>, u32) {
        let n = (self.camera.width * self.camera.height) as usize;
        let types = self.lpt.len();
        let diagonal = (self.scene.bounds_max - self.scene.bounds_min).length();
        let r0 = (gp.radius * diagonal).max(f32::MIN_POSITIVE);
        let mut state = vec![
            PixelState {
                radius: r0,
                n: 0.0,
                tau: DVec3::ZERO,
                tau_typed: Vec::new(),
            };
            n
        ];
        let mut done = 0u32;
        while done < gp.iterations {
            let visible: Vec<Option<Visible>> = (0..n as u32)
                .into_par_iter()
                .map(|p| self.visible(p, done, seed))
                .collect();
            let deposits = self.deposits(u64::from(done) * photons, photons, seed);
            let cell = visible
                .iter()
                .zip(&state)
                .filter(|(v, _)| v.is_some())
                .map(|(_, s)| s.radius)
                .fold(0.0f32, f32::max);
            if cell > 0.0 && !deposits.is_empty() {
                let grid = Grid::new(&deposits, cell);
                state.par_iter_mut().zip(&visible).for_each_init(
                    || vec![DVec3::ZERO; types],
                    |per_type, (s, v)| {
                        let Some(v) = v else { return };
                        per_type.fill(DVec3::ZERO);
                        let (phi, m) = self.gather(v, &grid, &deposits, s.radius, per_type);
                        if m == 0 {
                            return;
                        }
                        let n_new = s.n + gp.alpha * m as f32;
                        let r_new = s.radius * (n_new / (s.n + m as f32)).sqrt();
                        let shrink = f64::from((r_new / s.radius).powi(2));
                        s.tau = (s.tau + phi) * shrink;
                        for (t, add) in per_type.iter().enumerate() {
                            if *add == DVec3::ZERO {
                                continue;
                            }
                            let key = (t as u32, v.object);
                            match s.tau_typed.iter_mut().find(|e| (e.0, e.1) == key) {
                                Some(e) => e.2 += *add,
                                None => s.tau_typed.push((key.0, key.1, *add)),
                            }
                        }
                        for e in &mut s.tau_typed {
                            e.2 *= shrink;
                        }
                        s.n = n_new;
                        s.radius = r_new;
                    },
                );
            }
            done += 1;
            if stop() {
                break;
            }
        }
        let emitted = f64::from(done) * photons as f64;
        let scale = |s: &PixelState, tau: DVec3| -> Vec3 {
            let area = std::f64::consts::PI * f64::from(s.radius) * f64::from(s.radius);
            if emitted > 0.0 && area > 0.0 {
                (tau / (emitted * area)).as_vec3()
            } else {
                Vec3::ZERO
            }
        };
        let rgb = state.iter().map(|s| scale(s, s.tau)).collect();
        let typed = state
            .iter()
            .map(|s| {
                let mut t: Typed = s
                    .tau_typed
                    .iter()
                    .map(|e| (e.0, e.1, scale(s, e.2)))
                    .collect();
                t.sort_by_key(|e| (e.0, e.1));
                t
            })
            .collect();
        (rgb, typed, done)
    }

    /// The gathered image: `gp.chains` independent chains (the photons of an iteration split
    /// between them), their mean, and the variance of that mean from their spread.
    pub fn render_image(&self, gp: &GatherParams, seed: u64, stop: &dyn Fn() -> bool) -> Gathered {
        let t0 = Instant::now();
        let (w, h) = (self.camera.width, self.camera.height);
        let n = (w * h) as usize;
        let types = self.lpt.len();
        let chains = gp.chains.max(1);
        let photons = (gp.photons / u64::from(chains)).max(1);
        let mut stats = vec![SampleStats::default(); n];
        let mut typed: Vec<Typed> = vec![Vec::new(); n];
        let mut iterations = 0u32;
        let mut ran = 0u32;
        if self.can_contribute() {
            for c in 0..chains {
                let chain_seed = seed ^ u64::from(c).wrapping_mul(0x9e37_79b9_7f4a_7c15);
                let (rgb, chain_typed, done) = self.chain(gp, photons, chain_seed, stop);
                for (s, v) in stats.iter_mut().zip(&rgb) {
                    s.add(*v);
                }
                for (acc, add) in typed.iter_mut().zip(chain_typed) {
                    for (t, o, v) in add {
                        match acc.iter_mut().find(|e| (e.0, e.1) == (t, o)) {
                            Some(e) => e.2 += v,
                            None => acc.push((t, o, v)),
                        }
                    }
                }
                iterations += done;
                ran += 1;
                if stop() {
                    break;
                }
            }
        }
        let k = ran.max(1) as f32;
        let mut per_type = vec![vec![Vec3::ZERO; n]; types];
        for (i, t) in typed.iter_mut().enumerate() {
            t.sort_by_key(|e| (e.0, e.1));
            for e in t.iter_mut() {
                e.2 /= k;
                per_type[e.0 as usize][i] += e.2;
            }
        }
        let image = LightImage {
            width: w,
            height: h,
            rgb: stats.iter().map(SampleStats::mean).collect(),
            variance: stats
                .iter()
                .map(SampleStats::finite_variance_of_mean)
                .collect(),
            per_type,
            particles: u64::from(iterations) * photons,
            batches: iterations,
            seconds: t0.elapsed().as_secs_f64(),
        };
        Gathered { image, typed }
    }
}
