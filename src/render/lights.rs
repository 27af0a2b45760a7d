//! Light sampling: area emitters (by area) and point lights, chosen by emitted power.

use glam::{Vec2, Vec3};

use crate::{
    render::sampling::{Distribution1D, square_to_uniform_triangle},
    scene::Scene,
};

/// One entry of the light distribution.
#[derive(Clone, Copy, Debug)]
pub enum LightRef {
    /// An emissive triangle (scene triangle id).
    Triangle(u32),
    /// A point light (index into `scene.point_lights`).
    Point(u32),
}

/// A light sample as seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the reference point towards the light.
    pub wi: Vec3,
    /// Distance to the sampled point.
    pub distance: f32,
    /// Point on the light (for shadow rays and photon emission).
    pub point: Vec3,
    /// Geometric normal at the light point (zero for point lights).
    pub normal: Vec3,
    /// Incident radiance (area) or intensity / d² (point) arriving along `-wi`.
    pub li: Vec3,
    /// Solid-angle pdf at the reference point (area lights) or discrete pmf (point lights).
    pub pdf: f32,
    pub delta: bool,
    /// Light id of the sampled light ([`Lights::light_id`]), for light path classification.
    pub light: u32,
}

/// All emitters of a scene and the distribution used to pick one.
pub struct Lights {
    entries: Vec<LightRef>,
    /// Picks an entry proportionally to its emitted power (mean over RGB).
    distribution: Option<Distribution1D>,
    /// Index into `entries` of each scene triangle that emits, `u32::MAX` otherwise.
    triangle_entry: Vec<u32>,
    /// Emitted power per entry, RGB (W).
    powers: Vec<Vec3>,
    /// The light id of each entry, as light path types name it (`L1`): see [`Lights::light_id`].
    light_ids: Vec<u32>,
}

/// Area of triangle `[a, b, c]`.
#[inline]
pub fn triangle_area(t: [Vec3; 3]) -> f32 {
    0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length()
}

impl Lights {
    pub fn new(scene: &Scene) -> Self {
        let mut entries = Vec::new();
        let mut powers = Vec::new();
        let mut light_ids = Vec::new();
        let mut triangle_entry = vec![u32::MAX; scene.triangle_count()];
        // Emissive objects are lights 0, 1, … in object order; point lights follow.
        let mut object_light = vec![u32::MAX; scene.objects.len()];
        let mut next_id = 0u32;
        for (o, object) in scene.objects.iter().enumerate() {
            if scene.materials[object.material as usize].is_emitter() {
                object_light[o] = next_id;
                next_id += 1;
            }
        }
        for (i, entry) in triangle_entry.iter_mut().enumerate() {
            let m = scene.triangle_material(i);
            if m.is_emitter() {
                light_ids.push(object_light[scene.triangle_object[i] as usize]);
                // A one-sided Lambertian emitter of radiance L and area A emits Φ = π·L·A.
                let power = m.emission * (std::f32::consts::PI * triangle_area(scene.triangle(i)));
                *entry = entries.len() as u32;
                entries.push(LightRef::Triangle(i as u32));
                powers.push(power);
            }
        }
        for (i, l) in scene.point_lights.iter().enumerate() {
            entries.push(LightRef::Point(i as u32));
            powers.push(l.intensity * (4.0 * std::f32::consts::PI));
            light_ids.push(next_id + i as u32);
        }
        let weights: Vec<f32> = powers.iter().map(|p| p.element_sum() / 3.0).collect();
        let distribution = Distribution1D::new(&weights);
        Self {
            entries,
            distribution,
            triangle_entry,
            powers,
            light_ids,
        }
    }

    /// The id light path types use for entry `i` (`L<id>`): emissive objects are numbered 0, 1,
    /// … in object order, point lights follow in file order. All triangles of one emissive object
    /// share its id.
    #[inline]
    pub fn light_id(&self, i: usize) -> u32 {
        self.light_ids[i]
    }

    /// The light id of emissive triangle `triangle` (`u32::MAX` if it does not emit).
    #[inline]
    pub fn triangle_light_id(&self, triangle: u32) -> u32 {
        match self.triangle_entry[triangle as usize] {
            u32::MAX => u32::MAX,
            e => self.light_ids[e as usize],
        }
    }

    /// True when the scene has no light with positive power.
    pub fn is_empty(&self) -> bool {
        self.distribution.is_none()
    }

    pub fn entries(&self) -> &[LightRef] {
        &self.entries
    }

    /// Emitted power of entry `i` (RGB, W).
    pub fn power(&self, i: usize) -> Vec3 {
        self.powers[i]
    }

    /// Total emitted power (RGB, W).
    pub fn total_power(&self) -> Vec3 {
        self.powers.iter().copied().sum()
    }

    /// Picks an entry by power: `(entry index, pmf, remapped u)`.
    #[inline]
    pub fn pick(&self, u: f32) -> Option<(usize, f32, f32)> {
        self.distribution.as_ref().map(|d| d.sample(u))
    }

    /// Probability that `pick` chooses emissive triangle `triangle`.
    #[inline]
    pub fn triangle_pmf(&self, triangle: u32) -> f32 {
        let e = self.triangle_entry[triangle as usize];
        match (&self.distribution, e) {
            (Some(d), e) if e != u32::MAX => d.pmf(e as usize),
            _ => 0.0,
        }
    }

    /// Samples a light for next-event estimation from the point `p`.
    #[inline]
    pub fn sample(&self, scene: &Scene, p: Vec3, u_pick: f32, u: Vec2) -> Option<LightSample> {
        let (entry, pmf, _) = self.pick(u_pick)?;
        match self.entries[entry] {
            LightRef::Point(i) => {
                let l = &scene.point_lights[i as usize];
                let d = l.position - p;
                let dist2 = d.length_squared();
                if dist2 <= 0.0 {
                    return None;
                }
                let distance = dist2.sqrt();
                Some(LightSample {
                    wi: d / distance,
                    distance,
                    point: l.position,
                    normal: Vec3::ZERO,
                    li: l.intensity / dist2,
                    pdf: pmf,
                    delta: true,
                    light: self.light_ids[entry],
                })
            }
            LightRef::Triangle(t) => {
                let tri = scene.triangle(t as usize);
                let b = square_to_uniform_triangle(u);
                let q = tri[0] * (1.0 - b.x - b.y) + tri[1] * b.x + tri[2] * b.y;
                let cross = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                let area = 0.5 * cross.length();
                let n = cross.normalize_or_zero();
                let d = q - p;
                let dist2 = d.length_squared();
                let distance = dist2.sqrt();
                if distance <= 0.0 || area <= 0.0 {
                    return None;
                }
                let wi = d / distance;
                // One-sided: only the front face emits.
                let cos_l = -n.dot(wi);
                if cos_l <= 0.0 {
                    return None;
                }
                let pdf = pmf * dist2 / (cos_l * area);
                let li = scene.triangle_material(t as usize).emission;
                Some(LightSample {
                    wi,
                    distance,
                    point: q,
                    normal: n,
                    li,
                    pdf,
                    delta: false,
                    light: self.light_ids[entry],
                })
            }
        }
    }

    /// Solid-angle pdf with which `sample` from `p` would have produced the point `q` (normal
    /// `n`, front face) on emissive triangle `triangle` — for MIS when a BSDF-sampled ray hits it.
    #[inline]
    pub fn pdf_triangle(&self, scene: &Scene, triangle: u32, p: Vec3, q: Vec3, n: Vec3) -> f32 {
        let pmf = self.triangle_pmf(triangle);
        if pmf == 0.0 {
            return 0.0;
        }
        let d = q - p;
        let dist2 = d.length_squared();
        let cos_l = -n.dot(d) / dist2.sqrt();
        if cos_l <= 0.0 {
            return 0.0;
        }
        pmf * dist2 / (cos_l * triangle_area(scene.triangle(triangle as usize)))
    }
}
