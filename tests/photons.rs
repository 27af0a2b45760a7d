//! Photon shooting and the photon map (docs/method.md, ShootPhotons) against oracles: brute-force neighbour search,
//! the lights' emitted power, the analytic irradiance under a point light.

use std::path::Path;

use glam::Vec3;
use glimpse::{
    analysis::lpt::{LptSet, Symbol},
    analysis::photon::{Found, NO_PARENT, PhotonContext, PhotonMap, PhotonParams, Search},
    evaluation::knn::{self, Indices, Way},
    render::accel::Accel,
    render::lights::Lights,
    render::sampling::SampleRng,
    scene::{Scene, SurfaceKind, load::load_scene},
};

mod common;

fn scene(file: &str) -> Scene {
    load_scene(&Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap()
}

fn shoot(scene: &Scene, lpt: &LptSet, target: usize, seed: u64) -> PhotonMap {
    let accel = Accel::build(scene);
    let lights = Lights::new(scene);
    let ctx = PhotonContext {
        scene,
        accel: &accel,
        lights: &lights,
        lpt,
    };
    ctx.shoot(&PhotonParams::new(target, seed))
}

/// The map holds exactly the requested number of D/G photons, and each photon's stored state
/// is the automaton's state after `L` and the kinds of its parent chain.
#[test]
fn cut_is_exact_and_states_follow_the_parent_chain() {
    let lpt = LptSet::thesis_default();
    for file in ["scenes/glass-egg.gltf", "tests/scenes/lit-quad.gltf"] {
        let s = scene(file);
        let map = shoot(&s, &lpt, 12_345, 7);
        assert!(map.complete, "{file}");
        assert_eq!(map.searchable.len(), 12_345, "{file}");
        assert_eq!(
            map.searchable.len(),
            map.kind
                .iter()
                .filter(|k| **k != SurfaceKind::Specular)
                .count()
        );
        let mut with_parent = 0;
        for i in 0..map.len() {
            let parent = map.parent[i];
            if parent != NO_PARENT {
                assert!((parent as usize) < i, "{file}: parent after child");
                with_parent += 1;
            }
            // The default set names no ids, so light 0 stands for every light.
            let mut st = lpt.step(lpt.start(), Symbol::light(0));
            for sym in map.prefix(i) {
                st = lpt.step(st, sym);
            }
            assert_eq!(st, map.state[i], "{file}: photon {i}");
        }
        if file.contains("egg") {
            assert!(with_parent > 0, "the egg scene has bounces");
            let caustic = (0..map.len())
                .filter(|&i| {
                    map.kind[i] != SurfaceKind::Specular
                        && map.parent[i] != NO_PARENT
                        && map.kind[map.parent[i] as usize] == SurfaceKind::Specular
                })
                .count();
            assert!(caustic > 0, "the glass egg focuses caustic photons");
        }
    }
}

/// The power leaving the lights is the scene's emitted power: first hits plus escaped paths.
#[test]
fn first_hits_and_escaped_paths_carry_the_emitted_power() {
    let lpt = LptSet::thesis_default();
    let furnace = common::furnace_scene(0.5, 0.5, None, 1.0);
    for (name, s) in [
        ("lit-quad", scene("tests/scenes/lit-quad.gltf")),
        ("glass-egg", scene("scenes/glass-egg.gltf")),
        ("quad-area", scene("tests/scenes/quad-area.gltf")),
        ("furnace", furnace),
    ] {
        let map = shoot(&s, &lpt, 20_000, 1);
        let mut total = [0.0f64; 3];
        for i in 0..map.len() {
            if map.parent[i] == NO_PARENT {
                for (c, t) in total.iter_mut().enumerate() {
                    *t += map.power[i][c] as f64;
                }
            }
        }
        let expected = Lights::new(&s).total_power();
        for c in 0..3 {
            let got = total[c] + map.escaped_power[c] as f64;
            let want = expected[c] as f64;
            assert!(
                (got - want).abs() <= 1e-4 * want,
                "{name}: channel {c}: {got} vs emitted {want} ({} paths, {} escaped)",
                map.paths,
                map.escaped_paths
            );
        }
        if name == "furnace" {
            assert_eq!(map.escaped_paths, 0, "nothing escapes a closed sphere");
        }
    }
}

fn brute_force(map: &PhotonMap, p: Vec3, k: usize, r: f32) -> Vec<Found> {
    let mut all: Vec<Found> = map
        .searchable
        .iter()
        .map(|&i| {
            let d = map.position[i as usize] - p;
            Found {
                photon: i,
                slot: 0,
                dist2: d.x * d.x + d.y * d.y + d.z * d.z,
            }
        })
        .filter(|f| f.dist2 <= r * r)
        .collect();
    all.sort_by(|a, b| a.dist2.total_cmp(&b.dist2).then(a.photon.cmp(&b.photon)));
    all.truncate(k);
    all
}

/// Fixed-radius k-nearest queries return what a linear scan returns: the same distances, and
/// the same photons up to ties at the k-th distance. Queries at random points of the scene's
/// box and at photon positions (whose nearest photon is themselves).
#[test]
fn nearest_matches_a_linear_scan() {
    let lpt = LptSet::thesis_default();
    let s = scene("scenes/glass-egg.gltf");
    let map = shoot(&s, &lpt, 20_000, 3);
    let (lo, hi) = (s.bounds_min, s.bounds_max);
    let mut rng = SampleRng::new(0, 0, 99);
    let mut found = Vec::new();
    for q in 0..300 {
        let p = if q % 2 == 0 {
            let u = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            lo + (hi - lo) * u
        } else {
            let i = (rng.next_f32() * map.searchable.len() as f32) as usize;
            map.position[map.searchable[i] as usize]
        };
        let k = [1, 10, 160, 1000][q % 4];
        let r = s.diagonal() * [0.01, 0.05, 0.2][q % 3];
        map.nearest(p, k, r, &mut found);
        found.sort_by(|a, b| a.dist2.total_cmp(&b.dist2));
        let want = brute_force(&map, p, k, r);
        assert_eq!(found.len(), want.len(), "query {q} at {p}");
        for (a, b) in found.iter().zip(&want) {
            assert!(
                (a.dist2 - b.dist2).abs() <= 1e-6 * b.dist2.max(1e-12),
                "query {q}: {a:?} vs {b:?}"
            );
        }
        let kth = want.last().map(|f| f.dist2).unwrap_or(0.0);
        let mut a: Vec<u32> = found
            .iter()
            .filter(|f| f.dist2 < kth)
            .map(|f| f.photon)
            .collect();
        let mut b: Vec<u32> = want
            .iter()
            .filter(|f| f.dist2 < kth)
            .map(|f| f.photon)
            .collect();
        a.sort();
        b.sort();
        assert_eq!(a, b, "query {q}: different photons");
        if q % 2 == 1 {
            assert_eq!(found[0].dist2, 0.0);
        }
    }
}

/// Photon density under the point light of lit-quad (I = 1 W/sr at height h = 1 over a diffuse
/// plane): Σ Φ / (π r²) over a disk of radius r matches the irradiance I·h/(h² + ρ²)^{3/2}
/// within 5% (the photon count in each disk is ≈ 4000, so the noise is ≈ 1.6%; the curvature
/// of the irradiance over the disk changes the mean by < 0.5%).
#[test]
fn photon_density_matches_the_analytic_irradiance() {
    let lpt = LptSet::thesis_default();
    let s = scene("tests/scenes/lit-quad.gltf");
    let map = shoot(&s, &lpt, 320_000, 11);
    let r = 0.1f32;
    let mut found = Vec::new();
    for (x, y) in [(0.0, 0.0), (0.3, 0.1), (-0.5, 0.4), (0.6, -0.6), (0.0, 0.8)] {
        map.nearest(Vec3::new(x, y, 0.0), 1_000_000, r, &mut found);
        let power: f64 = found
            .iter()
            .map(|f| map.power[f.photon as usize].y as f64)
            .sum();
        let estimate = power / (std::f64::consts::PI * (r * r) as f64);
        let rho2 = (x * x + y * y) as f64;
        let analytic = 1.0 / (1.0 + rho2).powf(1.5);
        assert!(
            (estimate / analytic - 1.0).abs() < 0.05,
            "at ({x}, {y}): {estimate} vs {analytic} ({} photons)",
            found.len()
        );
    }
}

/// Same photons for one and for two worker threads, bit for bit.
#[test]
fn shooting_does_not_depend_on_the_thread_count() {
    let lpt = LptSet::thesis_default();
    let s = scene("scenes/glass-egg.gltf");
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| shoot(&s, &lpt, 30_000, 5))
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.len(), b.len());
    assert_eq!(a.paths, b.paths);
    for i in 0..a.len() {
        assert_eq!(a.photon(i), b.photon(i), "photon {i}");
    }
    let c = shoot(&s, &lpt, 30_000, 6);
    assert_ne!(a.position[..100], c.position[..100], "the seed matters");
}

/// The guided search's answer, order included, is the same whatever radius it starts from
/// (too small, about right, too large, none), and matches the linear scan's photon set.
#[test]
fn guided_search_does_not_depend_on_the_guess() {
    let lpt = LptSet::thesis_default();
    let s = scene("scenes/cornell-bunny.gltf");
    let map = shoot(&s, &lpt, 20_000, 5);
    let mut rng = SampleRng::new(1, 0, 7);
    let r = 0.05 * s.diagonal();
    for q in 0..100 {
        let i = (rng.next_f32() * map.searchable.len() as f32) as usize;
        let p = map.position[map.searchable[i] as usize] + Vec3::splat(1e-3 * rng.next_f32());
        let k = [1, 16, 160][q % 3];
        let mut reference = Vec::new();
        map.nearest(p, k, r, &mut reference);
        for start in [1e-12, 1e-4 * r * r, 0.3 * r * r, 10.0 * r * r, 0.0, -1.0] {
            let mut search = Search::with_guess(start);
            map.nearest_guided(p, k, r, &mut search);
            assert_eq!(search.found, reference, "query {q}, guess {start}");
            assert!(search.guess > 0.0 && search.guess.is_finite());
        }
        let mut want: Vec<u32> = brute_force(&map, p, k, r)
            .iter()
            .map(|f| f.photon)
            .collect();
        let mut got: Vec<u32> = reference.iter().map(|f| f.photon).collect();
        want.sort();
        got.sort();
        assert_eq!(
            got, want,
            "query {q}: the k nearest, ties broken by photon id"
        );
        for f in &reference {
            assert_eq!(map.searchable[f.slot as usize], f.photon);
        }
    }
}

/// kiddo's kd-trees over the same photons, asked every way the side-by-side benchmark times,
/// find the block tree's photons (up to which of those at exactly the k-th distance are
/// kept) with the same photon densities up to the summation order, on real photon maps and at
/// the kinds of points the estimate gathers at (on surfaces, at photons, in mid-air).
#[test]
fn kiddo_finds_the_block_trees_photons() {
    let lpt = LptSet::thesis_default();
    for (file, seed) in [
        ("scenes/cornell-bunny.gltf", 2),
        ("scenes/glass-egg.gltf", 4),
    ] {
        let s = scene(file);
        let map = shoot(&s, &lpt, 20_000, seed);
        let indices = Indices::new(&map);
        assert_eq!(indices.kd.len(), map.searchable.len());
        assert_eq!(indices.flat.len(), map.searchable.len());
        let mut rng = SampleRng::new(3, 0, seed);
        let (lo, hi) = (s.bounds_min, s.bounds_max);
        let (mut a, mut b) = (Search::default(), Search::default());
        for q in 0..300 {
            let i = (rng.next_f32() * map.searchable.len() as f32) as usize;
            let at = map.position[map.searchable[i] as usize];
            let p = match q % 3 {
                0 => at,
                1 => at + Vec3::splat(1e-3 * s.diagonal() * rng.next_f32()),
                _ => lo + (hi - lo) * Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()),
            };
            let k = [1, 16, 160, 1000][q % 4];
            let r = s.diagonal() * [0.005, 0.02, 0.1][q % 3];
            map.nearest_guided(p, k, r, &mut a);
            let want = knn::density(&map, &a.found);
            for way in &Way::ALL[1..] {
                indices.query(*way, p, k, r, &mut b);
                assert!(
                    knn::same_up_to_ties(&a.found, &b.found),
                    "{file}: {way:?}, query {q} at {p}, k {k}, r {r}"
                );
                let got = knn::density(&map, &b.found);
                assert!(
                    (got - want).abs() <= 1e-5 * want.abs(),
                    "{file}: {way:?}, query {q}: density {got} vs {want}"
                );
            }
        }
    }
}

/// Russian roulette of particles: glass (which absorbs nothing) survives for sure until
/// bounce `RR_BOUNCES`, then with `MAX_SURVIVAL`, so a particle trapped by total internal
/// reflection ends; the survivors' power is divided by the probability, so the factor's mean
/// is the BSDF weight's (1 for glass carrying importance) — over 100 000 draws, within 5 σ.
#[test]
fn glass_particles_survive_roulette_by_a_capped_probability() {
    use glimpse::{
        analysis::photon::{MAX_SURVIVAL, RR_BOUNCES, ShadingNormals, scatter, survival},
        render::{bsdf::Bsdf, geometry::SurfacePoint, integrator::Shading, sampling::SampleRng},
    };
    let glass = Bsdf::Dielectric { ior: 1.5 };
    let grey = Bsdf::Diffuse {
        albedo: glam::Vec3::splat(0.5),
    };
    for b in 1..RR_BOUNCES {
        assert_eq!(survival(&glass, b), 1.0);
    }
    for b in [RR_BOUNCES, 9, 63] {
        assert_eq!(survival(&glass, b), MAX_SURVIVAL);
        assert_eq!(survival(&grey, b), 0.5);
    }
    assert_eq!(survival(&grey, 1), 0.5);
    let sp = SurfacePoint {
        p: glam::Vec3::ZERO,
        ng: glam::Vec3::Z,
        ns: glam::Vec3::Z,
        triangle: 0,
        object: 0,
        material: 0,
    };
    let sh = Shading::new(&glass, &sp, glam::Vec3::new(0.3, 0.2, 0.9).normalize());
    let n = 100_000u32;
    let (mut alive, mut sum) = (0u32, 0.0f64);
    for i in 0..n {
        let mut rng = SampleRng::new(i, 0, 7);
        if let Some((w, _, _)) = scatter(
            &glass,
            &sh,
            glam::Vec3::ZERO,
            RR_BOUNCES,
            ShadingNormals::Adjoint,
            &mut rng,
        ) {
            alive += 1;
            sum += f64::from(w.x);
        }
    }
    let q = f64::from(MAX_SURVIVAL);
    let share = f64::from(alive) / f64::from(n);
    let sd = (q * (1.0 - q) / f64::from(n)).sqrt();
    assert!((share - q).abs() < 5.0 * sd, "survivors {share}");
    let mean = sum / f64::from(n);
    let sd = ((1.0 / q - 1.0) / f64::from(n)).sqrt();
    assert!((mean - 1.0).abs() < 5.0 * sd, "mean power factor {mean}");
}
