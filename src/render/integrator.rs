//! The reference path tracer: unidirectional path tracing with next-event estimation, multiple
//! importance sampling (power heuristic) between light and BSDF sampling, and Russian roulette.
//!
//! Depth follows Mitsuba 3's convention so the two renderers can be compared at equal depth:
//! `max_depth` counts path *segments* from the camera; 1 shows only directly visible emitters,
//! 2 adds direct lighting, and a negative value means unbounded (Russian roulette ends paths).

use glam::Vec3;

use crate::{
    analysis::lpt::{LptRevState, LptSet, Symbol},
    render::accel::{Accel, offset_ray_origin},
    render::bsdf::{Bsdf, TransportMode},
    render::camera::RasterCamera,
    render::geometry::SurfacePoint,
    render::lights::Lights,
    render::sampling::{Frame, SampleRng, power_heuristic},
    scene::Scene,
};

/// Shadow rays stop this fraction short of the light point, so they don't hit the emitter itself.
const SHADOW_EPSILON: f32 = 1e-4;

/// Path-tracing parameters.
#[derive(Clone, Copy, Debug)]
pub struct PathParams {
    /// Longest path in segments (Mitsuba semantics); negative = unbounded.
    pub max_depth: i32,
    /// Russian roulette starts once a path has this many segments.
    pub rr_depth: u32,
    /// Leave to the light tracer the paths it books in a split ([`crate::render::lighttrace::Paths::
    /// Split`]): an area light reached by a BSDF-sampled ray from a specular vertex (`L S…`,
    /// read from the light) on a path whose primary hit is D/G (`…D E`). Such paths — a
    /// caustic through glass lit by a small light — are found here only by rare hits, the
    /// light tracer finds them at every particle. Off for the plain path tracer.
    pub caustics_by_light: bool,
    /// Light tracing applies Veach's adjoint correction for shading normals
    /// ([`Shading::adjoint`]). On by default; off only to show what it corrects (a light tracer
    /// without it estimates a different integral than the path tracer on smooth-shaded meshes).
    pub adjoint: bool,
}

impl Default for PathParams {
    fn default() -> Self {
        Self {
            max_depth: 64,
            rr_depth: 5,
            caustics_by_light: false,
            adjoint: true,
        }
    }
}

/// Everything a sample needs to read; cheap to share between threads.
#[derive(Clone, Copy)]
pub struct RenderContext<'a> {
    pub scene: &'a Scene,
    pub accel: &'a Accel,
    pub lights: &'a Lights,
    pub camera: &'a RasterCamera,
    pub params: PathParams,
}

/// What [`RenderContext::trace`] books besides the radiance.
enum Book<'a> {
    /// Nothing: plain radiance.
    All,
    /// Every contribution also into the entry of its light path type.
    Classify(&'a LptSet, &'a mut [Vec3]),
    /// Only one type's contributions count (a component's render).
    Only(Only<'a>),
}

/// The filter of a component's samples: light path type `ty` of `lpt`, and (for components
/// whose regions overlap at borders) the object the primary hit must lie on.
#[derive(Clone, Copy, Debug)]
pub struct Only<'a> {
    pub lpt: &'a LptSet,
    pub ty: usize,
    pub object: Option<u32>,
}

/// Orients the normals of a hit for shading: two-sided BSDFs face the side the ray came from;
/// a dielectric keeps its front (outside) as modelled, because inside and outside differ.
#[inline]
pub fn shading_normals(bsdf: &Bsdf, sp: &SurfacePoint, wo: Vec3) -> (Vec3, Vec3) {
    if !matches!(bsdf, Bsdf::Dielectric { .. }) && sp.ng.dot(wo) < 0.0 {
        (-sp.ng, -sp.ns)
    } else {
        (sp.ng, sp.ns)
    }
}

/// The local shading frame at a hit, oriented for the BSDF (see [`shading_normals`]), with
/// the quantities every path step needs. Shared by eye paths, photon paths and the estimate's
/// eye rays, so the side conventions live in one place.
#[derive(Clone, Copy, Debug)]
pub struct Shading {
    /// Geometric normal, oriented like the shading normal.
    pub ng: Vec3,
    /// Frame around the shading normal.
    pub frame: Frame,
    /// `wo` in the frame.
    pub wo_local: Vec3,
    /// `wo·ng`: which side of the geometric surface the path arrived from.
    pub wo_side: f32,
}

/// A direction drawn by [`Shading::sample`].
#[derive(Clone, Copy, Debug)]
pub struct Scattered {
    /// The BSDF's sample (its `wi` in whichever frame produced it: use [`Self::wi`]).
    pub bs: crate::render::bsdf::BsdfSample,
    /// The direction in world space.
    pub wi: Vec3,
    /// `wi·ng`: the side of the geometric surface the path leaves on.
    pub side: f32,
    /// [`Shading::adjoint`] for this direction (1 when the geometric frame sampled it): the
    /// factor a light path's throughput takes besides `bs.weight`.
    pub adjoint: f32,
}

impl Shading {
    #[inline]
    pub fn new(bsdf: &Bsdf, sp: &SurfacePoint, wo: Vec3) -> Self {
        let (ng, ns) = shading_normals(bsdf, sp, wo);
        let frame = Frame::from_normal(ns);
        Self {
            ng,
            frame,
            wo_local: frame.to_local(wo),
            wo_side: wo.dot(ng),
        }
    }

    /// A BSDF sample in world space. Kept only if `wi` leaves on the side of the *geometric*
    /// surface its lobe says (the side of `wo` for reflection, the other side for
    /// transmission): shading normals would otherwise leak light through the surface.
    ///
    /// A dielectric whose shading-frame sample breaks that rule (a refraction the smooth
    /// normal bends back out of a coarse mesh's silhouette, or a reflection it bends inside),
    /// or whose shading normal puts `wo` on the other side than the geometry (so that the η of
    /// the crossing would disagree with the side the path is on), is sampled in the
    /// *geometric* frame with the same numbers, rather than killed or mis-weighted: glass
    /// absorbs nothing, and killing those samples darkened smooth glass silhouettes (the
    /// furnace test `tests/furnace.rs::smooth_glass_silhouettes_keep_their_energy`). Mirrors
    /// and conductors keep the rule: their lost samples are light the surface really blocks.
    #[inline]
    pub fn sample(
        &self,
        bsdf: &Bsdf,
        u_lobe: f32,
        u: glam::Vec2,
        mode: TransportMode,
    ) -> Option<Scattered> {
        let consistent = |transmission: bool, wi_side: f32| {
            if transmission {
                wi_side * self.wo_side < 0.0
            } else {
                wi_side * self.wo_side > 0.0
            }
        };
        let dielectric = matches!(bsdf, Bsdf::Dielectric { .. });
        // A dielectric reads inside and outside off the side of `wo`: when the shading normal
        // puts `wo` on the other side than the geometry does, only the geometric frame keeps
        // the η of each crossing consistent with the side the path is really on.
        if !dielectric || self.wo_local.z * self.wo_side > 0.0 {
            let bs = bsdf.sample(self.wo_local, u_lobe, u, mode)?;
            let wi = self.frame.to_world(bs.wi);
            let wi_side = wi.dot(self.ng);
            if consistent(bs.transmission, wi_side) {
                return Some(Scattered {
                    bs,
                    wi,
                    side: wi_side,
                    adjoint: self.adjoint(wi, wi_side),
                });
            }
            if !dielectric {
                return None;
            }
        }
        let geometric = Frame::from_normal(self.ng);
        let wo = self.frame.to_world(self.wo_local);
        let bs = bsdf.sample(geometric.to_local(wo), u_lobe, u, mode)?;
        let wi = geometric.to_world(bs.wi);
        let wi_side = wi.dot(self.ng);
        // The geometric normal is this interaction's shading normal: no adjoint correction.
        consistent(bs.transmission, wi_side).then_some(Scattered {
            bs,
            wi,
            side: wi_side,
            adjoint: 1.0,
        })
    }

    /// Veach's adjoint correction for shading normals (Veach 1997, §5.3) of a particle that
    /// arrived along `wo` and leaves along `wi` (`wi_side` = `wi·ng`):
    /// `|wo·ns| |wi·ng| / (|wo·ng| |wi·ns|)`. Radiance transport with shading normals weighs a
    /// bounce by `f |wi·ns|`; the flux a particle carries is measured against the geometric
    /// normal, so light paths need this factor to estimate the same integral as eye paths
    /// (without it path tracing and light tracing disagree on smooth-shaded specular meshes,
    /// `tests/lighttrace.rs::adjoint_makes_light_and_path_tracing_agree_on_smooth_glass`). Zero
    /// in the degenerate cases (a direction in either tangent plane).
    #[inline]
    pub fn adjoint(&self, wi: Vec3, wi_side: f32) -> f32 {
        let den = self.wo_side.abs() * wi.dot(self.frame.n).abs();
        let a = self.wo_local.z.abs() * wi_side.abs() / den;
        if den > 0.0 && a.is_finite() { a } else { 0.0 }
    }

    /// Origin for a ray leaving `p` to the side `side` (the sign of `dir·ng`).
    #[inline]
    pub fn spawn(&self, p: Vec3, side: f32) -> Vec3 {
        offset_ray_origin(p, if side > 0.0 { self.ng } else { -self.ng })
    }
}

impl RenderContext<'_> {
    /// One radiance sample through pixel `(x, y)`: sample `sample_index` of the pixel's stream.
    /// Returns the radiance estimate (possibly non-finite if something degenerate slipped
    /// through — the caller drops and counts those).
    #[inline]
    pub fn sample_pixel(&self, x: u32, y: u32, sample_index: u32, seed: u64) -> Vec3 {
        let pixel = y * self.camera.width + x;
        let mut rng = SampleRng::new(pixel, sample_index, seed);
        let dir = self.camera.ray_direction(x, y, rng.next_2d());
        self.radiance(self.camera.origin, dir, &mut rng)
    }

    /// Like [`sample_pixel`](Self::sample_pixel), and also adds every contribution to
    /// `per_type[t]`, `t` the light path type of its full path (docs/method.md, light path types; `per_type` has one
    /// entry per type of `lpt`). The returned radiance is bit-identical to `sample_pixel`'s.
    #[inline]
    pub fn sample_pixel_lpt(
        &self,
        x: u32,
        y: u32,
        sample_index: u32,
        seed: u64,
        lpt: &LptSet,
        per_type: &mut [Vec3],
    ) -> Vec3 {
        let pixel = y * self.camera.width + x;
        let mut rng = SampleRng::new(pixel, sample_index, seed);
        let dir = self.camera.ray_direction(x, y, rng.next_2d());
        self.trace(
            self.camera.origin,
            dir,
            &mut rng,
            Book::Classify(lpt, per_type),
        )
    }

    /// One sample of a component (docs/method.md, Render): only the contributions whose full path matches
    /// light path type `ty`, and nothing unless the primary hit lies on `object` (when given),
    /// so the components sharing a pixel add up to it. A path stops as soon as its eye part
    /// can no longer complete to `ty`. Sample streams are those of
    /// [`sample_pixel`](Self::sample_pixel) with the same seed.
    #[inline]
    pub fn sample_component(
        &self,
        x: u32,
        y: u32,
        sample_index: u32,
        seed: u64,
        only: Only<'_>,
    ) -> Vec3 {
        let pixel = y * self.camera.width + x;
        let mut rng = SampleRng::new(pixel, sample_index, seed);
        let dir = self.camera.ray_direction(x, y, rng.next_2d());
        self.trace(self.camera.origin, dir, &mut rng, Book::Only(only))
    }

    /// Radiance arriving at `origin` from direction `-dir`.
    pub fn radiance(&self, origin: Vec3, dir: Vec3, rng: &mut SampleRng) -> Vec3 {
        self.trace(origin, dir, rng, Book::All)
    }

    /// The path tracer. With [`Book::Classify`] or [`Book::Only`] the eye path is read
    /// backwards by the reversed automaton (`E`, then each vertex's kind and object), and the
    /// light vertex (`L` and its id) closes it, for emission found by the BSDF-sampled ray
    /// and for next-event estimation alike. Classifying only reads the path, so the radiance
    /// does not depend on it; [`Book::Only`] keeps one type's contributions and ends the path
    /// once that type is out of reach.
    #[inline]
    fn trace(&self, origin: Vec3, dir: Vec3, rng: &mut SampleRng, mut book: Book<'_>) -> Vec3 {
        let scene = self.scene;
        let (lpt, only) = match &book {
            Book::All => (None, None),
            Book::Classify(lpt, _) => (Some(*lpt), None),
            Book::Only(only) => (Some(only.lpt), Some(*only)),
        };
        // The eye path read so far, eye first (only when classifying).
        let mut rev: Option<LptRevState> = lpt.map(|l| l.step_rev(l.start_rev(), Symbol::EYE));
        // Books a contribution and returns what it adds to the sample's radiance.
        let mut book = |rev: Option<LptRevState>, light: u32, value: Vec3| -> Vec3 {
            let ty = |lpt: &LptSet, rev: LptRevState| {
                lpt.matched_rev(lpt.step_rev(rev, Symbol::light(light)))
            };
            match (&mut book, rev) {
                (Book::Classify(lpt, per_type), Some(rev)) => {
                    if let Some(t) = ty(lpt, rev) {
                        per_type[t] += value;
                    }
                    value
                }
                (Book::Only(only), Some(rev)) if ty(only.lpt, rev) == Some(only.ty) => value,
                (Book::Only(_), _) => Vec3::ZERO,
                _ => value,
            }
        };

        let max_depth = if self.params.max_depth < 0 {
            u32::MAX
        } else {
            self.params.max_depth as u32
        };
        let mut origin = origin;
        let mut dir = dir;
        let mut beta = Vec3::ONE;
        let mut radiance = Vec3::ZERO;
        // The camera acts like a delta vertex: emitters seen directly get full weight.
        let mut prev_delta = true;
        let mut prev_pdf = 0.0f32;
        let mut prev_p = origin;
        // Product of η² over refractions: undoes the radiance scaling for Russian roulette.
        let mut eta_scale = 1.0f32;
        // Whether the primary hit is D/G (only tracked for `caustics_by_light`).
        let mut primary_smooth = false;
        let mut depth = 0u32;
        while depth < max_depth {
            depth += 1;
            let Some(hit) = self.accel.intersect(origin, dir, f32::INFINITY) else {
                break;
            };
            let sp = SurfacePoint::from_hit(scene, &hit, origin, dir);
            if depth == 1
                && let Some(Only {
                    object: Some(o), ..
                }) = only
                && sp.object != o
            {
                break; // the primary hit belongs to another component of this pixel
            }
            let material = &scene.materials[sp.material as usize];
            let wo = -dir;

            if depth == 1 {
                primary_smooth = !material.bsdf.is_delta();
            }
            // Emission (one-sided: front face only), unless the light tracer books the path.
            let left_to_light =
                self.params.caustics_by_light && depth >= 2 && prev_delta && primary_smooth;
            if material.is_emitter() && sp.ng.dot(wo) > 0.0 && !left_to_light {
                let w = if prev_delta {
                    1.0
                } else {
                    let light_pdf =
                        self.lights
                            .pdf_triangle(scene, sp.triangle, prev_p, sp.p, sp.ng);
                    power_heuristic(prev_pdf, light_pdf)
                };
                let value = beta * material.emission * w;
                radiance += book(rev, self.lights.triangle_light_id(sp.triangle), value);
            }
            if depth >= max_depth {
                break;
            }

            let bsdf = material.bsdf;
            // From here on this hit is a scattering vertex of the path.
            if let (Some(r), Some(lpt)) = (rev, lpt) {
                let r = lpt.step_rev(r, Symbol::surface(bsdf.kind(), sp.object));
                if let Some(only) = only
                    && !lpt.can_match_rev(r, only.ty)
                {
                    break; // no continuation of this eye path is of the component's type
                }
                rev = Some(r);
            }
            let sh = Shading::new(&bsdf, &sp, wo);
            let Shading {
                ng,
                frame,
                wo_local,
                wo_side,
            } = sh;

            // Next-event estimation: a path of depth + 1 segments ending on a light.
            if !bsdf.is_delta() {
                let u_pick = rng.next_f32();
                let u_light = rng.next_2d();
                if let Some(ls) = self.lights.sample(scene, sp.p, u_pick, u_light) {
                    // The light must be on the side the path arrived from.
                    if ls.wi.dot(ng) * wo_side > 0.0 && ls.pdf > 0.0 {
                        let wi_local = frame.to_local(ls.wi);
                        let f = bsdf.eval(wo_local, wi_local, TransportMode::Radiance)
                            * wi_local.z.abs();
                        if f.max_element() > 0.0 {
                            let o = sh.spawn(sp.p, wo_side);
                            let to_light = ls.point - o;
                            let dist = to_light.length();
                            if !self.accel.occluded(
                                o,
                                to_light / dist,
                                dist * (1.0 - SHADOW_EPSILON),
                            ) {
                                let w = if ls.delta {
                                    1.0
                                } else {
                                    power_heuristic(ls.pdf, bsdf.pdf(wo_local, wi_local))
                                };
                                let value = beta * f * ls.li * (w / ls.pdf);
                                radiance += book(rev, ls.light, value);
                            }
                        }
                    }
                }
            }

            // Continue the path by sampling the BSDF.
            let u_lobe = rng.next_f32();
            let u = rng.next_2d();
            let Some(Scattered {
                bs,
                wi,
                side: wi_side,
                ..
            }) = sh.sample(&bsdf, u_lobe, u, TransportMode::Radiance)
            else {
                break;
            };
            beta *= bs.weight;
            if bs.transmission
                && let Bsdf::Dielectric { ior } = bsdf
            {
                let eta = if wo_side > 0.0 { ior } else { 1.0 / ior };
                eta_scale *= eta * eta;
            }
            prev_delta = bs.delta;
            prev_pdf = bs.pdf;
            prev_p = sp.p;
            origin = sh.spawn(sp.p, wi_side);
            dir = wi;

            if beta.max_element() <= 0.0 {
                break;
            }
            if depth >= self.params.rr_depth {
                let q = (beta.max_element() * eta_scale).min(0.95);
                if rng.next_f32() >= q {
                    break;
                }
                beta /= q;
            }
        }
        radiance
    }
}

/// Running per-pixel sample statistics (Welford-free: sums are exact enough in f64).
#[derive(bevy_ecs::component::Component, Clone, Copy, Debug, Default)]
pub struct SampleStats {
    pub sum: [f64; 3],
    pub sum_sq: [f64; 3],
    /// Sum and sum of squares of per-sample luminance, for the variance channel.
    pub sum_y: f64,
    pub sum_y_sq: f64,
    /// Valid samples accumulated.
    pub count: u32,
    /// Samples dropped because they were NaN or infinite.
    pub invalid: u32,
}

impl SampleStats {
    /// Adds one sample; non-finite samples are counted and dropped.
    #[inline]
    pub fn add(&mut self, v: Vec3) {
        if !v.is_finite() {
            self.invalid += 1;
            return;
        }
        for c in 0..3 {
            let x = v[c] as f64;
            self.sum[c] += x;
            self.sum_sq[c] += x * x;
        }
        let y = crate::image::luminance(v) as f64;
        self.sum_y += y;
        self.sum_y_sq += y * y;
        self.count += 1;
    }

    /// Sample mean (zero before any sample).
    pub fn mean(&self) -> Vec3 {
        if self.count == 0 {
            return Vec3::ZERO;
        }
        let n = self.count as f64;
        Vec3::new(
            (self.sum[0] / n) as f32,
            (self.sum[1] / n) as f32,
            (self.sum[2] / n) as f32,
        )
    }

    /// Variance of the pixel's mean luminance (sample variance / n): the squared standard
    /// error the convergence tests compare with thresholds. Infinite below two samples.
    pub fn variance_of_mean(&self) -> f32 {
        if self.count < 2 {
            return f32::INFINITY;
        }
        let n = self.count as f64;
        let mean = self.sum_y / n;
        let var = ((self.sum_y_sq - n * mean * mean) / (n - 1.0)).max(0.0);
        (var / n) as f32
    }

    /// [`variance_of_mean`](Self::variance_of_mean), 0 below two samples (an image's
    /// `variance` channel).
    pub fn finite_variance_of_mean(&self) -> f32 {
        let v = self.variance_of_mean();
        if v.is_finite() { v } else { 0.0 }
    }
}
