//! The photon search side by side, query only: glimpse's block tree against kiddo on the same
//! photons (each scene's default photon map: 160,000 D/G photons, seed 0) and the same queries
//! (every gather point of the scene's full estimate at its default resolution, k = 160, the
//! default radius), interleaved in one process (`glimpse::evaluation::knn`).
//!
//! ```sh
//! cargo bench --bench knn -- [SCENE…] [--repeats N] [--threads N]
//! ```
//!
//! Without scenes, the four bundled ones. Prints one table row per scene and way: medians over
//! the repeats of the process's CPU time (all threads) and, in brackets, the wall time, and
//! each way's ratio to the block tree. First checks that every kiddo way finds the block
//! tree's photons (up to ties at the k-th distance) for every query.

use std::sync::Arc;

use anyhow::{Context, Result, bail};
use glimpse::{
    analysis::{estimate::EstimateContext, lpt::LptSet, photon::PhotonParams},
    evaluation::knn::{self, Indices, Way},
    model::PhotonSettings,
    render::camera::RasterCamera,
    scene::bundled,
};

fn main() -> Result<()> {
    let mut scenes = Vec::new();
    let (mut repeats, mut threads) = (7usize, None);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--repeats" => repeats = args.next().context("--repeats N")?.parse()?,
            "--threads" => threads = Some(args.next().context("--threads N")?.parse()?),
            // what `cargo bench` passes to every bench target
            "--bench" => {}
            s if s.starts_with('-') => bail!("unknown option {s}"),
            s => scenes.push(s.to_string()),
        }
    }
    if scenes.is_empty() {
        scenes = bundled::BUNDLED.iter().map(|s| s.to_string()).collect();
    }
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        pool = pool.num_threads(n);
    }
    let pool = pool.build()?;
    pool.install(|| {
        println!(
            "threads {}  repeats {repeats} (medians, interleaved)",
            rayon::current_num_threads()
        );
        println!(
            "| scene | queries | way | build, CPU (wall) | all queries of the full estimate, CPU (wall) | ratio to block tree, CPU (wall) |"
        );
        println!("|---|---|---|---|---|---|");
        for name in &scenes {
            run_scene(name, repeats)?;
        }
        Ok(())
    })
}

fn run_scene(name: &str, repeats: usize) -> Result<()> {
    let scene = Arc::new(bundled::load(Some(name))?);
    let (w, h) = scene.default_resolution.unwrap_or((512, 512));
    let settings = PhotonSettings::for_scene(&scene, 0);
    let data = glimpse::pipeline::prepare_scene(scene.clone());
    let lpt = LptSet::thesis_default();
    let map = data
        .photon_context(&lpt)
        .shoot(&PhotonParams::new(settings.photons, settings.seed));
    let camera = RasterCamera::new(&scene.camera, w, h);
    let ctx = EstimateContext {
        scene: &data.scene,
        accel: &data.accel,
        lights: &data.lights,
        camera: &camera,
        map: &map,
        lpt: &lpt,
        k: settings.k,
        radius: settings.radius,
        seed: settings.seed,
    };
    let rows = knn::gather_points(&ctx);
    // The answers first: kiddo's must be the block tree's up to ties at the k-th distance.
    let indices = Indices::new(&map);
    for &way in &Way::ALL[1..] {
        let d = knn::compare(&indices, way, &rows, ctx.k, ctx.radius);
        eprintln!(
            "{name}: {} against the block tree: {} queries, {} not the same list, {} other \
             photons at the k-th distance, {} not the same set up to ties; densities of the same \
             sets within {:.1e}",
            way.name(),
            d.queries,
            d.not_identical,
            d.ties,
            d.not_equivalent,
            d.density
        );
        if d.not_equivalent > 0 || d.density > 1e-4 {
            bail!("{name}: {} answers differently", way.name());
        }
    }
    drop(indices);
    let s = knn::sitting(&map, &rows, ctx.k, ctx.radius, repeats, || {
        std::hint::black_box(ctx.estimate_image());
    });
    let ms = |t: knn::Time| format!("{:.1} ms ({:.1} ms)", 1e3 * t.cpu, 1e3 * t.wall);
    let base = s.ways[0];
    for (i, way) in Way::ALL.iter().enumerate() {
        let build = match way {
            Way::Blocks => ms(s.build[0]),
            Way::KiddoGuided => ms(s.build[1]),
            Way::KiddoGuidedImmutable => ms(s.build[2]),
            Way::KiddoNearest => "(the same)".into(),
        };
        println!(
            "| {name} {w}×{h} | {} | {} | {build} | {} | {:.2} ({:.2}) |",
            s.queries,
            way.name(),
            ms(s.ways[i]),
            s.ways[i].cpu / base.cpu,
            s.ways[i].wall / base.wall
        );
    }
    println!(
        "| {name} {w}×{h} | | whole full estimate (block tree) | | {} | |",
        ms(s.estimate)
    );
    eprintln!(
        "{name}: {} stored photons ({} searchable), k {}, radius {:.4}; sums {:?}",
        map.len(),
        map.searchable.len(),
        ctx.k,
        ctx.radius,
        s.sums
    );
    Ok(())
}
