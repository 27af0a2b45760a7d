//! Photon shooting and the photon map with light path bookkeeping (docs/method.md, ShootPhotons, thesis §2.5.3, §3.4).
//!
//! **Shooting.** Photon path `i` draws all its numbers from `SampleRng::new(i, 0, seed ^
//! PHOTON_SALT)`: a light picked by emitted power ([`Lights::pick`]), a point on it (area lights:
//! uniform by area, direction cosine-distributed about the front face; point lights: uniform
//! sphere), then bounces with [`TransportMode::Importance`]. Every surface hit is stored as a
//! [`Photon`], S hits included (they are the parents of caustic photons), each with the forward
//! light-path-type state of its prefix `L…X` (this hit included) and the index of its parent
//! hit, so the whole partial path can be read back.
//!
//! **Russian roulette** after every scattering: the photon survives with probability
//! q = min(1, max component of
//! [`Bsdf::reflectance_hint`](crate::render::bsdf::Bsdf::reflectance_hint)), at most
//! [`MAX_SURVIVAL`] from its [`RR_BOUNCES`]-th bounce on (so glass, which absorbs nothing, ends
//! trapped paths too), and its power is multiplied by the BSDF weight / q. With the max
//! component (not the mean), a coloured surface never kills more photons than the channel it
//! reflects best, so no channel's power grows above what it carried: for a flat-shaded diffuse
//! surface the power after a bounce is `Φ·ρ/max(ρ)`, at most Φ per channel. Grey
//! surfaces keep the power constant, which is what makes photons of similar power.
//!
//! **Counting and normalisation.** Paths are shot in batches until the stored D/G photons reach
//! the target; the list is then cut at exactly that many D/G photons in path order (the photons
//! of the last path after the cut are dropped, as are all later paths). Each path carries
//! `Φ_light / pmf_light / paths`, `paths` being the number of paths up to and including the
//! one the cut fell in; paths that leave the scene without a hit are counted too, so the total
//! power of the first hits plus that of the escaped paths is the lights' emitted power (exactly,
//! when all lights share one chromaticity — light picking uses the mean over RGB; in general
//! it is exact in expectation).
//!
//! **Determinism.** Path indices are split into fixed-size chunks traced in parallel (rayon)
//! and concatenated in index order, so the map does not depend on the number of threads or on
//! batch sizes.
//!
//! **Shading normals**: every bounce applies Veach's adjoint correction (Veach 1997, §5.3,
//! [`Shading::adjoint`]), so a photon's power is the flux an eye path's integrand with shading
//! normals implies; the gather divides by `|wi·ng|` and multiplies by `|wi·ns|` at the gather
//! point for the same reason ([`crate::analysis::estimate`]).

use crate::analysis::knn::BlockTree;
use bevy_ecs::prelude::*;
use glam::Vec3;
use rayon::prelude::*;

use crate::{
    analysis::lpt::{LptSet, LptState, Symbol},
    render::accel::{Accel, offset_ray_origin},
    render::bsdf::TransportMode,
    render::geometry::SurfacePoint,
    render::integrator::Shading,
    render::lights::{LightRef, Lights},
    render::sampling::{
        Frame, SampleRng, square_to_cosine_hemisphere, square_to_uniform_sphere,
        square_to_uniform_triangle,
    },
    scene::{Scene, SurfaceKind},
};

/// Mixed into the seed of photon paths so they never share random numbers with eye samples.
pub const PHOTON_SALT: u64 = 0x7068_6f74_6f6e_7321; // "photons!"

/// `parent` of a photon that is the first hit of its path.
pub const NO_PARENT: u32 = u32::MAX;

/// Paths traced per parallel work item; fixed so the split does not depend on the thread count.
const CHUNK: usize = 256;

/// Longest photon path (surface hits); Russian roulette ends almost all paths long before.
const MAX_PHOTON_DEPTH: u32 = 64;

/// A stored surface hit of a photon path. Photons are entities (the model); [`PhotonMap`] is
/// the flat copy queries run on.
#[derive(Component, Clone, Copy, Debug, PartialEq)]
pub struct Photon {
    /// Where the photon hit.
    pub position: Vec3,
    /// Unit direction towards where the photon came from (away from the surface).
    pub wi: Vec3,
    /// Geometric normal of the surface hit (front face, as modelled).
    pub normal: Vec3,
    /// Power (RGB, W).
    pub power: Vec3,
    /// Kind of the surface hit.
    pub kind: SurfaceKind,
    /// Object hit.
    pub object: u32,
    /// Index (into [`PhotonMap`]) of the hit that caused this one; [`NO_PARENT`] for a first hit.
    pub parent: u32,
    /// Forward light-path-type state after `L…` up to and including this hit.
    pub state: LptState,
}

/// What to shoot.
#[derive(Clone, Copy, Debug)]
pub struct PhotonParams {
    /// Stored D/G photons to reach (`--photons`).
    pub target: usize,
    pub seed: u64,
    /// Give up after this many paths even if the target is not reached (a scene whose light
    /// never reaches a D/G surface would otherwise loop forever).
    pub max_paths: u64,
}

impl PhotonParams {
    pub fn new(target: usize, seed: u64) -> Self {
        Self {
            target,
            seed,
            max_paths: (target as u64).max(1 << 14) * 64,
        }
    }
}

/// The photon map: every stored hit as flat arrays (struct of arrays, index = photon id) and a
/// search tree over the searchable (D/G) ones.
///
/// The searchable photons are kept in spatial order (along a Morton curve over their bounding
/// box), with what a gather reads packed per photon in [`PhotonMap::gather`]: the photons of one
/// query lie close together in memory.
#[derive(Resource)]
pub struct PhotonMap {
    pub position: Vec<Vec3>,
    pub wi: Vec<Vec3>,
    pub normal: Vec<Vec3>,
    pub power: Vec<Vec3>,
    pub kind: Vec<SurfaceKind>,
    pub object: Vec<u32>,
    pub parent: Vec<u32>,
    pub state: Vec<LptState>,
    /// Photon ids of the D/G photons, in spatial order; the search tree's slots index this.
    pub searchable: Vec<u32>,
    /// What a gather reads of `searchable[slot]`, at the same slot.
    pub gather: Vec<GatherPhoton>,
    tree: BlockTree,
    /// Photon paths shot (the normalisation: every path carries 1/paths of the emitted power).
    pub paths: u64,
    /// Paths that left the scene without any hit.
    pub escaped_paths: u64,
    /// Total (normalised) power of those paths.
    pub escaped_power: Vec3,
    /// Whether the target was reached (false when `max_paths` stopped shooting).
    pub complete: bool,
}

/// The part of a searchable photon a density estimate reads (40 bytes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GatherPhoton {
    pub wi: Vec3,
    pub power: Vec3,
    /// Geometric normal of the surface hit, as modelled.
    pub normal: Vec3,
    pub state: LptState,
}

/// The squared radius the next query of a coherent sequence starts from, relative to the
/// k-th distance² of the last one. Each unit of margin costs ≈ k more photons collected and
/// selected from (and more blocks scanned); too little makes queries retry. Measured on
/// cornell-bunny's adaptive grid by CPU time (BENCHMARKS.md, 2026-12-16): 1.1–1.2 best, 1.5
/// ≈ 4 % slower, 1.0 ≈ 11 % slower.
const GUESS_MARGIN: f32 = 1.2;

/// Reusable buffers of a sequence of searches (one per thread): the answer, the starting
/// radius for the next query, and the selection keys.
#[derive(Clone, Debug, Default)]
pub struct Search {
    pub found: Vec<Found>,
    pub guess: f32,
    /// Leave [`Found::photon`] 0: a caller that reads only slots (the estimate's gather) saves
    /// one load per photon kept, from an array the search does not otherwise touch.
    pub slots_only: bool,
    keys: Vec<u32>,
}

impl Search {
    /// Empty buffers, the next query starting from squared radius `guess` (≤ 0: none).
    pub fn with_guess(guess: f32) -> Self {
        Self {
            guess,
            ..Self::default()
        }
    }
}

/// One photon found by a query: its id, its slot in [`PhotonMap::searchable`] and
/// [`PhotonMap::gather`], and its squared distance to the query point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Found {
    pub photon: u32,
    pub slot: u32,
    pub dist2: f32,
}

/// Keeps the `k` nearest of `found` (at least `k`), in their order, and returns the k-th
/// squared distance; of the photons at exactly that distance, the first ones in `found` up to
/// `k` (the lowest slots, `found` being in slot order as the block tree reports). So the
/// result, and the order sums over it run in, depend only on the photons found, not on the
/// radius they were found in. Distances are ≥ 0, so their bits order like the floats: the
/// k-th distance is selected among 4-byte keys, then what is nearer is kept with the ties.
#[inline]
fn keep_nearest(found: &mut Vec<Found>, keys: &mut Vec<u32>, k: usize) -> f32 {
    debug_assert!(k >= 1 && found.len() >= k);
    keys.clear();
    keys.extend(found.iter().map(|f| f.dist2.to_bits()));
    let (left, &mut kth, _) = keys.select_nth_unstable(k - 1);
    if found.len() > k {
        let mut ties = k - left.iter().filter(|&&d| d < kth).count();
        found.retain(|f| {
            let d = f.dist2.to_bits();
            d < kth
                || (d == kth && ties > 0 && {
                    ties -= 1;
                    true
                })
        });
    }
    f32::from_bits(kth)
}

/// Spreads the low 10 bits of `v` to every third bit.
fn spread3(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    (x | (x << 2)) & 0x0924_9249
}

/// 30-bit Morton code of `p` in the box `[lo, lo + 1/inv)`.
fn morton(p: Vec3, lo: Vec3, inv: Vec3) -> u32 {
    let q = ((p - lo) * inv * 1023.0).clamp(Vec3::ZERO, Vec3::splat(1023.0));
    spread3(q.x as u32) | (spread3(q.y as u32) << 1) | (spread3(q.z as u32) << 2)
}

impl PhotonMap {
    /// Number of stored photons (all kinds).
    pub fn len(&self) -> usize {
        self.position.len()
    }

    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Photon `i` as a component value.
    pub fn photon(&self, i: usize) -> Photon {
        Photon {
            position: self.position[i],
            wi: self.wi[i],
            normal: self.normal[i],
            power: self.power[i],
            kind: self.kind[i],
            object: self.object[i],
            parent: self.parent[i],
            state: self.state[i],
        }
    }

    /// The map of shot photons: their arrays, the search tree, the counts.
    pub fn index(shot: &ShotPhotons) -> Self {
        let mut map = PhotonMap::from_photons(&shot.photons);
        map.paths = shot.paths;
        map.escaped_paths = shot.escaped_paths;
        map.escaped_power = shot.escaped_power;
        map.complete = shot.complete;
        map
    }

    /// Builds the map from photons in path order (`parent` indices refer to this order).
    pub fn from_photons(photons: &[Photon]) -> Self {
        let mut map = PhotonMap {
            position: photons.iter().map(|p| p.position).collect(),
            wi: photons.iter().map(|p| p.wi).collect(),
            normal: photons.iter().map(|p| p.normal).collect(),
            power: photons.iter().map(|p| p.power).collect(),
            kind: photons.iter().map(|p| p.kind).collect(),
            object: photons.iter().map(|p| p.object).collect(),
            parent: photons.iter().map(|p| p.parent).collect(),
            state: photons.iter().map(|p| p.state).collect(),
            searchable: Vec::new(),
            gather: Vec::new(),
            tree: BlockTree::default(),
            paths: 0,
            escaped_paths: 0,
            escaped_power: Vec3::ZERO,
            complete: true,
        };
        let searchable: Vec<u32> = (0..photons.len() as u32)
            .filter(|&i| photons[i as usize].kind != SurfaceKind::Specular)
            .collect();
        if searchable.is_empty() {
            return map;
        }
        let (lo, hi) = searchable.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &i| {
                let p = photons[i as usize].position;
                (lo.min(p), hi.max(p))
            },
        );
        let inv = (hi - lo).max(Vec3::splat(1e-20)).recip();
        // (code, id) pairs are unique, so the order is fully determined.
        let mut keyed: Vec<(u32, u32)> = searchable
            .iter()
            .map(|&i| (morton(photons[i as usize].position, lo, inv), i))
            .collect();
        keyed.par_sort_unstable();
        map.searchable = keyed.into_iter().map(|(_, i)| i).collect();
        map.gather = map
            .searchable
            .iter()
            .map(|&i| {
                let p = &photons[i as usize];
                GatherPhoton {
                    wi: p.wi,
                    power: p.power,
                    normal: p.normal,
                    state: p.state,
                }
            })
            .collect();
        map.tree = BlockTree::new(&map.slot_positions());
        map
    }

    /// The (at most) `k` searchable photons nearest to `p` within distance `radius` (the
    /// boundary included), in ascending slot order, into `out` (cleared first). Among photons
    /// at equal distance the lower slot wins, so the set is fully determined.
    pub fn nearest(&self, p: Vec3, k: usize, radius: f32, out: &mut Vec<Found>) {
        let mut search = Search {
            found: std::mem::take(out),
            ..Search::with_guess(0.0)
        };
        self.nearest_guided(p, k, radius, &mut search);
        *out = search.found;
    }

    /// [`PhotonMap::nearest`] into `search.found`, starting from a smaller search radius:
    /// `search.guess` (a squared radius; ≤ 0 for none) is what the previous query of a
    /// coherent sequence left, and is updated for the next one. The answer does not depend on
    /// the guess, only the time does: every photon within the trial radius is collected, and
    /// when at least `k` were found the k nearest of them are the k nearest overall; otherwise
    /// the radius grows, up to `radius`. Nothing is allocated once `search`'s buffers have grown.
    pub fn nearest_guided(&self, p: Vec3, k: usize, radius: f32, search: &mut Search) {
        self.nearest_guided_by(
            |p, r2, found| {
                self.tree.within(p, r2, found, |slot, dist2| Found {
                    photon: 0, // filled in for the photons kept
                    slot,
                    dist2,
                })
            },
            p,
            k,
            radius,
            search,
        );
    }

    /// [`PhotonMap::nearest_guided`] with another fixed-radius search over the same slots (the
    /// side-by-side benchmark's kiddo trees, [`crate::evaluation::knn`]): `within(p, r2,
    /// found)` appends every searchable photon within squared distance `r2` of `p` (the
    /// boundary included), leaving [`Found::photon`] 0. In ascending slot order, the answer is
    /// [`PhotonMap::nearest`]'s; in another order, the same photons up to which of those at
    /// exactly the k-th distance are kept (the first ones met), in that order.
    #[inline]
    pub fn nearest_guided_by(
        &self,
        within: impl Fn(Vec3, f32, &mut Vec<Found>),
        p: Vec3,
        k: usize,
        radius: f32,
        search: &mut Search,
    ) {
        let Search {
            found,
            guess,
            slots_only,
            keys,
        } = search;
        found.clear();
        if k == 0 || radius.is_nan() || radius < 0.0 || self.searchable.is_empty() {
            return;
        }
        let max2 = radius * radius;
        // Without a guess, start small: a cold query at the full radius can collect many
        // thousands of photons, a few cheap retries cost less.
        let mut r2 = if *guess > 0.0 {
            guess.min(max2)
        } else {
            max2 / 64.0
        };
        loop {
            found.clear();
            within(p, r2, found);
            if found.len() >= k {
                let kth = keep_nearest(found, keys, k);
                if !*slots_only {
                    self.fill_photons(found);
                }
                // A little more than this query needed: neighbours mostly succeed at once.
                *guess = kth * GUESS_MARGIN;
                return;
            }
            if r2 >= max2 {
                if !*slots_only {
                    self.fill_photons(found);
                }
                *guess = max2;
                return;
            }
            // Photons on a surface grow with r²: aim for ≈ 1.3 k, at least doubling r².
            let want = k as f32 / found.len().max(1) as f32 * 1.3;
            r2 = (r2 * want.max(2.0)).min(max2);
        }
    }

    /// The positions of the searchable photons by slot: the points the search tree is over.
    pub fn slot_positions(&self) -> Vec<Vec3> {
        self.searchable
            .iter()
            .map(|&i| self.position[i as usize])
            .collect()
    }

    fn fill_photons(&self, found: &mut [Found]) {
        for f in found.iter_mut() {
            f.photon = self.searchable[f.slot as usize];
        }
    }

    /// The partial light path of photon `i`, light first: the kinds and objects of its hits
    /// from the first one to itself (the light vertex is not stored per photon).
    pub fn prefix(&self, i: usize) -> Vec<Symbol> {
        let mut out = Vec::new();
        let mut j = i as u32;
        while j != NO_PARENT {
            out.push(Symbol::surface(
                self.kind[j as usize],
                self.object[j as usize],
            ));
            j = self.parent[j as usize];
        }
        out.reverse();
        out
    }
}

/// The photons of one path; `parent` indices are local to the path until the paths are joined.
#[derive(Default)]
struct PathPhotons {
    photons: Vec<Photon>,
    /// Power the path left the light with (unnormalised: Φ_light / pmf).
    power: Vec3,
}

/// A particle leaving a light: the light entry, the power it carries (`Φ_light / pmf_light`,
/// RGB, W), where it starts and its unit direction.
#[derive(Clone, Copy, Debug)]
pub struct Emission {
    pub entry: usize,
    pub power: Vec3,
    pub origin: Vec3,
    pub dir: Vec3,
}

/// Emits a particle as photon paths do (see the module docs): a light picked by power, a point
/// on it uniform by area, a direction uniform on the sphere (point lights) or cosine-distributed
/// about the front face (area lights). Draws one number and two pairs from `rng`, in that
/// order. `None` when the scene has no light.
#[inline]
pub fn emit(scene: &Scene, lights: &Lights, rng: &mut SampleRng) -> Option<Emission> {
    let (entry, pmf, _) = lights.pick(rng.next_f32())?;
    let power = lights.power(entry) / pmf;
    let u = rng.next_2d();
    let u_dir = rng.next_2d();
    let (origin, dir) = match lights.entries()[entry] {
        LightRef::Point(i) => (
            scene.point_lights[i as usize].position,
            square_to_uniform_sphere(u_dir),
        ),
        LightRef::Triangle(t) => {
            let tri = scene.triangle(t as usize);
            let b = square_to_uniform_triangle(u);
            let q = tri[0] * (1.0 - b.x - b.y) + tri[1] * b.x + tri[2] * b.y;
            let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero();
            let d = Frame::from_normal(n).to_world(square_to_cosine_hemisphere(u_dir));
            (offset_ray_origin(q, n), d)
        }
    };
    Some(Emission {
        entry,
        power,
        origin,
        dir,
    })
}

/// Bounces after which a particle's survival probability is capped at [`MAX_SURVIVAL`], as the
/// path tracer's Russian roulette starts after `PathParams::rr_depth` segments.
pub const RR_BOUNCES: u32 = 5;

/// Highest survival probability after [`RR_BOUNCES`] bounces. Glass absorbs nothing
/// (`reflectance_hint` 1): without the cap a particle trapped by total internal reflection
/// would end only at the vertex cap.
pub const MAX_SURVIVAL: f32 = 0.95;

/// How a particle bounce treats shading normals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadingNormals {
    /// Veach's adjoint correction ([`Shading::adjoint`]): the default, and what photons use.
    Adjoint,
    /// No correction: the eye paths' weight, which is a different integral on smooth-shaded
    /// meshes. Only to show what the correction does.
    Uncorrected,
}

/// One bounce of a particle at a hit (`sh` its shading at `p`), its `bounce`-th (1 for the
/// first hit): samples the BSDF with [`TransportMode::Importance`], applies the adjoint
/// correction for shading normals (unless `normals` says not to), and plays Russian roulette
/// with survival probability q = min(1, max component of
/// [`Bsdf::reflectance_hint`](crate::render::bsdf::Bsdf::reflectance_hint)), capped at
/// [`MAX_SURVIVAL`] from bounce [`RR_BOUNCES`] on. Returns the factor the power is multiplied
/// by (BSDF weight × correction / q), the next ray's origin and direction; `None` when the
/// path ends. Draws one number, one pair and one number from `rng`.
#[inline]
pub fn scatter(
    bsdf: &crate::render::bsdf::Bsdf,
    sh: &Shading,
    p: Vec3,
    bounce: u32,
    normals: ShadingNormals,
    rng: &mut SampleRng,
) -> Option<(Vec3, Vec3, Vec3)> {
    let u_lobe = rng.next_f32();
    let u = rng.next_2d();
    let u_rr = rng.next_f32();
    let s = sh.sample(bsdf, u_lobe, u, TransportMode::Importance)?;
    let q = survival(bsdf, bounce);
    if u_rr >= q || q.is_nan() {
        return None;
    }
    let adjoint = match normals {
        ShadingNormals::Adjoint => s.adjoint,
        ShadingNormals::Uncorrected => 1.0,
    };
    Some((s.bs.weight * (adjoint / q), sh.spawn(p, s.side), s.wi))
}

/// The survival probability of a particle's `bounce`-th bounce off `bsdf` (see [`scatter`]).
#[inline]
pub fn survival(bsdf: &crate::render::bsdf::Bsdf, bounce: u32) -> f32 {
    let q = bsdf.reflectance_hint().max_element().min(1.0);
    if bounce >= RR_BOUNCES {
        q.min(MAX_SURVIVAL)
    } else {
        q
    }
}

/// Everything photon tracing reads.
#[derive(Clone, Copy)]
pub struct PhotonContext<'a> {
    pub scene: &'a Scene,
    pub accel: &'a Accel,
    pub lights: &'a Lights,
    pub lpt: &'a LptSet,
}

impl PhotonContext<'_> {
    /// Traces photon path `index`.
    fn trace_path(&self, index: u64, seed: u64) -> PathPhotons {
        let scene = self.scene;
        let mut rng = SampleRng::new(index as u32, (index >> 32) as u32, seed ^ PHOTON_SALT);
        let mut out = PathPhotons::default();
        let Some(Emission {
            entry,
            power: emitted,
            mut origin,
            mut dir,
        }) = emit(scene, self.lights, &mut rng)
        else {
            return out;
        };
        let mut power = emitted;
        out.power = power;
        let mut state = self
            .lpt
            .step(self.lpt.start(), Symbol::light(self.lights.light_id(entry)));
        let mut parent = NO_PARENT;
        for bounce in 1..=MAX_PHOTON_DEPTH {
            let Some(hit) = self.accel.intersect(origin, dir, f32::INFINITY) else {
                break;
            };
            let sp = SurfacePoint::from_hit(scene, &hit, origin, dir);
            let bsdf = scene.materials[sp.material as usize].bsdf;
            let kind = bsdf.kind();
            let wo = -dir;
            state = self.lpt.step(state, Symbol::surface(kind, sp.object));
            out.photons.push(Photon {
                position: sp.p,
                wi: wo,
                normal: sp.ng,
                power,
                kind,
                object: sp.object,
                parent,
                state,
            });
            parent = out.photons.len() as u32 - 1;

            let sh = Shading::new(&bsdf, &sp, wo);
            let Some((weight, o, d)) =
                scatter(&bsdf, &sh, sp.p, bounce, ShadingNormals::Adjoint, &mut rng)
            else {
                break;
            };
            power *= weight;
            if power.max_element() <= 0.0 || !power.is_finite() {
                break;
            }
            origin = o;
            dir = d;
        }
        out
    }

    /// Shoots photons until `params.target` D/G photons are stored (see the module docs).
    pub fn shoot(&self, params: &PhotonParams) -> PhotonMap {
        PhotonMap::index(&self.shoot_photons(params))
    }

    /// Shoots the photons of `params`: every stored hit in path order, with the shooting's
    /// counts ([`PhotonMap::index`] builds the map from them).
    pub fn shoot_photons(&self, params: &PhotonParams) -> ShotPhotons {
        let mut paths: Vec<PathPhotons> = Vec::new();
        let mut searchable = 0usize;
        let mut complete = params.target == 0;
        if self.lights.is_empty() {
            return ShotPhotons {
                photons: Vec::new(),
                paths: 0,
                escaped_paths: 0,
                escaped_power: Vec3::ZERO,
                complete,
            };
        }
        let mut batch = (params.target as u64).clamp(1024, 1 << 16);
        while !complete && (paths.len() as u64) < params.max_paths {
            let first = paths.len() as u64;
            let n = batch.min(params.max_paths - first);
            let chunks: Vec<u64> = (first..first + n).step_by(CHUNK).collect();
            let traced: Vec<Vec<PathPhotons>> = chunks
                .par_iter()
                .map(|&c| {
                    (c..(c + CHUNK as u64).min(first + n))
                        .map(|i| self.trace_path(i, params.seed))
                        .collect()
                })
                .collect();
            for chunk in traced {
                for path in chunk {
                    if !complete {
                        searchable += path
                            .photons
                            .iter()
                            .filter(|p| p.kind != SurfaceKind::Specular)
                            .count();
                        complete = searchable >= params.target;
                        paths.push(path);
                    }
                }
            }
            batch = (batch * 2).min(1 << 18);
        }
        // Cut at exactly `target` D/G photons inside the last path.
        if complete && searchable > params.target {
            let last = paths.last_mut().expect("the target is positive");
            let mut excess = searchable - params.target;
            while excess > 0 {
                let p = last
                    .photons
                    .pop()
                    .expect("the excess photons are in the last path");
                if p.kind != SurfaceKind::Specular {
                    excess -= 1;
                }
            }
        }
        let scale = 1.0 / paths.len().max(1) as f32;
        let mut photons = Vec::with_capacity(paths.iter().map(|p| p.photons.len()).sum());
        let mut escaped_paths = 0u64;
        let mut escaped = [0.0f64; 3];
        for path in &paths {
            let base = photons.len() as u32;
            if path.photons.is_empty() {
                escaped_paths += 1;
                for (c, e) in escaped.iter_mut().enumerate() {
                    *e += (path.power[c] * scale) as f64;
                }
            }
            photons.extend(path.photons.iter().map(|p| Photon {
                power: p.power * scale,
                parent: if p.parent == NO_PARENT {
                    NO_PARENT
                } else {
                    base + p.parent
                },
                ..*p
            }));
        }
        ShotPhotons {
            photons,
            paths: paths.len() as u64,
            escaped_paths,
            escaped_power: Vec3::new(escaped[0] as f32, escaped[1] as f32, escaped[2] as f32),
            complete,
        }
    }
}

/// What photon shooting produced: the stored hits in path order (`parent` indices refer to
/// it) and the counts that normalise them.
#[derive(Clone, Debug, Default)]
pub struct ShotPhotons {
    pub photons: Vec<Photon>,
    /// Photon paths shot.
    pub paths: u64,
    /// Paths that left the scene without any hit, and their (normalised) power.
    pub escaped_paths: u64,
    pub escaped_power: Vec3,
    /// Whether the target was reached.
    pub complete: bool,
}
