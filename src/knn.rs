//! Fixed-radius neighbour search over points stored in spatial (Morton) order.
//!
//! The points are cut into blocks of [`BLOCK`] consecutive points; a complete binary tree of
//! axis-aligned boxes sits over the blocks (node `i` has children `2i`, `2i + 1`, the blocks
//! are the nodes `leaves..2·leaves`). Because the points follow a space-filling curve, a
//! block is a small patch of surface and the boxes are tight; the tree costs one build pass
//! and no pointers. A query walks the tree depth first, left child first, so the points it
//! reports come in ascending slot order whatever the radius: callers that keep a subset of
//! them sum in an order that does not depend on how large a radius they tried first.
//!
//! Positions are kept as three coordinate arrays padded to whole blocks (with NaN, which no
//! distance test accepts), so the scan of a block is one fixed-length loop over contiguous
//! floats that the compiler vectorises, and a query allocates nothing.

use glam::Vec3;

/// Points per block (leaf).
pub const BLOCK: usize = 16;

/// The tree over points in a caller-given order (slot `s` = the `s`-th point given).
#[derive(Clone, Debug, Default)]
pub struct BlockTree {
    /// Number of points.
    n: usize,
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// Node boxes, index 1-based (`lo[0]`/`hi[0]` unused).
    lo: Vec<Vec3>,
    hi: Vec<Vec3>,
    /// Number of leaves, a power of two (blocks beyond the points are empty boxes).
    leaves: usize,
}

impl BlockTree {
    pub fn new(points: &[Vec3]) -> Self {
        let blocks = points.len().div_ceil(BLOCK).max(1);
        let leaves = blocks.next_power_of_two();
        let mut lo = vec![Vec3::splat(f32::INFINITY); 2 * leaves];
        let mut hi = vec![Vec3::splat(f32::NEG_INFINITY); 2 * leaves];
        for (b, chunk) in points.chunks(BLOCK).enumerate() {
            let (l, h) = chunk
                .iter()
                .fold((lo[0], hi[0]), |(l, h), &p| (l.min(p), h.max(p)));
            lo[leaves + b] = l;
            hi[leaves + b] = h;
        }
        for i in (1..leaves).rev() {
            lo[i] = lo[2 * i].min(lo[2 * i + 1]);
            hi[i] = hi[2 * i].max(hi[2 * i + 1]);
        }
        let padded = |f: fn(&Vec3) -> f32| -> Vec<f32> {
            let mut v: Vec<f32> = points.iter().map(f).collect();
            v.resize(blocks * BLOCK, f32::NAN);
            v
        };
        Self {
            n: points.len(),
            x: padded(|p| p.x),
            y: padded(|p| p.y),
            z: padded(|p| p.z),
            lo,
            hi,
            leaves,
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Calls `hit(slot, squared distance)` for every point within squared distance `r2` of
    /// `p` (the boundary included), in ascending slot order.
    #[inline]
    pub fn within(&self, p: Vec3, r2: f32, mut hit: impl FnMut(u32, f32)) {
        if self.is_empty() || r2.is_nan() || r2 < 0.0 {
            return;
        }
        // Depth is log2(leaves) ≤ 32, and at most one sibling per level waits on the stack.
        let mut stack = [0u32; 64];
        let mut top = 1;
        stack[0] = 1;
        while top > 0 {
            top -= 1;
            let node = stack[top] as usize;
            let d = (self.lo[node] - p).max(p - self.hi[node]).max(Vec3::ZERO);
            if d.length_squared() > r2 {
                continue;
            }
            if node < self.leaves {
                stack[top] = (2 * node + 1) as u32;
                stack[top + 1] = (2 * node) as u32;
                top += 2;
                continue;
            }
            let start = (node - self.leaves) * BLOCK;
            let Some(((xs, ys), zs)) = self
                .x
                .get(start..start + BLOCK)
                .zip(self.y.get(start..start + BLOCK))
                .zip(self.z.get(start..start + BLOCK))
            else {
                continue; // an empty block past the points (its box is empty, never reached)
            };
            let mut d2 = [0.0f32; BLOCK];
            for i in 0..BLOCK {
                let (dx, dy, dz) = (xs[i] - p.x, ys[i] - p.y, zs[i] - p.z);
                d2[i] = dx * dx + dy * dy + dz * dz;
            }
            for (i, &d) in d2.iter().enumerate() {
                if d <= r2 {
                    hit((start + i) as u32, d);
                }
            }
        }
    }

    /// Bytes held.
    pub fn memory(&self) -> usize {
        (self.x.capacity() + self.y.capacity() + self.z.capacity()) * 4
            + (self.lo.capacity() + self.hi.capacity()) * std::mem::size_of::<Vec3>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{hash4, unit_f32};

    fn noise(i: u32, j: u32) -> f32 {
        unit_f32(hash4(i, j, 5, 9))
    }

    /// Every point within the radius, each once, in ascending slot order, against a scan;
    /// for clustered points (a plane and a sphere, as photons lie on surfaces) and for sizes
    /// that leave the last block part-full.
    #[test]
    fn within_matches_a_linear_scan() {
        for n in [0usize, 1, 15, 16, 17, 1000, 4099] {
            let points: Vec<Vec3> = (0..n as u32)
                .map(|i| {
                    if i % 3 == 0 {
                        Vec3::new(noise(i, 0), 0.0, noise(i, 1))
                    } else {
                        let (a, b) = (noise(i, 2) * std::f32::consts::TAU, noise(i, 3) * 2.0 - 1.0);
                        let s = (1.0 - b * b).sqrt();
                        Vec3::new(
                            0.5 + 0.3 * s * a.cos(),
                            0.4 + 0.3 * b,
                            0.5 + 0.3 * s * a.sin(),
                        )
                    }
                })
                .collect();
            let tree = BlockTree::new(&points);
            for q in 0..50u32 {
                let p = Vec3::new(noise(q, 7), noise(q, 8) * 0.8, noise(q, 9));
                let r2 = [0.0, 1e-3, 0.01, 0.1, 10.0][q as usize % 5];
                let mut got = Vec::new();
                tree.within(p, r2, |s, d2| got.push((s, d2)));
                let want: Vec<(u32, f32)> = points
                    .iter()
                    .enumerate()
                    .map(|(s, &x)| {
                        let d = x - p;
                        (s as u32, d.x * d.x + d.y * d.y + d.z * d.z)
                    })
                    .filter(|&(_, d2)| d2 <= r2)
                    .collect();
                assert_eq!(got, want, "n {n}, query {q}");
            }
        }
    }

    #[test]
    fn bad_radii_find_nothing() {
        let tree = BlockTree::new(&[Vec3::ZERO, Vec3::ONE]);
        for r2 in [f32::NAN, -1.0] {
            let mut n = 0;
            tree.within(Vec3::ZERO, r2, |_, _| n += 1);
            assert_eq!(n, 0);
        }
        let mut n = 0;
        tree.within(Vec3::ZERO, f32::INFINITY, |_, _| n += 1);
        assert_eq!(n, 2);
    }
}
