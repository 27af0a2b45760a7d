//! Oracles for the sampling and BSDF kernels (STYLE "Tests: oracles, not echoes").
//!
//! * Chi-square goodness-of-fit of every non-delta sampler against its own pdf, with the
//!   expected cell counts integrated from the pdf (adaptive Simpson), cells with expected < 5
//!   pooled, and Šidák-corrected significance over all chi-square tests in this file. Negative
//!   controls (`chi2_rejects_wrong_pdfs`) show the harness does reject slightly wrong pdfs.
//! * Per sample: `weight = eval·|cos|/pdf`, `f = eval`, `pdf = pdf()` — ties the three together.
//! * Energy (white furnace) for diffuse, conductor and mirror; exact optics for the dielectric.
//! * The hash RNG, the frame, the discrete distribution, the power heuristic.
//!
//! All randomness comes from the crate's own counter-based hash, so every run sees the same
//! numbers and a failure reproduces.

use std::f64::consts::PI as PI64;

use glam::{Vec2, Vec3};
use glimpse::render::bsdf::*;
use glimpse::render::sampling::*;

// ---------------------------------------------------------------------------------------------
// Statistics: regularised incomplete gamma and the chi-square p-value.
// ---------------------------------------------------------------------------------------------

/// ln Γ(x) for x > 0: shift to x ≥ 10 with Γ(x) = Γ(x+1)/x, then Stirling's series to x⁻⁷
/// (truncation error < 1e-12 there).
fn ln_gamma(x: f64) -> f64 {
    assert!(x > 0.0);
    let mut x = x;
    let mut acc = 0.0;
    while x < 10.0 {
        acc -= x.ln();
        x += 1.0;
    }
    let inv = 1.0 / x;
    let inv2 = inv * inv;
    let series = inv * (1.0 / 12.0 - inv2 * (1.0 / 360.0 - inv2 * (1.0 / 1260.0 - inv2 / 1680.0)));
    acc + (x - 0.5) * x.ln() - x + 0.5 * (2.0 * PI64).ln() + series
}

/// Regularised upper incomplete gamma Q(a, x) = Γ(a, x)/Γ(a).
///
/// For x < a + 1 the power series of P(a, x) converges fast and Q = 1 − P; beyond, the
/// continued fraction for Q converges fast (evaluated with the modified Lentz method). Using
/// each where it is good keeps both tails accurate.
fn gamma_q(a: f64, x: f64) -> f64 {
    assert!(a > 0.0 && x >= 0.0);
    if x == 0.0 {
        return 1.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        // P(a, x) = e^{-x} x^a / Γ(a) · Σ_n x^n / (a (a+1) … (a+n)).
        let mut term = 1.0 / a;
        let mut sum = term;
        let mut n = 1.0;
        while term > sum * 1e-16 {
            term *= x / (a + n);
            sum += term;
            n += 1.0;
            assert!(n < 1e6, "series did not converge");
        }
        (1.0 - sum * log_prefactor.exp()).max(0.0)
    } else {
        // Q(a, x) = e^{-x} x^a / Γ(a) · 1/(x+1−a− 1·(1−a)/(x+3−a− 2·(2−a)/(x+5−a− …))).
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        let mut i = 1.0;
        loop {
            let an = -i * (i - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-15 {
                break;
            }
            i += 1.0;
            assert!(i < 1e6, "continued fraction did not converge");
        }
        log_prefactor.exp() * h
    }
}

/// P(χ²_dof ≥ stat).
fn chi2_p_value(stat: f64, dof: usize) -> f64 {
    gamma_q(dof as f64 / 2.0, stat / 2.0)
}

#[test]
fn stats_incomplete_gamma_matches_known_values() {
    // Γ(1/2) = √π, Γ(10) = 9!, Γ(1) = 1.
    assert!((ln_gamma(0.5) - PI64.sqrt().ln()).abs() < 1e-12);
    assert!((ln_gamma(10.0) - 362_880f64.ln()).abs() < 1e-11);
    assert!(ln_gamma(1.0).abs() < 1e-12);
    // Q(1, x) = e^{-x} on both sides of the series/fraction switch.
    for x in [0.1, 1.5, 2.0, 7.0, 40.0] {
        assert!(
            (gamma_q(1.0, x) / (-x).exp() - 1.0).abs() < 1e-10,
            "Q(1,{x})"
        );
    }
    // Tabulated chi-square critical values.
    for (stat, dof, p) in [
        (3.841_459, 1, 0.05),
        (6.634_897, 1, 0.01),
        (23.209_25, 10, 0.01),
        (18.307_04, 10, 0.05),
        (135.806_7, 100, 0.01),
        (124.342_1, 100, 0.05),
    ] {
        let got = chi2_p_value(stat, dof);
        assert!(
            (got / p - 1.0).abs() < 1e-4,
            "p({stat}, {dof}) = {got}, want {p}"
        );
    }
    // At the harness's typical 400–800 dof, against the Wilson–Hilferty approximation
    // (χ²/k)^{1/3} ≈ N(1 − 2/9k, 2/9k), which is good to a few per cent in the tails there.
    for (stat, dof) in [(888.6, 799usize), (460.0, 400), (330.0, 400)] {
        let k = dof as f64;
        let z = ((stat / k).cbrt() - (1.0 - 2.0 / (9.0 * k))) / (2.0 / (9.0 * k)).sqrt();
        let normal_tail = 0.5 * erfc(z / 2f64.sqrt());
        let got = chi2_p_value(stat, dof);
        assert!(
            (got / normal_tail - 1.0).abs() < 0.02,
            "p({stat}, {dof}) = {got} vs {normal_tail}"
        );
    }
    // Far tails do not break: huge statistic → 0, zero statistic → 1.
    assert!(chi2_p_value(1e5, 800) < 1e-300);
    assert_eq!(chi2_p_value(0.0, 800), 1.0);
}

/// erfc(x) = Q(½, x²) for x ≥ 0, reflected for x < 0.
fn erfc(x: f64) -> f64 {
    if x >= 0.0 {
        gamma_q(0.5, x * x)
    } else {
        2.0 - gamma_q(0.5, x * x)
    }
}

/// Family-wise significance over all chi-square tests of this file.
const FAMILY_ALPHA: f64 = 0.01;

/// Every chi-square test in this file, for the Šidák correction. Keep in sync when adding one:
/// cosine 1, uniform sphere 1, diffuse BSDF 2 (both sides), GGX (one full-sphere test per case
/// plus a lobe-centred one for narrow lobes), triangle 1, Distribution1D 1, RNG pairs 1.
const CHI2_TESTS: usize = 1 + 1 + 2 + ggx_test_count() + 1 + 1 + 1 + 1; // + light sampling

/// Per-test α such that the chance of any false rejection over the file is FAMILY_ALPHA.
fn sidak_alpha() -> f64 {
    1.0 - (1.0 - FAMILY_ALPHA).powf(1.0 / CHI2_TESTS as f64)
}

/// Outcome of one chi-square test.
struct Chi2 {
    stat: f64,
    dof: usize,
    p: f64,
    /// Cells entering the statistic (the pool counts as one).
    cells: usize,
    /// Original cells merged into the pool.
    pooled: usize,
}

impl std::fmt::Debug for Chi2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "χ² = {:.1} on {} dof, p = {:.3e} ({} cells, {} of them pooled into one)",
            self.stat, self.dof, self.p, self.cells, self.pooled
        )
    }
}

/// Pearson's statistic over cells, pooling small ones: cells are taken in ascending order of
/// expected count and merged into one pool while either the cell or the pool is below 5, so
/// the pool, if any, ends up with expected ≥ 5 and every other cell has ≥ 5 too.
/// A cell with expected 0 but observed > 0 is an impossible event: `Err`.
fn chi2_from_counts(observed: &[f64], expected: &[f64]) -> Result<Chi2, String> {
    assert_eq!(observed.len(), expected.len());
    let mut order: Vec<usize> = (0..observed.len()).collect();
    order.sort_by(|&a, &b| expected[a].total_cmp(&expected[b]));
    let (mut pool_o, mut pool_e, mut pooled) = (0.0, 0.0, 0usize);
    let (mut stat, mut cells) = (0.0, 0usize);
    for &i in &order {
        let (o, e) = (observed[i], expected[i]);
        if e <= 0.0 && o > 0.0 {
            return Err(format!("cell {i}: {o} samples where the pdf is zero"));
        }
        if e < 5.0 || (pool_e < 5.0 && pooled > 0) {
            pool_o += o;
            pool_e += e;
            pooled += 1;
        } else {
            stat += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        cells += 1;
    }
    if cells < 2 {
        return Err(format!("only {cells} usable cells"));
    }
    let dof = cells - 1;
    Ok(Chi2 {
        stat,
        dof,
        p: chi2_p_value(stat, dof),
        cells,
        pooled,
    })
}

fn assert_chi2_accepts(name: &str, r: Result<Chi2, String>) {
    match r {
        Ok(c) => {
            let alpha = sidak_alpha();
            println!("{name}: {c:?}");
            assert!(
                c.p > alpha,
                "{name}: chi-square rejects (p = {:.3e} < {alpha:.3e}): {c:?}",
                c.p
            );
        }
        Err(e) => panic!("{name}: {e}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Spherical binning and pdf integration.
// ---------------------------------------------------------------------------------------------

/// Cells over a spherical cap `cos θ' ≥ cos_min` of a frame, uniform in (cos θ', φ'), plus one
/// overflow cell for everything else: directions outside the cap and samples the sampler
/// refused (`None`). With `cos_min = −1` the cap is the whole sphere. A cap centred on a narrow
/// lobe resolves it with many cells instead of leaving it inside one.
struct SphereBins {
    frame: Frame,
    cos_min: f64,
    n_cos: usize,
    n_phi: usize,
}

impl SphereBins {
    fn full_sphere() -> Self {
        Self {
            frame: Frame::from_normal(Vec3::Z),
            cos_min: -1.0,
            n_cos: 20,
            n_phi: 40,
        }
    }

    fn cap(axis: Vec3, cos_min: f64) -> Self {
        Self {
            frame: Frame::from_normal(axis.normalize()),
            cos_min,
            n_cos: 20,
            n_phi: 40,
        }
    }

    fn cell_count(&self) -> usize {
        self.n_cos * self.n_phi + 1
    }

    fn overflow(&self) -> usize {
        self.n_cos * self.n_phi
    }

    fn cell(&self, w: Vec3) -> usize {
        let l = self.frame.to_local(w).as_dvec3();
        let c = l.z.clamp(-1.0, 1.0);
        if c < self.cos_min {
            return self.overflow();
        }
        let mut phi = l.y.atan2(l.x);
        if phi < 0.0 {
            phi += 2.0 * PI64;
        }
        let i = (((c - self.cos_min) / (1.0 - self.cos_min) * self.n_cos as f64) as usize)
            .min(self.n_cos - 1);
        let j = ((phi / (2.0 * PI64) * self.n_phi as f64) as usize).min(self.n_phi - 1);
        i * self.n_phi + j
    }

    /// Probability of each cell under `pdf` (solid-angle density). The overflow cell gets
    /// 1 − Σ, which is where refused samples go; a pdf integrating to more than one shows up as
    /// a negative overflow and is reported.
    fn probabilities(&self, pdf: &dyn Fn(Vec3) -> f32) -> Result<Vec<f64>, String> {
        let dc = (1.0 - self.cos_min) / self.n_cos as f64;
        let dphi = 2.0 * PI64 / self.n_phi as f64;
        let frame = self.frame;
        let f = |c: f64, phi: f64| {
            let s = (1.0 - c * c).max(0.0).sqrt();
            let local = Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, c as f32);
            f64::from(pdf(frame.to_world(local)))
        };
        let tol = 1e-4 / (self.n_cos * self.n_phi) as f64;
        let mut p = Vec::with_capacity(self.cell_count());
        for i in 0..self.n_cos {
            let c0 = self.cos_min + i as f64 * dc;
            for j in 0..self.n_phi {
                let phi0 = j as f64 * dphi;
                p.push(adaptive_simpson_2d(
                    &f,
                    c0,
                    c0 + dc,
                    phi0,
                    phi0 + dphi,
                    tol,
                    0,
                ));
            }
        }
        let rest = 1.0 - p.iter().sum::<f64>();
        if rest < -1e-4 {
            return Err(format!("pdf integrates to {} > 1", 1.0 - rest));
        }
        p.push(rest.max(0.0));
        Ok(p)
    }
}

/// ∫∫ f over a rectangle, by Simpson's rule on a 3×3 grid compared with the composite rule on
/// the 5×5 grid; subdivides where they disagree. Forced to depth 2 first so a narrow peak
/// cannot slip between the first nine points unnoticed.
fn adaptive_simpson_2d(
    f: &dyn Fn(f64, f64) -> f64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
    tol: f64,
    depth: u32,
) -> f64 {
    const MIN_DEPTH: u32 = 2;
    const MAX_DEPTH: u32 = 9;
    let (hx, hy) = ((x1 - x0) / 4.0, (y1 - y0) / 4.0);
    let mut v = [[0.0; 5]; 5];
    for (a, row) in v.iter_mut().enumerate() {
        for (b, val) in row.iter_mut().enumerate() {
            *val = f(x0 + a as f64 * hx, y0 + b as f64 * hy);
        }
    }
    let area = (x1 - x0) * (y1 - y0);
    const W3: [f64; 3] = [1.0, 4.0, 1.0];
    const W5: [f64; 5] = [1.0, 4.0, 2.0, 4.0, 1.0];
    let mut coarse = 0.0;
    for a in 0..3 {
        for b in 0..3 {
            coarse += W3[a] * W3[b] * v[2 * a][2 * b];
        }
    }
    coarse *= area / 36.0;
    let mut fine = 0.0;
    for a in 0..5 {
        for b in 0..5 {
            fine += W5[a] * W5[b] * v[a][b];
        }
    }
    fine *= area / 144.0;
    if depth >= MAX_DEPTH || (depth >= MIN_DEPTH && (fine - coarse).abs() <= 15.0 * tol) {
        return fine + (fine - coarse) / 15.0;
    }
    let (xm, ym) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let t = tol / 4.0;
    adaptive_simpson_2d(f, x0, xm, y0, ym, t, depth + 1)
        + adaptive_simpson_2d(f, xm, x1, y0, ym, t, depth + 1)
        + adaptive_simpson_2d(f, x0, xm, ym, y1, t, depth + 1)
        + adaptive_simpson_2d(f, xm, x1, ym, y1, t, depth + 1)
}

const SAMPLES: u32 = 1_000_000;

/// A per-test seed from its name, so tests do not share random numbers.
fn seed_of(name: &str) -> u64 {
    name.bytes().fold(0xCBF2_9CE4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01B3)
    })
}

/// Draws `SAMPLES` directions (`None` = refused) and tests them against `pdf` over `bins`.
fn chi2_directions(
    name: &str,
    bins: &SphereBins,
    mut sampler: impl FnMut(&mut SampleRng) -> Option<Vec3>,
    pdf: &dyn Fn(Vec3) -> f32,
) -> Result<Chi2, String> {
    let seed = seed_of(name);
    let mut observed = vec![0.0; bins.cell_count()];
    for i in 0..SAMPLES {
        let mut rng = SampleRng::new(i, 0, seed);
        let cell = match sampler(&mut rng) {
            Some(w) => {
                if !w.is_finite() || (w.length() - 1.0).abs() >= 1e-4 {
                    return Err(format!("sample {i}: direction {w} is not unit length"));
                }
                bins.cell(w)
            }
            None => bins.overflow(),
        };
        observed[cell] += 1.0;
    }
    let expected: Vec<f64> = bins
        .probabilities(pdf)?
        .into_iter()
        .map(|p| p * f64::from(SAMPLES))
        .collect();
    chi2_from_counts(&observed, &expected)
}

fn rel_close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()) || (a - b).abs() < 1e-30
}

fn vec_rel_close(a: Vec3, b: Vec3, rel: f32) -> bool {
    (0..3).all(|k| rel_close(a[k], b[k], rel))
}

/// Sampler for a BSDF that also checks every sample against `eval` and `pdf`:
/// `f = eval(wo, wi)`, `pdf = pdf(wo, wi)` and `weight = eval·|cos θi|/pdf`, relative 1e-3.
fn checked_bsdf_sampler(bsdf: Bsdf, wo: Vec3) -> impl FnMut(&mut SampleRng) -> Option<Vec3> {
    move |rng: &mut SampleRng| {
        let u_lobe = rng.next_f32();
        let u = rng.next_2d();
        let s = bsdf.sample(wo, u_lobe, u, TransportMode::Radiance)?;
        assert!(!s.delta && !s.transmission);
        assert!(
            s.pdf > 0.0 && s.pdf.is_finite() && s.f.is_finite() && s.weight.is_finite(),
            "{s:?}"
        );
        let e = bsdf.eval(wo, s.wi, TransportMode::Radiance);
        let p = bsdf.pdf(wo, s.wi);
        let expected_weight = e * s.wi.z.abs() / p;
        assert!(
            vec_rel_close(s.f, e, 1e-3),
            "{bsdf:?} wo {wo}: f {} vs eval {e}",
            s.f
        );
        assert!(
            rel_close(s.pdf, p, 1e-3),
            "{bsdf:?} wo {wo}: pdf {} vs pdf() {p}",
            s.pdf
        );
        assert!(
            vec_rel_close(s.weight, expected_weight, 1e-3),
            "{bsdf:?} wo {wo} wi {}: weight {} vs eval·cos/pdf {expected_weight}",
            s.wi,
            s.weight
        );
        Some(s.wi)
    }
}

fn dir(cos_theta: f32, phi: f32) -> Vec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), cos_theta)
}

// ---------------------------------------------------------------------------------------------
// Chi-square tests of the direction samplers.
// ---------------------------------------------------------------------------------------------

#[test]
fn chi2_cosine_hemisphere() {
    let r = chi2_directions(
        "cosine hemisphere",
        &SphereBins::full_sphere(),
        |rng| Some(square_to_cosine_hemisphere(rng.next_2d())),
        &|w| cosine_hemisphere_pdf(w.z),
    );
    assert_chi2_accepts("cosine hemisphere", r);
}

#[test]
fn chi2_uniform_sphere() {
    let r = chi2_directions(
        "uniform sphere",
        &SphereBins::full_sphere(),
        |rng| Some(square_to_uniform_sphere(rng.next_2d())),
        &|_| UNIFORM_SPHERE_PDF,
    );
    assert_chi2_accepts("uniform sphere", r);
}

#[test]
fn chi2_diffuse_bsdf_both_sides() {
    let bsdf = Bsdf::Diffuse {
        albedo: Vec3::new(0.8, 0.5, 0.2),
    };
    for (name, wo) in [
        ("diffuse front", dir(0.6, 1.0)),
        ("diffuse back", dir(-0.3, 4.0)),
    ] {
        let r = chi2_directions(
            name,
            &SphereBins::full_sphere(),
            checked_bsdf_sampler(bsdf, wo),
            &|wi| bsdf.pdf(wo, wi),
        );
        assert_chi2_accepts(name, r);
    }
}

/// One GGX configuration: alpha and the incident direction's cos θ (negative = flipped side).
#[derive(Clone, Copy)]
struct GgxCase {
    alpha: f32,
    cos_o: f32,
}

const GGX_CASES: [GgxCase; 13] = [
    GgxCase {
        alpha: 0.05,
        cos_o: 1.0,
    },
    GgxCase {
        alpha: 0.05,
        cos_o: 0.5,
    },
    GgxCase {
        alpha: 0.05,
        cos_o: 0.1,
    },
    GgxCase {
        alpha: 0.3,
        cos_o: 1.0,
    },
    GgxCase {
        alpha: 0.3,
        cos_o: 0.5,
    },
    GgxCase {
        alpha: 0.3,
        cos_o: 0.1,
    },
    GgxCase {
        alpha: 0.8,
        cos_o: 1.0,
    },
    GgxCase {
        alpha: 0.8,
        cos_o: 0.5,
    },
    GgxCase {
        alpha: 0.8,
        cos_o: 0.1,
    },
    // The flipped side: wo below the shading plane.
    GgxCase {
        alpha: 0.05,
        cos_o: -0.5,
    },
    GgxCase {
        alpha: 0.3,
        cos_o: -0.1,
    },
    GgxCase {
        alpha: 0.8,
        cos_o: -0.7,
    },
    GgxCase {
        alpha: 0.05,
        cos_o: -0.1,
    },
];

/// Lobes narrower than this get a second test on a cap around the mirror direction.
const NARROW_ALPHA: f32 = 0.1;

const fn ggx_test_count() -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < GGX_CASES.len() {
        n += if GGX_CASES[i].alpha < NARROW_ALPHA {
            2
        } else {
            1
        };
        i += 1;
    }
    n
}

/// Chi-square of one GGX case; `pdf_scale`/`pdf_alpha` let the negative controls feed the
/// harness a deliberately wrong pdf.
fn ggx_chi2(
    case: GgxCase,
    pdf_scale: f32,
    pdf_alpha: f32,
    narrow_cap: bool,
) -> (String, Result<Chi2, String>) {
    // An azimuth off the axes, so x/y mix-ups would show.
    let wo = dir(case.cos_o, 0.7);
    let bsdf = Bsdf::Conductor {
        alpha: case.alpha,
        f0: Vec3::new(0.9, 0.6, 0.3),
    };
    let pdf_bsdf = Bsdf::Conductor {
        alpha: pdf_alpha,
        f0: Vec3::ONE,
    };
    let (bins, tag) = if narrow_cap {
        // Cap of half-angle ~7α around the mirror direction holds nearly all of the lobe.
        let mirror = Vec3::new(-wo.x, -wo.y, wo.z);
        (
            SphereBins::cap(mirror, f64::from((7.0 * case.alpha).cos())),
            "cap",
        )
    } else {
        (SphereBins::full_sphere(), "sphere")
    };
    let name = format!("ggx alpha {} cos_o {} ({tag})", case.alpha, case.cos_o);
    let r = chi2_directions(&name, &bins, checked_bsdf_sampler(bsdf, wo), &|wi| {
        pdf_scale * pdf_bsdf.pdf(wo, wi)
    });
    (name, r)
}

fn run_ggx_cases(filter: impl Fn(&GgxCase) -> bool) {
    for case in GGX_CASES.iter().copied().filter(filter) {
        let (name, r) = ggx_chi2(case, 1.0, case.alpha, false);
        assert_chi2_accepts(&name, r);
        if case.alpha < NARROW_ALPHA {
            let (name, r) = ggx_chi2(case, 1.0, case.alpha, true);
            assert_chi2_accepts(&name, r);
        }
    }
}

#[test]
fn chi2_ggx_alpha_0_05() {
    run_ggx_cases(|c| c.alpha == 0.05 && c.cos_o > 0.0);
}

#[test]
fn chi2_ggx_alpha_0_3() {
    run_ggx_cases(|c| c.alpha == 0.3 && c.cos_o > 0.0);
}

#[test]
fn chi2_ggx_alpha_0_8() {
    run_ggx_cases(|c| c.alpha == 0.8 && c.cos_o > 0.0);
}

#[test]
fn chi2_ggx_flipped_side() {
    run_ggx_cases(|c| c.cos_o < 0.0);
}

/// The harness must be able to fail: a pdf 10% too large, a pdf for a slightly different
/// roughness, and the cosine sampler against a uniform-hemisphere pdf are all rejected.
#[test]
fn chi2_rejects_wrong_pdfs() {
    let alpha = sidak_alpha();
    let rejected = |name: &str, r: Result<Chi2, String>| match r {
        Ok(c) => {
            println!("{name}: {c:?}");
            assert!(c.p < alpha, "{name}: wrong pdf accepted: {c:?}")
        }
        Err(e) => println!("{name}: rejected outright: {e}"),
    };
    let case = GgxCase {
        alpha: 0.3,
        cos_o: 0.5,
    };
    rejected("pdf × 1.1", ggx_chi2(case, 1.1, case.alpha, false).1);
    rejected("pdf × 0.97", ggx_chi2(case, 0.97, case.alpha, false).1);
    rejected("pdf of alpha 0.32", ggx_chi2(case, 1.0, 0.32, false).1);
    let narrow = GgxCase {
        alpha: 0.05,
        cos_o: 0.5,
    };
    rejected(
        "narrow pdf of alpha 0.052",
        ggx_chi2(narrow, 1.0, 0.052, true).1,
    );
    rejected(
        "cosine vs uniform hemisphere",
        chi2_directions(
            "cosine vs uniform",
            &SphereBins::full_sphere(),
            |rng| Some(square_to_cosine_hemisphere(rng.next_2d())),
            &|w| {
                if w.z > 0.0 {
                    2.0 * UNIFORM_SPHERE_PDF
                } else {
                    0.0
                }
            },
        ),
    );
}

#[test]
fn chi2_uniform_triangle() {
    // Barycentrics (b1, b2) are the coordinates of the point in the triangle (0,0), (1,0), (0,1),
    // so uniform barycentrics = uniform points there. A 16×16 grid over the unit square: the
    // hypotenuse runs through grid corners, so each cell is inside, outside or exactly half.
    const N: usize = 16;
    let seed = seed_of("triangle");
    let mut observed = vec![0.0; N * N];
    for i in 0..SAMPLES {
        let b = square_to_uniform_triangle(SampleRng::new(i, 0, seed).next_2d());
        assert!(
            b.x >= 0.0 && b.y >= 0.0 && b.x + b.y <= 1.0 + 1e-6,
            "{b} outside the triangle"
        );
        let (x, y) = (
            ((b.x * N as f32) as usize).min(N - 1),
            ((b.y * N as f32) as usize).min(N - 1),
        );
        observed[x * N + y] += 1.0;
    }
    let mut expected = vec![0.0; N * N];
    for x in 0..N {
        for y in 0..N {
            let area = match (x + y).cmp(&(N - 1)) {
                std::cmp::Ordering::Less => 1.0,
                std::cmp::Ordering::Equal => 0.5,
                std::cmp::Ordering::Greater => 0.0,
            } / (N * N) as f64;
            expected[x * N + y] = area / 0.5 * f64::from(SAMPLES);
        }
    }
    assert_chi2_accepts("uniform triangle", chi2_from_counts(&observed, &expected));
}

// ---------------------------------------------------------------------------------------------
// Distribution1D.
// ---------------------------------------------------------------------------------------------

#[test]
fn chi2_distribution1d() {
    let weights = [
        0.0, 1.0, 3.0, 0.0, 0.5, 2.0, 0.0, 0.0, 7.0, 0.004, 0.0, 1e-3, 0.0,
    ];
    let d = Distribution1D::new(&weights).expect("valid weights");
    assert_eq!(d.len(), weights.len());
    assert!(!d.is_empty());
    let total: f32 = weights.iter().sum();
    assert!(rel_close(d.total(), total, 1e-6));
    let pmf_sum: f64 = (0..d.len()).map(|i| f64::from(d.pmf(i))).sum();
    assert!((pmf_sum - 1.0).abs() < 1e-6, "pmf sums to {pmf_sum}");
    for (i, &w) in weights.iter().enumerate() {
        assert!(rel_close(d.pmf(i), w / total, 1e-6));
    }
    assert_eq!(d.pmf(weights.len()), 0.0);

    let seed = seed_of("distribution1d");
    let mut observed = vec![0.0; weights.len()];
    let mut remapped_sum = vec![0.0f64; weights.len()];
    for i in 0..SAMPLES {
        let u = SampleRng::new(i, 0, seed).next_f32();
        let (k, pmf, v) = d.sample(u);
        assert!(weights[k] > 0.0, "zero-weight index {k} chosen for u = {u}");
        assert_eq!(pmf, d.pmf(k));
        assert!((0.0..1.0).contains(&v), "remapped u {v}");
        observed[k] += 1.0;
        remapped_sum[k] += f64::from(v);
    }
    // The remapped value is uniform within the bin: its mean is ½ (4σ, σ = 1/√(12 n)).
    for k in 0..weights.len() {
        if observed[k] > 100.0 {
            let mean = remapped_sum[k] / observed[k];
            assert!(
                (mean - 0.5).abs() < 4.0 / (12.0 * observed[k]).sqrt(),
                "bin {k}: remapped mean {mean}"
            );
        }
    }
    let expected: Vec<f64> = weights
        .iter()
        .map(|&w| f64::from(w / total) * f64::from(SAMPLES))
        .collect();
    assert_chi2_accepts("distribution1d", chi2_from_counts(&observed, &expected));
}

#[test]
fn distribution1d_edge_cases() {
    assert!(Distribution1D::new(&[]).is_none());
    assert!(Distribution1D::new(&[0.0, 0.0]).is_none());
    assert!(Distribution1D::new(&[f32::NAN, f32::INFINITY, -1.0, 0.0]).is_none());
    assert!(
        Distribution1D::new(&[f32::MAX, f32::MAX]).is_none(),
        "total overflows f32"
    );
    // Unusable weights count as zero and keep their index.
    let d =
        Distribution1D::new(&[f32::NAN, 1.0, f32::INFINITY, -0.5, 3.0, f32::NEG_INFINITY]).unwrap();
    assert_eq!(d.len(), 6);
    assert_eq!(d.total(), 4.0);
    assert_eq!([0, 2, 3, 5].map(|i| d.pmf(i)), [0.0; 4]);
    assert_eq!((d.pmf(1), d.pmf(4)), (0.25, 0.75));
    for k in 0..10_000u32 {
        let (i, _, _) = d.sample(unit_f32(hash4(k, 0, 0, 3)));
        assert!(i == 1 || i == 4, "picked unusable weight {i}");
    }

    // Zeros at both ends and a lone positive bin: every u, including the extremes and
    // out-of-range or NaN values, lands on it.
    let d = Distribution1D::new(&[0.0, 0.0, 2.5, 0.0, 0.0]).unwrap();
    for u in [
        0.0,
        1e-30,
        0.4,
        0.9999,
        ONE_MINUS_EPSILON,
        1.0,
        7.0,
        -1.0,
        f32::NAN,
    ] {
        let (k, pmf, v) = d.sample(u);
        assert_eq!((k, pmf), (2, 1.0), "u = {u}");
        assert!((0.0..1.0).contains(&v));
    }

    // Many bins, mostly zero: u exactly at, just below and just above every CDF step never
    // selects a zero-weight bin.
    let weights: Vec<f32> = (0..1000u32)
        .map(|i| {
            if hash4(i, 0, 0, 99).is_multiple_of(3) {
                unit_f32(hash4(i, 1, 0, 99)) + 1e-3
            } else {
                0.0
            }
        })
        .collect();
    let d = Distribution1D::new(&weights).unwrap();
    let mut step = 0.0f64;
    let total: f64 = weights.iter().map(|&w| f64::from(w)).sum();
    for &w in &weights {
        step += f64::from(w) / total;
        let c = step as f32;
        for u in [c.next_down(), c, c.next_up()] {
            let (k, _, v) = d.sample(u);
            assert!(weights[k] > 0.0, "u = {u} picked zero-weight bin {k}");
            assert!((0.0..1.0).contains(&v));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Energy.
// ---------------------------------------------------------------------------------------------

/// Mean and standard error of the mean of the red channel of `weight` over `SAMPLES` draws;
/// refused samples count as zero.
fn albedo_by_sampling(bsdf: Bsdf, wo: Vec3, name: &str) -> (f64, f64) {
    let seed = seed_of(name);
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for i in 0..SAMPLES {
        let mut rng = SampleRng::new(i, 0, seed);
        let (ul, u) = (rng.next_f32(), rng.next_2d());
        if let Some(s) = bsdf.sample(wo, ul, u, TransportMode::Radiance) {
            let w = f64::from(s.weight.x);
            sum += w;
            sum2 += w * w;
        }
    }
    mean_and_error(sum, sum2, SAMPLES)
}

/// The same albedo, ∫ f |cos θi| dωi, estimated from `eval` with uniform sphere directions —
/// independent of `sample` and `pdf`, so it checks eval's normalisation.
fn albedo_by_eval(bsdf: Bsdf, wo: Vec3, name: &str) -> (f64, f64) {
    let seed = seed_of(name) ^ 1;
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for i in 0..SAMPLES {
        let wi = square_to_uniform_sphere(SampleRng::new(i, 0, seed).next_2d());
        let w = f64::from(
            bsdf.eval(wo, wi, TransportMode::Radiance).x * wi.z.abs() / UNIFORM_SPHERE_PDF,
        );
        sum += w;
        sum2 += w * w;
    }
    mean_and_error(sum, sum2, SAMPLES)
}

fn mean_and_error(sum: f64, sum2: f64, n: u32) -> (f64, f64) {
    let n = f64::from(n);
    let mean = sum / n;
    let var = (sum2 / n - mean * mean).max(0.0);
    (mean, (var / (n - 1.0)).sqrt())
}

#[test]
fn energy_diffuse_albedo_one() {
    let bsdf = Bsdf::Diffuse { albedo: Vec3::ONE };
    for (k, wo) in [dir(1.0, 0.0), dir(0.3, 2.0), dir(-0.8, 1.0), dir(0.01, 5.0)]
        .into_iter()
        .enumerate()
    {
        let (m, s) = albedo_by_sampling(bsdf, wo, &format!("diffuse sample {k}"));
        assert!(
            (m - 1.0).abs() <= 3.0 * s + 1e-6 && s < 1e-3,
            "sampled albedo {m} ± {s}"
        );
        let (m, s) = albedo_by_eval(bsdf, wo, &format!("diffuse eval {k}"));
        assert!(
            (m - 1.0).abs() <= 3.0 * s && s < 2e-3,
            "eval albedo {m} ± {s}"
        );
    }
}

#[test]
fn energy_conductor_f0_one() {
    for alpha in [0.01f32, 0.05, 0.3, 0.8, 1.0] {
        for cos_o in [1.0f32, 0.7, 0.3, 0.1, -0.5] {
            let bsdf = Bsdf::Conductor {
                alpha,
                f0: Vec3::ONE,
            };
            let wo = dir(cos_o, 0.3);
            let name = format!("conductor {alpha} {cos_o}");
            let (m, s) = albedo_by_sampling(bsdf, wo, &name);
            println!("{name}: albedo {m:.5} ± {s:.1e}");
            assert!(m <= 1.0 + 3.0 * s, "{name}: albedo {m} ± {s} exceeds 1");
            assert!(s < 5e-3, "{name}: σ = {s}");
            if alpha <= 0.05 && cos_o == 1.0 {
                assert!(
                    m > 0.95,
                    "{name}: a smooth conductor at normal incidence loses {}",
                    1.0 - m
                );
            }
            // For lobes wide enough for uniform directions to find them, the eval-based
            // estimate agrees (4σ combined).
            if alpha >= 0.3 {
                let (me, se) = albedo_by_eval(bsdf, wo, &name);
                let tol = 4.0 * (s * s + se * se).sqrt();
                assert!(
                    (m - me).abs() <= tol,
                    "{name}: sampled {m} vs eval {me} (tol {tol})"
                );
            }
        }
    }
}

#[test]
fn energy_mirror_is_reflectance() {
    let reflectance = Vec3::new(0.9, 0.5, 0.25);
    let bsdf = Bsdf::Mirror { reflectance };
    let seed = seed_of("mirror");
    for i in 0..10_000 {
        let mut rng = SampleRng::new(i, 0, seed);
        let wo = square_to_uniform_sphere(rng.next_2d());
        let Some(s) = bsdf.sample(wo, rng.next_f32(), rng.next_2d(), TransportMode::Radiance)
        else {
            assert!(wo.z.abs() < 1e-6);
            continue;
        };
        assert_eq!(s.weight, reflectance);
        assert_eq!(s.wi, Vec3::new(-wo.x, -wo.y, wo.z));
        assert!(s.delta && !s.transmission && s.pdf == 1.0);
        assert!(vec_rel_close(s.f * s.wi.z.abs() / s.pdf, s.weight, 1e-6));
        assert_eq!(bsdf.eval(wo, s.wi, TransportMode::Radiance), Vec3::ZERO);
        assert_eq!(bsdf.pdf(wo, s.wi), 0.0);
    }
}

/// GGX conductor written the textbook way, in f64, from the formulas rather than the crate's
/// rearrangements: D = α²/(π((α²−1)cos²θh + 1)²), Λ = (−1 + √(1 + 1/a²))/2 with
/// a = 1/(α tan θ), height-correlated G2 = 1/(1 + Λ(wo) + Λ(wi)), f = F·D·G2/(4 cos θo cos θi).
fn ggx_reference(alpha: f64, f0: f64, wo: glam::DVec3, wi: glam::DVec3) -> f64 {
    if wo.z * wi.z <= 0.0 {
        return 0.0;
    }
    let (wo, wi) = if wo.z < 0.0 { (-wo, -wi) } else { (wo, wi) };
    let h = (wo + wi).normalize();
    let a2 = alpha * alpha;
    let c2 = h.z * h.z;
    let d = a2 / (PI64 * ((a2 - 1.0) * c2 + 1.0).powi(2));
    let lambda = |w: glam::DVec3| {
        let tan = (1.0 - w.z * w.z).max(0.0).sqrt() / w.z;
        if tan == 0.0 {
            return 0.0;
        }
        let a = 1.0 / (alpha * tan);
        (-1.0 + (1.0 + 1.0 / (a * a)).sqrt()) / 2.0
    };
    let g2 = 1.0 / (1.0 + lambda(wo) + lambda(wi));
    f0 * d * g2 / (4.0 * wo.z * wi.z)
}

#[test]
fn ggx_eval_matches_reference_and_is_reciprocal() {
    let seed = seed_of("ggx reference");
    for alpha in [0.02f32, 0.1, 0.3, 0.6, 1.0] {
        let bsdf = Bsdf::Conductor {
            alpha,
            f0: Vec3::new(1.0, 0.5, 0.25),
        };
        for i in 0..20_000 {
            let mut rng = SampleRng::new(i, 0, seed);
            let wo = square_to_uniform_sphere(rng.next_2d());
            let wi = square_to_uniform_sphere(rng.next_2d());
            if wo.z.abs() < 1e-3 || wi.z.abs() < 1e-3 {
                continue;
            }
            let got = bsdf.eval(wo, wi, TransportMode::Radiance);
            let want = ggx_reference(f64::from(alpha), 1.0, wo.as_dvec3(), wi.as_dvec3());
            assert!(
                (f64::from(got.x) - want).abs() <= 1e-4 * want.abs() + 1e-9,
                "alpha {alpha}: eval({wo}, {wi}) = {}, reference {want}",
                got.x
            );
            assert!(
                rel_close(got.y, 0.5 * got.x, 1e-6) && rel_close(got.z, 0.25 * got.x, 1e-6),
                "F = f0"
            );
            let back = bsdf.eval(wi, wo, TransportMode::Importance);
            assert!(
                vec_rel_close(got, back, 1e-5),
                "not reciprocal: {got} vs {back}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Dielectric.
// ---------------------------------------------------------------------------------------------

/// Unpolarised Fresnel reflectance in the g-form (Walter et al. 2007, eq. 22) — different
/// algebra from the crate's s/p amplitudes, so agreement means something. `None` on TIR.
fn fresnel_g_form(cos_i: f64, eta: f64) -> Option<f64> {
    let c = cos_i.abs();
    let eta = if cos_i < 0.0 { 1.0 / eta } else { eta };
    let g2 = eta * eta - 1.0 + c * c;
    if g2 < 0.0 {
        return None;
    }
    let g = g2.sqrt();
    let a = (g - c) / (g + c);
    let b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0);
    Some(0.5 * a * a * (1.0 + b * b))
}

#[test]
fn dielectric_fresnel_limits() {
    for eta in [1.33f32, 1.5, 2.4, 1.0 / 1.5] {
        let normal = ((eta - 1.0) / (eta + 1.0)).powi(2);
        assert!(
            rel_close(fresnel_dielectric(1.0, eta), normal, 1e-6),
            "eta {eta}"
        );
        assert!(
            rel_close(fresnel_dielectric(-1.0, eta), normal, 1e-5),
            "eta {eta} from inside"
        );
        // Grazing: everything is reflected.
        assert_eq!(fresnel_dielectric(0.0, eta), 1.0);
        assert!(fresnel_dielectric(1e-4, eta) > 0.999);
        // Everywhere: the independent g-form.
        for k in 0..=400 {
            let c = -1.0 + k as f32 / 200.0;
            let got = fresnel_dielectric(c, eta);
            match fresnel_g_form(f64::from(c), f64::from(eta)) {
                Some(want) => assert!(
                    (f64::from(got) - want).abs() < 2e-5,
                    "F({c}, {eta}) = {got}, want {want}"
                ),
                None => assert_eq!(got, 1.0, "TIR at cos {c}, eta {eta}"),
            }
        }
    }
    // TIR from inside glass past the critical angle sin θc = 1/1.5.
    let cos_c = (1.0f32 - 1.0 / 2.25).sqrt();
    assert_eq!(fresnel_dielectric(-(cos_c - 0.01), 1.5), 1.0);
    assert_eq!(fresnel_dielectric(-0.1, 1.5), 1.0);
    assert!(fresnel_dielectric(-(cos_c + 0.01), 1.5) < 1.0);
    // Outside, no TIR at any angle.
    assert!(fresnel_dielectric(0.01, 1.5) < 1.0);
}

#[test]
fn dielectric_reflection_and_snell_exact() {
    let seed = seed_of("snell");
    for ior in [1.33f32, 1.5, 2.0] {
        let bsdf = Bsdf::Dielectric { ior };
        for i in 0..20_000 {
            let mut rng = SampleRng::new(i, 0, seed);
            let wo = square_to_uniform_sphere(rng.next_2d());
            if wo.z.abs() < 1e-3 {
                continue;
            }
            let (n_o, n_other) = if wo.z > 0.0 { (1.0, ior) } else { (ior, 1.0) };
            let sin_o = (wo.x * wo.x + wo.y * wo.y).sqrt();
            let tir = sin_o * n_o / n_other >= 1.0;
            // u_lobe = 0 → reflection (F > 0 always for η ≠ 1).
            let r = bsdf
                .sample(wo, 0.0, Vec2::ZERO, TransportMode::Radiance)
                .unwrap();
            assert!(!r.transmission && r.delta);
            assert!(
                (r.wi - Vec3::new(-wo.x, -wo.y, wo.z)).abs().max_element() < 1e-5,
                "law of reflection"
            );
            // u_lobe just below 1 → refraction unless TIR.
            let t = bsdf
                .sample(wo, ONE_MINUS_EPSILON, Vec2::ZERO, TransportMode::Radiance)
                .unwrap();
            if tir {
                assert!(!t.transmission, "TIR must reflect: wo {wo}");
                continue;
            }
            assert!(t.transmission && t.delta);
            let wi = t.wi;
            assert!((wi.length() - 1.0).abs() < 1e-5);
            assert!(wi.z * wo.z < 0.0, "refraction crosses the surface");
            let sin_i = (wi.x * wi.x + wi.y * wi.y).sqrt();
            assert!(
                (n_o * sin_o - n_other * sin_i).abs() < 1e-5,
                "Snell: {} vs {}",
                n_o * sin_o,
                n_other * sin_i
            );
            // Plane of incidence: wi's tangential part is opposite wo's.
            assert!((wo.x * wi.y - wo.y * wi.x).abs() < 1e-5);
            assert!(wo.x * wi.x + wo.y * wi.y <= 1e-7);
        }
    }
}

#[test]
fn dielectric_reflection_probability_matches_fresnel() {
    const N: u32 = 100_000;
    let ior = 1.5;
    let bsdf = Bsdf::Dielectric { ior };
    for cos_o in [
        1.0f32, 0.8, 0.5, 0.2, 0.05, -1.0, -0.9, -0.8, -0.76, -0.7, -0.3,
    ] {
        let wo = dir(cos_o, 0.4);
        let f = fresnel_dielectric(cos_o, ior);
        let seed = seed_of(&format!("lobe {cos_o}"));
        let mut reflected = 0u32;
        for i in 0..N {
            let mut rng = SampleRng::new(i, 0, seed);
            let s = bsdf
                .sample(wo, rng.next_f32(), rng.next_2d(), TransportMode::Radiance)
                .unwrap();
            let expected_pdf = if s.transmission { 1.0 - f } else { f };
            assert!(rel_close(s.pdf, expected_pdf, 1e-6));
            reflected += u32::from(!s.transmission);
        }
        let p = f64::from(reflected) / f64::from(N);
        let sigma = (f64::from(f) * (1.0 - f64::from(f)) / f64::from(N)).sqrt();
        assert!(
            (p - f64::from(f)).abs() <= 3.0 * sigma + 1e-12,
            "cos {cos_o}: reflected {p}, F = {f} ± {sigma}"
        );
        if f == 1.0 {
            assert_eq!(reflected, N, "TIR");
        }
    }
}

#[test]
fn dielectric_weights_by_transport_mode() {
    let ior = 1.5f32;
    let bsdf = Bsdf::Dielectric { ior };
    // Importance: R + T = 1, so every weight is exactly 1 and E[weight] = 1.
    let seed = seed_of("dielectric importance");
    let mut sum = 0.0f64;
    let mut n = 0u32;
    for i in 0..100_000 {
        let mut rng = SampleRng::new(i, 0, seed);
        let wo = square_to_uniform_sphere(rng.next_2d());
        if let Some(s) = bsdf.sample(wo, rng.next_f32(), rng.next_2d(), TransportMode::Importance) {
            assert_eq!(s.weight, Vec3::ONE);
            assert!(vec_rel_close(s.f * s.wi.z.abs() / s.pdf, s.weight, 1e-5));
            sum += f64::from(s.weight.y);
            n += 1;
        }
    }
    assert!(n > 99_000);
    assert!((sum / f64::from(n) - 1.0).abs() < 1e-12);

    // Radiance: entering (wo outside) scales by 1/η², leaving by η²; reflection by 1.
    let enter = dir(0.8, 1.0);
    let leave = dir(-0.9, 1.0);
    let t_in = bsdf
        .sample(
            enter,
            ONE_MINUS_EPSILON,
            Vec2::ZERO,
            TransportMode::Radiance,
        )
        .unwrap();
    let t_out = bsdf
        .sample(
            leave,
            ONE_MINUS_EPSILON,
            Vec2::ZERO,
            TransportMode::Radiance,
        )
        .unwrap();
    assert!(t_in.transmission && t_out.transmission);
    assert!(
        vec_rel_close(t_in.weight, Vec3::splat(1.0 / (ior * ior)), 1e-6),
        "{:?}",
        t_in.weight
    );
    assert!(
        vec_rel_close(t_out.weight, Vec3::splat(ior * ior), 1e-6),
        "{:?}",
        t_out.weight
    );
    for s in [t_in, t_out] {
        assert!(vec_rel_close(s.f * s.wi.z.abs() / s.pdf, s.weight, 1e-5));
    }
    let r = bsdf
        .sample(enter, 0.0, Vec2::ZERO, TransportMode::Radiance)
        .unwrap();
    assert!(!r.transmission && r.weight == Vec3::ONE);
    // Importance transmission is exactly 1 on both sides.
    for wo in [enter, leave] {
        let s = bsdf
            .sample(wo, ONE_MINUS_EPSILON, Vec2::ZERO, TransportMode::Importance)
            .unwrap();
        assert!(s.transmission && s.weight == Vec3::ONE);
    }
}

// ---------------------------------------------------------------------------------------------
// Kinds, delta flags, degenerate input.
// ---------------------------------------------------------------------------------------------

#[test]
fn bsdf_kind_delta_and_hint() {
    use glimpse::scene::SurfaceKind;
    let c = Vec3::new(0.7, 0.6, 0.5);
    let cases = [
        (Bsdf::Diffuse { albedo: c }, SurfaceKind::Diffuse, false, c),
        (
            Bsdf::Conductor { alpha: 0.2, f0: c },
            SurfaceKind::Glossy,
            false,
            c,
        ),
        (
            Bsdf::Mirror { reflectance: c },
            SurfaceKind::Specular,
            true,
            c,
        ),
        (
            Bsdf::Dielectric { ior: 1.5 },
            SurfaceKind::Specular,
            true,
            Vec3::ONE,
        ),
    ];
    for (bsdf, kind, delta, hint) in cases {
        assert_eq!(bsdf.kind(), kind);
        assert_eq!(bsdf.is_delta(), delta);
        assert_eq!(bsdf.reflectance_hint(), hint);
        let (wo, wi) = (dir(0.5, 0.0), dir(0.5, std::f32::consts::PI));
        if delta {
            assert_eq!(bsdf.eval(wo, wi, TransportMode::Radiance), Vec3::ZERO);
            assert_eq!(bsdf.pdf(wo, wi), 0.0);
        } else {
            assert!(bsdf.eval(wo, wi, TransportMode::Radiance).min_element() > 0.0);
            assert!(bsdf.pdf(wo, wi) > 0.0);
            // Two-sided: the opposite side of wo gets nothing, the mirrored pair the same.
            let wi_below = Vec3::new(wi.x, wi.y, -wi.z);
            assert_eq!(bsdf.eval(wo, wi_below, TransportMode::Radiance), Vec3::ZERO);
            assert_eq!(bsdf.pdf(wo, wi_below), 0.0);
            let flip = |v: Vec3| Vec3::new(v.x, v.y, -v.z);
            assert_eq!(
                bsdf.eval(flip(wo), flip(wi), TransportMode::Radiance),
                bsdf.eval(wo, wi, TransportMode::Radiance)
            );
            assert_eq!(bsdf.pdf(flip(wo), flip(wi)), bsdf.pdf(wo, wi));
        }
    }
}

#[test]
fn degenerate_inputs_never_nan() {
    let bsdfs = [
        Bsdf::Diffuse { albedo: Vec3::ONE },
        Bsdf::Mirror {
            reflectance: Vec3::ONE,
        },
        Bsdf::Conductor {
            alpha: 0.0,
            f0: Vec3::ONE,
        },
        Bsdf::Conductor {
            alpha: 1e-7,
            f0: Vec3::ONE,
        },
        Bsdf::Conductor {
            alpha: f32::NAN,
            f0: Vec3::ONE,
        },
        Bsdf::Conductor {
            alpha: 1e-4,
            f0: Vec3::ONE,
        },
        Bsdf::Conductor {
            alpha: 0.5,
            f0: Vec3::ONE,
        },
        Bsdf::Conductor {
            alpha: 1.0,
            f0: Vec3::ONE,
        },
        Bsdf::Dielectric { ior: 1.5 },
        Bsdf::Dielectric { ior: 1.0 },
    ];
    let zs = [
        0.0f32, -0.0, 1e-30, -1e-30, 1e-8, -1e-8, 1e-6, 1e-4, 1e-3, 0.5, 1.0, -1.0,
    ];
    let dirs: Vec<Vec3> = zs
        .iter()
        .flat_map(|&z| [dir(z, 0.0), dir(z, 2.0), dir(z, -1.1)])
        .collect();
    let us = [
        Vec2::ZERO,
        Vec2::splat(ONE_MINUS_EPSILON),
        Vec2::new(0.0, ONE_MINUS_EPSILON),
        Vec2::new(0.5, 0.25),
    ];
    for bsdf in bsdfs {
        for &wo in &dirs {
            for &wi in dirs.iter().chain([-wo, wo, Vec3::Z, -Vec3::Z].iter()) {
                let e = bsdf.eval(wo, wi, TransportMode::Radiance);
                let p = bsdf.pdf(wo, wi);
                assert!(
                    e.is_finite() && e.min_element() >= 0.0,
                    "{bsdf:?} eval({wo}, {wi}) = {e}"
                );
                assert!(p.is_finite() && p >= 0.0, "{bsdf:?} pdf({wo}, {wi}) = {p}");
            }
            for &u in &us {
                for ul in [0.0, 0.5, ONE_MINUS_EPSILON] {
                    for mode in [TransportMode::Radiance, TransportMode::Importance] {
                        if let Some(s) = bsdf.sample(wo, ul, u, mode) {
                            assert!(
                                s.wi.is_finite() && s.f.is_finite() && s.weight.is_finite(),
                                "{bsdf:?} wo {wo}: {s:?}"
                            );
                            assert!(s.pdf > 0.0 && s.pdf.is_finite(), "{bsdf:?} wo {wo}: {s:?}");
                            assert!(
                                (s.wi.length() - 1.0).abs() < 1e-4,
                                "{bsdf:?} wo {wo}: {s:?}"
                            );
                        }
                    }
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// RNG, frame, power heuristic.
// ---------------------------------------------------------------------------------------------

#[test]
fn rng_uniform_moments_and_range() {
    assert_eq!(unit_f32(0), 0.0);
    assert!(unit_f32(u32::MAX) < 1.0);
    assert_eq!(unit_f32(u32::MAX), ONE_MINUS_EPSILON);
    let mut rng = SampleRng::new(3, 7, 11);
    assert_eq!(rng.dimension(), 0);
    let first = rng.next_f32();
    assert_eq!(first, unit_f32(hash4(3, 7, 0, 11)), "the RNG is the hash");
    let _ = rng.next_2d();
    assert_eq!(rng.dimension(), 3);
    rng.seek(0);
    assert_eq!(rng.next_f32(), first, "same dimension, same number");

    const N: u32 = 1_000_000;
    let (mut sum, mut sum2, mut lag1) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..N / 4 {
        let mut rng = SampleRng::new(i, 1, 5);
        let mut prev = None;
        for _ in 0..4 {
            let x = rng.next_f32();
            assert!((0.0..1.0).contains(&x));
            let x = f64::from(x) - 0.5;
            sum += x;
            sum2 += x * x;
            if let Some(p) = prev {
                lag1 += p * x;
            }
            prev = Some(x);
        }
    }
    let n = f64::from(N);
    let mean = sum / n + 0.5;
    let var = sum2 / n - (mean - 0.5) * (mean - 0.5);
    // σ(mean) = √(1/12n); σ(var) = √((1/80 − 1/144)/n) = √(1/180n).
    assert!(
        (mean - 0.5).abs() < 4.0 * (1.0 / (12.0 * n)).sqrt(),
        "mean {mean}"
    );
    assert!(
        (var - 1.0 / 12.0).abs() < 4.0 * (1.0 / (180.0 * n)).sqrt(),
        "variance {var}"
    );
    // Consecutive dimensions are uncorrelated: with 3 pairs per path, the correlation
    // coefficient has σ = 1/√(3N/4).
    let pairs = 0.75 * n;
    let corr = lag1 / pairs * 12.0;
    assert!(corr.abs() < 4.0 / pairs.sqrt(), "lag-1 correlation {corr}");
}

#[test]
fn rng_changes_with_every_input() {
    // A few thousand base points; each argument perturbed by +1 and by a single flipped bit.
    // Also the strict avalanche criterion: every input bit flips every output bit with
    // probability ½ (±0.05, > 6σ at 4000 trials).
    const TRIALS: u32 = 4000;
    let mut flips = vec![[0u32; 32]; 32 * 3 + 64];
    for t in 0..TRIALS {
        let a = hash4(t, 0, 0, 1);
        let b = hash4(t, 1, 0, 1);
        let c = hash4(t, 2, 0, 1);
        let seed = u64::from(hash4(t, 3, 0, 1)) << 32 | u64::from(hash4(t, 4, 0, 1));
        let h = hash4(a, b, c, seed);
        assert_ne!(h, hash4(a.wrapping_add(1), b, c, seed), "stream");
        assert_ne!(h, hash4(a, b.wrapping_add(1), c, seed), "sample index");
        assert_ne!(h, hash4(a, b, c.wrapping_add(1), seed), "dimension");
        assert_ne!(h, hash4(a, b, c, seed.wrapping_add(1)), "seed");
        let mut input_bit = 0;
        let mut record = |h2: u32| {
            let d = h ^ h2;
            assert_ne!(d, 0, "a flipped input bit left the hash unchanged");
            for (k, f) in flips[input_bit].iter_mut().enumerate() {
                *f += (d >> k) & 1;
            }
            input_bit += 1;
        };
        for k in 0..32 {
            record(hash4(a ^ (1 << k), b, c, seed));
        }
        for k in 0..32 {
            record(hash4(a, b ^ (1 << k), c, seed));
        }
        for k in 0..32 {
            record(hash4(a, b, c ^ (1 << k), seed));
        }
        for k in 0..64 {
            record(hash4(a, b, c, seed ^ (1 << k)));
        }
    }
    for (i, row) in flips.iter().enumerate() {
        for (k, &n) in row.iter().enumerate() {
            let p = f64::from(n) / f64::from(TRIALS);
            assert!(
                (p - 0.5).abs() < 0.05,
                "input bit {i} flips output bit {k} with p = {p}"
            );
        }
    }
    // The RNG exposes the same function.
    assert_eq!(
        SampleRng::new(9, 8, 7).next_f32(),
        unit_f32(hash4(9, 8, 0, 7))
    );
}

#[test]
fn chi2_rng_consecutive_pairs() {
    const G: usize = 16;
    let mut observed = vec![0.0; G * G];
    let mut xy = 0.0f64;
    for i in 0..SAMPLES / 4 {
        let mut rng = SampleRng::new(i, 42, 0xDEAD_BEEF);
        for _ in 0..4 {
            let p = rng.next_2d();
            let (x, y) = ((p.x * G as f32) as usize, (p.y * G as f32) as usize);
            observed[x * G + y] += 1.0;
            xy += (f64::from(p.x) - 0.5) * (f64::from(p.y) - 0.5);
        }
    }
    // The grid misses correlations finer than a cell; the correlation coefficient does not.
    let n = f64::from(SAMPLES);
    let corr = xy / n * 12.0;
    assert!(corr.abs() < 4.0 / n.sqrt(), "x/y correlation {corr}");
    let expected = vec![f64::from(SAMPLES) / (G * G) as f64; G * G];
    assert_chi2_accepts("rng pairs", chi2_from_counts(&observed, &expected));
}

#[test]
fn frame_orthonormal_and_round_trip() {
    let mut normals = vec![
        Vec3::X,
        -Vec3::X,
        Vec3::Y,
        -Vec3::Y,
        Vec3::Z,
        -Vec3::Z,
        Vec3::new(0.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, -0.0),
        Vec3::new(1e-7, 0.0, -1.0).normalize(),
        Vec3::new(0.0, 1e-4, -1.0).normalize(),
        Vec3::new(1e-3, -1e-3, -1.0).normalize(),
        Vec3::new(-2e-4, 3e-4, 1.0).normalize(),
        Vec3::new(1.0, 1.0, -1e-6).normalize(),
    ];
    let seed = seed_of("frame");
    normals.extend(
        (0..20_000).map(|i| square_to_uniform_sphere(SampleRng::new(i, 0, seed).next_2d())),
    );
    for (i, &n) in normals.iter().enumerate() {
        let f = Frame::from_normal(n);
        for v in [f.t, f.b, f.n] {
            assert!((v.length() - 1.0).abs() < 1e-5, "n {n}: |{v}| ≠ 1");
        }
        assert!(
            f.t.dot(f.b).abs() < 1e-5 && f.t.dot(f.n).abs() < 1e-5 && f.b.dot(f.n).abs() < 1e-5,
            "n {n}: {f:?}"
        );
        assert!(
            (f.t.cross(f.b) - f.n).length() < 1e-5,
            "n {n}: left-handed {f:?}"
        );
        assert!((f.to_local(n) - Vec3::Z).length() < 1e-5);
        let mut rng = SampleRng::new(i as u32, 1, seed);
        let v = square_to_uniform_sphere(rng.next_2d()) * (0.1 + 10.0 * rng.next_f32());
        assert!(
            (f.to_world(f.to_local(v)) - v).length() <= 1e-5 * v.length(),
            "n {n}: round trip of {v}"
        );
        assert!((f.to_local(f.to_world(v)) - v).length() <= 1e-5 * v.length());
    }
}

#[test]
fn power_heuristic_edge_cases() {
    assert_eq!(power_heuristic(1.0, 1.0), 0.5);
    assert!(rel_close(power_heuristic(2.0, 1.0), 0.8, 1e-6));
    assert_eq!(power_heuristic(0.0, 0.0), 0.0);
    assert_eq!(power_heuristic(0.0, 1.0), 0.0);
    assert_eq!(power_heuristic(1.0, 0.0), 1.0);
    assert_eq!(power_heuristic(f32::INFINITY, 1.0), 1.0);
    assert_eq!(power_heuristic(1.0, f32::INFINITY), 0.0);
    assert_eq!(power_heuristic(f32::INFINITY, f32::INFINITY), 0.5);
    assert_eq!(power_heuristic(1e30, 1e30), 0.5);
    assert_eq!(power_heuristic(1e-30, 1e-30), 0.5);
    assert_eq!(power_heuristic(f32::NAN, 1.0), 0.0);
    assert_eq!(power_heuristic(1.0, f32::NAN), 1.0);
    assert_eq!(power_heuristic(-1.0, 1.0), 0.0);
    let seed = seed_of("power heuristic");
    for i in 0..10_000 {
        let mut rng = SampleRng::new(i, 0, seed);
        let f = (rng.next_f32() * 80.0 - 40.0).exp2();
        let g = (rng.next_f32() * 80.0 - 40.0).exp2();
        let (a, b) = (power_heuristic(f, g), power_heuristic(g, f));
        assert!(
            (0.0..=1.0).contains(&a) && (a + b - 1.0).abs() < 1e-6,
            "{f} {g}: {a} + {b}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Light sampling: next-event estimation's direction distribution against its own solid-angle pdf.

/// Three one-sided emissive triangles around the origin: two facing it with different power,
/// one facing away (it must never be sampled from the origin).
fn light_scene() -> glimpse::scene::Scene {
    use glimpse::scene::{Camera, LoadReport, Material, Object, Scene};
    let tris: [[Vec3; 3]; 3] = [
        // Above, facing down (front = (v1−v0)×(v2−v0) points to −y).
        [
            Vec3::new(-1.5, 1.0, -1.0),
            Vec3::new(1.5, 1.0, -1.5),
            Vec3::new(1.0, 1.0, 1.5),
        ],
        // To the side (+x), facing −x, brighter.
        [
            Vec3::new(1.2, -1.0, -1.0),
            Vec3::new(1.2, 0.0, 1.3),
            Vec3::new(1.2, 1.0, -1.0),
        ],
        // Below, facing away (−y): emits downwards only.
        [
            Vec3::new(-1.0, -1.0, -1.0),
            Vec3::new(1.0, -1.0, -1.0),
            Vec3::new(1.0, -1.0, 1.0),
        ],
    ];
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for t in &tris {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        positions.extend(t);
        normals.extend([n; 3]);
    }
    let mat = |name: &str, e: f32| Material {
        name: name.into(),
        bsdf: Bsdf::Diffuse { albedo: Vec3::ZERO },
        emission: Vec3::splat(e),
    };
    Scene {
        name: "lights".into(),
        source: "<code>".into(),
        positions,
        normals,
        triangle_object: vec![0, 1, 2],
        objects: (0..3)
            .map(|i| Object {
                name: format!("light {i}"),
                material: i,
                node: 0,
                first_triangle: i,
                triangle_count: 1,
                area: 1.0,
            })
            .collect(),
        materials: vec![mat("a", 1.0), mat("b", 3.0), mat("c", 2.0)],
        point_lights: vec![],
        camera: Camera {
            name: "c".into(),
            world_from_camera: glam::Mat4::IDENTITY,
            yfov: 1.0,
            aspect_ratio: None,
        },
        default_resolution: None,
        bounds_min: Vec3::splat(-2.0),
        bounds_max: Vec3::splat(2.0),
        report: LoadReport::default(),
    }
}

/// t of the ray `o + t·d` on triangle `tri`, if it hits (double precision).
fn ray_triangle(o: Vec3, d: Vec3, tri: [Vec3; 3]) -> Option<f64> {
    let (o, d) = (o.as_dvec3(), d.as_dvec3());
    let [a, b, c] = tri.map(|v| v.as_dvec3());
    let (e1, e2) = (b - a, c - a);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-14 {
        return None;
    }
    let t0 = o - a;
    let u = t0.dot(p) / det;
    let q = t0.cross(e1);
    let v = d.dot(q) / det;
    let t = e2.dot(q) / det;
    (u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0).then_some(t)
}

#[test]
fn chi2_area_light_sampling() {
    let scene = light_scene();
    let lights = glimpse::render::lights::Lights::new(&scene);
    let p = Vec3::new(0.05, -0.1, 0.02);
    // The pdf of a direction sums over every emissive triangle the ray crosses (sampling ignores
    // occlusion), each through the same conversion the integrator uses for MIS.
    let pdf = |w: Vec3| -> f32 {
        (0..scene.triangle_count())
            .filter_map(|t| {
                let dist = ray_triangle(p, w, scene.triangle(t))? as f32;
                let tri = scene.triangle(t);
                let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
                Some(lights.pdf_triangle(&scene, t as u32, p, p + w * dist, n))
            })
            .sum()
    };
    let r = chi2_directions(
        "area light sampling",
        &SphereBins::full_sphere(),
        |rng| {
            let u_pick = rng.next_f32();
            let u = rng.next_2d();
            lights.sample(&scene, p, u_pick, u).map(|ls| {
                // The sample's pdf is its own triangle's term of the sum (triangles may overlap
                // in direction, so it can be smaller than the total but never larger).
                let total = pdf(ls.wi);
                assert!(
                    ls.pdf > 0.0 && ls.pdf <= total * 1.002,
                    "pdf {} vs total {}",
                    ls.pdf,
                    total
                );
                ls.wi
            })
        },
        &|w| pdf(w),
    );
    assert_chi2_accepts("area light sampling", r);
    // The back-facing triangle (index 2) is below p and faces away: never sampled.
    let mut below = 0;
    for i in 0..100_000 {
        let mut rng = SampleRng::new(i, 1, 3);
        let (u_pick, u) = (rng.next_f32(), rng.next_2d());
        if let Some(ls) = lights.sample(&scene, p, u_pick, u) {
            // Points of triangle 2 lie on y = −1 with x ≤ 1; triangle 1 is at x = 1.2.
            below += usize::from(ls.point.y < -0.999 && ls.point.x < 1.1);
        }
    }
    assert_eq!(below, 0, "the one-sided emitter facing away was sampled");
}
