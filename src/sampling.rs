//! TEMPORARY minimal sampling (replaced by the sampling work).
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

pub fn hash4(a: u32, b: u32, c: u32, seed: u64) -> u32 {
    let mut h = (seed ^ 0x9E37_79B9_7F4A_7C15)
        .wrapping_add((a as u64) << 32 | b as u64)
        .wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= (c as u64).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    h = h.wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^= h >> 32;
    h as u32
}
pub struct SampleRng { stream: u32, sample: u32, seed: u64, dim: u32 }
impl SampleRng {
    pub fn new(stream: u32, sample_index: u32, seed: u64) -> Self { Self { stream, sample: sample_index, seed, dim: 0 } }
    #[inline]
    pub fn next_f32(&mut self) -> f32 { let h = hash4(self.stream, self.sample, self.dim, self.seed); self.dim += 1; (h >> 8) as f32 * (1.0 / 16_777_216.0) }
    #[inline]
    pub fn next_2d(&mut self) -> Vec2 { Vec2::new(self.next_f32(), self.next_f32()) }
    pub fn dimension(&self) -> u32 { self.dim }
}
#[derive(Clone, Copy, Debug)]
pub struct Frame { pub t: Vec3, pub b: Vec3, pub n: Vec3 }
impl Frame {
    pub fn from_normal(n: Vec3) -> Self {
        let s = 1.0f32.copysign(n.z);
        let a = -1.0 / (s + n.z);
        let b = n.x * n.y * a;
        Self { t: Vec3::new(1.0 + s * n.x * n.x * a, s * b, -s * n.x), b: Vec3::new(b, s + n.y * n.y * a, -n.y), n }
    }
    #[inline] pub fn to_local(&self, v: Vec3) -> Vec3 { Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n)) }
    #[inline] pub fn to_world(&self, v: Vec3) -> Vec3 { self.t * v.x + self.b * v.y + self.n * v.z }
}
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let r = u.x.sqrt(); let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u.x).max(0.0).sqrt())
}
pub fn cosine_hemisphere_pdf(c: f32) -> f32 { c.max(0.0) / PI }
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x; let r = (1.0 - z * z).max(0.0).sqrt(); let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}
pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);
pub fn square_to_uniform_triangle(u: Vec2) -> Vec2 { let s = u.x.sqrt(); Vec2::new(1.0 - s, u.y * s) }
pub fn power_heuristic(f: f32, g: f32) -> f32 { let (f2, g2) = (f * f, g * g); if f2.is_infinite() { 1.0 } else if f2 + g2 == 0.0 { 0.0 } else { f2 / (f2 + g2) } }
pub struct Distribution1D { cdf: Vec<f32>, w: Vec<f32>, total: f32 }
impl Distribution1D {
    pub fn new(weights: &[f32]) -> Option<Self> {
        let mut cdf = Vec::with_capacity(weights.len()); let mut acc = 0.0f64;
        for &w in weights { acc += if w.is_finite() && w > 0.0 { w as f64 } else { 0.0 }; cdf.push(acc as f32); }
        if acc <= 0.0 { return None; }
        let total = acc as f32;
        Some(Self { cdf: cdf.iter().map(|c| c / total).collect(), w: weights.iter().map(|&w| if w.is_finite() && w > 0.0 { w / total } else { 0.0 }).collect(), total })
    }
    pub fn sample(&self, u: f32) -> (usize, f32, f32) {
        let mut i = self.cdf.partition_point(|&c| c <= u).min(self.cdf.len() - 1);
        while self.w[i] == 0.0 && i > 0 { i -= 1; }
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        (i, self.w[i], ((u - lo) / self.w[i]).clamp(0.0, 0.999_999_94))
    }
    pub fn pmf(&self, i: usize) -> f32 { self.w[i] }
    pub fn len(&self) -> usize { self.w.len() }
    pub fn is_empty(&self) -> bool { self.w.is_empty() }
    pub fn total(&self) -> f32 { self.total }
}
