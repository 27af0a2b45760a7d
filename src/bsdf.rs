//! BSDFs of the material contract (SPEC §1). INTERFACE ONLY — implemented by the BSDF work.
//!
//! All directions are in the local shading frame (z = shading normal) and point away from the
//! surface: `wo` towards where the path came from (the camera side for eye paths), `wi` the other
//! direction. `eval` returns f (no cosine); `sample` returns `weight = f·|cos θi| / pdf`.

use glam::{Vec2, Vec3};

use crate::scene::SurfaceKind;

/// Which quantity a path carries through the BSDF (matters only for refraction's 1/η² scaling).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransportMode {
    /// Eye paths carrying radiance.
    Radiance,
    /// Light paths (photons) carrying importance / power.
    Importance,
}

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

#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f(wo, wi) (for delta lobes: the weight times pdf convention does not apply; see `weight`).
    pub f: Vec3,
    /// Solid-angle pdf; for delta lobes the discrete probability of the chosen lobe.
    pub pdf: f32,
    /// f·|cos θi|/pdf — what the path throughput is multiplied by.
    pub weight: Vec3,
    pub delta: bool,
    /// True when wi is on the other side of the surface than wo (refraction).
    pub transmission: bool,
}

// TEMPORARY minimal implementation (replaced by the BSDF work).
use crate::sampling::{cosine_hemisphere_pdf, square_to_cosine_hemisphere};
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let (cos_i, eta) = if cos_i < 0.0 { (-cos_i, 1.0 / eta) } else { (cos_i, eta) };
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 { return 1.0; }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}
impl Bsdf {
    pub fn kind(&self) -> SurfaceKind { match self { Bsdf::Diffuse{..} => SurfaceKind::Diffuse, Bsdf::Conductor{..} => SurfaceKind::Glossy, _ => SurfaceKind::Specular } }
    pub fn is_delta(&self) -> bool { matches!(self, Bsdf::Mirror{..} | Bsdf::Dielectric{..}) }
    pub fn reflectance_hint(&self) -> Vec3 { match *self { Bsdf::Diffuse{albedo} => albedo, Bsdf::Mirror{reflectance} => reflectance, Bsdf::Conductor{f0, ..} => f0, Bsdf::Dielectric{..} => Vec3::ONE } }
    pub fn eval(&self, wo: Vec3, wi: Vec3, _mode: TransportMode) -> Vec3 {
        match *self { Bsdf::Diffuse{albedo} | Bsdf::Conductor{f0: albedo, ..} => if wo.z * wi.z > 0.0 { albedo / std::f32::consts::PI } else { Vec3::ZERO }, _ => Vec3::ZERO }
    }
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 { match self { Bsdf::Diffuse{..} | Bsdf::Conductor{..} => if wo.z * wi.z > 0.0 { cosine_hemisphere_pdf(wi.z.abs()) } else { 0.0 }, _ => 0.0 } }
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: Vec2, mode: TransportMode) -> Option<BsdfSample> {
        match *self {
            Bsdf::Diffuse{albedo} | Bsdf::Conductor{f0: albedo, ..} => { let mut wi = square_to_cosine_hemisphere(u); if wo.z < 0.0 { wi.z = -wi.z; } let pdf = cosine_hemisphere_pdf(wi.z.abs()); if pdf <= 0.0 { return None; } Some(BsdfSample{ wi, f: albedo / std::f32::consts::PI, pdf, weight: albedo, delta: false, transmission: false }) }
            Bsdf::Mirror{reflectance} => Some(BsdfSample{ wi: Vec3::new(-wo.x, -wo.y, wo.z), f: reflectance, pdf: 1.0, weight: reflectance, delta: true, transmission: false }),
            Bsdf::Dielectric{ior} => {
                let f = fresnel_dielectric(wo.z, ior);
                if u_lobe < f { return Some(BsdfSample{ wi: Vec3::new(-wo.x, -wo.y, wo.z), f: Vec3::ONE, pdf: f, weight: Vec3::ONE, delta: true, transmission: false }); }
                let eta = if wo.z > 0.0 { ior } else { 1.0 / ior };
                let cos_i = wo.z.abs(); let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta); let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
                let wi = Vec3::new(-wo.x / eta, -wo.y / eta, -cos_t.copysign(wo.z));
                let s = if mode == TransportMode::Radiance { 1.0 / (eta * eta) } else { 1.0 };
                Some(BsdfSample{ wi, f: Vec3::splat(s), pdf: 1.0 - f, weight: Vec3::splat(s), delta: true, transmission: true })
            }
        }
    }
}
