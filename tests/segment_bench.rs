//! Timings and quality tables of the segmenters — run by hand, in release:
//! `cargo test --release --test segment_bench -- --ignored --nocapture --test-threads 1`.
//! Nothing here asserts a time (machines differ); the numbers go into the report.

use std::time::{Duration, Instant};

use glimpse::segment::synthetic::{self, ShapesSpec, Synthetic};
use glimpse::segment::*;

fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best: Option<(Duration, T)> = None;
    for _ in 0..runs {
        let t = Instant::now();
        let out = f();
        let e = t.elapsed();
        if best.as_ref().is_none_or(|(b, _)| e < *b) {
            best = Some((e, out));
        }
    }
    best.expect("at least one run")
}

/// CPU seconds of this process so far (user + system, all threads), from /proc on Linux.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat[stat.rfind(')')? + 2..].split_whitespace().collect();
    let ticks = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn ms(d: Duration) -> String {
    format!("{:7.1} ms", d.as_secs_f64() * 1e3)
}

/// 512², 60 shapes, one-step edges of 0.2, soft edges (blur 2), noise σ.
fn big(sigma: f32) -> Synthetic {
    synthetic::shapes(&ShapesSpec {
        width: 512,
        height: 512,
        shapes: 60,
        one_step_edges: true,
        noise_sigma: sigma,
        ..Default::default()
    })
}

#[test]
#[ignore = "benchmark: run by hand in release"]
fn mean_shift_timings_at_512() {
    println!("rayon threads: {}", rayon::current_num_threads());
    // Runs per measurement: fewer on the noisy image, where one run of every variant takes
    // about 10 s in all.
    for (name, image, hr, runs) in [
        ("σ 0.01, hr 0.02 (thesis hr)", big(0.01), 0.02f32, 5),
        ("σ 0.02, hr 0.1", big(0.02), 0.1, 5),
        (
            "σ 0.15, hr 0.1 (σ = 0.75 c: robust's blob split on)",
            big(0.15),
            0.1,
            3,
        ),
    ] {
        println!("\n512² {name}: filter + connect + fuse + prune (best of {runs}, wall)");
        for kernel in [Kernel::Flat, Kernel::Epanechnikov, Kernel::Gaussian] {
            for speedup in [SpeedUp::None, SpeedUp::Medium, SpeedUp::High] {
                let params = MeanShiftParams {
                    kernel,
                    speedup,
                    bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
                    ..MeanShiftParams::edison()
                };
                let cpu0 = cpu_seconds();
                let (_, seg) = best_of(runs, || segment_mean_shift(&image.image, None, &params));
                let cpu = cpu0.zip(cpu_seconds()).map_or("n/a".to_string(), |(a, b)| {
                    format!("{:.0} ms", (b - a) * 1e3 / runs as f64)
                });
                let t = seg.timings;
                println!(
                    "{kernel:?}/{speedup:?}: core {} [cpu/run {cpu}] (filter {} connect {} fuse {} prune {}) | trajectories {} iterations {} | regions {} ARI {:.4}",
                    ms(t.core()),
                    ms(t.filter),
                    ms(t.connect),
                    ms(t.fuse),
                    ms(t.prune),
                    seg.filtered.stats.trajectories,
                    seg.filtered.stats.iterations,
                    seg.labels.count,
                    adjusted_rand_index(&seg.labels, &image.truth)
                );
            }
        }
        let robust = MeanShiftParams {
            bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
            ..MeanShiftParams::robust()
        };
        // `robust` before the fifth round: no blob split.
        let before = MeanShiftParams {
            boundaries: Some(BoundaryRefinement {
                blobs: None,
                ..BoundaryRefinement::DEFAULT
            }),
            ..robust
        };
        // One variant of `robust`: best of `runs`, its CPU time per run, stage times, regions
        // and ARI.
        let variant = |name: &str, params: &MeanShiftParams| {
            let cpu0 = cpu_seconds();
            let (_, seg) = best_of(runs, || segment_mean_shift(&image.image, None, params));
            let cpu = cpu0.zip(cpu_seconds()).map_or("n/a".to_string(), |(a, b)| {
                format!("{:.0} ms", (b - a) * 1e3 / runs as f64)
            });
            let t = seg.timings;
            println!(
                "{name}: core {} [cpu/run {cpu}] (noise {} filter {} connect {} fuse {} prune {} boundaries {}) | regions {} ARI {:.4}",
                ms(t.core()),
                ms(t.noise),
                ms(t.filter),
                ms(t.connect),
                ms(t.fuse),
                ms(t.prune),
                ms(t.boundaries),
                seg.labels.count,
                adjusted_rand_index(&seg.labels, &image.truth)
            );
        };
        variant(
            "robust preset (Flat/Medium, noise floor, fusion by means closest first, blob split, boundaries)",
            &robust,
        );
        variant("robust before the fifth round (no blob split)", &before);
        // Fusion by means in passes, as `robust` fused before closest-first.
        let passes = MeanShiftParams {
            fusion: Fusion::Means(MeanFusion {
                order: FusionOrder::Passes,
                input_check: Some(InputCheck::DEFAULT),
                ..MeanFusion::DEFAULT
            }),
            ..robust
        };
        variant("robust, fusion by means in passes", &passes);
        let glimpse = MeanShiftParams {
            bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
            ..MeanShiftParams::glimpse()
        };
        let (_, seg) = best_of(3, || segment_mean_shift(&image.image, None, &glimpse));
        let t = seg.timings;
        println!(
            "glimpse preset: core {} round {} refine {} total {} regions {}",
            ms(t.core()),
            ms(t.round),
            ms(t.refine),
            ms(t.total()),
            seg.labels.count
        );
        let variable = MeanShiftParams {
            bandwidth: Bandwidth::Variable { hs: 5.0, hr },
            ..MeanShiftParams::edison()
        };
        let (wall, _) = best_of(3, || segment_mean_shift(&image.image, None, &variable));
        println!("variable bandwidth (medium): {}", ms(wall));
        let (wall, p) = best_of(5, || {
            pyramid_segment(&image.image, &PyramidParams::default())
        });
        println!("pyramid: {} ({} rectangles)", ms(wall), p.rects.len());
        let (wall, _) = best_of(5, || edge_segment(&image.image, &EdgeParams::default()));
        println!("edge detection: {}", ms(wall));
    }
}

#[test]
#[ignore = "quality table: run by hand in release"]
fn quality_table() {
    // The sets `glimpse bench synthetic` exports (8 images each; 4 shadow scenes), without
    // the one 512² timing image.
    let sets: Vec<(&str, Vec<Synthetic>, f32)> = glimpse::evaluation::bench::synthetic_sets(8)
        .into_iter()
        .filter(|s| s.name != "shapes-512")
        .map(|mut s| {
            if s.name == "shadows" {
                s.images.truncate(4);
            }
            (s.name, s.images, s.hr)
        })
        .collect();
    for (name, set, hr) in &sets {
        println!("\n{name}");
        let fixed = Bandwidth::Fixed { hs: 5.0, hr: *hr };
        let methods: Vec<(&str, MeanShiftParams)> = vec![
            (
                "edison / none",
                MeanShiftParams {
                    bandwidth: fixed,
                    speedup: SpeedUp::None,
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "edison / medium",
                MeanShiftParams {
                    bandwidth: fixed,
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "edison / high",
                MeanShiftParams {
                    bandwidth: fixed,
                    speedup: SpeedUp::High,
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "edison gaussian",
                MeanShiftParams {
                    bandwidth: fixed,
                    kernel: Kernel::Gaussian,
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "edison epanechnikov",
                MeanShiftParams {
                    bandwidth: fixed,
                    kernel: Kernel::Epanechnikov,
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "variable",
                MeanShiftParams {
                    bandwidth: Bandwidth::Variable { hs: 5.0, hr: *hr },
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "silverman",
                MeanShiftParams {
                    bandwidth: Bandwidth::Silverman { hs: 5.0 },
                    ..MeanShiftParams::edison()
                },
            ),
            (
                "thesis (SPEC radii)",
                MeanShiftParams {
                    bandwidth: fixed,
                    ..MeanShiftParams::thesis()
                },
            ),
            (
                "glimpse",
                MeanShiftParams {
                    bandwidth: fixed,
                    ..MeanShiftParams::glimpse()
                },
            ),
        ];
        for (method, params) in &methods {
            let aris: Vec<f64> = set
                .iter()
                .map(|s| {
                    adjusted_rand_index(
                        &segment_mean_shift(&s.image, None, params).labels,
                        &s.truth,
                    )
                })
                .collect();
            report(method, &aris);
        }
        let pyramid: Vec<f64> = set
            .iter()
            .map(|s| {
                adjusted_rand_index(
                    &pyramid_segment(&s.image, &PyramidParams::default()).labels,
                    &s.truth,
                )
            })
            .collect();
        report("pyramid (DD05), t .01", &pyramid);
        let fine = PyramidParams {
            threshold: 1e-3,
            ..PyramidParams::default()
        };
        let pyramid: Vec<f64> = set
            .iter()
            .map(|s| adjusted_rand_index(&pyramid_segment(&s.image, &fine).labels, &s.truth))
            .collect();
        report("pyramid (DD05), t .001", &pyramid);
        for sensitivity in [0.04, 0.06, 0.08, 0.1] {
            let params = EdgeParams {
                sensitivity,
                ..EdgeParams::default()
            };
            let edges: Vec<f64> = set
                .iter()
                .map(|s| adjusted_rand_index(&edge_segment(&s.image, &params).labels, &s.truth))
                .collect();
            report(&format!("edge detection t {sensitivity}"), &edges);
        }
    }
}

fn report(method: &str, aris: &[f64]) {
    let mean = aris.iter().sum::<f64>() / aris.len() as f64;
    let min = aris.iter().copied().fold(1.0, f64::min);
    println!("  {method:22} mean {mean:.3} min {min:.3}");
}

/// The grid of the "ARI ≥ 0.9 where the noise is below the contrast" claim: one-step shapes
/// (every edge exactly `contrast`, soft edges of blur 2), noise σ (the fixed list, 0.75 and
/// 0.9 · contrast), hr = contrast / 2, four images per cell; per preset the median and
/// minimum ARI. `edison` is EDISON's pipeline (transitive fusion, no boundary refinement),
/// `robust` the same with the filter's bandwidth raised to σ̂, fusion by region means
/// (closest pair first) and boundary refinement.
#[test]
#[ignore = "quality grid: run by hand in release"]
fn noise_contrast_grid() {
    println!("| contrast | σ | hr | preset | ARI median | ARI min |");
    println!("|---|---|---|---|---|---|");
    for contrast in [0.1f32, 0.2, 0.4] {
        for sigma in [
            0.005f32,
            0.01,
            0.02,
            0.05,
            0.1,
            0.2,
            0.75 * contrast,
            0.9 * contrast,
        ] {
            let hr = contrast / 2.0;
            let images: Vec<Synthetic> = (1..=4)
                .map(|seed| synthetic::shapes(&ShapesSpec::one_step(contrast, sigma, seed)))
                .collect();
            for (preset, base) in [
                ("edison", MeanShiftParams::edison()),
                ("robust", MeanShiftParams::robust()),
                ("glimpse", MeanShiftParams::glimpse()),
            ] {
                let params = MeanShiftParams {
                    bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
                    ..base
                };
                let mut aris: Vec<f64> = images
                    .iter()
                    .map(|s| {
                        adjusted_rand_index(
                            &segment_mean_shift(&s.image, None, &params).labels,
                            &s.truth,
                        )
                    })
                    .collect();
                aris.sort_by(f64::total_cmp);
                let median = 0.5 * (aris[1] + aris[2]);
                println!(
                    "| {contrast} | {sigma} | {hr} | {preset} | {median:.3} | {:.3} |",
                    aris[0]
                );
            }
        }
    }
}

/// Seeds `GRID_SEED_FROM ..= GRID_SEED_FROM + GRID_SEEDS − 1` (defaults 1 and 12).
fn grid_seeds() -> Vec<u64> {
    let var = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let (from, count) = (var("GRID_SEED_FROM", 1), var("GRID_SEEDS", 12));
    (from..from + count).collect()
}

/// The `robust` preset over many seeds: per contrast and σ ∈ {c/20, c/2, 0.75 c, 0.9 c, c}
/// (hr = c / 2, one-step shapes as in [`noise_contrast_grid`]), the minimum and median ARI
/// and the seed of the minimum. Seeds from `GRID_SEED_FROM` (1) and `GRID_SEEDS` (12), e.g.
/// `GRID_SEED_FROM=13 GRID_SEEDS=12` for the held-out seeds 13–24; `GRID_TRUTH=resolvable`
/// scores against [`synthetic::resolvable_truth`], `GRID_NOISE=unclamped` leaves the noise
/// unclamped (`ShapesSpec::clamp_noise`). `robust, clipped window`
/// is `robust` with EDISON's clipped spatial window at the image border (the `robust` of
/// before the third round).
#[test]
#[ignore = "quality grid: run by hand in release"]
fn robust_seed_grid() {
    use rayon::prelude::*;
    let seeds = grid_seeds();
    // σ / contrast, `GRID_FACTORS=0.5,0.6` to override.
    let factors: Vec<f32> = std::env::var("GRID_FACTORS")
        .map(|v| v.split(',').map(|f| f.parse().expect("factor")).collect())
        .unwrap_or_else(|_| vec![0.05, 0.5, 0.75, 0.9, 1.0]);
    // `GRID_TRUTH=resolvable` scores against the truth the blurred image can show.
    let resolvable = std::env::var("GRID_TRUTH").is_ok_and(|v| v == "resolvable");
    // `GRID_NOISE=unclamped`: Gaussian noise not clamped to [0, 1].
    let clamp_noise = std::env::var("GRID_NOISE").map_or(true, |v| v != "unclamped");
    println!(
        "seeds {}–{}, noise {}: ARI against the {} truth, min (seed) / median [images below 0.9: their seeds]",
        seeds[0],
        seeds[seeds.len() - 1],
        if clamp_noise { "clamped" } else { "unclamped" },
        if resolvable { "resolvable" } else { "full" }
    );
    // `GRID_VARIANTS=robust` (comma-separated names) for a subset.
    let only = std::env::var("GRID_VARIANTS").ok();
    let variants: Vec<_> = robust_variants()
        .into_iter()
        .filter(|(name, _)| {
            only.as_ref()
                .is_none_or(|o| o.split(',').any(|n| n.trim() == *name))
        })
        .collect();
    println!("| contrast, variant | σ = c/20 | c/2 | 0.75 c | 0.9 c | c |");
    println!("|---|---|---|---|---|---|");
    for contrast in [0.1f32, 0.2, 0.4] {
        let hr = contrast / 2.0;
        for &(variant, base) in &variants {
            let params = MeanShiftParams {
                bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
                ..base
            };
            let mut row = format!("| {contrast}, {variant} |");
            for &factor in &factors {
                let sigma = factor * contrast;
                let mut aris: Vec<(f64, u64)> = seeds
                    .par_iter()
                    .map(|&seed| {
                        let s = synthetic::shapes(&ShapesSpec {
                            clamp_noise,
                            ..ShapesSpec::one_step(contrast, sigma, seed)
                        });
                        let labels = segment_mean_shift(&s.image, None, &params).labels;
                        let truth = if resolvable { &s.resolvable } else { &s.truth };
                        (adjusted_rand_index(&labels, truth), seed)
                    })
                    .collect();
                aris.sort_by(|a, b| a.0.total_cmp(&b.0));
                let n = aris.len();
                let median = 0.5 * (aris[(n - 1) / 2].0 + aris[n / 2].0);
                let below: Vec<String> = aris
                    .iter()
                    .filter(|a| a.0 < 0.9)
                    .map(|a| a.1.to_string())
                    .collect();
                row += &format!(
                    " {:.3} ({}) / {median:.3} [{}{}] |",
                    aris[0].0,
                    aris[0].1,
                    below.len(),
                    if below.is_empty() {
                        String::new()
                    } else {
                        format!(": seeds {}", below.join(", "))
                    }
                );
            }
            println!("{row}");
        }
    }
}

/// The variants [`robust_seed_grid`] compares.
fn robust_variants() -> Vec<(&'static str, MeanShiftParams)> {
    vec![
        ("robust", MeanShiftParams::robust()),
        (
            "robust, no split",
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement {
                    split: false,
                    ..BoundaryRefinement::DEFAULT
                }),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no blob split",
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement {
                    blobs: None,
                    ..BoundaryRefinement::DEFAULT
                }),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no rejoin",
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement {
                    rejoin: None,
                    ..BoundaryRefinement::DEFAULT
                }),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no neck split",
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement {
                    necks: None,
                    ..BoundaryRefinement::DEFAULT
                }),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no flat levels",
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement {
                    flat_levels: false,
                    ..BoundaryRefinement::DEFAULT
                }),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no strip sides",
            MeanShiftParams {
                boundaries: Some(BoundaryRefinement {
                    strip_sides: false,
                    ..BoundaryRefinement::DEFAULT
                }),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, near zero",
            MeanShiftParams {
                near_zero: Some(NEAR_ZERO_EPSILON),
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no strip dissolve",
            MeanShiftParams {
                ramps: None,
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, clipped window",
            MeanShiftParams {
                filter_border: FilterBorder::Clip,
                ..MeanShiftParams::robust()
            },
        ),
        (
            "robust, no input check",
            MeanShiftParams {
                fusion: Fusion::Means(MeanFusion::DEFAULT),
                ..MeanShiftParams::robust()
            },
        ),
    ]
}

/// Writes `truth | noisy input | modes | result before boundary refinement | result` false-colour pictures of one one-step
/// shapes image for `robust` to `$SEGMENT_PNG_DIR` (default `target/segment-png`):
/// `SEGMENT_CASE=contrast,sigma,seed` (default `0.1,0.075,10`).
#[test]
#[ignore = "pictures: run by hand"]
fn robust_label_pictures() {
    let case = std::env::var("SEGMENT_CASE").unwrap_or_else(|_| "0.1,0.075,10".into());
    let v: Vec<f32> = case
        .split(',')
        .map(|s| s.parse().expect("number"))
        .collect();
    let (contrast, sigma, seed) = (v[0], v[1], v[2] as u64);
    let dir = std::path::PathBuf::from(
        std::env::var("SEGMENT_PNG_DIR").unwrap_or_else(|_| "target/segment-png".into()),
    );
    std::fs::create_dir_all(&dir).expect("png dir");
    let s = synthetic::shapes(&ShapesSpec::one_step(contrast, sigma, seed));
    let (w, h) = (s.image.width, s.image.height);
    let grey = |img: &Image| -> Vec<u8> {
        img.data
            .iter()
            .flat_map(|&v| {
                let b = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                [b, b, b]
            })
            .collect()
    };
    for (variant, base) in robust_variants() {
        let params = MeanShiftParams {
            bandwidth: Bandwidth::Fixed {
                hs: 5.0,
                hr: contrast / 2.0,
            },
            ..base
        };
        let seg = segment_mean_shift(&s.image, None, &params);
        let ari = adjusted_rand_index(&seg.labels, &s.truth);
        let unrefined = segment_mean_shift(
            &s.image,
            None,
            &MeanShiftParams {
                boundaries: None,
                ..params
            },
        );
        let panels = [
            label_colours(&s.truth),
            grey(&s.image),
            grey(&seg.filtered.modes),
            label_colours(&unrefined.labels),
            label_colours(&seg.labels),
        ];
        // Three times enlarged, 8 px apart.
        let (z, gap) = (3, 8);
        let width = panels.len() * (z * w + gap) - gap;
        let mut bytes = vec![255u8; width * z * h * 3];
        for (p, panel) in panels.iter().enumerate() {
            for y in 0..z * h {
                for x in 0..z * w {
                    let src = ((y / z) * w + x / z) * 3;
                    let dst = (y * width + p * (z * w + gap) + x) * 3;
                    bytes[dst..dst + 3].copy_from_slice(&panel[src..src + 3]);
                }
            }
        }
        let name = format!(
            "c{contrast}-s{sigma}-seed{seed}-{}.png",
            variant.replace([' ', ','], "_")
        );
        glimpse::image::write_png_rgb8(&dir.join(&name), width, z * h, &bytes).expect("png");
        println!(
            "{name}: ARI {ari:.3}, {} connected → {} fused → {} regions",
            seg.connected_regions, seg.fused_regions, seg.labels.count
        );
        // Overlaps of truth and result regions (pixels), with each region's bounding box.
        let mut overlap = std::collections::BTreeMap::<(u32, u32), usize>::new();
        for (&t, &r) in s.truth.labels.iter().zip(&seg.labels.labels) {
            *overlap.entry((t, r)).or_default() += 1;
        }
        let bbox = |labels: &Labels, id: u32| {
            let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
            for (i, _) in labels.labels.iter().enumerate().filter(|(_, l)| **l == id) {
                x0 = x0.min(i % w);
                x1 = x1.max(i % w);
                y0 = y0.min(i / w);
                y1 = y1.max(i / w);
            }
            format!("x {x0}–{x1} y {y0}–{y1}")
        };
        // Per region of one labelling, its area and the other's regions covering ≥ 2 % of it.
        let cover = |count: usize, side: usize, tag: &str, other: char, labels: &Labels| {
            for a in 0..count as u32 {
                let of = |k: &(u32, u32)| if side == 0 { k.0 } else { k.1 };
                let by = |k: &(u32, u32)| if side == 0 { k.1 } else { k.0 };
                let area: usize = overlap
                    .iter()
                    .filter(|(k, _)| of(k) == a)
                    .map(|(_, n)| n)
                    .sum();
                let parts: Vec<String> = overlap
                    .iter()
                    .filter(|(k, n)| of(k) == a && **n * 50 >= area)
                    .map(|(k, n)| format!("{other}{}:{n}", by(k)))
                    .collect();
                println!(
                    "  {tag} {a} ({area} px, {}): {}",
                    bbox(labels, a),
                    parts.join(" ")
                );
            }
        };
        cover(s.truth.count, 0, "truth", 'r', &s.truth);
        cover(seg.labels.count, 1, "result", 't', &seg.labels);
    }
}
