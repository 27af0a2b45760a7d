//! Rounding (thesis §5.7) and refinement by the geometric segmentation: geometric borders never
//! move, the order-independent rounding ignores region numbering, the thesis's sequential one
//! does not.

use std::collections::HashSet;

use glimpse::segment::synthetic::{self, ShapesSpec, SplitMix64};
use glimpse::segment::*;

/// A realistic jagged label map: mean shift of a noisy soft-edged image (no rounding).
fn jagged() -> Labels {
    let s = synthetic::shapes(&ShapesSpec {
        one_step_edges: true,
        shapes: 12,
        noise_sigma: 0.04,
        seed: 4,
        ..Default::default()
    });
    let params = MeanShiftParams {
        bandwidth: Bandwidth::Fixed { hs: 5.0, hr: 0.1 },
        ..MeanShiftParams::edison()
    };
    segment_mean_shift(&s.image, None, &params).labels
}

/// Objects: the second-largest region of `labels` is an object of its own (so its jagged border
/// is a geometric border), the rest is split at x = 50.
fn geometry(labels: &Labels) -> Labels {
    let areas = labels.areas();
    let mut by_area: Vec<usize> = (0..labels.count).collect();
    by_area.sort_by_key(|&r| std::cmp::Reverse(areas[r]));
    let object = by_area[1] as u32;
    Labels::new(
        labels.width,
        labels.height,
        labels
            .labels
            .iter()
            .enumerate()
            .map(|(i, &l)| {
                if l == object {
                    2
                } else {
                    u32::from(i % labels.width >= 50)
                }
            })
            .collect(),
    )
}

/// Applies `perm` (old id → new id) to a label map.
fn permute(labels: &Labels, perm: &[u32]) -> Labels {
    Labels {
        labels: labels.labels.iter().map(|&l| perm[l as usize]).collect(),
        ..labels.clone()
    }
}

fn shuffled(n: usize, seed: u64) -> Vec<u32> {
    let mut rng = SplitMix64::new(seed);
    let mut p: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        p.swap(i, rng.below(i + 1));
    }
    p
}

fn changed(a: &Labels, b: &Labels) -> usize {
    a.labels
        .iter()
        .zip(&b.labels)
        .filter(|(x, y)| x != y)
        .count()
}

#[test]
fn rounding_never_moves_a_geometric_border() {
    let input = jagged();
    let geom = geometry(&input);
    // (region, object) pairs present before rounding.
    let covered: HashSet<(u32, u32)> = input
        .labels
        .iter()
        .zip(&geom.labels)
        .map(|(&l, &g)| (l, g))
        .collect();
    let order: Vec<u32> = (0..input.count as u32).collect();
    for (name, out) in [
        (
            "sequential",
            round_sequential(&input, Some(&geom), 10.0, &order),
        ),
        ("symmetric", round_symmetric(&input, Some(&geom), 10.0)),
    ] {
        assert!(
            changed(&input, &out) > 20,
            "{name}: rounding did something ({} pixels)",
            changed(&input, &out)
        );
        for (i, (&l, &g)) in out.labels.iter().zip(&geom.labels).enumerate() {
            assert!(
                covered.contains(&(l, g)),
                "{name}: pixel {i} went to region {l}, which did not lie on object {g}"
            );
        }
        // Refining afterwards splits nothing that rounding joined across objects.
        let refined = refine_with_geometry(&out, &geom, Connectivity::Eight);
        let mut object_of = vec![u32::MAX; refined.count];
        for (&r, &g) in refined.labels.iter().zip(&geom.labels) {
            assert!(object_of[r as usize] == u32::MAX || object_of[r as usize] == g);
            object_of[r as usize] = g;
        }
    }
    // The check has teeth: rounding blind to the geometry does move object borders.
    for blind in [
        round_sequential(&input, None, 10.0, &order),
        round_symmetric(&input, None, 10.0),
    ] {
        let moved = blind
            .labels
            .iter()
            .zip(&geom.labels)
            .filter(|&(&l, &g)| !covered.contains(&(l, g)))
            .count();
        assert!(
            moved > 0,
            "without geometry some pixel crosses an object border"
        );
    }
}

#[test]
fn symmetric_rounding_ignores_region_numbering() {
    let input = jagged();
    let geom = geometry(&input);
    let reference = round_symmetric(&input, Some(&geom), 10.0);
    assert!(changed(&input, &reference) > 20);
    for seed in 1..=5 {
        let perm = shuffled(input.count, seed);
        let out = round_symmetric(&permute(&input, &perm), Some(&geom), 10.0);
        assert_eq!(out, permute(&reference, &perm), "permutation {seed}");
    }
    // The same check catches the thesis's rounding (ascending ids) for some numbering.
    let ascending: Vec<u32> = (0..input.count as u32).collect();
    let sequential = round_sequential(&input, Some(&geom), 10.0, &ascending);
    let differs = (1..=5).any(|seed| {
        let perm = shuffled(input.count, seed);
        round_sequential(&permute(&input, &perm), Some(&geom), 10.0, &ascending)
            != permute(&sequential, &perm)
    });
    assert!(differs, "sequential rounding depends on the numbering");
    let without_geometry = round_symmetric(&input, None, 6.0);
    let perm = shuffled(input.count, 9);
    assert_eq!(
        round_symmetric(&permute(&input, &perm), None, 6.0),
        permute(&without_geometry, &perm)
    );
}

/// Two regions meeting along a zigzag (teeth 4 px wide, 6 px deep): the first region closed
/// fills the other's teeth. The thesis's order decides who wins; the symmetric rounding splits
/// the teeth down the middle whatever the numbering.
#[test]
fn sequential_rounding_depends_on_the_order_on_a_zigzag() {
    let (w, h) = (48, 32);
    let zigzag = Labels::new(
        w,
        h,
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let border = if (x / 4) % 2 == 0 { 13 } else { 19 };
                u32::from(y >= border)
            })
            .collect(),
    );
    let first0 = round_sequential(&zigzag, None, 4.0, &[0, 1]);
    let first1 = round_sequential(&zigzag, None, 4.0, &[1, 0]);
    assert!(!first0.same_partition(&first1), "the order matters");
    // Region 0 only grows when it goes first, region 1 only when it does.
    let area = |l: &Labels, r: usize| l.areas()[r];
    assert!(area(&first0, 0) > area(&zigzag, 0) && area(&first1, 1) > area(&zigzag, 1));
    // The symmetric result is the same for both numberings and sits between the two.
    let sym = round_symmetric(&zigzag, None, 4.0);
    let swapped = round_symmetric(&permute(&zigzag, &[1, 0]), None, 4.0);
    assert_eq!(swapped, permute(&sym, &[1, 0]));
    assert!(area(&first1, 0) < area(&sym, 0) && area(&sym, 0) < area(&first0, 0));
}

#[test]
fn rounding_fills_concavities_and_leaves_convex_regions_alone() {
    // A 20×20 square with a 3-pixel notch in a sea of region 0.
    let (w, h) = (40, 40);
    let square = Labels::new(
        w,
        h,
        (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let inside = (10..30).contains(&x) && (10..30).contains(&y);
                let notch = (19..22).contains(&x) && (10..16).contains(&y);
                u32::from(inside && !notch)
            })
            .collect(),
    );
    let filled = round_sequential(&square, None, 3.0, &[1]);
    assert_eq!(filled.at(20, 12), 1, "the notch is closed");
    assert_eq!(filled.at(5, 5), 0);
    // A disc is its own closing.
    let disc = Labels::new(
        w,
        h,
        (0..w * h)
            .map(|i| {
                u32::from(((i % w) as f32 - 20.0).powi(2) + ((i / w) as f32 - 20.0).powi(2) < 100.0)
            })
            .collect(),
    );
    assert_eq!(round_sequential(&disc, None, 4.0, &[1]), disc);
}

#[test]
fn refinement_splits_regions_at_object_borders() {
    let labels = Labels::constant(20, 10);
    let geom = Labels::new(20, 10, (0..200).map(|i| u32::from(i % 20 >= 7)).collect());
    let refined = refine_with_geometry(&labels, &geom, Connectivity::Four);
    assert_eq!(refined.count, 2);
    assert!(refined.same_partition(&geom));
    // Within the pipeline: one flat image, two objects → two regions.
    let image = Image::from_channel(20, 10, vec![0.5; 200]);
    let seg = segment_mean_shift(&image, Some(&geom), &MeanShiftParams::glimpse());
    assert!(seg.labels.same_partition(&geom));
    let seg = segment_mean_shift(
        &image,
        Some(&geom),
        &MeanShiftParams {
            refine_with_geometry: false,
            ..MeanShiftParams::glimpse()
        },
    );
    assert_eq!(seg.labels.count, 1);
}

/// A 6×6 region in a hole of another (a small caustic spot on a floor), radius 5: the floor's
/// closing claims the whole spot. The thesis's rounding, floor first, deletes it; the symmetric
/// rounding keeps a region claimed whole — rounding smooths borders, pruning chooses regions.
#[test]
fn symmetric_rounding_keeps_a_region_lying_in_a_hole() {
    let (w, h) = (40, 40);
    let spot = Labels::new(
        w,
        h,
        (0..w * h)
            .map(|i| u32::from((17..23).contains(&(i % w)) && (17..23).contains(&(i / w))))
            .collect(),
    );
    let sequential = round_sequential(&spot, None, 5.0, &[0, 1]);
    assert_eq!(
        sequential.areas()[1],
        0,
        "the floor's closing fills the hole"
    );
    assert_eq!(round_symmetric(&spot, None, 5.0), spot);
}
