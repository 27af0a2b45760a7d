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
//! A block's coordinates are one cache-line-aligned record (x, y, z arrays of [`BLOCK`],
//! padded with NaN, which no distance test accepts), so the scan of a block is one
//! fixed-length loop the compiler vectorises over three adjacent cache lines; sibling boxes
//! share a line and are tested together. A query allocates nothing.
//!
//! The same points also go into kiddo's kd-trees ([`KdTree`], [`FlatKdTree`]) for the
//! side-by-side benchmark that keeps this tree (BENCHMARKS.md).

use glam::Vec3;

/// Points per block (leaf); at most 32, the bits of the scan's hit mask.
pub const BLOCK: usize = 32;
const _: () = assert!(BLOCK <= 32);

/// The coordinates of one block's points, one cache-line-aligned record (three lines).
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Block {
    x: [f32; BLOCK],
    y: [f32; BLOCK],
    z: [f32; BLOCK],
}

/// A node's box; two siblings (`2i`, `2i + 1`) share one cache line.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct NodeBox {
    lo: Vec3,
    hi: Vec3,
}

impl NodeBox {
    const EMPTY: NodeBox = NodeBox {
        lo: Vec3::splat(f32::INFINITY),
        hi: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Squared distance from `p` to the box (infinite for an empty box).
    #[inline]
    fn dist2(&self, p: Vec3) -> f32 {
        (self.lo - p)
            .max(p - self.hi)
            .max(Vec3::ZERO)
            .length_squared()
    }
}

/// The tree over points in a caller-given order (slot `s` = the `s`-th point given).
#[derive(Clone, Debug, Default)]
pub struct BlockTree {
    /// Number of points.
    n: usize,
    /// The points, [`BLOCK`] per block, the last block padded with NaN.
    blocks: Vec<Block>,
    /// Node boxes, index 1-based (`nodes[0]` unused).
    nodes: Vec<NodeBox>,
    /// Number of leaves, a power of two (blocks beyond the points are empty boxes).
    leaves: usize,
}

impl BlockTree {
    pub fn new(points: &[Vec3]) -> Self {
        let leaves = points.len().div_ceil(BLOCK).max(1).next_power_of_two();
        let mut nodes = vec![NodeBox::EMPTY; 2 * leaves];
        let mut blocks = Vec::with_capacity(points.len().div_ceil(BLOCK));
        for (b, chunk) in points.chunks(BLOCK).enumerate() {
            let mut block = Block {
                x: [f32::NAN; BLOCK],
                y: [f32::NAN; BLOCK],
                z: [f32::NAN; BLOCK],
            };
            let mut bx = NodeBox::EMPTY;
            for (i, &p) in chunk.iter().enumerate() {
                (block.x[i], block.y[i], block.z[i]) = (p.x, p.y, p.z);
                bx.lo = bx.lo.min(p);
                bx.hi = bx.hi.max(p);
            }
            blocks.push(block);
            nodes[leaves + b] = bx;
        }
        for i in (1..leaves).rev() {
            let (l, r) = (nodes[2 * i], nodes[2 * i + 1]);
            nodes[i] = NodeBox {
                lo: l.lo.min(r.lo),
                hi: l.hi.max(r.hi),
            };
        }
        Self {
            n: points.len(),
            blocks,
            nodes,
            leaves,
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Appends `make(slot, squared distance)` to `out` for every point within squared distance
    /// `r2` of `p` (the boundary included), in ascending slot order.
    ///
    /// A block's points are written without branching on the test (every point is written at
    /// the end of `out`, which grows only past those that pass): which of a block's points lie
    /// in the ball is close to random, and a branch per point would be mispredicted half the
    /// time.
    #[inline]
    pub fn within<T: Copy>(
        &self,
        p: Vec3,
        r2: f32,
        out: &mut Vec<T>,
        make: impl Fn(u32, f32) -> T,
    ) {
        if self.is_empty() || r2.is_nan() || r2 < 0.0 || self.nodes[1].dist2(p) > r2 {
            return;
        }
        // Nodes on the stack overlap the ball. Depth is log2(leaves) ≤ 32, and at most one
        // sibling per level waits.
        let mut stack = [0u32; 64];
        let mut top = 1;
        stack[0] = 1;
        while top > 0 {
            top -= 1;
            let node = stack[top] as usize;
            if node < self.leaves {
                // Both children's boxes are in one cache line: test them here, push the right
                // one first so the left one's points come first.
                let (l, r) = (2 * node, 2 * node + 1);
                if self.nodes[r].dist2(p) <= r2 {
                    stack[top] = r as u32;
                    top += 1;
                }
                if self.nodes[l].dist2(p) <= r2 {
                    stack[top] = l as u32;
                    top += 1;
                }
                continue;
            }
            let b = node - self.leaves;
            let Some(block) = self.blocks.get(b) else {
                continue; // an empty leaf past the points (its box is empty, never pushed)
            };
            let mut d2 = [0.0f32; BLOCK];
            for (i, d) in d2.iter_mut().enumerate() {
                let (dx, dy, dz) = (block.x[i] - p.x, block.y[i] - p.y, block.z[i] - p.z);
                *d = dx * dx + dy * dy + dz * dz;
            }
            // One bit per point inside (the compare vectorises), then only the points
            // inside are visited, lowest slot first.
            let mut inside = 0u32;
            for (i, &d) in d2.iter().enumerate() {
                inside |= u32::from(d <= r2) << i;
            }
            out.reserve(BLOCK);
            while inside != 0 {
                let i = inside.trailing_zeros() as usize;
                inside &= inside - 1;
                out.push(make((b * BLOCK + i) as u32, d2[i]));
            }
        }
    }
}

/// The same points in a kiddo kd-tree (items = slots), for the side-by-side query benchmark
/// (`cargo bench --bench knn`, [`crate::evaluation::knn`]) and its tests. The photon search
/// stays on [`BlockTree`]: on every query of the four scenes' full estimates it measured 1.52×
/// faster than the fastest kiddo configuration found and 1.66× faster than kiddo's recommended
/// one, both through kiddo's streaming fixed-radius search under the same guided k-nearest
/// selection (BENCHMARKS.md). Two configurations are kept: [`KdTree`], kiddo's
/// [`ImmutableKdTree`](kiddo::ImmutableKdTree) (Eytzinger stems, arena leaves of 32), and
/// [`FlatKdTree`] (flat leaves of 128), the fastest on these queries.
macro_rules! kiddo_tree {
    ($(#[$doc:meta])* $name:ident, $tree:ty) => {
        $(#[$doc])*
        pub struct $name {
            tree: Option<$tree>,
        }

        impl $name {
            pub fn new(points: &[Vec3]) -> Self {
                let coords: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
                let tree = (!coords.is_empty()).then(|| {
                    <$tree>::new_from_slice(&coords)
                        .expect("slots of fewer than 2^32 points fit in u32")
                });
                Self { tree }
            }

            pub fn len(&self) -> usize {
                self.tree.as_ref().map_or(0, |t| t.size())
            }

            pub fn is_empty(&self) -> bool {
                self.len() == 0
            }

            /// Appends `make(slot, squared distance)` to `out` for the (at most) `n` points
            /// nearest to `p` within squared distance `r2` (the boundary included), nearest
            /// first: kiddo's `nearest_n(n).within(r2)` (it returns a `Vec` of at most `n`, its
            /// one allocation). Among points at equal distance the order, and which of them
            /// make the cut at the n-th, are kiddo's.
            #[inline]
            pub fn nearest_n_within<T>(
                &self,
                p: Vec3,
                n: usize,
                r2: f32,
                out: &mut Vec<T>,
                make: impl Fn(u32, f32) -> T,
            ) {
                let (Some(tree), Some(n)) = (&self.tree, std::num::NonZeroUsize::new(n)) else {
                    return;
                };
                if r2.is_nan() || r2 < 0.0 {
                    return;
                }
                let found = tree
                    .query(&p.to_array())
                    .nearest_n::<kiddo::SquaredEuclidean<f32>>(n)
                    .within::<kiddo::SquaredEuclidean<f32>>(r2)
                    .execute();
                out.extend(found.iter().map(|f| make(f.item, f.distance)));
            }

            /// Appends `make(slot, squared distance)` to `out` for every point within squared
            /// distance `r2` of `p` (the boundary included), in kiddo's traversal order:
            /// kiddo's streaming `within(r2).unsorted().visit(…)`, which allocates nothing.
            #[inline]
            pub fn within_unsorted<T>(
                &self,
                p: Vec3,
                r2: f32,
                out: &mut Vec<T>,
                make: impl Fn(u32, f32) -> T,
            ) {
                let Some(tree) = &self.tree else {
                    return;
                };
                if r2.is_nan() || r2 < 0.0 {
                    return;
                }
                tree.query(&p.to_array())
                    .within::<kiddo::SquaredEuclidean<f32>>(r2)
                    .unsorted()
                    .visit(|f| out.push(make(f.item, f.distance)));
            }
        }
    };
}

kiddo_tree!(
    /// kiddo's [`ImmutableKdTree`](kiddo::ImmutableKdTree) over the points.
    KdTree,
    kiddo::ImmutableKdTree<f32, 3>
);

kiddo_tree!(
    /// A kiddo kd-tree with flat leaves of 128 points over the points (of the leaf layouts and
    /// sizes tried, 16–128 points, arenas or flat, Eytzinger or Donnelly stems, the fastest
    /// on the estimate's queries).
    FlatKdTree,
    kiddo::kd_tree::KdTree<
        f32,
        u32,
        kiddo::stem_strategies::Eytzinger,
        kiddo::leaf_strategies::FlatVec<f32, u32, 3, 128>,
        3,
        128,
    >
);

/// The test points' curved surface: the point of the sphere of radius 0.3 around
/// (0.5, 0.4, 0.5) at uniform numbers `u` (longitude) and `v` (height).
#[cfg(test)]
pub(crate) fn sphere_point(u: f32, v: f32) -> Vec3 {
    let (a, b) = (u * std::f32::consts::TAU, v * 2.0 - 1.0);
    let s = (1.0 - b * b).sqrt();
    Vec3::new(
        0.5 + 0.3 * s * a.cos(),
        0.4 + 0.3 * b,
        0.5 + 0.3 * s * a.sin(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampling::{hash4, unit_f32};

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
                        sphere_point(noise(i, 2), noise(i, 3))
                    }
                })
                .collect();
            let tree = BlockTree::new(&points);
            for q in 0..50u32 {
                let p = Vec3::new(noise(q, 7), noise(q, 8) * 0.8, noise(q, 9));
                let r2 = [0.0, 1e-3, 0.01, 0.1, 10.0][q as usize % 5];
                let mut got = Vec::new();
                tree.within(p, r2, &mut got, |s, d2| (s, d2));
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
            let mut got: Vec<(u32, f32)> = Vec::new();
            tree.within(Vec3::ZERO, r2, &mut got, |s, d| (s, d));
            assert!(got.is_empty());
        }
        let mut got = Vec::new();
        tree.within(Vec3::ZERO, f32::INFINITY, &mut got, |s, d| (s, d));
        assert_eq!(got, vec![(0, 0.0), (1, 3.0)]);
    }
}
