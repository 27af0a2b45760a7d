//! Edge detection (thesis §5.4) and why the thesis dropped it: a fill leaks through a gap in a
//! closed boundary, while mean shift segments the same image.

use glimpse::segment::synthetic;
use glimpse::segment::*;

const INSIDE: (usize, usize) = (64, 64);
const OUTSIDE: (usize, usize) = (5, 5);

#[test]
fn laplacian_and_blur_kernels() {
    // The Laplacian of a lone peak: 8 at the peak, −1 around it, 0 beyond.
    let mut plane = vec![0.0f32; 25];
    plane[12] = 1.0;
    let lap = laplacian(&plane, 5, 5);
    assert_eq!(lap[12], 8.0);
    assert_eq!(
        (
            lap[6], lap[7], lap[8], lap[11], lap[13], lap[16], lap[17], lap[18]
        ),
        (-1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0, -1.0)
    );
    assert_eq!(lap[0], 0.0);
    // The 5×5 box blur spreads the peak evenly over 25 pixels.
    let mut big = vec![0.0f32; 81];
    big[40] = 25.0;
    let blurred = box_blur(&big, 9, 9, 2);
    assert!(
        (blurred[40] - 1.0).abs() < 1e-6 && (blurred[20] - 1.0).abs() < 1e-6 && blurred[0] == 0.0
    );
    // A step gives a zero crossing along it and nowhere else.
    let step: Vec<f32> = (0..400)
        .map(|i| if i % 20 < 10 { 0.2 } else { 0.8 })
        .collect();
    let edges = zero_crossings(
        &laplacian(&box_blur(&step, 20, 20, 2), 20, 20),
        20,
        20,
        0.1,
        3,
    );
    // Lobes −0.36 at x = 7 and +0.36 at x = 12 (the ramp runs from 8 to 11): within reach 3
    // of both are x = 9 and 10.
    let columns: Vec<usize> = (0..20).filter(|&x| edges[5 * 20 + x]).collect();
    assert_eq!(columns, vec![9, 10]);
    for y in 0..20 {
        for x in 0..20 {
            assert_eq!(
                edges[y * 20 + x],
                columns.contains(&x),
                "the band is straight"
            );
        }
    }
}

#[test]
fn edge_detection_segments_a_closed_boundary() {
    let s = synthetic::gapped_ring(128, 0.0, 0.06, 0.0, 1);
    let e = edge_segment(&s.image, &EdgeParams::default());
    assert_ne!(
        e.labels.at(INSIDE.0, INSIDE.1),
        e.labels.at(OUTSIDE.0, OUTSIDE.1),
        "a closed ring holds the fill"
    );
    assert!(adjusted_rand_index(&e.labels, &s.truth) > 0.9);
}

/// The gapped ring: inside 0.47, outside 0.53 — a step whose Laplacian lobes (±0.036) stay
/// below half the default sensitivity — and a dark ring between them broken over 12 px of arc.
/// The fill leaks through the gap, inside and outside become one region; mean shift, which
/// compares values instead of looking for edges, separates them. (A narrower gap in the ring is
/// bridged by the 5×5 blur and the reach of the zero-crossing test — about 10 px at the default
/// sensitivity — so the gap the fill leaks through is a gap in the *detected* edges, one pixel
/// wide or more.)
#[test]
fn a_gap_in_the_boundary_leaks_the_fill_but_not_mean_shift() {
    let s = synthetic::gapped_ring(128, 12.0, 0.06, 0.005, 7);
    let e = edge_segment(&s.image, &EdgeParams::default());
    assert_eq!(
        e.labels.at(INSIDE.0, INSIDE.1),
        e.labels.at(OUTSIDE.0, OUTSIDE.1),
        "the fill leaked"
    );
    let edge_ari = adjusted_rand_index(&e.labels, &s.truth);
    assert!(edge_ari < 0.5, "edge detection ARI {edge_ari}");

    let params = MeanShiftParams {
        bandwidth: Bandwidth::Fixed { hs: 5.0, hr: 0.03 },
        ..MeanShiftParams::edison()
    };
    let seg = segment_mean_shift(&s.image, None, &params);
    assert_ne!(
        seg.labels.at(INSIDE.0, INSIDE.1),
        seg.labels.at(OUTSIDE.0, OUTSIDE.1)
    );
    let ms_ari = adjusted_rand_index(&seg.labels, &s.truth);
    assert!(ms_ari >= 0.9, "mean shift ARI {ms_ari}");
}

#[test]
fn edge_pixels_join_the_closest_neighbouring_region() {
    let s = synthetic::gapped_ring(96, 0.0, 0.06, 0.0, 1);
    let e = edge_segment(&s.image, &EdgeParams::default());
    assert!(e.labels.is_contiguous());
    // Every edge pixel got a label of some filled region next to it, not a region of its own:
    // the region count equals the count of fills that contain a non-edge pixel.
    let mut has_fill = vec![false; e.labels.count];
    for (i, &l) in e.labels.labels.iter().enumerate() {
        if !e.edges[i] {
            has_fill[l as usize] = true;
        }
    }
    assert!(has_fill.iter().all(|&f| f));
}
