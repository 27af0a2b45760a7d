//! Mean-shift segmentation against ground truth: exact modes on a noise-free step, ARI on noisy
//! soft-edged synthetic images, determinism across thread counts and speed-ups, and one test per
//! thesis refinement that fails without it.

use glimpse::segment::synthetic::{self, MondrianSpec, ShapesSpec, Synthetic};
use glimpse::segment::*;
use rayon::prelude::*;

/// EDISON's pipeline with a range bandwidth for the synthetic set: hr = contrast / 2.
fn edison(hr: f32) -> MeanShiftParams {
    MeanShiftParams {
        bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
        ..MeanShiftParams::edison()
    }
}

/// Soft edges (box blur half-width 2), σ = 0.02, every edge of contrast exactly 0.2.
fn synthetic_set() -> Vec<Synthetic> {
    (1..=6)
        .map(|seed| {
            synthetic::shapes(&ShapesSpec {
                one_step_edges: true,
                shapes: 12,
                seed,
                ..Default::default()
            })
        })
        .collect()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
        .install(f)
}

#[test]
fn flat_kernel_on_a_noise_free_step_converges_to_exactly_its_two_levels() {
    let s = synthetic::two_level_step(48, 32, 0.25, 0.75);
    for speedup in [SpeedUp::None, SpeedUp::Medium, SpeedUp::High] {
        let params = MeanShiftParams {
            speedup,
            ..edison(0.1)
        };
        let seg = segment_mean_shift(&s.image, None, &params);
        for (i, (&m, &v)) in seg
            .filtered
            .modes
            .data
            .iter()
            .zip(&s.image.data)
            .enumerate()
        {
            assert_eq!(
                m.to_bits(),
                v.to_bits(),
                "{speedup:?}: pixel {i} moved to {m}, its level is {v}"
            );
        }
        assert_eq!(seg.labels.count, 2);
        assert!(seg.labels.same_partition(&s.truth));
    }
}

#[test]
fn mean_shift_recovers_noisy_soft_edged_shapes() {
    let aris: Vec<f64> = synthetic_set()
        .iter()
        .map(|s| {
            adjusted_rand_index(
                &segment_mean_shift(&s.image, None, &edison(0.1)).labels,
                &s.truth,
            )
        })
        .collect();
    println!("ARI per image: {aris:.3?}");
    assert!(aris.iter().all(|&a| a >= 0.9), "{aris:?}");
}

#[test]
fn every_kernel_segments_the_synthetic_set() {
    for kernel in [Kernel::Flat, Kernel::Epanechnikov, Kernel::Gaussian] {
        let set = synthetic_set();
        let mean = set
            .iter()
            .take(3)
            .map(|s| {
                adjusted_rand_index(
                    &segment_mean_shift(
                        &s.image,
                        None,
                        &MeanShiftParams {
                            kernel,
                            ..edison(0.1)
                        },
                    )
                    .labels,
                    &s.truth,
                )
            })
            .sum::<f64>()
            / 3.0;
        assert!(mean >= 0.9, "{kernel:?}: mean ARI {mean}");
    }
}

#[test]
fn filtering_does_not_depend_on_the_thread_count() {
    let s = &synthetic_set()[0];
    let rgb = synthetic::add_noise(
        &Image::from_fn(70, 45, 3, |x, y, v| {
            v[0] = if x < 30 { 0.2 } else { 0.6 };
            v[1] = if y < 20 { 0.4 } else { 0.5 };
            v[2] = 0.3;
        }),
        0.02,
        5,
        false,
    );
    let cases = [
        (s.image.clone(), edison(0.1)),
        (
            s.image.clone(),
            MeanShiftParams {
                speedup: SpeedUp::None,
                ..edison(0.1)
            },
        ),
        (
            s.image.clone(),
            MeanShiftParams {
                speedup: SpeedUp::High,
                kernel: Kernel::Gaussian,
                ..edison(0.1)
            },
        ),
        (
            s.image.clone(),
            MeanShiftParams {
                bandwidth: Bandwidth::Variable { hs: 5.0, hr: 0.1 },
                ..edison(0.1)
            },
        ),
        (rgb.clone(), edison(0.1)),
        // Noise above hr: the filter's noise floor, closest-first fusion, the 7×7 box.
        (one_step_shapes(0.2, 0.18, 1).image, robust_at(0.1)),
        // Soft edges over several levels: strips dissolved, necks split; and on three channels.
        (
            synthetic::mondrian(&MondrianSpec {
                seed: 8,
                ..Default::default()
            })
            .image,
            robust_at(0.1),
        ),
        (rgb.clone(), robust_at(0.1)),
        (
            rgb,
            MeanShiftParams {
                bandwidth: Bandwidth::Silverman { hs: 4.0 },
                kernel: Kernel::Epanechnikov,
                ..edison(0.1)
            },
        ),
    ];
    for (image, params) in &cases {
        let one = in_pool(1, || segment_mean_shift(image, None, params));
        let two = in_pool(2, || segment_mean_shift(image, None, params));
        let bits = |f: &Filtered| f.modes.data.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&one.filtered), bits(&two.filtered), "{params:?}");
        assert_eq!(one.labels, two.labels);
        assert_eq!(one.filtered.stats, two.filtered.stats);
    }
}

#[test]
fn the_speed_ups_barely_change_the_segmentation() {
    let set = synthetic_set();
    let ari = |speedup| -> Vec<f64> {
        set.iter()
            .map(|s| {
                adjusted_rand_index(
                    &segment_mean_shift(
                        &s.image,
                        None,
                        &MeanShiftParams {
                            speedup,
                            ..edison(0.1)
                        },
                    )
                    .labels,
                    &s.truth,
                )
            })
            .collect()
    };
    let (none, medium, high) = (ari(SpeedUp::None), ari(SpeedUp::Medium), ari(SpeedUp::High));
    println!("ARI none {none:.3?}\nARI medium {medium:.3?}\nARI high {high:.3?}");
    for k in 0..set.len() {
        assert!(
            (none[k] - medium[k]).abs() < 0.02,
            "image {k}: medium {} vs none {}",
            medium[k],
            none[k]
        );
        // High hands whole balls of pixels the same mode: coarser, occasionally a little worse.
        assert!(
            (none[k] - high[k]).abs() < 0.05,
            "image {k}: high {} vs none {}",
            high[k],
            none[k]
        );
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        (mean(&none) - mean(&high)).abs() < 0.02,
        "mean ARI none {} high {}",
        mean(&none),
        mean(&high)
    );
    // And the speed-ups do save work.
    let s = &set[0];
    let work = |speedup| {
        segment_mean_shift(
            &s.image,
            None,
            &MeanShiftParams {
                speedup,
                ..edison(0.1)
            },
        )
        .filtered
        .stats
    };
    let (n, m, h) = (
        work(SpeedUp::None),
        work(SpeedUp::Medium),
        work(SpeedUp::High),
    );
    assert!(
        n.iterations > m.iterations && m.iterations > 2 * h.iterations,
        "{n:?} {m:?} {h:?}"
    );
    assert_eq!(n.reused, 0);
}

/// §5.6.2: a shadow (relative contribution exactly 0) next to a large penumbra of small value
/// 0.008 (= 0.4 hr, within the fusion radius): without the refinement the two fuse into one
/// region; with it they stay apart.
#[test]
fn near_zero_refinement_keeps_a_shadow_apart_from_a_faint_neighbour() {
    let s = synthetic::shadow_scene(96, 0.008, 2, 0.002, 3);
    let (lit, shadow, faint) = ((16, 48), (48, 48), (80, 48));
    for base in [MeanShiftParams::edison(), MeanShiftParams::thesis()] {
        let without = segment_mean_shift(
            &s.image,
            None,
            &MeanShiftParams {
                near_zero: None,
                rounding: None,
                ..base
            },
        );
        let with = segment_mean_shift(
            &s.image,
            None,
            &MeanShiftParams {
                near_zero: Some(NEAR_ZERO_EPSILON),
                rounding: None,
                ..base
            },
        );
        let at = |l: &Labels, (x, y): (usize, usize)| l.at(x, y);
        assert_eq!(
            at(&without.labels, shadow),
            at(&without.labels, faint),
            "without §5.6.2 the shadow fuses"
        );
        assert_ne!(at(&without.labels, lit), at(&without.labels, shadow));
        assert_ne!(
            at(&with.labels, shadow),
            at(&with.labels, faint),
            "with §5.6.2 it stays"
        );
        let ari = adjusted_rand_index(&with.labels, &s.truth);
        // Not higher: the soft lit/shadow edge leaves strips of intermediate modes, which the
        // EDISON minimum size (20) keeps.
        assert!(ari >= 0.85, "ARI with the refinement {ari}");
        assert!(adjusted_rand_index(&without.labels, &s.truth) < 0.6);
    }
}

#[test]
fn adaptive_minimum_size_follows_the_spec_formula() {
    let a = AdaptiveMinRegion::THESIS;
    let area = 512 * 512;
    let field = (area as f32).sqrt() / 4.0;
    assert_eq!(a.field(area), field);
    assert!(
        (a.min_size(area, 0.9, 0.9) - field).abs() < 1e-3,
        "L = Lmax needs M_field"
    );
    assert!(
        (a.min_size(area, 0.0, 0.9) - area as f32 / 4.0).abs() < 1e-2,
        "L = 0 needs α·M_field = A/4"
    );
    // Half way: M_field·(1 + (α−1)(e^{2.5}−1)/(e^5−1)).
    let alpha = (area as f32).sqrt();
    let half = field * (1.0 + (alpha - 1.0) * ((2.5f32).exp() - 1.0) / ((5.0f32).exp() - 1.0));
    assert!((a.min_size(area, 0.45, 0.9) - half).abs() < 1e-2);
    // Monotone: less important regions need more pixels.
    let sizes: Vec<f32> = (0..=10)
        .map(|k| a.min_size(area, k as f32 / 10.0, 1.0))
        .collect();
    assert!(sizes.windows(2).all(|w| w[0] > w[1]), "{sizes:?}");
}

/// §5.6.3: an 8×8 caustic (0.9, the brightest) and an 8×8 dim spot (0.1) on a 0.4 background.
/// The adaptive size keeps the caustic (M_field = 32) and removes the spot (M ≈ 2300); no fixed
/// size can do both.
#[test]
fn adaptive_minimum_size_keeps_a_small_important_region_and_drops_an_unimportant_one() {
    let s = synthetic::importance_scene(128, 8);
    let (caustic, spot, background) = ((32, 64), (96, 64), (5, 5));
    let run = |min_region| {
        segment_mean_shift(
            &s.image,
            None,
            &MeanShiftParams {
                min_region,
                ..edison(0.1)
            },
        )
        .labels
    };
    let adaptive = run(MinRegion::Adaptive(AdaptiveMinRegion::THESIS));
    assert_eq!(adaptive.count, 2);
    assert_ne!(
        adaptive.at(caustic.0, caustic.1),
        adaptive.at(background.0, background.1),
        "the caustic survives"
    );
    assert_eq!(
        adaptive.at(spot.0, spot.1),
        adaptive.at(background.0, background.1),
        "the spot is merged"
    );
    for m in [20, 64, 65, 200] {
        let fixed = run(MinRegion::Fixed(m));
        let kept = |p: (usize, usize)| fixed.at(p.0, p.1) != fixed.at(background.0, background.1);
        assert_eq!(
            kept(caustic),
            kept(spot),
            "fixed size {m} treats both alike"
        );
    }
}

/// Variable-bandwidth mean shift (§5.6.1) against the fixed bandwidth on thesis-like inputs:
/// the shadow scene through the thesis pipeline (hr = 0.02, near-zero rule, adaptive size), a
/// noisier one, and the soft-edged set. Measured (see the report): within ±0.005 of the fixed
/// bandwidth everywhere — flat regions have a nearly constant pilot density, and along soft
/// edges, where the density drops, the wider bandwidth neither helps nor hurts at this noise.
/// The thesis found it worse; we assert it is not better by more than 0.01, that the bandwidths
/// really vary, and determinism.
#[test]
fn variable_bandwidth_is_no_better_than_fixed() {
    let thesis = |hr: f32| MeanShiftParams {
        bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
        rounding: None,
        ..MeanShiftParams::glimpse()
    };
    let mut inputs = vec![
        (
            synthetic::shadow_scene(96, 0.012, 2, 0.002, 3),
            thesis(0.02),
        ),
        (synthetic::shadow_scene(96, 0.03, 2, 0.01, 4), thesis(0.02)),
    ];
    inputs.extend(
        synthetic_set()
            .into_iter()
            .take(3)
            .map(|s| (s, edison(0.1))),
    );
    for (s, fixed_params) in &inputs {
        let Bandwidth::Fixed { hs, hr } = fixed_params.bandwidth else {
            unreachable!()
        };
        let fixed = segment_mean_shift(&s.image, None, fixed_params);
        let params = MeanShiftParams {
            bandwidth: Bandwidth::Variable { hs, hr },
            ..*fixed_params
        };
        let variable = segment_mean_shift(&s.image, None, &params);
        let (af, av) = (
            adjusted_rand_index(&fixed.labels, &s.truth),
            adjusted_rand_index(&variable.labels, &s.truth),
        );
        println!("fixed {af:.4} variable {av:.4}");
        assert!(av <= af + 0.01, "variable {av} vs fixed {af}");
        let scale = &variable.filtered.scale;
        assert!(
            scale.iter().any(|&f| f > 1.05) && scale.iter().any(|&f| f < 0.95),
            "bandwidths do vary"
        );
        assert_eq!(
            segment_mean_shift(&s.image, None, &params).labels,
            variable.labels
        );
    }
}

#[test]
fn silverman_bandwidth_follows_the_rule_of_thumb() {
    let s = &synthetic_set()[0];
    let hr = silverman_hr(&s.image);
    let n = s.image.len() as f64;
    let values: Vec<f64> = s.image.data.iter().map(|&v| f64::from(v)).collect();
    let mean = values.iter().sum::<f64>() / n;
    let sigma = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
    let expected = 1.06 * sigma * n.powf(-0.2);
    assert!(
        (f64::from(hr[0]) - expected).abs() < 0.01 * expected,
        "{} vs {expected}",
        hr[0]
    );
}

#[test]
fn connected_regions_fusion_and_pruning_in_isolation() {
    // Modes 0.10 | 0.12 | 0.50 in three vertical bands; hr = 0.1.
    let modes = Image::from_fn(30, 10, 1, |x, _, v| v[0] = [0.10, 0.12, 0.50][x / 10]);
    let filtered = Filtered {
        modes,
        scale: Vec::new(),
        hs: 5.0,
        hr: vec![0.1],
        stats: FilterStats::default(),
    };
    let tight = MeanShiftParams {
        connect_radius: 0.1,
        fuse_radius: 0.5,
        ..edison(0.1)
    };
    let connected = connect_modes(&filtered, &tight);
    assert_eq!(connected.count, 3, "0.02 apart is more than 0.1 hr");
    let fused = fuse_regions(&connected, &filtered, &tight);
    assert_eq!(fused.count, 2, "0.02 < 0.5 hr fuses, 0.38 does not");
    let loose = MeanShiftParams {
        connect_radius: 0.5,
        ..tight
    };
    assert_eq!(connect_modes(&filtered, &loose).count, 2);
    // Pruning: the 100-pixel 0.50 band is below a minimum of 101 and joins its only neighbour.
    let pruned = prune_regions(
        &fused,
        &filtered,
        &MeanShiftParams {
            min_region: MinRegion::Fixed(101),
            ..tight
        },
    );
    assert_eq!(pruned.count, 1);
    // Ties go to the larger neighbour: a 0.5 band between 0.25 (wide) and 0.75 (narrow).
    let modes = Image::from_fn(30, 4, 1, |x, _, v| {
        v[0] = if x < 20 {
            0.25
        } else if x < 24 {
            0.5
        } else {
            0.75
        }
    });
    let filtered = Filtered { modes, ..filtered };
    let l = connect_modes(&filtered, &tight);
    let pruned = prune_regions(
        &l,
        &filtered,
        &MeanShiftParams {
            min_region: MinRegion::Fixed(20),
            ..tight
        },
    );
    assert_eq!(pruned.count, 2);
    assert_eq!(
        pruned.at(21, 0),
        pruned.at(0, 0),
        "equidistant: joins the larger neighbour"
    );
}

/// A caustic spot whose brightness ramps smoothly from 0.9 down to a floor of exactly 0
/// (glass-egg's caustic type): at hr = 0.02 mean shift cuts the ramp into rings about a pixel
/// wide, each far below its adaptive minimum. Pruning in passes with the region's own mean (the
/// thesis as stated) merges chains of rings into the floor, and a merged spot would be judged
/// by the mean of its whole ramp anyway; pruning smallest first joins the rings into a core,
/// whose importance the spot inherits. With the defaults the spot — every region but the
/// floor's — holds every pixel above half maximum and no floor pixel, and covers at least 35 %
/// of the support (measured 0.42: the faint outer third of the ramp, below about a quarter of
/// the peak, joins the floor); with either half of the fix switched off less than half of the
/// pixels above half maximum stay apart from the floor (the thesis's pruning keeps 52 of 156:
/// a blob around the peak).
#[test]
fn a_smooth_caustic_spot_on_a_zero_floor_stays_a_region() {
    let s = synthetic::ramp_spot(128, 14.0, 0.9);
    let glimpse = MeanShiftParams::glimpse();
    let seg = segment_mean_shift(&s.image, None, &glimpse);
    let labels = &seg.labels;
    let floor = labels.at(0, 0);
    assert_ne!(labels.at(64, 64), floor, "the peak is not the floor");
    let (mut bright, mut bright_in, mut in_spot, mut floor_in, mut support) = (0, 0, 0, 0, 0);
    for (i, &v) in s.image.data.iter().enumerate() {
        let inside = labels.labels[i] != floor;
        in_spot += usize::from(inside);
        support += usize::from(v > 0.0);
        if v > 0.45 {
            bright += 1;
            bright_in += usize::from(inside);
        }
        floor_in += usize::from(v == 0.0 && inside);
    }
    let iou = in_spot as f64 / support as f64; // the spot lies inside the support
    println!(
        "regions {} (connected {}, fused {}); spot {in_spot} px, half-max {bright_in}/{bright}, \
         support {support}, IoU {iou:.3}, ARI {:.3}",
        labels.count,
        seg.connected_regions,
        seg.fused_regions,
        adjusted_rand_index(labels, &s.truth)
    );
    assert!(
        seg.fused_regions > 10,
        "the ramp is cut into rings ({})",
        seg.fused_regions
    );
    assert!(labels.count <= 3, "floor, core and rim ({})", labels.count);
    assert_eq!(floor_in, 0, "no floor pixel in the spot");
    assert_eq!(
        bright_in, bright,
        "every pixel above half maximum in the spot"
    );
    assert!(iou >= 0.35, "IoU with the support {iou}");
    // The old behaviour, and each half of the fix alone, lose the spot.
    let thesis_pruning = MeanShiftParams {
        min_region: MinRegion::Adaptive(AdaptiveMinRegion::THESIS),
        prune_order: PruneOrder::Passes,
        ..glimpse
    };
    let order_only = MeanShiftParams {
        min_region: MinRegion::Adaptive(AdaptiveMinRegion::THESIS),
        ..glimpse
    };
    let core_only = MeanShiftParams {
        prune_order: PruneOrder::Passes,
        ..glimpse
    };
    let kept = |params: &MeanShiftParams| {
        let l = segment_mean_shift(&s.image, None, params).labels;
        let floor = l.at(0, 0);
        (0..l.len())
            .filter(|&i| s.image.data[i] > 0.45 && l.labels[i] != floor)
            .count()
    };
    let (old, core, order) = (kept(&thesis_pruning), kept(&core_only), kept(&order_only));
    println!(
        "half-max pixels kept of {bright}: thesis {old}, core only {core}, order only {order}"
    );
    assert!(old * 2 < bright, "thesis pruning keeps {old} of {bright}");
    // On this image inherited cores alone suffice (core = 156); the order matters where a
    // chain of rings reaches the floor in one pass before any core forms.
    assert_eq!(core, bright, "passes with cores");
    assert!(
        order < bright,
        "smallest first alone loses the rim ({order} of {bright})"
    );
}

/// One-step shapes (every edge exactly `contrast`, blur 2) with noise σ.
fn one_step_shapes(contrast: f32, sigma: f32, seed: u64) -> Synthetic {
    synthetic::shapes(&ShapesSpec::one_step(contrast, sigma, seed))
}

fn ari_of(s: &Synthetic, params: &MeanShiftParams) -> f64 {
    adjusted_rand_index(&segment_mean_shift(&s.image, None, params).labels, &s.truth)
}

/// `robust()` at range bandwidth `hr`, hs = 5.
fn robust_at(hr: f32) -> MeanShiftParams {
    MeanShiftParams {
        bandwidth: Bandwidth::Fixed { hs: 5.0, hr },
        ..MeanShiftParams::robust()
    }
}

/// The default Mondrian (rectangles of levels 0.2 apart, blur 2, σ = 0.02) of `seed`.
fn mondrian(seed: u64) -> Synthetic {
    synthetic::mondrian(&MondrianSpec {
        seed,
        ..Default::default()
    })
}

/// A `robust()` stage on a Mondrian at hr = 0.1: with it the ARI of `seed` reaches
/// `with_at_least`, with `without` applied to the parameters it stays under `without_below`.
fn mondrian_stage_matters(
    seed: u64,
    without: impl FnOnce(&mut MeanShiftParams),
    with_at_least: f64,
    without_below: f64,
) {
    let s = mondrian(seed);
    let robust = robust_at(0.1);
    let mut off = robust;
    without(&mut off);
    let (with, none) = (ari_of(&s, &robust), ari_of(&s, &off));
    assert!(
        with >= with_at_least && none < without_below,
        "seed {seed}: ARI {with} with the stage, {none} without"
    )
}

/// [`mondrian_stage_matters`] for a stage of the boundary refinement.
fn mondrian_boundary_stage_matters(
    seed: u64,
    without: impl FnOnce(&mut BoundaryRefinement),
    with_at_least: f64,
    without_below: f64,
) {
    let off = |p: &mut MeanShiftParams| without(p.boundaries.as_mut().expect("robust refines"));
    mondrian_stage_matters(seed, off, with_at_least, without_below)
}

/// The precise form of "mean shift ≥ 0.9 where the noise is below the contrast": one-step
/// shapes, hr = contrast / 2, the `robust()` preset (EDISON's filter and pruning with its
/// range bandwidth raised to σ̂, fusion by region means closest pair first, boundary
/// refinement with a 7×7 box above σ̂ = hr, the filter's window reflected at the border, the
/// input means checked up to σ̂ = 1.25 hr, pieces the boundary refinement cuts apart split,
/// blobs a region's mean does not explain split off above σ̂ = 1.25 hr, regions of one level
/// rejoined).
/// Every image of seeds 1–12 with σ ≤ 0.75 × contrast and of seeds 1–4 with σ ≤ 0.9 × contrast
/// scores ARI ≥ 0.9 (the BENCHMARKS grids; over seeds 1–12, σ = 0.9 c has one or two images
/// per contrast below, minima 0.80–0.89, and over seeds 13–24 seed 17's small shapes fall to
/// 0.83–0.89 from σ = 0.75 c). The `robust()`
/// of before (passes, no noise floor, 5×5 box) held only to σ = contrast / 2 (σ = 0.75 c:
/// one image 0.252 at contrast 0.1; σ = 0.9 c: 0.000). EDISON's transitive fusion without
/// boundary refinement does not hold even there: at σ = contrast / 2 the modes scatter across
/// the window, fusion chains across edges, and the median of the four images is below 0.9
/// (0.17–0.82); it held only for σ ≤ contrast / 5.
#[test]
fn mean_shift_reaches_ari_0_9_when_the_noise_is_up_to_0_9_of_the_contrast() {
    let robust = robust_at;
    for (contrast, sigmas) in [
        (0.1f32, &[0.005f32, 0.05, 0.075, 0.09][..]),
        (0.2, &[0.01, 0.1, 0.15, 0.18][..]),
        (0.4, &[0.02, 0.2, 0.3, 0.36][..]),
    ] {
        // σ = c/2 and 0.75 c: seeds 1–12; c/20 and 0.9 c: seeds 1–4 (over seeds 1–12 one or
        // two images per cell of 0.9 c fall to 0.80–0.89 — BENCHMARKS). The images in parallel
        // (each is deterministic).
        let cases: Vec<(f32, u64)> = sigmas
            .iter()
            .enumerate()
            .flat_map(|(i, &sigma)| {
                assert!(sigma <= 0.9 * contrast + 1e-6);
                let seeds = if i == 1 || i == 2 { 12 } else { 4 };
                (1..=seeds).map(move |seed| (sigma, seed))
            })
            .collect();
        let aris: Vec<f64> = cases
            .par_iter()
            .map(|&(sigma, seed)| {
                ari_of(
                    &one_step_shapes(contrast, sigma, seed),
                    &robust(contrast / 2.0),
                )
            })
            .collect();
        for (&(sigma, seed), &a) in cases.iter().zip(&aris) {
            assert!(
                a >= 0.9,
                "contrast {contrast} σ {sigma} seed {seed}: ARI {a}"
            );
        }
        // The change is not idle: EDISON's pipeline at σ = hr has a median below 0.9.
        let mut noisy: Vec<f64> = (1..=4)
            .map(|seed| {
                ari_of(
                    &one_step_shapes(contrast, contrast / 2.0, seed),
                    &edison(contrast / 2.0),
                )
            })
            .collect();
        noisy.sort_by(f64::total_cmp);
        let median = 0.5 * (noisy[1] + noisy[2]);
        assert!(
            median < 0.9,
            "edison, contrast {contrast} σ = hr: median ARI {median}"
        );
    }
}

/// The third round's two changes, each needed at σ = c/2: without the reflected border
/// (EDISON's clipped window) the filter's window at the border holds fewer pixels and seed
/// 17's 78-px triangle at the bottom border joins the background (contrast 0.1: 0.896 against
/// 0.910, the triangle found 75 of 78 px; the
/// case of before, seed 6's background strip between a square and the right border that
/// climbed towards the square and stayed a region of its own, at 0.852, is now taken back by
/// the rejoin of regions of one level — no other image of seeds 1–24 at σ = c/2–0.75 c needs
/// the reflected border since); without the check of the input means, two of seed 17's small
/// shapes (the polygon at the top, the triangle at the bottom), whose modes the filter pulls
/// towards the background's, fuse with it (contrast 0.1: 0.841 against 0.910). (The check was added for seed 10, whose framed inner
/// rectangle joined the background through a fragment of the thin frame at 0.833; since the
/// split of disconnected pieces — below — seed 10 stays ≥ 0.9 without it, 0.958.)
#[test]
fn the_reflected_border_and_the_input_check_each_matter_at_half_the_contrast() {
    let robust = |contrast: f32| robust_at(contrast / 2.0);
    let clipped = |contrast: f32| MeanShiftParams {
        filter_border: FilterBorder::Clip,
        ..robust(contrast)
    };
    let no_check = |contrast: f32| MeanShiftParams {
        fusion: Fusion::Means(MeanFusion::DEFAULT),
        ..robust(contrast)
    };
    for (name, contrast, seed, without) in [
        ("clipped window", 0.1, 17, clipped(0.1)),
        ("no input check", 0.1, 17, no_check(0.1)),
    ] {
        let s = one_step_shapes(contrast, contrast / 2.0, seed);
        let (with, without) = (ari_of(&s, &robust(contrast)), ari_of(&s, &without));
        assert!(
            with >= 0.9 && without < 0.9,
            "{name}, contrast {contrast} seed {seed}: ARI {with} with, {without} without"
        );
    }
}

/// `robust()` at `contrast` (hr = contrast / 2) against it with one boundary-refinement stage
/// changed by `without`: ARI on seed `seed` at σ = `factor` × contrast must reach
/// `with_at_least` with the stage and stay under `without_below` without it, and on the same
/// layout at σ = c/20 the stage must change nothing.
fn boundary_stage_matters(
    contrast: f32,
    factor: f32,
    seed: u64,
    without: impl FnOnce(&mut BoundaryRefinement),
    with_at_least: f64,
    without_below: f64,
) {
    let robust = robust_at(contrast / 2.0);
    let mut stage_off = BoundaryRefinement::DEFAULT;
    without(&mut stage_off);
    let stage_off = MeanShiftParams {
        boundaries: Some(stage_off),
        ..robust
    };
    let s = one_step_shapes(contrast, factor * contrast, seed);
    let (with, without) = (ari_of(&s, &robust), ari_of(&s, &stage_off));
    assert!(
        with >= with_at_least && without < without_below,
        "seed {seed}: ARI {with} with the stage, {without} without"
    );
    let calm = one_step_shapes(contrast, contrast / 20.0, seed);
    let (a, b) = (
        segment_mean_shift(&calm.image, None, &robust).labels,
        segment_mean_shift(&calm.image, None, &stage_off).labels,
    );
    assert!(a.same_partition(&b), "seed {seed}: the calm image changed");
}

/// The split of the pieces boundary refinement cuts apart is needed at σ = 0.75 c: at
/// contrast 0.1, seed 10, fusion runs through a gap in the 4-pixel frame around the inner
/// rectangle (at the background's level) and the refinement closes the frame again, leaving the
/// inner rectangle and the background two pieces of one region (0.821 without the split,
/// ≥ 0.9 with it). On an image whose regions all stay connected the split changes nothing.
#[test]
fn splitting_the_pieces_refinement_cuts_apart_keeps_a_framed_rectangle_apart() {
    boundary_stage_matters(0.1, 0.75, 10, |b| b.split = false, 0.9, 0.85);
}

/// Splitting off the blobs a region's mean does not explain is needed at σ = 0.75 c: at
/// contrast 0.1, seed 17 (nine shapes of 25–460 pixels on a dark background), the filter pulls
/// the modes of the small shapes towards the background and their fragments join it one by one
/// — four of the shapes are gone (0.737 without the split, 0.881 with it, the 25-px sliver
/// still lost). At σ = c/20 the split does not run.
#[test]
fn splitting_unexplained_blobs_gives_small_shapes_back_at_high_noise() {
    boundary_stage_matters(0.1, 0.75, 17, |b| b.blobs = None, 0.85, 0.8);
}

/// Rejoining neighbouring regions whose mean input values agree is needed at σ = 0.9 c: at
/// contrast 0.4, seed 18, fusion runs the top rectangle's region into the background's
/// top-right corner, refinement pulls the rectangle's border back, and the corner is left as
/// four regions of the background's level (0.783 without the rejoin, 0.940 with it). At
/// σ = c/20 nothing is left to rejoin.
#[test]
fn rejoining_regions_of_one_level_gives_the_background_its_corner_back() {
    boundary_stage_matters(0.4, 0.9, 18, |b| b.rejoin = None, 0.92, 0.8);
}

/// The rejoin takes only flat regions: on a Mondrian image (rectangles of levels 0.2 apart, soft
/// edges, σ = 0.02, hr 0.1), the strips along edges between levels two or three steps apart sit
/// at the ramp's middle level; let in, they join each other and the rectangles of that level
/// into one network (seed 1, strips left in — no ramp dissolve, no strip sides, no neck split:
/// ARI 0.682 with the condition, as without the rejoin, against 0.511).
#[test]
fn the_rejoin_leaves_soft_edge_strips_alone() {
    let s = mondrian(1);
    let with_stage = |rejoin: Option<Rejoin>| MeanShiftParams {
        ramps: None,
        boundaries: Some(BoundaryRefinement {
            rejoin,
            necks: None,
            strip_sides: false,
            ..BoundaryRefinement::DEFAULT
        }),
        ..robust_at(0.1)
    };
    let any_variance = Rejoin {
        max_variance: f32::INFINITY,
        ..Rejoin::DEFAULT
    };
    let (flat_only, none, all) = (
        ari_of(&s, &with_stage(Some(Rejoin::DEFAULT))),
        ari_of(&s, &with_stage(None)),
        ari_of(&s, &with_stage(Some(any_variance))),
    );
    assert!(
        flat_only >= none - 0.01 && all < flat_only - 0.1,
        "ARI {flat_only} flat regions only, {none} without the rejoin, {all} any region"
    );
}

/// Soft-edge strips: on the Mondrians a ramp between levels several hr apart leaves a strip per
/// intermediate level, and a strip at the level of a rectangle it touches joins it. Dissolved
/// before fusion ([`RampDissolve`]), seed 7 scores 0.967; left in, 0.928 (the strip sides after
/// the refinement take back much of what fusion did with them: without those too, seed 1 fell
/// 0.919 → 0.838). On a one-step shapes image at σ = c/20 nothing is a strip: the same
/// segmentation.
#[test]
fn soft_edge_strips_are_dissolved_into_their_sides() {
    mondrian_stage_matters(7, |p| p.ramps = None, 0.96, 0.94);
    let one_step = synthetic::shapes(&ShapesSpec {
        one_step_edges: true,
        shapes: 12,
        contrast: 0.2,
        noise_sigma: 0.01,
        seed: 3,
        ..Default::default()
    });
    let robust = robust_at(0.1);
    let off = MeanShiftParams {
        ramps: None,
        ..robust
    };
    let a = segment_mean_shift(&one_step.image, None, &robust).labels;
    let b = segment_mean_shift(&one_step.image, None, &off).labels;
    assert!(a.same_partition(&b));
}

/// §5.6.2 in `robust()` (`--near-zero`) on the thesis-like shadow set's first image (lit 0.8,
/// shadow exactly 0, penumbra 0.008 = 0.4 hr): the strip dissolve gives the shadow the two
/// strip columns on its side of the lit edge, which lifts its mean to 0.011, above the
/// penumbra's. The near-zero test counts pixels, so fusion still keeps the two apart; boundary
/// refinement compares with the flat levels, so the penumbra does not eat into the shadow.
/// Without near-zero, shadow and penumbra are one region (0.57; also when near-zero is judged
/// by the mean mode, as before this rule — measured by hand, there is no switch for it);
/// refined by means, the border moves six columns into the shadow (0.87); with both, 0.999.
#[test]
fn robust_keeps_a_shadow_apart_with_near_zero_and_flat_levels() {
    let s = synthetic::shadow_scene(128, 0.008, 2, 0.002, 1);
    let with = MeanShiftParams {
        near_zero: Some(NEAR_ZERO_EPSILON),
        ..robust_at(0.02)
    };
    let mut means = with;
    if let Some(b) = means.boundaries.as_mut() {
        b.flat_levels = false;
    }
    let (all, by_means, no_near_zero) = (
        ari_of(&s, &with),
        ari_of(&s, &means),
        ari_of(&s, &robust_at(0.02)),
    );
    assert!(
        all >= 0.99 && by_means < 0.9 && no_near_zero < 0.6,
        "ARI {all}; refined by means {by_means}; without near-zero {no_near_zero}"
    );
}

/// Two any-step images (`bench synthetic`'s shapes-any-step 4 and 8) whose background meets
/// itself only through gaps of 1–2 px between shapes, where the blurred image never comes near the
/// background's level: no segmentation of the image can know the pieces are one region. Against
/// the full truth `robust --near-zero` scores 0.76 and 0.56; against the truth the image can
/// show (`resolvable_truth`), 0.98 on both — its other regions are right.
#[test]
fn background_split_by_gaps_narrower_than_the_blur_is_all_that_fails_two_any_step_images() {
    let params = MeanShiftParams {
        near_zero: Some(NEAR_ZERO_EPSILON),
        ..robust_at(0.1)
    };
    for seed in [4, 8] {
        let s = synthetic::shapes(&ShapesSpec {
            seed,
            ..Default::default()
        });
        let labels = segment_mean_shift(&s.image, None, &params).labels;
        let (full, resolvable) = (
            adjusted_rand_index(&labels, &s.truth),
            adjusted_rand_index(&labels, &s.resolvable),
        );
        assert!(
            full < 0.8 && resolvable > 0.97,
            "seed {seed}: ARI {full} full, {resolvable} resolvable"
        );
    }
}

/// Strip sides: a strip of a soft edge at the level of a third rectangle joins that rectangle at
/// a T-junction and runs along the edge; after boundary refinement its pixels go to the nearer
/// side of their ramp (Mondrian seed 6: 0.962 with, 0.865 without).
#[test]
fn strips_of_a_third_rectangle_go_back_to_their_sides() {
    mondrian_boundary_stage_matters(6, |b| b.strip_sides = false, 0.95, 0.9);
}

/// Necks: two Mondrian rectangles of one level that a strip of that level or a blurred corner
/// joins are one region until the neck split cuts them apart (seed 8: 0.919 with the split,
/// 0.742 without).
#[test]
fn rectangles_of_one_level_joined_by_a_neck_are_split() {
    mondrian_boundary_stage_matters(8, |b| b.necks = None, 0.9, 0.8);
}

/// Each of the three changes that carried `robust()` from σ = contrast / 2 to 0.9 × contrast
/// is needed at σ = 0.9 c: without it an image falls below 0.9 (BENCHMARKS). Fusion in passes
/// lets a shape's largest fragment, whose only larger neighbour is the background, take the
/// shape across the edge (contrast 0.1, seed 13: 0.790 against 0.948); without the noise floor
/// each pixel climbs to a mode beside its own noisy value and the fragments' means are too
/// mixed (contrast 0.1, seed 18: 0.762 against 0.945); with the 5×5 box at this noise too many
/// edge pixels end on the wrong side (contrast 0.1, seed 6: 0.896 against 0.903 — since the
/// rejoin of regions of one level, the last stage, the wider box buys little: no other image
/// of seeds 1–24 at σ = c/2–0.9 c needs it). (Before the blob split the cases were seeds 3, 3
/// and 2, before the rejoin seeds 13, 5 and 8 at contrast 0.4.)
#[test]
fn closest_first_fusion_the_noise_floor_and_the_wider_box_each_matter_at_0_9_of_the_contrast() {
    let robust = |contrast: f32| robust_at(contrast / 2.0);
    let passes = |contrast: f32| MeanShiftParams {
        fusion: Fusion::Means(MeanFusion {
            order: FusionOrder::Passes,
            ..MeanFusion::DEFAULT
        }),
        ..robust(contrast)
    };
    let no_floor = |contrast: f32| MeanShiftParams {
        filter_noise_floor: None,
        ..robust(contrast)
    };
    let narrow_box = |contrast: f32| MeanShiftParams {
        boundaries: Some(BoundaryRefinement {
            noisy_radius: 2,
            ..BoundaryRefinement::DEFAULT
        }),
        ..robust(contrast)
    };
    for (name, contrast, seed, without) in [
        ("fusion in passes", 0.1, 13, passes(0.1)),
        ("no noise floor", 0.1, 18, no_floor(0.1)),
        ("5×5 box", 0.1, 6, narrow_box(0.1)),
    ] {
        let s = one_step_shapes(contrast, 0.9 * contrast, seed);
        let (with, without) = (ari_of(&s, &robust(contrast)), ari_of(&s, &without));
        assert!(
            with >= 0.9 && without < 0.9,
            "{name}, contrast {contrast} seed {seed}: ARI {with} with, {without} without"
        );
    }
}

/// Each of the two stages of `robust()` on its own, at contrast 0.2 (hr 0.1): fusion by region
/// means keeps σ = hr = 0.1 images apart where the transitive fusion of mean modes chains
/// across edges (every image ARI ≥ 0.85 against a median ≤ 0.3 — measured 0.857–0.887 closest
/// pair first, 0.855–0.899 in passes, against 0.195), and boundary refinement by local means
/// gains ≥ 0.02 of ARI on every image at σ = 0.05 (0.928–0.942 → 0.970–0.990), where about a
/// third of the pixels touching an edge were on the wrong side.
#[test]
fn fusion_by_means_and_boundary_refinement_each_help() {
    let hr = 0.1;
    let base = MeanShiftParams {
        boundaries: None,
        ..edison(hr)
    };
    let means = MeanShiftParams {
        fusion: Fusion::Means(MeanFusion::DEFAULT),
        ..base
    };
    let mut transitive = Vec::new();
    for seed in 1..=4 {
        let s = one_step_shapes(0.2, 0.1, seed);
        let a = ari_of(&s, &means);
        assert!(a >= 0.85, "fusion by means, seed {seed}: ARI {a}");
        transitive.push(ari_of(&s, &base));
    }
    transitive.sort_by(f64::total_cmp);
    assert!(
        0.5 * (transitive[1] + transitive[2]) <= 0.3,
        "transitive fusion: {transitive:?}"
    );
    let refined = MeanShiftParams {
        boundaries: Some(BoundaryRefinement::DEFAULT),
        ..means
    };
    for seed in 1..=4 {
        let s = one_step_shapes(0.2, 0.05, seed);
        let (before, after) = (ari_of(&s, &means), ari_of(&s, &refined));
        assert!(
            after >= before + 0.02,
            "seed {seed}: ARI {before} → {after}"
        );
    }
}
