//! Segmentation helpers with exact answers: the adjusted Rand index, label bookkeeping, region
//! statistics, the synthetic generators and DD05's rectangular pyramid.

use glimpse::segment::synthetic::{self, MondrianSpec, ShapesSpec, SplitMix64};
use glimpse::segment::*;

fn labels(width: usize, v: &[u32]) -> Labels {
    Labels::new(width, v.len() / width, v.to_vec())
}

#[test]
fn ari_of_identical_partitions_is_one_whatever_the_ids() {
    let a = labels(3, &[0, 0, 1, 1, 2, 2]);
    let b = labels(3, &[5, 5, 0, 0, 9, 9]);
    assert_eq!(adjusted_rand_index(&a, &a), 1.0);
    assert_eq!(adjusted_rand_index(&a, &b), 1.0);
    // Degenerate margins: both one region.
    let one = Labels::constant(3, 2);
    assert_eq!(adjusted_rand_index(&one, &one), 1.0);
}

/// By hand: a = {0,0,0,1,1,1}, b = {0,0,1,1,2,2}. Contingency cells 2,1 / 1,2 give
/// Σ C(nᵢⱼ,2) = 2; row pairs 3 + 3 = 6, column pairs 1+1+1 = 3, C(6,2) = 15; expected
/// 6·3/15 = 1.2, max ½(6+3) = 4.5; ARI = (2 − 1.2)/(4.5 − 1.2) = 8/33.
#[test]
fn ari_matches_a_hand_computed_example() {
    let a = labels(6, &[0, 0, 0, 1, 1, 1]);
    let b = labels(6, &[0, 0, 1, 1, 2, 2]);
    let ari = adjusted_rand_index(&a, &b);
    assert!((ari - 8.0 / 33.0).abs() < 1e-12, "{ari}");
    assert!(
        (adjusted_rand_index(&b, &a) - ari).abs() < 1e-15,
        "symmetric"
    );
    // One region against all singletons: no agreement beyond chance.
    let one = Labels::constant(6, 1);
    let singletons = labels(6, &[0, 1, 2, 3, 4, 5]);
    assert_eq!(adjusted_rand_index(&one, &singletons), 0.0);
}

#[test]
fn canonical_form_and_contiguous_relabelling() {
    let l = labels(4, &[7, 7, 2, 2, 9, 2, 2, 7]);
    let c = l.canonical();
    assert_eq!(c.labels, vec![0, 0, 1, 1, 2, 1, 1, 0]);
    assert_eq!(c.count, 3);
    assert!(l.same_partition(&c));
    let mut m = l.clone();
    let map = relabel_contiguous(&mut m);
    assert_eq!(m.labels, vec![1, 1, 0, 0, 2, 0, 0, 1], "order of ids kept");
    assert_eq!((map[2], map[7], map[9], map[0]), (0, 1, 2, u32::MAX));
    assert!(m.is_contiguous() && !l.is_contiguous());
}

#[test]
fn region_statistics_and_adjacency() {
    // 0 0 1
    // 0 2 1
    let l = labels(3, &[0, 0, 1, 0, 2, 1]);
    let image = Image::from_channel(3, 2, vec![1.0, 3.0, 5.0, 2.0, 7.0, 6.0]);
    let s = RegionStats::compute(&l, &image);
    assert_eq!(s.area, vec![3, 2, 1]);
    assert_eq!(s.mean(0), &[2.0]);
    assert_eq!(s.mean(1), &[5.5]);
    assert_eq!(
        s.bbox[0],
        Rect {
            x: 0,
            y: 0,
            width: 2,
            height: 2
        }
    );
    assert_eq!(s.first_pixel, vec![0, 2, 4]);
    let four = Adjacency::compute(&l, Connectivity::Four);
    assert_eq!(four.neighbours(0), &[1, 2]);
    assert_eq!(four.neighbours(2), &[0, 1]);
    // Only diagonal contact: 1 (at (2,0)) and the 0 at (1,0)… are 4-adjacent already; build a
    // pure diagonal case.
    let d = labels(2, &[0, 1, 1, 0]);
    assert_eq!(
        Adjacency::compute(&d, Connectivity::Four).neighbours(0),
        &[1]
    );
    let c4 = connected_components(2, 2, Connectivity::Four, |i, j| d.labels[i] == d.labels[j]);
    let c8 = connected_components(2, 2, Connectivity::Eight, |i, j| d.labels[i] == d.labels[j]);
    assert_eq!(
        (c4.count, c8.count),
        (4, 2),
        "diagonal pixels join only under 8-connectivity"
    );
}

#[test]
fn synthetic_images_are_reproducible_and_truthful() {
    let spec = ShapesSpec {
        one_step_edges: true,
        shapes: 12,
        ..Default::default()
    };
    let a = synthetic::shapes(&spec);
    let b = synthetic::shapes(&spec);
    assert_eq!(a, b, "same seed, same image");
    assert_ne!(
        a.image,
        synthetic::shapes(&ShapesSpec { seed: 2, ..spec }).image
    );
    assert!(a.image.data.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(a.truth.count >= 3, "shapes were placed");
    // Every edge of a one-step image has contrast exactly 0.2.
    let clean = &a.clean;
    for y in 0..clean.height {
        for x in 0..clean.width - 1 {
            let d = (clean.at(x, y)[0] - clean.at(x + 1, y)[0]).abs();
            assert!(d < 1e-6 || (d - 0.2).abs() < 1e-5, "edge contrast {d}");
        }
    }
    // The noise is Gaussian with the requested σ (flat-region residuals).
    let flat = synthetic::add_noise(
        &Image::from_channel(256, 256, vec![0.5; 65536]),
        0.02,
        4,
        false,
    );
    let n = flat.data.len() as f64;
    let mean = flat.data.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    let sd = (flat
        .data
        .iter()
        .map(|&v| (f64::from(v) - mean).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    assert!(
        (mean - 0.5).abs() < 5e-4 && (sd - 0.02).abs() < 5e-4,
        "mean {mean} sd {sd}"
    );
    let m = synthetic::mondrian(&MondrianSpec::default());
    assert!(m.truth.count >= 8);
    let mut rng = SplitMix64::new(1);
    let u: Vec<f32> = (0..1000).map(|_| rng.next_f32()).collect();
    assert!(u.iter().all(|v| (0.0..1.0).contains(v)));
}

/// Every region of `fine` lies inside one region of `coarse`.
fn refines(fine: &Labels, coarse: &Labels) -> bool {
    let mut parent = vec![u32::MAX; fine.count];
    fine.labels.iter().zip(&coarse.labels).all(|(&f, &c)| {
        let p = &mut parent[f as usize];
        if *p == u32::MAX {
            *p = c;
        }
        *p == c
    })
}

#[test]
fn resolvable_truth_splits_a_region_where_a_passage_is_narrower_than_the_blur() {
    // Background 0 above and below two rectangles (labels 1 and 2, touching the left and right
    // borders) that leave a vertical gap of `g` px between them: the only way from the
    // background's top to its bottom. A 5×5 box blur (radius 2) puts the middle of a 1- or 2-px
    // gap at 20 % / 40 % background — never near its level — and of a 3-px gap at 60 %.
    for (g, pieces) in [(1, 4), (2, 4), (3, 3), (6, 3)] {
        let (w, h) = (40, 40);
        let v: Vec<u32> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                match (x, (10..30).contains(&y)) {
                    (_, false) => 0,
                    (x, true) if x < 18 => 1,
                    (x, true) if x >= 18 + g => 2,
                    _ => 0,
                }
            })
            .collect();
        let truth = labels(w, &v);
        assert_eq!(truth.count, 3);
        let r = synthetic::resolvable_truth(&truth, 2);
        assert_eq!(r.count, pieces, "gap {g}");
        assert!(refines(&r, &truth), "gap {g}");
        assert_eq!(synthetic::resolvable_truth(&truth, 0), truth);
        let at = |x: usize, y: usize| r.labels[y * w + x];
        if pieces == 4 {
            // The gap's upper half joins the top, its lower half the bottom.
            assert_eq!(at(18, 12), at(5, 2));
            assert_eq!(at(18, 27), at(5, 37));
            assert_ne!(at(5, 2), at(5, 37));
        } else {
            assert_eq!(at(5, 2), at(5, 37), "gap {g}");
        }
    }
    // A 1-px line has no core pixel of its own: it stays one region (a sliver, not split).
    let (w, h) = (20, 20);
    let v: Vec<u32> = (0..w * h)
        .map(|i| u32::from(i % w == 10 && (2..18).contains(&(i / w))))
        .collect();
    let truth = labels(w, &v);
    assert_eq!(synthetic::resolvable_truth(&truth, 2), truth);
    // Any-step shapes, seed 8: its background's top and bottom meet only through a 1-px gap
    // between two rectangles (looked at: syn/shapes-any-step-8 of `bench synthetic`).
    let s = synthetic::shapes(&ShapesSpec {
        seed: 8,
        ..Default::default()
    });
    assert!(refines(&s.resolvable, &s.truth));
    assert!(s.resolvable.count > s.truth.count);
    assert_eq!(s.resolvable, synthetic::resolvable_truth(&s.truth, 2));
}

#[test]
fn pyramid_of_a_constant_image_is_one_region() {
    let image = Image::from_channel(64, 48, vec![0.3; 64 * 48]);
    let p = pyramid_segment(&image, &PyramidParams::default());
    assert_eq!(p.labels.count, 1);
    assert_eq!(
        p.rects,
        vec![Rect {
            x: 0,
            y: 0,
            width: 64,
            height: 48
        }]
    );
}

#[test]
fn pyramid_splits_a_checkerboard_exactly_at_its_blocks() {
    let image = Image::from_fn(64, 64, 1, |x, y, v| {
        v[0] = if (x < 32) == (y < 32) { 0.2 } else { 0.8 }
    });
    let p = pyramid_segment(
        &image,
        &PyramidParams {
            threshold: 1e-3,
            mean_floor: 1e-3,
        },
    );
    let mut rects = p.rects.clone();
    rects.sort_by_key(|r| (r.y, r.x));
    assert_eq!(
        rects,
        vec![
            Rect {
                x: 0,
                y: 0,
                width: 32,
                height: 32
            },
            Rect {
                x: 32,
                y: 0,
                width: 32,
                height: 32
            },
            Rect {
                x: 0,
                y: 32,
                width: 32,
                height: 32
            },
            Rect {
                x: 32,
                y: 32,
                width: 32,
                height: 32
            },
        ]
    );
    let truth = Labels::new(
        64,
        64,
        (0..64 * 64)
            .map(|i| u32::from(i % 64 >= 32) + 2 * u32::from(i / 64 >= 32))
            .collect(),
    );
    assert!(p.labels.same_partition(&truth));
}

#[test]
fn pyramid_error_is_the_relative_standard_error_with_a_floor() {
    // Two pixels 1 and 3: mean 2, sample sd √2, SEM 1, relative 0.5.
    let image = Image::from_channel(2, 1, vec![1.0, 3.0]);
    let all = Rect {
        x: 0,
        y: 0,
        width: 2,
        height: 1,
    };
    let params = PyramidParams::default();
    assert!((rectangle_error(&image, all, &params) - 0.5).abs() < 1e-12);
    // Near-zero mean: judged against the floor.
    let dark = Image::from_channel(2, 1, vec![0.0, 2e-4]);
    let e = rectangle_error(
        &dark,
        all,
        &PyramidParams {
            threshold: 0.01,
            mean_floor: 1e-3,
        },
    );
    assert!((e - 0.1).abs() < 1e-6, "SEM 1e-4 over the floor 1e-3: {e}");
    // A step off the quadtree's midlines: rectangles straddling it have a large error (and
    // their children too, the error growing as n shrinks), so the split runs down to the step
    // and every accepted rectangle is homogeneous.
    let step = Image::from_fn(64, 64, 1, |x, _, v| v[0] = if x < 21 { 0.3 } else { 0.6 });
    let p = pyramid_segment(
        &step,
        &PyramidParams {
            threshold: 1e-3,
            mean_floor: 1e-3,
        },
    );
    for r in &p.rects {
        assert!(
            r.x + r.width <= 21 || r.x >= 21,
            "rectangle {r:?} straddles the step"
        );
    }
    assert!(p.rects.len() > 4, "{} rectangles", p.rects.len());
    assert_eq!(p.labels.areas().iter().sum::<usize>(), 64 * 64);
}
