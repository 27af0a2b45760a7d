//! The per-pixel light path type estimate (docs/method.md, Estimate, thesis §5.1).
//!
//! Per pixel one eye ray through the pixel centre follows specular (S) bounces, at most
//! [`MAX_SPECULAR_BOUNCES`], to the first D/G hit; the eye path read so far (`E`, then the S
//! vertices) is kept as a state of the reversed automaton. There the k nearest photons within
//! the maximum radius are gathered, and each adds `β·f_r(wo, wi_p)·Φ_p / (π r²)` to the type
//! `join(photon state, eye state)` — the photon's state already includes the gather vertex (its
//! own hit), so the eye state stops before it. `r` is the distance to the k-th photon found, or
//! the maximum radius when fewer were found (then the disk really is that large). Emitters seen
//! along the eye path (`LS*E`) add their emission to their type directly.
//!
//! At a dielectric the eye path continues into one lobe, chosen by a hash of the pixel (a
//! single sample of the reflection/refraction split, with the Fresnel weight folded in): the
//! estimate is meant to be cheap and noise-free where it matters, not a full specular tree.
//!
//! Only photons arriving on the side of the surface the eye looks at count (the sign of
//! `wi·n_g` must match that of `wo·n_g`), so thin walls do not leak light through, and only
//! photons on a surface facing about the same way, `|n_p·n_g| ≥` [`MIN_NORMAL_COS`]: near a
//! crease the sphere of the k nearest photons also holds photons of the other surface, which
//! do not lie in the gather disk (counting them overestimated the floor and walls along the
//! corner of metal-ring by ≈ 10%).

use glam::Vec3;

use crate::{
    analysis::lpt::{LptSet, Symbol},
    analysis::photon::{PhotonMap, Search},
    render::accel::Accel,
    render::bsdf::TransportMode,
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::integrator::Shading,
    render::lights::Lights,
    render::sampling::{Frame, SampleRng},
    scene::{Scene, SurfaceKind},
};

/// Longest specular chain followed from the eye before giving up (the eye part `S…SE`).
pub const MAX_SPECULAR_BOUNCES: u32 = 16;

/// Photons on surfaces whose normal is more than ≈ 25° from the gather point's are not in its
/// disk.
pub const MIN_NORMAL_COS: f32 = 0.9;

/// Mixed into the seed of the estimate's lobe choices at dielectrics.
pub const ESTIMATE_SALT: u64 = 0x6573_7469_6d61_7465; // "estimate"

/// The estimate of one pixel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PixelEstimate {
    /// Radiance per light path type (index = type of the set).
    pub rgb: crate::analysis::estimate::PerType,
    /// The first D/G hit the photons were gathered at, if any.
    pub hit: Option<GatherPoint>,
}

/// Where a pixel's photons were gathered: what the adaptive grid and the segmentations read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GatherPoint {
    pub position: Vec3,
    /// Geometric normal, facing the eye path.
    pub normal: Vec3,
    pub object: u32,
    /// Gather radius: distance to the k-th photon, or the maximum radius.
    pub radius: f32,
    /// Photons gathered.
    pub photons: u32,
}

/// Per-thread scratch space of the estimate: the photons found and the search radius the
/// previous (nearby) query needed, which only speeds the next one up.
#[derive(Default)]
pub struct Scratch {
    pub search: Search,
    /// When set, every photon a gather adds to a type is recorded here as (slot, type): the
    /// photon references of the thesis's photon approximation (§6.3.3).
    pub refs: Option<Vec<(u32, u8)>>,
}

/// Everything the estimate reads.
#[derive(Clone, Copy)]
pub struct EstimateContext<'a> {
    pub scene: &'a Scene,
    pub accel: &'a Accel,
    pub lights: &'a Lights,
    pub camera: &'a RasterCamera,
    pub map: &'a PhotonMap,
    pub lpt: &'a LptSet,
    /// Photons per estimate.
    pub k: usize,
    /// Maximum gather radius.
    pub radius: f32,
    pub seed: u64,
}

impl EstimateContext<'_> {
    /// Every pixel's estimate in image order, rows in parallel (each pixel depends only on its
    /// own position, so the result does not depend on the thread count).
    pub fn estimate_image(&self) -> Vec<PixelEstimate> {
        use rayon::prelude::*;
        let (w, h) = (self.camera.width, self.camera.height);
        (0..h)
            .into_par_iter()
            .flat_map_iter(|y| {
                let mut scratch = Scratch::default();
                (0..w)
                    .map(|x| self.estimate_pixel(x, y, &mut scratch))
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// The estimate through the centre of pixel `(x, y)`.
    pub fn estimate_pixel(&self, x: u32, y: u32, scratch: &mut Scratch) -> PixelEstimate {
        let dir = self.camera.ray_direction(x, y, glam::Vec2::splat(0.5));
        let mut rng = SampleRng::new(y * self.camera.width + x, 0, self.seed ^ ESTIMATE_SALT);
        self.estimate_ray(self.camera.origin, dir, &mut rng, scratch)
    }

    /// The estimate of the radiance arriving at `origin` from `-dir`, by light path type.
    pub fn estimate_ray(
        &self,
        origin: Vec3,
        dir: Vec3,
        rng: &mut SampleRng,
        scratch: &mut Scratch,
    ) -> PixelEstimate {
        let lpt = self.lpt;
        let scene = self.scene;
        let mut out = PixelEstimate {
            rgb: smallvec::smallvec![Vec3::ZERO; lpt.len()],
            hit: None,
        };
        let mut rev = lpt.step_rev(lpt.start_rev(), Symbol::EYE);
        let mut beta = Vec3::ONE;
        let (mut origin, mut dir) = (origin, dir);
        for _ in 0..=MAX_SPECULAR_BOUNCES {
            let Some(hit) = self.accel.intersect(origin, dir, f32::INFINITY) else {
                break;
            };
            let sp = SurfacePoint::from_hit(scene, &hit, origin, dir);
            let material = &scene.materials[sp.material as usize];
            let wo = -dir;
            if material.is_emitter() && sp.ng.dot(wo) > 0.0 {
                let light = Symbol::light(self.lights.triangle_light_id(sp.triangle));
                if let Some(t) = lpt.matched_rev(lpt.step_rev(rev, light)) {
                    out.rgb[t] += beta * material.emission;
                }
            }
            let bsdf = material.bsdf;
            let sh = Shading::new(&bsdf, &sp, wo);
            let Shading {
                ng,
                frame,
                wo_local,
                wo_side,
            } = sh;
            if bsdf.kind() != SurfaceKind::Specular {
                out.hit = Some(self.gather(
                    &sp,
                    ng,
                    wo_side,
                    &frame,
                    wo_local,
                    beta,
                    rev,
                    &mut out.rgb,
                    scratch,
                ));
                break;
            }
            rev = lpt.step_rev(rev, Symbol::surface(bsdf.kind(), sp.object));
            let u_lobe = rng.next_f32();
            let u = rng.next_2d();
            let Some(crate::render::integrator::Scattered {
                bs,
                wi,
                side: wi_side,
                ..
            }) = sh.sample(&bsdf, u_lobe, u, TransportMode::Radiance)
            else {
                break;
            };
            beta *= bs.weight;
            if beta.max_element() <= 0.0 {
                break;
            }
            origin = sh.spawn(sp.p, wi_side);
            dir = wi;
        }
        out
    }

    /// Gathers the photons around a D/G hit into `rgb`.
    #[allow(clippy::too_many_arguments)]
    fn gather(
        &self,
        sp: &SurfacePoint,
        ng: Vec3,
        wo_side: f32,
        frame: &Frame,
        wo_local: Vec3,
        beta: Vec3,
        rev: crate::analysis::lpt::LptRevState,
        rgb: &mut [Vec3],
        scratch: &mut Scratch,
    ) -> GatherPoint {
        let map = self.map;
        let bsdf = self.scene.materials[sp.material as usize].bsdf;
        // The gather reads the photons by slot only.
        scratch.search.slots_only = true;
        map.nearest_guided(sp.p, self.k, self.radius, &mut scratch.search);
        let found = &scratch.search.found;
        let radius = if found.len() >= self.k {
            found.iter().map(|f| f.dist2).fold(0.0f32, f32::max).sqrt()
        } else {
            self.radius
        };
        let point = GatherPoint {
            position: sp.p,
            normal: ng,
            object: sp.object,
            radius,
            photons: found.len() as u32,
        };
        if radius <= 0.0 || found.is_empty() {
            return point;
        }
        let scale = beta / (std::f32::consts::PI * radius * radius);
        let lambert = match bsdf {
            crate::render::bsdf::Bsdf::Diffuse { albedo } => {
                Some(albedo * std::f32::consts::FRAC_1_PI)
            }
            _ => None,
        };
        // The join of the last photon's state, reused while states repeat (they mostly do).
        let mut last: Option<(crate::analysis::lpt::LptState, Option<usize>)> = None;
        for f in found.iter() {
            let g = &map.gather[f.slot as usize];
            if g.wi.dot(ng) * wo_side <= 0.0 || g.normal.dot(ng).abs() < MIN_NORMAL_COS {
                continue;
            }
            let t = match last {
                Some((s, t)) if s == g.state => t,
                _ => {
                    let t = self.lpt.join(g.state, rev);
                    last = Some((g.state, t));
                    t
                }
            };
            if let Some(t) = t {
                let fr = match lambert {
                    // What `Bsdf::eval` gives for a diffuse surface, without the tangent
                    // projections: f / π when wi is on wo's side of the shading normal.
                    Some(f) => {
                        let z = g.wi.dot(frame.n);
                        if (wo_local.z > 0.0 && z > 0.0) || (wo_local.z < 0.0 && z < 0.0) {
                            f
                        } else {
                            Vec3::ZERO
                        }
                    }
                    None => bsdf.eval(wo_local, frame.to_local(g.wi), TransportMode::Radiance),
                };
                // The photons measure flux against the geometric normal; the radiance
                // integral with shading normals weighs by |wi·ns| (Veach's adjoint, the last
                // step of the photon's path).
                let adjoint = g.wi.dot(frame.n).abs() / g.wi.dot(ng).abs();
                rgb[t] += scale * fr * g.power * adjoint;
                if let Some(refs) = &mut scratch.refs {
                    refs.push((f.slot, t as u8));
                }
            }
        }
        point
    }
}

/// Rec. 709 (linear, D65) RGB to CIE 1976 L*u*v*, white point D65 with Y_n = 1: radiance 1 in
/// every channel is white with L* = 100 (higher radiances give L* > 100).
pub fn rgb_to_luv(c: Vec3) -> Vec3 {
    let x = 0.412_456_4 * c.x + 0.357_576_1 * c.y + 0.180_437_5 * c.z;
    let y = 0.212_672_9 * c.x + 0.715_152_2 * c.y + 0.072_175 * c.z;
    let z = 0.019_333_9 * c.x + 0.119_192 * c.y + 0.950_304_1 * c.z;
    // D65 white (x, y) = (0.3127, 0.3290) → u'n, v'n.
    const UN: f32 = 0.197_83;
    const VN: f32 = 0.468_319_9;
    let l = if y > (6.0f32 / 29.0).powi(3) {
        116.0 * y.cbrt() - 16.0
    } else {
        (29.0f32 / 3.0).powi(3) * y
    };
    let d = x + 15.0 * y + 3.0 * z;
    if d <= 0.0 || l <= 0.0 {
        return Vec3::new(l.max(0.0), 0.0, 0.0);
    }
    let (u, v) = (4.0 * x / d, 9.0 * y / d);
    Vec3::new(l, 13.0 * l * (u - UN), 13.0 * l * (v - VN))
}

/// A blue → cyan → green → yellow → red ramp for `t ∈ [0, 1]` (false colour).
pub fn false_colour(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [0.0, 0.0, 0.5],
        [0.0, 0.8, 1.0],
        [0.1, 0.9, 0.1],
        [1.0, 0.9, 0.0],
        [0.9, 0.0, 0.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f32;
    let i = (x as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let c = |k: usize| ((STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f) * 255.0).round() as u8;
    [c(0), c(1), c(2)]
}

/// One value per light path type, stored inline for up to 8 types (the default set has 6), so
/// computing a per-pixel estimate costs no heap allocation.
pub type PerType = smallvec::SmallVec<[Vec3; 8]>;

/// The per-pixel light path type estimate (docs/method.md, Estimate), on the pixel entities.
#[derive(bevy_ecs::component::Component, Clone, Debug, Default, PartialEq)]
pub struct LptEstimate {
    /// Radiance per type (index = type of [`LptTypes`]).
    pub rgb: Vec<Vec3>,
    /// The same as CIE L*u*v* (D65 white, Y_n = 1; see [`crate::analysis::estimate::rgb_to_luv`]).
    pub luv: Vec<Vec3>,
    /// Where the photons were gathered (none when the eye ray found no D/G surface, or the
    /// pixel was interpolated).
    pub hit: Option<GatherPoint>,
    /// Estimated from the photon map (false: interpolated by the adaptive grid).
    pub estimated: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// White is (100, 0, 0); black is zero; the luminance of grey follows L* = 116 Y^{1/3} − 16.
    #[test]
    fn luv_of_greys() {
        let w = rgb_to_luv(Vec3::ONE);
        assert!(
            (w.x - 100.0).abs() < 0.01 && w.y.abs() < 0.05 && w.z.abs() < 0.05,
            "{w}"
        );
        assert_eq!(rgb_to_luv(Vec3::ZERO), Vec3::ZERO);
        let g = rgb_to_luv(Vec3::splat(0.18));
        assert!((g.x - (116.0 * 0.18f32.cbrt() - 16.0)).abs() < 0.01, "{g}");
        assert!(g.y.abs() < 0.05 && g.z.abs() < 0.05);
        // Red has positive u*.
        assert!(rgb_to_luv(Vec3::X).y > 50.0);
    }
}
