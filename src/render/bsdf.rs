//! BSDFs of the material contract (docs/scenes.md).
//!
//! All directions are in the local shading frame (z = shading normal) and point away from the
//! surface: `wo` towards where the path came from (the camera side for eye paths), `wi` the other
//! direction. `eval` returns f (no cosine); `sample` returns `weight = f·|cos θi| / pdf`.
//!
//! Diffuse, Mirror and Conductor are two-sided: a `wo` below the shading plane sees the same
//! BSDF mirrored through it, so scenes with inconsistently wound or single-sheet geometry still
//! render. Only the dielectric has an inside (the side `wo.z < 0`).
//!
//! Degenerate configurations (a direction in the tangent plane, a half vector that cannot be
//! formed) give `None` from `sample` and zero from `eval`/`pdf` rather than NaN or ∞: one bad
//! sample would otherwise poison a pixel mean, and the photon map, forever.
//!
//! Non-symmetry caused by shading normals is the integrator's business; here `TransportMode`
//! matters only for refraction.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::{Vec2, Vec3};

use crate::render::sampling::square_to_cosine_hemisphere;

/// The thesis's surface kinds (Table 3.1), plus what a path vertex can be in Heckbert notation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SurfaceKind {
    /// Lambertian.
    Diffuse,
    /// GGX conductor with alpha > 0.
    Glossy,
    /// Perfect mirror or smooth dielectric.
    Specular,
}

impl SurfaceKind {
    /// The Heckbert letter: `D`, `G` or `S`.
    pub fn letter(self) -> char {
        match self {
            SurfaceKind::Diffuse => 'D',
            SurfaceKind::Glossy => 'G',
            SurfaceKind::Specular => 'S',
        }
    }
}

/// Which quantity a path carries through the BSDF (matters only for refraction's 1/η² scaling).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    /// Eye paths carrying radiance.
    Radiance,
    /// Light paths (photons) carrying importance / power.
    Importance,
}

/// A surface's scattering model, one variant per row of docs/scenes.md's material table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bsdf {
    /// Lambertian, two-sided.
    Diffuse { albedo: Vec3 },
    /// Perfect mirror, reflectance constant (no Fresnel), two-sided.
    Mirror { reflectance: Vec3 },
    /// GGX microfacet conductor, constant Fresnel F = f0, alpha = roughness², two-sided.
    Conductor { alpha: f32, f0: Vec3 },
    /// Smooth dielectric; the side `wo.z > 0` is outside (IOR 1), the inside has IOR `ior`.
    Dielectric { ior: f32 },
}

/// One direction drawn by [`Bsdf::sample`].
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// The sampled direction, unit length, local frame.
    pub wi: Vec3,
    /// f(wo, wi) (for delta lobes: the weight times pdf convention does not apply; see `weight`).
    /// Delta lobes report the coefficient of their Dirac, `weight·pdf/|cos θi|`, so that
    /// `weight = f·|cos θi|/pdf` holds for every sample.
    pub f: Vec3,
    /// Solid-angle pdf; for delta lobes the discrete probability of the chosen lobe.
    pub pdf: f32,
    /// f·|cos θi|/pdf — what the path throughput is multiplied by.
    pub weight: Vec3,
    /// True for a Dirac lobe: `eval`/`pdf` of this `wi` are zero, MIS must not be applied.
    pub delta: bool,
    /// True when wi is on the other side of the surface than wo (refraction).
    pub transmission: bool,
}

/// Directions closer than this (in |cos θ|) to the tangent plane carry no energy in the
/// microfacet model. Without the cut, `4·cos θo·cos θi` underflows and G/(4 cos cos) turns into
/// 0/0; the energy ignored is below 1e-6 relative.
const COS_EPSILON: f32 = 1e-6;

/// Smallest GGX alpha: below it D's peak (1/πα²) and the α² of the slope terms lose f32
/// precision, and the lobe is a mirror for every practical purpose anyway.
const MIN_ALPHA: f32 = 1e-4;

impl Bsdf {
    /// The thesis's surface kind (Table 3.1), used by light path classification.
    #[inline]
    pub fn kind(&self) -> SurfaceKind {
        match self {
            Bsdf::Diffuse { .. } => SurfaceKind::Diffuse,
            Bsdf::Conductor { .. } => SurfaceKind::Glossy,
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => SurfaceKind::Specular,
        }
    }

    /// True when every sample is a Dirac lobe (no `eval`, no MIS, no photon lookups).
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self, Bsdf::Mirror { .. } | Bsdf::Dielectric { .. })
    }

    /// f(wo, wi) without the cosine. Zero for delta BSDFs (their value is a Dirac, reachable
    /// only through `sample`) and for `wi` on the other side than `wo` of a two-sided BSDF.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> Vec3 {
        match *self {
            Bsdf::Diffuse { albedo } => {
                if same_hemisphere(wo, wi) {
                    albedo * FRAC_1_PI
                } else {
                    Vec3::ZERO
                }
            }
            Bsdf::Conductor { alpha, f0 } => match same_side_canonical(wo, wi) {
                Some((wo, wi)) => f0 * Ggx::new(alpha).reflection_f(wo, wi),
                None => Vec3::ZERO,
            },
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => Vec3::ZERO,
        }
    }

    /// Solid-angle density with which `sample` produces `wi`; zero for delta BSDFs.
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            Bsdf::Diffuse { .. } => {
                if same_hemisphere(wo, wi) {
                    wi.z.abs() * FRAC_1_PI
                } else {
                    0.0
                }
            }
            Bsdf::Conductor { alpha, .. } => match same_side_canonical(wo, wi) {
                Some((wo, wi)) => Ggx::new(alpha).reflection_pdf(wo, wi),
                None => 0.0,
            },
            Bsdf::Mirror { .. } | Bsdf::Dielectric { .. } => 0.0,
        }
    }

    /// Draws `wi` given `wo`. `u_lobe` picks between reflection and refraction (dielectric
    /// only), `u` is the 2-D sample for the direction. `None` when no direction can be produced
    /// (grazing `wo`, a microfacet reflection below the horizon): the path ends there, which is
    /// unbiased because `eval` is zero for exactly those directions.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        match *self {
            Bsdf::Diffuse { albedo } => {
                if wo.z == 0.0 {
                    return None;
                }
                let mut wi = square_to_cosine_hemisphere(u);
                if wi.z <= 0.0 {
                    // Only for u.x = 1, outside the documented [0, 1) range.
                    return None;
                }
                wi.z = wi.z.copysign(wo.z);
                Some(BsdfSample {
                    wi,
                    f: albedo * FRAC_1_PI,
                    pdf: wi.z.abs() * FRAC_1_PI,
                    weight: albedo,
                    delta: false,
                    transmission: false,
                })
            }
            Bsdf::Mirror { reflectance } => {
                let cos = wo.z.abs();
                if cos < COS_EPSILON {
                    return None;
                }
                // A single Dirac lobe chosen with certainty: pdf is the probability 1.
                Some(BsdfSample {
                    wi: Vec3::new(-wo.x, -wo.y, wo.z),
                    f: reflectance / cos,
                    pdf: 1.0,
                    weight: reflectance,
                    delta: true,
                    transmission: false,
                })
            }
            Bsdf::Conductor { alpha, f0 } => {
                let flip = wo.z < 0.0;
                let wo_c = if flip {
                    Vec3::new(wo.x, wo.y, -wo.z)
                } else {
                    wo
                };
                let s = Ggx::new(alpha).sample_reflection(wo_c, u)?;
                let wi = if flip {
                    Vec3::new(s.wi.x, s.wi.y, -s.wi.z)
                } else {
                    s.wi
                };
                Some(BsdfSample {
                    wi,
                    f: f0 * s.f,
                    pdf: s.pdf,
                    weight: f0 * s.weight,
                    delta: false,
                    transmission: false,
                })
            }
            Bsdf::Dielectric { ior } => sample_dielectric(wo, ior, u_lobe, mode),
        }
    }

    /// Albedo-like colour used for Russian roulette of photons etc.: Diffuse albedo, Mirror
    /// reflectance, Conductor f0, Dielectric 1 (glass absorbs nothing; it only splits energy).
    #[inline]
    pub fn reflectance_hint(&self) -> Vec3 {
        match *self {
            Bsdf::Diffuse { albedo } => albedo,
            Bsdf::Mirror { reflectance } => reflectance,
            Bsdf::Conductor { f0, .. } => f0,
            Bsdf::Dielectric { .. } => Vec3::ONE,
        }
    }
}

/// Strictly on the same side of the shading plane. Compares signs rather than testing
/// `wo.z·wi.z > 0`, whose product can underflow to zero for tiny but valid cosines.
#[inline]
fn same_hemisphere(wo: Vec3, wi: Vec3) -> bool {
    (wo.z > 0.0 && wi.z > 0.0) || (wo.z < 0.0 && wi.z < 0.0)
}

/// For a two-sided reflector: both directions moved to the `z > 0` side, or `None` when they
/// are on different sides or either is (almost) in the tangent plane.
#[inline]
fn same_side_canonical(wo: Vec3, wi: Vec3) -> Option<(Vec3, Vec3)> {
    if !same_hemisphere(wo, wi) || wo.z.abs() < COS_EPSILON || wi.z.abs() < COS_EPSILON {
        return None;
    }
    if wo.z > 0.0 {
        Some((wo, wi))
    } else {
        Some((Vec3::new(wo.x, wo.y, -wo.z), Vec3::new(wi.x, wi.y, -wi.z)))
    }
}

/// Unpolarised Fresnel reflectance of a smooth interface.
///
/// `eta` is the IOR of the side the normal points *into* (below, "inside") over that of the side
/// it points out of: for glass in air, 1.5. `cos_theta_i` is measured against the normal, so a
/// negative value means the light arrives from inside; the roles of the media swap (η → 1/η).
/// Past the critical angle the light is totally internally reflected and the result is 1.
#[inline]
pub fn fresnel_dielectric(cos_theta_i: f32, eta: f32) -> f32 {
    let mut cos_i = cos_theta_i.clamp(-1.0, 1.0);
    let mut eta = eta;
    if cos_i < 0.0 {
        cos_i = -cos_i;
        eta = 1.0 / eta;
    }
    // Snell: sin θt = sin θi / η.
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let r_p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (r_s * r_s + r_p * r_p)
}

/// Smooth dielectric: one Dirac lobe for reflection, one for refraction, chosen with
/// probabilities F and 1 − F so that the Fresnel factor cancels out of the weight.
#[inline]
fn sample_dielectric(wo: Vec3, ior: f32, u_lobe: f32, mode: TransportMode) -> Option<BsdfSample> {
    let cos_o = wo.z;
    if cos_o.abs() < COS_EPSILON || ior.is_nan() || ior <= 0.0 {
        return None;
    }
    let f = fresnel_dielectric(cos_o, ior);
    if f >= 1.0 || u_lobe < f {
        // pdf = F, f = F/|cos|, weight = f·|cos|/pdf = 1.
        return Some(BsdfSample {
            wi: Vec3::new(-wo.x, -wo.y, wo.z),
            f: Vec3::splat(f / cos_o.abs()),
            pdf: f,
            weight: Vec3::ONE,
            delta: true,
            transmission: false,
        });
    }
    // η: IOR of the side wi goes to over the side wo is on.
    let eta = if cos_o > 0.0 { ior } else { 1.0 / ior };
    let sin2_t = (1.0 - cos_o * cos_o).max(0.0) / (eta * eta);
    let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
    if cos_t < COS_EPSILON {
        return None;
    }
    // Tangential part shrinks by 1/η (Snell), normal part points through the surface.
    let wi = Vec3::new(-wo.x / eta, -wo.y / eta, -cos_t.copysign(cos_o));
    let t = 1.0 - f;
    // Radiance is compressed by (η_wo/η_wi)² = 1/η² when light crosses from wi's side to wo's;
    // importance (photon power) is not.
    let scale = match mode {
        TransportMode::Radiance => 1.0 / (eta * eta),
        TransportMode::Importance => 1.0,
    };
    Some(BsdfSample {
        wi,
        f: Vec3::splat(t * scale / cos_t),
        pdf: t,
        weight: Vec3::splat(scale),
        delta: true,
        transmission: true,
    })
}

/// Isotropic Trowbridge-Reitz (GGX) microfacet distribution with the height-correlated Smith
/// masking-shadowing function G2 = 1 / (1 + Λ(wo) + Λ(wi)) (Heitz 2014, "Understanding the
/// Masking-Shadowing Function"). Height-correlated rather than separable because a facet masked
/// from wo tends to be shadowed from wi too (both happen in valleys); the separable form
/// G1·G1 counts that twice and darkens rough metals.
///
/// All directions here are in the canonical upper hemisphere (`z > 0`).
#[derive(Clone, Copy, Debug)]
struct Ggx {
    alpha: f32,
}

/// What [`Ggx::sample_reflection`] returns (without the Fresnel factor).
struct GgxSample {
    wi: Vec3,
    f: f32,
    pdf: f32,
    weight: f32,
}

impl Ggx {
    #[inline]
    fn new(alpha: f32) -> Self {
        // `max` also maps NaN to the minimum.
        Self {
            alpha: alpha.max(MIN_ALPHA),
        }
    }

    /// Normal distribution D(m) = 1 / (π α² ((m_x² + m_y²)/α² + m_z²)²), for m with m_z > 0.
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        let a2 = self.alpha * self.alpha;
        let k = (m.x * m.x + m.y * m.y) / a2 + m.z * m.z;
        1.0 / (PI * a2 * k * k)
    }

    /// √(1 + α² tan²θ) = 1 + 2Λ(w). Working with this instead of Λ keeps G1 and G2 finite when
    /// tan θ is huge: Λ's own closed form would give ∞/∞ there.
    #[inline]
    fn lambda_root(&self, w: Vec3) -> f32 {
        let z2 = w.z * w.z;
        let t2 = (w.x * w.x + w.y * w.y) / z2;
        (1.0 + self.alpha * self.alpha * t2).sqrt()
    }

    /// Smith masking G1(w) = 1 / (1 + Λ(w)) = 2 / (1 + √(1 + α² tan²θ)).
    #[inline]
    fn g1(&self, w: Vec3) -> f32 {
        2.0 / (1.0 + self.lambda_root(w))
    }

    /// Height-correlated G2 = 1 / (1 + Λo + Λi) = 2 / (√(..o) + √(..i)).
    #[inline]
    fn g2(&self, wo: Vec3, wi: Vec3) -> f32 {
        2.0 / (self.lambda_root(wo) + self.lambda_root(wi))
    }

    /// f = D(h)·G2 / (4 cos θo cos θi) (F applied by the caller).
    #[inline]
    fn reflection_f(&self, wo: Vec3, wi: Vec3) -> f32 {
        let Some(h) = (wo + wi).try_normalize() else {
            return 0.0;
        };
        let v = self.d(h) * self.g2(wo, wi) / (4.0 * wo.z * wi.z);
        if v.is_finite() { v } else { 0.0 }
    }

    /// pdf of visible-normal sampling mapped through reflection:
    /// D_wo(h)/(4 |wo·h|) with D_wo(h) = G1(wo)·max(0, wo·h)·D(h)/cos θo, i.e.
    /// G1(wo)·D(h)/(4 cos θo).
    #[inline]
    fn reflection_pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        let Some(h) = (wo + wi).try_normalize() else {
            return 0.0;
        };
        if wo.dot(h) <= 0.0 {
            return 0.0;
        }
        let v = self.g1(wo) * self.d(h) / (4.0 * wo.z);
        if v.is_finite() { v } else { 0.0 }
    }

    /// Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4)): stretch the
    /// view direction so the rough surface becomes the unit hemisphere, sample the projected
    /// area of that hemisphere as seen from the view direction, unstretch. Only facets wo can
    /// see are drawn, in proportion to their projected area, so the weight F·G2/G1(wo) is
    /// bounded by F and varies far less than with plain D(m)·cos θm sampling.
    #[inline]
    fn sample_reflection(&self, wo: Vec3, u: Vec2) -> Option<GgxSample> {
        if wo.z < COS_EPSILON {
            return None;
        }
        let a = self.alpha;
        // View direction in the stretched configuration (α = 1).
        let v = Vec3::new(a * wo.x, a * wo.y, wo.z).normalize();
        // Basis around v; at normal incidence any tangent will do.
        let len2 = v.x * v.x + v.y * v.y;
        let t1 = if len2 > 0.0 {
            Vec3::new(-v.y, v.x, 0.0) / len2.sqrt()
        } else {
            Vec3::X
        };
        let t2 = v.cross(t1);
        // A uniform point on the unit disk...
        let r = u.x.sqrt();
        let (sin_phi, cos_phi) = (std::f32::consts::TAU * u.y).sin_cos();
        let p1 = r * cos_phi;
        let mut p2 = r * sin_phi;
        // ...squeezed onto the visible part of the projected hemisphere: of the disk seen from
        // v, the half facing v is a full half-disk, the far half is foreshortened by v.z.
        let s = 0.5 * (1.0 + v.z);
        p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
        // Lift onto the hemisphere, then unstretch the normal.
        let lift = (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
        let nh = t1 * p1 + t2 * p2 + v * lift;
        let m = Vec3::new(a * nh.x, a * nh.y, nh.z.max(0.0)).try_normalize()?;

        let wo_m = wo.dot(m);
        if wo_m <= 0.0 {
            return None;
        }
        let wi = 2.0 * wo_m * m - wo;
        if wi.z < COS_EPSILON {
            // Reflected below the horizon: the facet is visible but the light path is shadowed.
            return None;
        }
        let d = self.d(m);
        let g1 = self.g1(wo);
        let g2 = self.g2(wo, wi);
        let pdf = g1 * d / (4.0 * wo.z);
        let f = d * g2 / (4.0 * wo.z * wi.z);
        // f·cos θi/pdf simplifies to G2/G1: no D, no cosines, no 1/(4 cos) to blow up.
        let weight = g2 / g1;
        (pdf > 0.0 && pdf.is_finite() && f.is_finite() && weight.is_finite()).then_some(GgxSample {
            wi,
            f,
            pdf,
            weight,
        })
    }
}
