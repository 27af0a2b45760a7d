//! The adjusted Rand index (Hubert & Arabie 1985), the agreement measure of the quality tables.

use super::image::Labels;

/// Adjusted Rand index of two labelings of the same pixels: 1 for identical partitions (ids may
/// differ), about 0 for independent ones, negative when worse than chance.
///
/// ARI = (Σᵢⱼ C(nᵢⱼ,2) − E) / (½(Σᵢ C(aᵢ,2) + Σⱼ C(bⱼ,2)) − E) with E = Σᵢ C(aᵢ,2) Σⱼ C(bⱼ,2) / C(n,2),
/// from the contingency table nᵢⱼ and its margins aᵢ, bⱼ. When the denominator vanishes (both
/// labelings one region, or both all singletons) the partitions are identical and 1 is returned.
pub fn adjusted_rand_index(a: &Labels, b: &Labels) -> f64 {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "labelings of different images"
    );
    let n = a.labels.len() as f64;
    if a.labels.len() < 2 {
        return 1.0;
    }
    let pairs = |k: f64| k * (k - 1.0) / 2.0;
    // Sorted keys instead of a hash map: the sums below run in a fixed order, so the result is
    // bit-reproducible.
    let mut keys: Vec<u64> = a
        .labels
        .iter()
        .zip(&b.labels)
        .map(|(&p, &q)| (u64::from(p) << 32) | u64::from(q))
        .collect();
    keys.sort_unstable();
    let mut rows = vec![0u64; a.count];
    let mut cols = vec![0u64; b.count];
    let mut index = 0.0;
    for run in keys.chunk_by(|x, y| x == y) {
        let c = run.len() as u64;
        index += pairs(c as f64);
        rows[(run[0] >> 32) as usize] += c;
        cols[(run[0] & 0xffff_ffff) as usize] += c;
    }
    let sum_a: f64 = rows.iter().map(|&c| pairs(c as f64)).sum();
    let sum_b: f64 = cols.iter().map(|&c| pairs(c as f64)).sum();
    let expected = sum_a * sum_b / pairs(n);
    let max = 0.5 * (sum_a + sum_b);
    if (max - expected).abs() < 1e-12 {
        return 1.0;
    }
    (index - expected) / (max - expected)
}
