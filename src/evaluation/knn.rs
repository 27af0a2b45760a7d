//! The photon search side by side: glimpse's block tree ([`BlockTree`], what the estimate
//! uses) against kiddo's kd-trees on the same photons and the same queries — every gather
//! point of the full estimate, as the estimate makes them (image rows in parallel, each row one
//! coherent sequence with its own search buffers). Run by `cargo bench --bench knn`.
//!
//! The ways of answering the estimate's query (the `k` nearest searchable photons within the
//! maximum radius) that are timed:
//!
//! - [`Way::Blocks`]: [`PhotonMap::nearest_guided`], the estimate's call.
//! - [`Way::KiddoGuided`], [`Way::KiddoGuidedImmutable`]: the same guided search
//!   ([`PhotonMap::nearest_guided_by`]) over kiddo's streaming, non-allocating
//!   `within(r²).unsorted().visit(…)`, on [`FlatKdTree`] and on kiddo's recommended
//!   [`KdTree`] (`ImmutableKdTree`). The answer is the block tree's photons in kiddo's
//!   traversal order, up to which photons at exactly the k-th distance are kept.
//! - [`Way::KiddoNearest`]: kiddo's k-nearest query, `nearest_n(k).within(r²)`, on
//!   [`KdTree`], as it comes (nearest first, kiddo's ties).
//!
//! Times are the process's CPU time (all threads), which other work on the machine inflates
//! less than the wall time; both are reported.

use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::{
    analysis::estimate::EstimateContext,
    analysis::knn::{BlockTree, FlatKdTree, KdTree},
    analysis::photon::{Found, PhotonMap, Search},
    evaluation::bench::median,
};

/// A way of answering the estimate's k-nearest query.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Way {
    Blocks,
    KiddoGuided,
    KiddoGuidedImmutable,
    KiddoNearest,
}

impl Way {
    pub const ALL: [Way; 4] = [
        Way::Blocks,
        Way::KiddoGuided,
        Way::KiddoGuidedImmutable,
        Way::KiddoNearest,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Way::Blocks => "block tree, guided",
            Way::KiddoGuided => "kiddo flat leaves of 128, within visit, guided",
            Way::KiddoGuidedImmutable => "kiddo ImmutableKdTree, within visit, guided",
            Way::KiddoNearest => "kiddo ImmutableKdTree, nearest_n(k).within",
        }
    }
}

fn found(slot: u32, dist2: f32) -> Found {
    Found {
        photon: 0,
        slot,
        dist2,
    }
}

/// The indices over the searchable photons of one map, in its slot order.
pub struct Indices<'a> {
    pub map: &'a PhotonMap,
    pub kd: KdTree,
    pub flat: FlatKdTree,
}

impl<'a> Indices<'a> {
    /// Builds kiddo's trees over `map`'s searchable photons (the block tree is the map's own).
    pub fn new(map: &'a PhotonMap) -> Self {
        let points = map.slot_positions();
        Self {
            map,
            kd: KdTree::new(&points),
            flat: FlatKdTree::new(&points),
        }
    }

    /// One query of `way` into `search.found` ([`Found::photon`] filled in only by the block
    /// tree, and only when `search.slots_only` is unset).
    #[inline]
    pub fn query(&self, way: Way, p: Vec3, k: usize, radius: f32, search: &mut Search) {
        let map = self.map;
        match way {
            Way::Blocks => map.nearest_guided(p, k, radius, search),
            Way::KiddoGuided => map.nearest_guided_by(
                |p, r2, out| self.flat.within_unsorted(p, r2, out, found),
                p,
                k,
                radius,
                search,
            ),
            Way::KiddoGuidedImmutable => map.nearest_guided_by(
                |p, r2, out| self.kd.within_unsorted(p, r2, out, found),
                p,
                k,
                radius,
                search,
            ),
            Way::KiddoNearest => {
                search.found.clear();
                self.kd
                    .nearest_n_within(p, k, radius * radius, &mut search.found, found);
            }
        }
    }

    /// Every query of `rows` by `way`, rows in parallel as the estimate runs them; returns
    /// what the estimate reads of the answers, summed: the photons found and the squared
    /// gather radii (the largest distance² of each query).
    pub fn run(&self, way: Way, rows: &[Vec<Vec3>], k: usize, radius: f32) -> (u64, f64) {
        rows.par_iter()
            .map(|row| {
                let mut search = Search::default();
                search.slots_only = true;
                let (mut n, mut r2) = (0u64, 0f64);
                for &p in row {
                    self.query(way, p, k, radius, &mut search);
                    n += search.found.len() as u64;
                    r2 += search.found.iter().map(|f| f.dist2).fold(0.0f32, f32::max) as f64;
                }
                (n, r2)
            })
            .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
    }
}

/// The gather points of the full estimate by image row (rows with no D/G hit are empty):
/// where [`EstimateContext::estimate_image`] queries the photon map, in its order.
pub fn gather_points(ctx: &EstimateContext) -> Vec<Vec<Vec3>> {
    let w = ctx.camera.width as usize;
    let estimates = ctx.estimate_image();
    estimates
        .chunks(w.max(1))
        .map(|row| {
            row.iter()
                .filter_map(|e| e.hit.map(|h| h.position))
                .collect()
        })
        .collect()
}

/// How another way's answers differ from the block tree's.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Disagreement {
    /// Queries compared.
    pub queries: u64,
    /// Queries whose answers are not the same list (photons, distances, order).
    pub not_identical: u64,
    /// Queries whose answers are the same set up to ties but not the same set: other photons
    /// at exactly the k-th distance were kept.
    pub ties: u64,
    /// Queries whose answers are not the same set up to ties: a different count, k-th
    /// distance, or set of photons nearer than the k-th.
    pub not_equivalent: u64,
    /// Over the queries whose answers are the same set, the largest relative difference of
    /// the photon density, Σ Φ / (π r²) over the photons found (RGB summed; r the distance to
    /// the farthest), the estimate's sum before the BSDF and the type split: what the
    /// summation order changes.
    pub density: f64,
}

/// The photon density of one answer, summed in its order as the estimate's gather does.
pub fn density(map: &PhotonMap, found: &[Found]) -> f32 {
    let r2 = found.iter().map(|f| f.dist2).fold(0.0f32, f32::max);
    if r2 <= 0.0 {
        return 0.0;
    }
    let scale = 1.0 / (std::f32::consts::PI * r2);
    found
        .iter()
        .map(|f| scale * map.gather[f.slot as usize].power)
        .fold(Vec3::ZERO, |a, b| a + b)
        .element_sum()
}

/// Compares `way` against the block tree on every query of `rows`.
pub fn compare(
    indices: &Indices,
    way: Way,
    rows: &[Vec<Vec3>],
    k: usize,
    radius: f32,
) -> Disagreement {
    let mut d = Disagreement::default();
    let (mut a, mut b) = (Search::default(), Search::default());
    a.slots_only = true;
    b.slots_only = true;
    for &p in rows.iter().flatten() {
        indices.query(Way::Blocks, p, k, radius, &mut a);
        indices.query(way, p, k, radius, &mut b);
        d.queries += 1;
        if a.found != b.found {
            d.not_identical += 1;
        }
        if !same_up_to_ties(&a.found, &b.found) {
            d.not_equivalent += 1;
            continue;
        }
        let slots = |f: &[Found]| {
            let mut v: Vec<u32> = f.iter().map(|f| f.slot).collect();
            v.sort_unstable();
            v
        };
        if slots(&a.found) != slots(&b.found) {
            d.ties += 1;
            continue;
        }
        let (da, db) = (
            density(indices.map, &a.found),
            density(indices.map, &b.found),
        );
        if da != db {
            d.density = d
                .density
                .max(((da - db).abs() / da.abs().max(db.abs())) as f64);
        }
    }
    d
}

/// Whether two k-nearest answers are the same set up to which photons at the largest
/// distance were kept: the same count and largest distance, and the same photons nearer.
pub fn same_up_to_ties(a: &[Found], b: &[Found]) -> bool {
    let far = |f: &[Found]| f.iter().map(|f| f.dist2).fold(0.0f32, f32::max);
    let (fa, fb) = (far(a), far(b));
    if a.len() != b.len() || fa != fb {
        return false;
    }
    let nearer = |f: &[Found]| {
        let mut v: Vec<(u32, u32)> = f
            .iter()
            .filter(|f| f.dist2 < fa)
            .map(|f| (f.slot, f.dist2.to_bits()))
            .collect();
        v.sort_unstable();
        v
    };
    nearer(a) == nearer(b)
}

/// CPU time of the whole process so far (all threads), in seconds; the wall clock where the
/// platform has no such clock.
pub fn cpu_seconds() -> f64 {
    #[cfg(unix)]
    {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid timespec to write to; the clock id is a constant.
        if unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut t) } == 0 {
            return t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64;
        }
    }
    use std::sync::OnceLock;
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// One timing: CPU seconds (all threads) and wall seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Time {
    pub cpu: f64,
    pub wall: f64,
}

fn timed(f: impl FnOnce()) -> Time {
    let (c0, t0) = (cpu_seconds(), Instant::now());
    f();
    Time {
        cpu: cpu_seconds() - c0,
        wall: t0.elapsed().as_secs_f64(),
    }
}

fn medians(t: &[Time]) -> Time {
    Time {
        cpu: median(t.iter().map(|t| t.cpu).collect()),
        wall: median(t.iter().map(|t| t.wall).collect()),
    }
}

/// The medians of one side-by-side sitting.
#[derive(Clone, Debug)]
pub struct Sitting {
    /// Queries per run (gather points of the full estimate).
    pub queries: usize,
    /// Build of each index over the same (slot-ordered) points: block tree, [`FlatKdTree`],
    /// [`KdTree`].
    pub build: [Time; 3],
    /// All queries of the full estimate, per way (in [`Way::ALL`] order).
    pub ways: [Time; 4],
    /// The whole full estimate (eye rays, search, gather) as the pipeline runs it, for scale.
    pub estimate: Time,
    /// What each way's answers summed to (photons found, squared radii), from its last run.
    pub sums: [(u64, f64); 4],
}

/// Times, `repeats` times and interleaved (the order rotates each repeat): the builds over
/// `map`'s searchable photons, every way's queries of `rows` (`k` nearest within `radius`),
/// and `estimate`, the whole estimate for scale. Medians.
pub fn sitting(
    map: &PhotonMap,
    rows: &[Vec<Vec3>],
    k: usize,
    radius: f32,
    repeats: usize,
    estimate: impl Fn(),
) -> Sitting {
    let repeats = repeats.max(1);
    let points = map.slot_positions();
    let indices = Indices::new(map);
    let mut build: [Vec<Time>; 3] = Default::default();
    let mut ways: [Vec<Time>; 4] = Default::default();
    let mut whole = Vec::new();
    let mut sums = [(0u64, 0f64); 4];
    use std::hint::black_box;
    for rep in 0..repeats {
        for b in 0..3 {
            let b = (b + rep) % 3;
            let pts = black_box(&points);
            build[b].push(match b {
                0 => timed(|| drop(black_box(BlockTree::new(pts)))),
                1 => timed(|| drop(black_box(FlatKdTree::new(pts)))),
                _ => timed(|| drop(black_box(KdTree::new(pts)))),
            });
        }
        let n = Way::ALL.len();
        for j in 0..n + 1 {
            let j = (j + rep) % (n + 1);
            if j == n {
                whole.push(timed(&estimate));
            } else {
                ways[j].push(timed(|| {
                    sums[j] = black_box(indices.run(Way::ALL[j], rows, k, radius));
                }));
            }
        }
    }
    Sitting {
        queries: rows.iter().map(Vec::len).sum(),
        build: build.map(|t| medians(&t)),
        ways: ways.map(|t| medians(&t)),
        estimate: medians(&whole),
        sums,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::photon::Photon;
    use crate::render::sampling::{hash4, unit_f32};
    use crate::scene::SurfaceKind;

    fn noise(i: u32, j: u32) -> f32 {
        unit_f32(hash4(i, j, 3, 17))
    }

    /// Photons on two planes and a sphere (a crease, a curved surface), some at exactly the
    /// same place (ties at every distance), and some specular ones that are not searchable.
    fn photons(n: u32) -> Vec<Photon> {
        let state = crate::analysis::lpt::LptSet::thesis_default().start();
        (0..n)
            .map(|i| {
                let position = match i % 5 {
                    0 => Vec3::new(noise(i, 0), 0.0, noise(i, 1)),
                    1 => Vec3::new(0.0, noise(i, 0), noise(i, 1)),
                    // a grid: many photons at equal distances from grid-aligned queries
                    2 => Vec3::new((i % 17) as f32 / 16.0, ((i / 17) % 13) as f32 / 12.0, 1.0),
                    _ => crate::analysis::knn::sphere_point(noise(i, 2), noise(i, 3)),
                };
                Photon {
                    position,
                    wi: Vec3::Y,
                    normal: Vec3::Y,
                    power: Vec3::ONE,
                    kind: if i % 11 == 0 {
                        SurfaceKind::Specular
                    } else {
                        SurfaceKind::Diffuse
                    },
                    object: 0,
                    parent: crate::analysis::photon::NO_PARENT,
                    state,
                }
            })
            .collect()
    }

    /// The k nearest within the radius by a scan of every searchable photon: sorted by
    /// (distance, slot), cut at k, back in slot order.
    fn brute(map: &PhotonMap, p: Vec3, k: usize, radius: f32) -> Vec<Found> {
        let mut all: Vec<Found> = map
            .slot_positions()
            .iter()
            .enumerate()
            .map(|(s, &x)| {
                let d = x - p;
                Found {
                    photon: map.searchable[s],
                    slot: s as u32,
                    dist2: d.x * d.x + d.y * d.y + d.z * d.z,
                }
            })
            .filter(|f| f.dist2 <= radius * radius)
            .collect();
        all.sort_by(|a, b| a.dist2.total_cmp(&b.dist2).then(a.slot.cmp(&b.slot)));
        all.truncate(k);
        all.sort_by_key(|f| f.slot);
        all
    }

    fn queries() -> Vec<Vec<Vec3>> {
        (0..8u32)
            .map(|r| {
                (0..40u32)
                    .map(|q| match q % 4 {
                        // on the grid (ties) and off it
                        0 => Vec3::new((q % 17) as f32 / 16.0, (r % 13) as f32 / 12.0, 1.0),
                        _ => Vec3::new(noise(q, r + 7), noise(q, r + 8), noise(q, r + 9)),
                    })
                    .collect()
            })
            .collect()
    }

    /// The block tree gives the brute-force answer (same photons, distances, slot order);
    /// every kiddo way the same set up to ties. For several k and radii, including ones that
    /// cut no query short and ones that leave fewer than k.
    #[test]
    fn every_way_answers_like_a_scan() {
        let map = PhotonMap::from_photons(&photons(3000));
        let indices = Indices::new(&map);
        let rows = queries();
        let mut ties = 0;
        for (k, radius) in [(1, 0.5), (16, 0.2), (160, 0.3), (160, 5.0), (40, 0.01)] {
            for way in Way::ALL {
                let mut search = Search::default();
                for &p in rows.iter().flatten() {
                    let want = brute(&map, p, k, radius);
                    indices.query(way, p, k, radius, &mut search);
                    let mut got = search.found.clone();
                    if way == Way::Blocks {
                        assert_eq!(got, want, "k {k} r {radius} at {p}");
                        continue;
                    }
                    for f in &mut got {
                        f.photon = map.searchable[f.slot as usize];
                    }
                    assert!(
                        same_up_to_ties(&got, &want),
                        "{way:?} k {k} r {radius} at {p}"
                    );
                    got.sort_by_key(|f| f.slot);
                    ties += usize::from(got != want);
                }
            }
        }
        // The photon set has ties at the cut that kiddo settles otherwise (else the test
        // would not show that `same_up_to_ties` lets exactly those through).
        assert!(ties > 0, "no query had a tie at the k-th distance");
    }

    /// kiddo's traversal order does not depend on the radius, so the guided search over it
    /// gives the same list, order and ties included, whatever radius it starts from: an
    /// estimate over it would not depend on which pixel a row's search started at.
    #[test]
    fn guided_kiddo_does_not_depend_on_the_guess() {
        let map = PhotonMap::from_photons(&photons(3000));
        let indices = Indices::new(&map);
        for way in [Way::KiddoGuided, Way::KiddoGuidedImmutable] {
            for &p in queries().iter().flatten() {
                for (k, radius) in [(1, 0.5), (16, 0.2), (160, 0.3)] {
                    let mut reference = Search::with_guess(0.0);
                    indices.query(way, p, k, radius, &mut reference);
                    for g in [1e-9, 1e-3, 0.01, 0.05, 0.3, 10.0] {
                        let mut search = Search::with_guess(g);
                        indices.query(way, p, k, radius, &mut search);
                        assert_eq!(
                            search.found, reference.found,
                            "{way:?} at {p}, k {k}, guess {g}"
                        );
                    }
                }
            }
        }
    }

    /// `compare` counts a difference in order as not identical but equivalent, and a
    /// different set as neither.
    #[test]
    fn same_up_to_ties_tells_order_ties_and_sets_apart() {
        let f = |slot, dist2| Found {
            photon: 0,
            slot,
            dist2,
        };
        let a = [f(1, 0.5), f(2, 1.0), f(3, 1.0)];
        assert!(same_up_to_ties(&a, &[f(3, 1.0), f(1, 0.5), f(2, 1.0)]));
        assert!(same_up_to_ties(&a, &[f(1, 0.5), f(2, 1.0), f(9, 1.0)]));
        assert!(!same_up_to_ties(&a, &[f(4, 0.5), f(2, 1.0), f(3, 1.0)]));
        assert!(!same_up_to_ties(&a, &[f(1, 0.5), f(2, 1.0)]));
        assert!(!same_up_to_ties(&a, &[f(1, 0.5), f(2, 1.0), f(3, 1.5)]));
    }

    /// On the same queries every way finds as many photons with the same radii, and `compare`
    /// finds kiddo's answers equivalent, with densities equal up to the summation order (all
    /// photons carry the same power here, so ties do not change them).
    #[test]
    fn ways_sum_alike_on_the_same_queries() {
        let map = PhotonMap::from_photons(&photons(2000));
        let indices = Indices::new(&map);
        let rows = queries();
        let sums: Vec<(u64, f64)> = Way::ALL
            .iter()
            .map(|&w| indices.run(w, &rows, 50, 0.2))
            .collect();
        assert!(sums[0].0 > 0);
        for s in &sums[1..] {
            assert_eq!(s.0, sums[0].0);
            assert!(
                (s.1 - sums[0].1).abs() <= 1e-9 * sums[0].1,
                "{s:?} {:?}",
                sums[0]
            );
        }
        for way in &Way::ALL[1..] {
            let d = compare(&indices, *way, &rows, 50, 0.2);
            assert_eq!((d.queries, d.not_equivalent), (320, 0), "{way:?}");
            assert!(
                d.not_identical > 0,
                "{way:?}: kiddo's order is not the slot order"
            );
            assert!(d.density < 1e-5, "{way:?}: {}", d.density);
        }
        let d = compare(&indices, Way::Blocks, &rows, 50, 0.2);
        assert_eq!((d.not_identical, d.not_equivalent, d.density), (0, 0, 0.0));
    }

    /// A sitting times what it says: the builds and every way over the queries given (each a
    /// positive time, all finding the same photons), and the estimate once per repeat.
    #[test]
    fn a_sitting_times_every_way() {
        let map = PhotonMap::from_photons(&photons(2000));
        let rows = queries();
        let runs = std::sync::atomic::AtomicUsize::new(0);
        let s = sitting(&map, &rows, 50, 0.2, 3, || {
            runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        });
        assert_eq!(s.queries, 320);
        assert_eq!(runs.into_inner(), 3);
        for t in s.build.iter().chain(&s.ways) {
            assert!(t.wall > 0.0 && t.cpu >= 0.0, "{s:?}");
        }
        assert!(s.sums[0].0 > 0);
        assert!(s.sums.iter().all(|x| x.0 == s.sums[0].0), "{:?}", s.sums);
    }
}
