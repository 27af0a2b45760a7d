//! The thesis's blurs (§6.3.1, §6.4.2, Figs. 6.6–6.7; docs/method.md, Components) and a seam-free refinement of the
//! masked one (§8.2.1).
//!
//! * [`gaussian_blur`]: the 3×3 kernel [1 2 1; 2 4 2; 1 2 1]/16 ([`KERNEL`]) applied `passes` times
//!   ("radius r = r passes"; r passes have variance r/2 per axis). At the image border the kernel is
//!   cut to the pixels that exist and renormalised (a corner pixel divides by 9, an edge pixel by 12).
//! * [`partitioned_blur`]: the same, but neighbours in another partition cell also get weight 0 before
//!   renormalising ([`local_kernel`] gives the resulting integer weights, Fig. 6.7: a centre pixel with
//!   three foreign neighbours gets [1 0 0; 2 4 0; 1 2 1]/11). Cells never exchange light.
//! * [`masked_partitioned_blur`]: rendered pixels keep the identity kernel (they are bit-for-bit
//!   unchanged); approximated pixels are recomputed from every neighbour in their cell, rendered
//!   ones included. This halves the seam between a rendered and an approximated part (§6.4.2).
//! * [`seam_free_blur`]: the masked blur followed by a screened membrane (Poisson-blending) correction
//!   of the approximated pixels that makes them meet their rendered neighbours: see its docs.
//! * [`seam_step`] measures a seam: the mean luminance step across rendered/approximated
//!   neighbour pairs of one cell.
//!
//! Images are row-major `&[Vec3]` (linear RGB), partitions one `u32` label per pixel, masks one
//! `bool` per pixel (true = rendered). Passes run over rows in parallel (rayon, fixed chunks of
//! rows); each pixel's arithmetic is fixed, so results are bit-identical for any thread count.
//!
//! Numerics: a pixel whose 3×3 neighbourhood is complete (inside the image and its cell) uses the
//! separable form ¼(a + c) + ½b vertically then horizontally, in f32; any other pixel sums its
//! integer-weighted neighbours in f64 and divides by the weight sum. Both reproduce a constant
//! image bit-exactly. Values must be finite and below ≈ 10³⁸ (no overflow handling).

use glam::{DVec3, Vec3, Vec3A};
use rayon::prelude::*;

/// The 3×3 Gaussian kernel's integer weights (divide by their sum, 16).
pub const KERNEL: [[u32; 3]; 3] = [[1, 2, 1], [2, 4, 2], [1, 2, 1]];

/// Blur passes used for approximations (docs/method.md, Components: radius 20).
pub const DEFAULT_PASSES: usize = 20;

/// Rows per rayon task.
const ROWS_PER_TASK: usize = 8;

/// Pixels per rayon task in the membrane solver's vector operations.
const PIXELS_PER_TASK: usize = 4096;

/// Neighbour-flag word with all nine bits set: the complete 3×3 neighbourhood.
const FULL: u16 = 0x1FF;

pub use crate::image::luminance;

/// Bit t = 3(dy+1) + (dx+1) set when the neighbour (x+dx, y+dy) exists and, with a partition, is in
/// the same cell.
fn neighbour_flags(partition: Option<&[u32]>, width: usize, height: usize) -> Vec<u16> {
    let mut flags = vec![0u16; width * height];
    if flags.is_empty() {
        return flags;
    }
    flags
        .par_chunks_mut(width * ROWS_PER_TASK)
        .enumerate()
        .for_each(|(task, chunk)| {
            for (r, row) in chunk.chunks_mut(width).enumerate() {
                let y = task * ROWS_PER_TASK + r;
                for (x, f) in row.iter_mut().enumerate() {
                    *f = flags_at(partition, width, height, x, y);
                }
            }
        });
    flags
}

fn flags_at(partition: Option<&[u32]>, width: usize, height: usize, x: usize, y: usize) -> u16 {
    let mut f = 0u16;
    let own = partition.map(|p| p[y * width + x]);
    for dy in -1isize..=1 {
        for dx in -1isize..=1 {
            let (nx, ny) = (x as isize + dx, y as isize + dy);
            if nx < 0 || ny < 0 || nx >= width as isize || ny >= height as isize {
                continue;
            }
            let same = match (partition, own) {
                (Some(p), Some(o)) => p[ny as usize * width + nx as usize] == o,
                _ => true,
            };
            if same {
                f |= 1 << ((dy + 1) * 3 + (dx + 1));
            }
        }
    }
    f
}

/// The partitioned kernel at pixel (x, y): [`KERNEL`]'s weights with those of neighbours outside the
/// image or in another cell set to 0, and their sum (the renormalisation divisor). Rows are dy =
/// −1, 0, 1, columns dx = −1, 0, 1.
///
/// # Panics
/// If (x, y) is outside the image or `partition.len() != width * height`.
pub fn local_kernel(
    partition: &[u32],
    width: usize,
    height: usize,
    x: usize,
    y: usize,
) -> ([[u32; 3]; 3], u32) {
    assert_eq!(partition.len(), width * height, "partition size");
    assert!(x < width && y < height, "pixel outside the image");
    let f = flags_at(Some(partition), width, height, x, y);
    let mut k = [[0u32; 3]; 3];
    let mut sum = 0;
    for (t, w) in KERNEL.iter().flatten().enumerate() {
        if f >> t & 1 == 1 {
            k[t / 3][t % 3] = *w;
            sum += w;
        }
    }
    (k, sum)
}

/// One renormalised 3×3 sum at pixel i = (x, y) over the neighbours whose flag bit is set, in f64.
#[inline]
fn general_pixel(src: &[Vec3A], f: u16, x: usize, y: usize, width: usize) -> Vec3A {
    const W: [u32; 9] = [1, 2, 1, 2, 4, 2, 1, 2, 1];
    let mut acc = DVec3::ZERO;
    let mut wsum = 0u32;
    let mut bits = f;
    while bits != 0 {
        let t = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        let j = (y + t / 3 - 1) * width + (x + t % 3 - 1);
        acc += src[j].as_dvec3() * W[t] as f64;
        wsum += W[t];
    }
    (acc / wsum as f64).as_vec3a()
}

/// Per-row work lists of a blur: runs of pixels with a complete neighbourhood (the separable fast
/// path) and single pixels needing the renormalised sum; rendered pixels appear in neither.
struct Plan {
    /// Half-open x ranges, all rows concatenated; row y's are `runs[run_start[y]..run_start[y + 1]]`.
    runs: Vec<(u32, u32)>,
    run_start: Vec<usize>,
    /// x of the pixels of the general path, indexed like `runs`.
    general: Vec<u32>,
    general_start: Vec<usize>,
}

impl Plan {
    fn new(flags: &[u16], rendered: Option<&[bool]>, width: usize, height: usize) -> Self {
        let mut plan = Plan {
            runs: Vec::new(),
            run_start: vec![0],
            general: Vec::new(),
            general_start: vec![0],
        };
        for y in 0..height {
            let mut open: Option<u32> = None;
            for x in 0..width {
                let i = y * width + x;
                let fast = flags[i] == FULL && !rendered.is_some_and(|m| m[i]);
                match (fast, open) {
                    (true, None) => open = Some(x as u32),
                    (false, Some(x0)) => {
                        plan.runs.push((x0, x as u32));
                        open = None;
                    }
                    _ => {}
                }
                if !fast && !rendered.is_some_and(|m| m[i]) {
                    plan.general.push(x as u32);
                }
            }
            if let Some(x0) = open {
                plan.runs.push((x0, width as u32));
            }
            plan.run_start.push(plan.runs.len());
            plan.general_start.push(plan.general.len());
        }
        plan
    }
}

/// `passes` passes of the (partitioned, masked) kernel given by `flags`; `rendered` pixels are kept.
fn blur_core(
    image: &[Vec3],
    flags: &[u16],
    rendered: Option<&[bool]>,
    width: usize,
    height: usize,
    passes: usize,
    mut after_pass: impl FnMut(usize, &[Vec3A]),
) -> Vec<Vec3> {
    assert_eq!(image.len(), width * height, "image size");
    if let Some(m) = rendered {
        assert_eq!(m.len(), width * height, "mask size");
    }
    if image.is_empty() || passes == 0 {
        return image.to_vec();
    }
    let plan = Plan::new(flags, rendered, width, height);
    // Both buffers start as the image; rendered pixels are never written, so they stay in both.
    let mut src: Vec<Vec3A> = image.iter().map(|&v| Vec3A::from(v)).collect();
    let mut dst = src.clone();
    for pass in 0..passes {
        let s = &src;
        dst.par_chunks_mut(width * ROWS_PER_TASK)
            .enumerate()
            .for_each(|(task, chunk)| {
                let mut col = vec![Vec3A::ZERO; width];
                for (r, out) in chunk.chunks_mut(width).enumerate() {
                    let y = task * ROWS_PER_TASK + r;
                    let row = y * width;
                    let runs = &plan.runs[plan.run_start[y]..plan.run_start[y + 1]];
                    if !runs.is_empty() {
                        // Vertical half of the separable kernel, pairing the symmetric taps first
                        // (a run implies 0 < y < height − 1).
                        let (up, mid, down) = (
                            &s[row - width..row],
                            &s[row..row + width],
                            &s[row + width..row + 2 * width],
                        );
                        for (((c, &a), &b), &d) in col.iter_mut().zip(up).zip(mid).zip(down) {
                            *c = 0.25 * (a + d) + 0.5 * b;
                        }
                        for &(x0, x1) in runs {
                            let (x0, x1) = (x0 as usize, x1 as usize);
                            let (l, c, rr) =
                                (&col[x0 - 1..x1 - 1], &col[x0..x1], &col[x0 + 1..x1 + 1]);
                            for (((o, &a), &b), &d) in out[x0..x1].iter_mut().zip(l).zip(c).zip(rr)
                            {
                                *o = 0.25 * (a + d) + 0.5 * b;
                            }
                        }
                    }
                    for &x in &plan.general[plan.general_start[y]..plan.general_start[y + 1]] {
                        let x = x as usize;
                        out[x] = general_pixel(s, flags[row + x], x, y, width);
                    }
                }
            });
        std::mem::swap(&mut src, &mut dst);
        after_pass(pass + 1, &src);
    }
    src.into_iter().map(Vec3::from).collect()
}

/// `passes` passes of the 3×3 Gaussian [`KERNEL`], renormalised over the pixels inside the image.
///
/// # Panics
/// If `image.len() != width * height`.
pub fn gaussian_blur(image: &[Vec3], width: usize, height: usize, passes: usize) -> Vec<Vec3> {
    let flags = neighbour_flags(None, width, height);
    blur_core(image, &flags, None, width, height, passes, |_, _| {})
}

/// `passes` passes of the partitioned Gaussian: per pixel, [`local_kernel`] — neighbours outside the
/// image or in another cell of `partition` weigh 0, the rest are renormalised (thesis Fig. 6.7).
///
/// # Panics
/// If a buffer's length is not `width * height`.
pub fn partitioned_blur(
    image: &[Vec3],
    partition: &[u32],
    width: usize,
    height: usize,
    passes: usize,
) -> Vec<Vec3> {
    assert_eq!(partition.len(), width * height, "partition size");
    let flags = neighbour_flags(Some(partition), width, height);
    blur_core(image, &flags, None, width, height, passes, |_, _| {})
}

/// [`partitioned_blur`], calling `after_pass(pass, image)` after every pass (1-based) with
/// the image blurred that many times: an adaptive blur picks, per pixel, the pass it needs.
///
/// # Panics
/// If a buffer's length is not `width * height`.
pub fn partitioned_blur_each(
    image: &[Vec3],
    partition: &[u32],
    width: usize,
    height: usize,
    passes: usize,
    after_pass: impl FnMut(usize, &[Vec3A]),
) -> Vec<Vec3> {
    assert_eq!(partition.len(), width * height, "partition size");
    let flags = neighbour_flags(Some(partition), width, height);
    blur_core(image, &flags, None, width, height, passes, after_pass)
}

/// `passes` passes of the masked partitioned Gaussian (§6.4.2): pixels with `rendered[i]` keep the
/// identity kernel and are returned bit-for-bit unchanged; the others are recomputed each pass with
/// [`local_kernel`] from all neighbours in their cell, rendered ones included.
///
/// # Panics
/// If a buffer's length is not `width * height`.
pub fn masked_partitioned_blur(
    image: &[Vec3],
    partition: &[u32],
    rendered: &[bool],
    width: usize,
    height: usize,
    passes: usize,
) -> Vec<Vec3> {
    assert_eq!(partition.len(), width * height, "partition size");
    let flags = neighbour_flags(Some(partition), width, height);
    blur_core(
        image,
        &flags,
        Some(rendered),
        width,
        height,
        passes,
        |_, _| {},
    )
}

/// Parameters of [`seam_free_blur`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeamFreeParams {
    /// Passes of the masked partitioned blur that precedes the correction (default 20).
    pub passes: usize,
    /// Length in pixels over which the seam correction fades into the approximation (default 16,
    /// ≈ 5 σ of the 20-pass blur): the screening weight of the membrane is 1/length².
    pub decay_length: f32,
    /// Keep the mean of each cell's approximated pixels equal to the input's (default false: the
    /// correction is a local move towards the rendered truth and adds light near the seam; with
    /// true, that light is taken from the approximated pixels far from the seam instead).
    pub preserve_mean: bool,
    /// Relative residual (per channel, ‖r‖/‖b‖) at which the conjugate-gradient solve stops
    /// (default 1e-4).
    pub tolerance: f32,
    /// Iteration cap of the solve (default 500).
    pub max_iterations: usize,
}

impl Default for SeamFreeParams {
    fn default() -> Self {
        Self {
            passes: DEFAULT_PASSES,
            decay_length: 16.0,
            preserve_mean: false,
            tolerance: 1e-4,
            max_iterations: 500,
        }
    }
}

/// 4-neighbour offsets (dx, dy): left, right, up, down.
const N4: [(isize, isize); 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];

/// Index of the 4-neighbour `k` of pixel i = (x, y) when it exists and is in the same cell.
#[inline]
fn n4(partition: &[u32], width: usize, height: usize, i: usize, k: usize) -> Option<usize> {
    let (x, y) = ((i % width) as isize, (i / width) as isize);
    let (nx, ny) = (x + N4[k].0, y + N4[k].1);
    if nx < 0 || ny < 0 || nx >= width as isize || ny >= height as isize {
        return None;
    }
    let j = ny as usize * width + nx as usize;
    (partition[j] == partition[i]).then_some(j)
}

/// The masked partitioned blur with the seam between rendered and approximated pixels of a cell
/// removed (the improvement thesis §8.2.1 asks for, its first option: let the approximation converge
/// to the rendered part).
///
/// First the approximated pixels Ω of `image` (I) get an offset field m (per RGB channel; rendered
/// pixels untouched) minimising, over 4-neighbour pairs within a cell,
///
///   Σ_{p,n ∈ Ω} (m_p − m_n)² + Σ_{p ∈ Ω, q rendered} (I_p + m_p − I_q)² + λ Σ_{p∈Ω} m_p²,
///
/// i.e. keep the approximation's own gradients inside Ω (its segment steps survive), allow no step
/// across a rendered/approximated pair, and let the correction fade with λ = 1/`decay_length`²: the
/// approximation starts at its rendered neighbours' values and returns to itself over ≈
/// `decay_length` pixels. This is Poisson blending (Pérez et al. 2003) with a screening term; the
/// normal equations (deg_p + λ) m_p − Σ_{n∈Ω} m_n = Σ_q (I_q − I_p) are solved by
/// Jacobi-preconditioned conjugate gradients, only on approximated pixels within 6·`decay_length`
/// (4-connected, same cell) of a rendered neighbour (farther, the correction is below e⁻⁶ of the
/// step and is taken as 0). Then `params.passes` passes of [`masked_partitioned_blur`] smooth the
/// result as usual — the blur now meets no step, so it no longer leaves one (correcting after the
/// blur instead would keep the blurred step's steep ramp as a "gradient to preserve").
///
/// Cells without rendered pixels come out exactly as from the masked blur. With `preserve_mean`,
/// the offset is instead the minimiser under the constraint that it sums to zero over each cell's
/// approximated pixels (m = m₀ − μ_c h with A h = 1: the compensation goes mostly to the pixels far
/// from the seam), and after the blur each cell's approximated pixels are shifted by one (small)
/// constant so that their mean equals exactly the mean of the input's approximated pixels of that
/// cell — the component's approximation keeps its mean.
///
/// # Panics
/// If a buffer's length is not `width * height`.
pub fn seam_free_blur(
    image: &[Vec3],
    partition: &[u32],
    rendered: &[bool],
    width: usize,
    height: usize,
    params: &SeamFreeParams,
) -> Vec<Vec3> {
    let n = width * height;
    assert_eq!(image.len(), n, "image size");
    assert_eq!(partition.len(), n, "partition size");
    assert_eq!(rendered.len(), n, "mask size");
    let corrected = seam_corrected(image, partition, rendered, width, height, params);
    let mut out = masked_partitioned_blur(
        &corrected,
        partition,
        rendered,
        width,
        height,
        params.passes,
    );
    if params.preserve_mean {
        // Per cell: Σ input and Σ output over approximated pixels, and their count (BTreeMap:
        // deterministic order).
        let mut cells: std::collections::BTreeMap<u32, (DVec3, DVec3, f64)> = Default::default();
        for i in (0..n).filter(|&i| !rendered[i]) {
            let e = cells.entry(partition[i]).or_default();
            e.0 += image[i].as_dvec3();
            e.1 += out[i].as_dvec3();
            e.2 += 1.0;
        }
        for i in (0..n).filter(|&i| !rendered[i]) {
            let (want, have, count) = cells[&partition[i]];
            out[i] = (out[i].as_dvec3() + (want - have) / count).as_vec3();
        }
    }
    out
}

/// `image` with the membrane offset of [`seam_free_blur`] added to its approximated pixels.
fn seam_corrected(
    image: &[Vec3],
    partition: &[u32],
    rendered: &[bool],
    width: usize,
    height: usize,
    params: &SeamFreeParams,
) -> Vec<Vec3> {
    let mut out = image.to_vec();
    let n = width * height;
    if n == 0 {
        return out;
    }
    let length = if params.decay_length.is_finite() && params.decay_length > 0.0 {
        params.decay_length as f64
    } else {
        16.0
    };
    let lambda = 1.0 / (length * length);
    let reach = (6.0 * length).ceil() as u32;

    // Multi-source BFS from the approximated pixels touching a rendered pixel of their cell.
    let mut dist = vec![u32::MAX; n];
    let mut queue = std::collections::VecDeque::new();
    for i in 0..n {
        if !rendered[i]
            && (0..4).any(|k| n4(partition, width, height, i, k).is_some_and(|j| rendered[j]))
        {
            dist[i] = 0;
            queue.push_back(i);
        }
    }
    if queue.is_empty() {
        return out;
    }
    let mut active = Vec::new();
    while let Some(i) = queue.pop_front() {
        active.push(i);
        if dist[i] >= reach {
            continue;
        }
        for k in 0..4 {
            if let Some(j) = n4(partition, width, height, i, k)
                && !rendered[j]
                && dist[j] == u32::MAX
            {
                dist[j] = dist[i] + 1;
                queue.push_back(j);
            }
        }
    }
    active.sort_unstable(); // row-major order: deterministic and cache-friendly
    let mut slot = vec![u32::MAX; n];
    for (s, &i) in active.iter().enumerate() {
        slot[i] = s as u32;
    }

    // System rows: active neighbours (slots), diagonal, right-hand side.
    let m = active.len();
    let mut nbrs = vec![[u32::MAX; 4]; m];
    let mut diag = vec![0.0f64; m];
    let mut rhs = vec![DVec3::ZERO; m];
    let mut rendered_count = vec![0.0f64; m];
    for (s, &p) in active.iter().enumerate() {
        let mut deg = 0.0;
        let bp = out[p].as_dvec3();
        for (k, nb) in nbrs[s].iter_mut().enumerate() {
            if let Some(q) = n4(partition, width, height, p, k) {
                deg += 1.0;
                if rendered[q] {
                    rhs[s] += out[q].as_dvec3() - bp;
                    rendered_count[s] += 1.0;
                } else {
                    *nb = slot[q]; // u32::MAX when inactive: its m is taken as 0
                }
            }
        }
        diag[s] = deg + lambda;
    }
    let tol = params.tolerance as f64;
    let x = solve_membrane(&nbrs, &diag, &rhs, tol, params.max_iterations);
    if !params.preserve_mean {
        for (s, &i) in active.iter().enumerate() {
            out[i] = (out[i].as_dvec3() + x[s]).as_vec3();
        }
        return out;
    }
    // Mean-free correction: minimise the same energy subject to Σ_{Ω_c} m = 0 per cell c. With a
    // Lagrange multiplier, m = m₀ − μ_c h, where A h = 1 on Ω. h = (1 − u)/λ with A u = (number of
    // rendered neighbours) — the same system, so u lives on the active set too and h = 1/λ beyond
    // it. h is ≈ decay_length near a seam and 1/λ = decay_length² far away, so the compensation
    // lands far from the seam.
    let ones: Vec<DVec3> = rendered_count.iter().map(|&c| DVec3::splat(c)).collect();
    let u = solve_membrane(&nbrs, &diag, &ones, tol, params.max_iterations);
    let h = |i: usize| {
        if slot[i] == u32::MAX {
            DVec3::splat(1.0 / lambda)
        } else {
            (DVec3::ONE - u[slot[i] as usize]) / lambda
        }
    };
    let m0 = |i: usize| {
        if slot[i] == u32::MAX {
            DVec3::ZERO
        } else {
            x[slot[i] as usize]
        }
    };
    // Per cell Σ m₀ and Σ h over its approximated pixels (BTreeMap: deterministic order).
    let mut cells: std::collections::BTreeMap<u32, (DVec3, DVec3)> = Default::default();
    for i in (0..n).filter(|&i| !rendered[i]) {
        let e = cells.entry(partition[i]).or_default();
        e.0 += m0(i);
        e.1 += h(i);
    }
    for i in (0..n).filter(|&i| !rendered[i]) {
        let (sm, sh) = cells[&partition[i]];
        let mu = DVec3::select(sh.cmpgt(DVec3::ZERO), sm / sh, DVec3::ZERO);
        out[i] = (out[i].as_dvec3() + m0(i) - mu * h(i)).as_vec3();
    }
    out
}

/// Jacobi-preconditioned conjugate gradients for (diag_s) x_s − Σ_{t ∈ nbrs_s} x_t = rhs_s, the
/// three channels as independent systems in lockstep. Each iteration is three parallel passes over
/// fixed chunks (operator + p·Ap; update + r·z + r·r; new direction) with partial sums added in
/// chunk order, so the result does not depend on the thread count. Stops when every channel's
/// ‖r‖ ≤ `tolerance`·‖rhs‖ or after `max_iterations`.
fn solve_membrane(
    nbrs: &[[u32; 4]],
    diag: &[f64],
    rhs: &[DVec3],
    tolerance: f64,
    max_iterations: usize,
) -> Vec<DVec3> {
    const C: usize = PIXELS_PER_TASK;
    let m = rhs.len();
    let sum = |parts: Vec<DVec3>| parts.into_iter().fold(DVec3::ZERO, |a, b| a + b);
    let mut x = vec![DVec3::ZERO; m];
    let mut r = rhs.to_vec();
    let inv_diag: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
    let mut z: Vec<DVec3> = r.iter().zip(&inv_diag).map(|(v, d)| *v * *d).collect();
    let mut p = z.clone();
    let mut ap = vec![DVec3::ZERO; m];
    let tol2 = tolerance
        * tolerance
        * sum(rhs
            .par_chunks(C)
            .map(|c| c.iter().map(|v| *v * *v).sum())
            .collect());
    let mut rz = sum(r
        .par_chunks(C)
        .zip(z.par_chunks(C))
        .map(|(a, b)| a.iter().zip(b).map(|(u, v)| *u * *v).sum())
        .collect());
    let mut r2 = sum(r
        .par_chunks(C)
        .map(|c| c.iter().map(|v| *v * *v).sum())
        .collect());
    for _ in 0..max_iterations {
        if r2.cmple(tol2).all() {
            break;
        }
        let pap = sum(ap
            .par_chunks_mut(C)
            .enumerate()
            .map(|(c, out)| {
                let mut acc = DVec3::ZERO;
                for (o, v) in out.iter_mut().enumerate() {
                    let s = c * C + o;
                    let mut a = p[s] * diag[s];
                    for &t in &nbrs[s] {
                        if t != u32::MAX {
                            a -= p[t as usize];
                        }
                    }
                    *v = a;
                    acc += p[s] * a;
                }
                acc
            })
            .collect());
        let alpha = DVec3::select(pap.cmpgt(DVec3::ZERO), rz / pap, DVec3::ZERO);
        let (rz_new, r2_new) = x
            .par_chunks_mut(C)
            .zip(r.par_chunks_mut(C))
            .zip(z.par_chunks_mut(C))
            .enumerate()
            .map(|(c, ((xs, rs), zs))| {
                let (mut rz, mut r2) = (DVec3::ZERO, DVec3::ZERO);
                for o in 0..xs.len() {
                    let s = c * C + o;
                    xs[o] += alpha * p[s];
                    rs[o] -= alpha * ap[s];
                    zs[o] = rs[o] * inv_diag[s];
                    rz += rs[o] * zs[o];
                    r2 += rs[o] * rs[o];
                }
                (rz, r2)
            })
            .collect::<Vec<_>>()
            .into_iter()
            .fold((DVec3::ZERO, DVec3::ZERO), |a, b| (a.0 + b.0, a.1 + b.1));
        let beta = DVec3::select(rz.cmpgt(DVec3::ZERO), rz_new / rz, DVec3::ZERO);
        rz = rz_new;
        r2 = r2_new;
        p.par_chunks_mut(C)
            .zip(z.par_chunks(C))
            .for_each(|(ps, zs)| {
                ps.iter_mut()
                    .zip(zs)
                    .for_each(|(pv, zv)| *pv = *zv + beta * *pv)
            });
    }
    x
}

/// The seam between rendered and approximated pixels: the mean absolute Rec. 709 luminance step
/// |Y(p) − Y(q)| over 4-neighbour pairs (p, q) in the same cell of `partition` with exactly one of
/// them `rendered`. 0 when there is no such pair.
///
/// # Panics
/// If a buffer's length is not `width * height`.
pub fn seam_step(
    image: &[Vec3],
    rendered: &[bool],
    partition: &[u32],
    width: usize,
    height: usize,
) -> f32 {
    let s = seam_sums(image, rendered, partition, width, height);
    if s.pairs == 0 {
        0.0
    } else {
        (s.abs_sum / s.pairs as f64) as f32
    }
}

/// The sums behind [`seam_step`], to pool several layers: the absolute steps and their count,
/// and per cell the *signed* step Y(rendered) − Y(approximated) summed over its pairs and their
/// count. The signed per-cell mean is the seam's systematic offset: the rendered pixels' noise
/// averages out in it, unlike in the absolute step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeamSums {
    pub abs_sum: f64,
    pub pairs: u64,
    /// (cell, Σ signed step, pairs), by cell.
    pub cells: Vec<(u32, f64, u64)>,
}

impl SeamSums {
    /// Mean over the pairs of the absolute per-cell offset |Σ signed / pairs| (each cell weighted
    /// by its pairs): Σ_cells |Σ signed| / Σ pairs. 0 without pairs.
    pub fn offset(&self) -> f64 {
        let total: f64 = self.cells.iter().map(|c| c.1.abs()).sum();
        if self.pairs == 0 {
            0.0
        } else {
            total / self.pairs as f64
        }
    }
}

/// [`SeamSums`] of one image.
///
/// # Panics
/// If a buffer's length is not `width * height`.
pub fn seam_sums(
    image: &[Vec3],
    rendered: &[bool],
    partition: &[u32],
    width: usize,
    height: usize,
) -> SeamSums {
    let n = width * height;
    assert_eq!(image.len(), n, "image size");
    assert_eq!(rendered.len(), n, "mask size");
    assert_eq!(partition.len(), n, "partition size");
    let mut out = SeamSums::default();
    let mut cells: std::collections::BTreeMap<u32, (f64, u64)> = Default::default();
    for i in 0..n {
        // Right and down neighbours: each unordered pair once.
        for k in [1, 3] {
            if let Some(j) = n4(partition, width, height, i, k)
                && rendered[i] != rendered[j]
            {
                let (r, a) = if rendered[i] { (i, j) } else { (j, i) };
                let d = f64::from(luminance(image[r])) - f64::from(luminance(image[a]));
                out.abs_sum += d.abs();
                out.pairs += 1;
                let c = cells.entry(partition[i]).or_default();
                c.0 += d;
                c.1 += 1;
            }
        }
    }
    out.cells = cells.into_iter().map(|(c, (s, k))| (c, s, k)).collect();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic hash noise in [0, 1) (the sampler's hash).
    fn hash01(i: u32) -> f32 {
        crate::render::sampling::unit_f32(crate::render::sampling::hash4(i, 0, 0, 0x006e_6f69_7365))
    }

    fn noise_image(w: usize, h: usize) -> Vec<Vec3> {
        (0..w * h)
            .map(|i| {
                let i = i as u32 * 3;
                Vec3::new(hash01(i), hash01(i + 1), hash01(i + 2)) * 4.0
            })
            .collect()
    }

    /// Irregular partition: three cells cut by a circle and a diagonal line.
    fn blob_partition(w: usize, h: usize) -> Vec<u32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let (cx, cy) = (w as f32 * 0.4, h as f32 * 0.5);
                if (x - cx).powi(2) + (y - cy).powi(2) < (w.min(h) as f32 * 0.3).powi(2) {
                    7
                } else if x + 0.5 * y > w as f32 * 0.8 {
                    2
                } else {
                    0
                }
            })
            .collect()
    }

    #[test]
    fn figure_6_7_local_kernel() {
        // Partition of Fig. 6.7(a); the centre pixel is in set 1.
        let part = [1, 0, 0, 1, 1, 0, 1, 1, 1];
        let (k, sum) = local_kernel(&part, 3, 3, 1, 1);
        assert_eq!(k, [[1, 0, 0], [2, 4, 0], [1, 2, 1]]);
        assert_eq!(sum, 11);
        // One pass at the centre is Σ w v / 11, the rational rounded once.
        let img: Vec<Vec3> = (0..9).map(|i| Vec3::splat((i * i) as f32 + 1.0)).collect();
        let out = partitioned_blur(&img, &part, 3, 3, 1);
        let num: u32 = [(0, 1), (3, 2), (4, 4), (6, 1), (7, 2), (8, 1)]
            .iter()
            .map(|&(i, w)| w * (i * i + 1))
            .sum();
        assert_eq!(out[4], Vec3::splat((num as f64 / 11.0) as f32));
        // Top-left pixel (set 1): outside the image and (1,0) of set 0 drop out; (0,1) and (1,1) stay.
        let (k, sum) = local_kernel(&part, 3, 3, 0, 0);
        assert_eq!(k, [[0, 0, 0], [0, 4, 0], [0, 2, 1]]);
        assert_eq!(sum, 7);
    }

    /// Straightforward reference: every pass, every approximated pixel = Σ w v / Σ w over the
    /// kernel taps inside the image and the cell, in f64.
    fn naive(
        img: &[Vec3],
        part: &[u32],
        mask: &[bool],
        w: usize,
        h: usize,
        passes: usize,
    ) -> Vec<DVec3> {
        let mut cur: Vec<DVec3> = img.iter().map(|v| v.as_dvec3()).collect();
        for _ in 0..passes {
            let prev = cur.clone();
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    if mask[i] {
                        continue;
                    }
                    let (mut acc, mut ws) = (DVec3::ZERO, 0.0);
                    for dy in -1i32..=1 {
                        for dx in -1i32..=1 {
                            let (nx, ny) = (x as i32 + dx, y as i32 + dy);
                            if nx < 0 || ny < 0 || nx >= w as i32 || ny >= h as i32 {
                                continue;
                            }
                            let j = ny as usize * w + nx as usize;
                            if part[j] != part[i] {
                                continue;
                            }
                            let wt = f64::from((2 - dx.abs()) * (2 - dy.abs()));
                            acc += prev[j] * wt;
                            ws += wt;
                        }
                    }
                    cur[i] = acc / ws;
                }
            }
        }
        cur
    }

    #[test]
    fn matches_a_naive_reference() {
        let (w, h) = (29, 21);
        let img = noise_image(w, h);
        let part = blob_partition(w, h);
        let mask: Vec<bool> = (0..w * h).map(|i| hash01(i as u32 + 99) < 0.25).collect();
        let none = vec![false; w * h];
        let one_cell = vec![0u32; w * h];
        let close = |a: &[Vec3], b: &[DVec3]| {
            a.iter()
                .zip(b)
                .all(|(u, v)| (u.as_dvec3() - *v).abs().max_element() < 1e-5)
        };
        for passes in [1, 3, 12] {
            assert!(close(
                &gaussian_blur(&img, w, h, passes),
                &naive(&img, &one_cell, &none, w, h, passes)
            ));
            assert!(close(
                &partitioned_blur(&img, &part, w, h, passes),
                &naive(&img, &part, &none, w, h, passes)
            ));
            assert!(close(
                &masked_partitioned_blur(&img, &part, &mask, w, h, passes),
                &naive(&img, &part, &mask, w, h, passes)
            ));
        }
    }

    #[test]
    fn two_cells_four_by_four_by_hand() {
        // Cells: left 2 columns = 0, right 2 = 1 except (2,0) which is 0.
        //   0 0 0 1
        //   0 0 1 1
        //   0 0 1 1
        //   0 0 1 1
        let part = [0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1];
        // Pixel (1,1): taps of cell 0 are (0,0)1 (1,0)2 (2,0)1 (0,1)2 (1,1)4 (0,2)1 (1,2)2 = 13.
        assert_eq!(
            local_kernel(&part, 4, 4, 1, 1),
            ([[1, 2, 1], [2, 4, 0], [1, 2, 0]], 13)
        );
        // Pixel (2,0) (cell 0, top edge): (1,0)2 (2,0)4 (1,1)1 = 7.
        assert_eq!(
            local_kernel(&part, 4, 4, 2, 0),
            ([[0, 0, 0], [2, 4, 0], [1, 0, 0]], 7)
        );
        // Pixel (2,1) (cell 1): (3,0)1 (2,1)4 (3,1)2 (2,2)2 (3,2)1 = 10.
        assert_eq!(
            local_kernel(&part, 4, 4, 2, 1),
            ([[0, 0, 1], [0, 4, 2], [0, 2, 1]], 10)
        );
        // One pass on an image of distinct integers: exact quotients.
        let img: Vec<Vec3> = (0..16).map(|i| Vec3::splat(i as f32)).collect();
        let out = partitioned_blur(&img, &part, 4, 4, 1);
        // Σ weight · value over (weight, pixel index = value) pairs, over the divisor, rounded once.
        let q = |taps: &[(u32, u32)], den: u32| {
            let num: u32 = taps.iter().map(|(w, v)| w * v).sum();
            Vec3::splat((num as f64 / den as f64) as f32)
        };
        assert_eq!(
            out[5],
            q(
                &[(1, 0), (2, 1), (1, 2), (2, 4), (4, 5), (1, 8), (2, 9)],
                13
            )
        );
        assert_eq!(out[2], q(&[(2, 1), (4, 2), (1, 5)], 7));
        assert_eq!(out[6], q(&[(1, 3), (4, 6), (2, 7), (2, 10), (1, 11)], 10));
    }

    #[test]
    fn delta_one_pass_is_the_kernel() {
        let (w, h) = (7, 6);
        let mut img = vec![Vec3::ZERO; w * h];
        img[3 * w + 3] = Vec3::new(1.0, 16.0, 0.5);
        let out = gaussian_blur(&img, w, h, 1);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as isize - 3, y as isize - 3);
                let expect = if dx.abs() <= 1 && dy.abs() <= 1 {
                    KERNEL[(dy + 1) as usize][(dx + 1) as usize] as f32 / 16.0
                } else {
                    0.0
                };
                assert_eq!(
                    out[y * w + x],
                    Vec3::new(1.0, 16.0, 0.5) * expect,
                    "({x},{y})"
                );
            }
        }
    }

    #[test]
    fn image_edges_renormalise_exactly() {
        let (w, h) = (5, 4);
        let mut img = vec![Vec3::ZERO; w * h];
        img[0] = Vec3::splat(36.0);
        let out = gaussian_blur(&img, w, h, 1);
        assert_eq!(out[0], Vec3::splat(36.0 * 4.0 / 9.0)); // corner: 4 of 9
        assert_eq!(out[1], Vec3::splat(36.0 * 2.0 / 12.0)); // edge: 2 of 12
        assert_eq!(out[w], Vec3::splat(36.0 * 2.0 / 12.0));
        assert_eq!(out[w + 1], Vec3::splat(36.0 / 16.0)); // interior: 1 of 16
        let flat = vec![0u32; w * h];
        assert_eq!(
            local_kernel(&flat, w, h, 0, 0),
            ([[0, 0, 0], [0, 4, 2], [0, 2, 1]], 9)
        );
        assert_eq!(local_kernel(&flat, w, h, 2, 3).1, 12);
    }

    #[test]
    fn constant_images_stay_constant_bit_exactly() {
        let (w, h) = (23, 17);
        let part = blob_partition(w, h);
        let mask: Vec<bool> = (0..w * h).map(|i| hash01(i as u32) < 0.3).collect();
        for c in [
            Vec3::new(1.1, 0.3, 7.77),
            Vec3::splat(1e-20),
            Vec3::new(3e20, 0.0, 0.1),
        ] {
            let img = vec![c; w * h];
            assert!(gaussian_blur(&img, w, h, 5).iter().all(|&v| v == c));
            assert!(
                partitioned_blur(&img, &part, w, h, 5)
                    .iter()
                    .all(|&v| v == c)
            );
            assert!(
                masked_partitioned_blur(&img, &part, &mask, w, h, 5)
                    .iter()
                    .all(|&v| v == c)
            );
            // No seam to remove: the correction is zero.
            let sf = seam_free_blur(&img, &part, &mask, w, h, &SeamFreeParams::default());
            assert!(sf.iter().all(|&v| v == c));
        }
    }

    #[test]
    fn interior_energy_is_preserved() {
        let (w, h) = (64, 48);
        let mut img = vec![Vec3::ZERO; w * h];
        for y in 16..32 {
            for x in 24..40 {
                let i = (y * w + x) as u32;
                img[y * w + x] = Vec3::new(hash01(i), hash01(i + 7), 2.0 * hash01(i + 13));
            }
        }
        let total = |v: &[Vec3]| v.iter().fold(DVec3::ZERO, |a, b| a + b.as_dvec3());
        let before = total(&img);
        let out = gaussian_blur(&img, w, h, 10); // support grows by 10: still inside
        let after = total(&out);
        assert!(((after - before) / before).abs().max_element() < 1e-6);
        // Two passes equal the 5×5 binomial kernel in the interior.
        let two = gaussian_blur(&img, w, h, 2);
        let b5 = [1.0f64, 4.0, 6.0, 4.0, 1.0];
        let (x0, y0) = (30, 20);
        let mut expect = DVec3::ZERO;
        for (dy, wy) in b5.iter().enumerate() {
            for (dx, wx) in b5.iter().enumerate() {
                expect += img[(y0 + dy - 2) * w + x0 + dx - 2].as_dvec3() * wx * wy / 256.0;
            }
        }
        assert!((two[y0 * w + x0].as_dvec3() - expect).abs().max_element() < 1e-6);
    }

    #[test]
    fn partitioned_blur_never_mixes_cells() {
        let (w, h) = (40, 30);
        let part = blob_partition(w, h);
        let img: Vec<Vec3> = part
            .iter()
            .map(|&c| if c == 7 { Vec3::ONE } else { Vec3::ZERO })
            .collect();
        let out = partitioned_blur(&img, &part, w, h, 20);
        assert_eq!(out, img);
        // A noisy image: each cell's values stay within that cell's original range.
        let noisy: Vec<Vec3> = noise_image(w, h)
            .iter()
            .zip(&part)
            .map(|(v, &c)| *v + Vec3::splat(10.0 * c as f32))
            .collect();
        let out = partitioned_blur(&noisy, &part, w, h, 20);
        for (o, &c) in out.iter().zip(&part) {
            assert!(o.min_element() >= 10.0 * c as f32 && o.max_element() <= 10.0 * c as f32 + 4.0);
        }
    }

    #[test]
    fn one_cell_partition_is_the_plain_blur() {
        let (w, h) = (31, 19);
        let img = noise_image(w, h);
        let part = vec![5u32; w * h];
        assert_eq!(
            partitioned_blur(&img, &part, w, h, 7),
            gaussian_blur(&img, w, h, 7)
        );
        let none = vec![false; w * h];
        assert_eq!(
            masked_partitioned_blur(&img, &part, &none, w, h, 7),
            gaussian_blur(&img, w, h, 7)
        );
        assert_eq!(gaussian_blur(&img, w, h, 0), img);
    }

    #[test]
    fn rendered_pixels_are_unchanged_bit_exactly() {
        let (w, h) = (40, 30);
        let part = blob_partition(w, h);
        let img = noise_image(w, h);
        let mask: Vec<bool> = (0..w * h)
            .map(|i| (i % w) < 15 || hash01(i as u32) < 0.1)
            .collect();
        let masked = masked_partitioned_blur(&img, &part, &mask, w, h, 20);
        let seamless = seam_free_blur(&img, &part, &mask, w, h, &SeamFreeParams::default());
        let mean = seam_free_blur(
            &img,
            &part,
            &mask,
            w,
            h,
            &SeamFreeParams {
                preserve_mean: true,
                ..Default::default()
            },
        );
        for i in 0..w * h {
            if mask[i] {
                assert_eq!(
                    masked[i].to_array().map(f32::to_bits),
                    img[i].to_array().map(f32::to_bits)
                );
                assert_eq!(
                    seamless[i].to_array().map(f32::to_bits),
                    img[i].to_array().map(f32::to_bits)
                );
                assert_eq!(
                    mean[i].to_array().map(f32::to_bits),
                    img[i].to_array().map(f32::to_bits)
                );
            }
        }
        // The approximated pixels did change.
        assert!((0..w * h).any(|i| !mask[i] && masked[i] != img[i]));
    }

    /// A 96×64 image with two cells (left 3/4, right 1/4). In the left cell the truth is a gentle
    /// ramp around 1.0; its left part (x < 40) is rendered, the rest approximated by a uniform 0.6.
    /// The right cell is approximated at 0.2 and must not be touched by the seam correction.
    fn seam_scene() -> (Vec<Vec3>, Vec<u32>, Vec<bool>, usize, usize) {
        let (w, h) = (96, 64);
        let part: Vec<u32> = (0..w * h).map(|i| u32::from(i % w >= 72)).collect();
        let mask: Vec<bool> = (0..w * h).map(|i| i % w < 40).collect();
        let img = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if part[i] == 1 {
                    Vec3::splat(0.2)
                } else if mask[i] {
                    Vec3::new(1.0, 0.95, 0.9) * (1.0 + 0.002 * y as f32)
                        + Vec3::splat(0.05 * hash01(i as u32))
                } else {
                    let _ = x;
                    Vec3::new(0.6, 0.55, 0.5)
                }
            })
            .collect();
        (img, part, mask, w, h)
    }

    #[test]
    fn seam_free_blur_removes_most_of_the_seam() {
        let (img, part, mask, w, h) = seam_scene();
        let raw = seam_step(&img, &mask, &part, w, h);
        let masked = masked_partitioned_blur(&img, &part, &mask, w, h, 20);
        let s_masked = seam_step(&masked, &mask, &part, w, h);
        let free = seam_free_blur(&img, &part, &mask, w, h, &SeamFreeParams::default());
        let s_free = seam_step(&free, &mask, &part, w, h);
        assert!(raw > 0.35, "raw seam {raw}");
        assert!(s_masked < raw, "masked {s_masked} vs raw {raw}");
        assert!(
            s_masked > 0.2 * raw,
            "masked blur does not remove the seam ({s_masked})"
        );
        assert!(
            s_free < 0.25 * s_masked,
            "seam-free {s_free} vs masked {s_masked}"
        );
        // The correction fades with distance from the seam (x = 40) towards the cell border (72):
        // a monotone ramp from the rendered level down towards the approximation's.
        let approx = luminance(Vec3::new(0.6, 0.55, 0.5));
        for y in [5, 32, 60] {
            let d = |x: usize| luminance(free[y * w + x]) - approx;
            for x in 41..72 {
                assert!(d(x) <= d(x - 1) + 1e-6, "row {y}: not decreasing at {x}");
            }
            assert!(
                d(71) > 0.0 && d(71) < 0.35 * d(40),
                "row {y}: {} vs {}",
                d(71),
                d(40)
            );
        }
        // The other cell is untouched.
        for i in 0..w * h {
            if part[i] == 1 {
                assert_eq!(free[i], masked[i]);
            }
        }
        // Mean-preserving variant: approximated mean of the left cell equals the input's, and the
        // seam is still smaller than the masked blur's.
        let mp = seam_free_blur(
            &img,
            &part,
            &mask,
            w,
            h,
            &SeamFreeParams {
                preserve_mean: true,
                ..Default::default()
            },
        );
        let approx_mean = |v: &[Vec3]| {
            let (s, c) = (0..w * h)
                .filter(|&i| !mask[i] && part[i] == 0)
                .fold((0.0f64, 0.0f64), |(s, c), i| {
                    (s + luminance(v[i]) as f64, c + 1.0)
                });
            s / c
        };
        assert!((approx_mean(&mp) - approx_mean(&img)).abs() < 1e-5);
        let s_mp = seam_step(&mp, &mask, &part, w, h);
        assert!(
            s_mp < 0.5 * s_masked,
            "mean-preserving seam {s_mp} vs masked {s_masked}"
        );
    }

    #[test]
    fn seam_step_of_a_hand_made_image() {
        // 3×2, one cell but the last column is another cell. Rendered: column 0.
        let (w, h) = (3, 2);
        let part = [0, 0, 1, 0, 0, 1];
        let mask = [true, false, false, true, false, false];
        let img = [
            Vec3::splat(1.0),
            Vec3::splat(0.5),
            Vec3::splat(9.0),
            Vec3::splat(2.0),
            Vec3::splat(1.0),
            Vec3::splat(9.0),
        ];
        // Pairs within cell 0 with one rendered: (0,1): 0.5, (3,4): 1.0. Vertical pairs (0,3) and
        // (1,4) have equal status; pixel 2/5 are another cell.
        assert!((seam_step(&img, &mask, &part, w, h) - 0.75).abs() < 1e-6);
        assert_eq!(seam_step(&img, &[false; 6], &part, w, h), 0.0);
        assert!((luminance(Vec3::ONE) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn results_do_not_depend_on_thread_count() {
        let (w, h) = (83, 57);
        let img = noise_image(w, h);
        let part = blob_partition(w, h);
        let mask: Vec<bool> = (0..w * h).map(|i| (i % w) < 30).collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    (
                        gaussian_blur(&img, w, h, 9),
                        partitioned_blur(&img, &part, w, h, 9),
                        masked_partitioned_blur(&img, &part, &mask, w, h, 9),
                        seam_free_blur(&img, &part, &mask, w, h, &SeamFreeParams::default()),
                    )
                })
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(7));
    }

    #[test]
    fn degenerate_sizes() {
        assert!(gaussian_blur(&[], 0, 0, 3).is_empty());
        let one = [Vec3::new(1.0, 2.0, 3.0)];
        assert_eq!(gaussian_blur(&one, 1, 1, 3), one);
        let row: Vec<Vec3> = (0..5).map(|i| Vec3::splat(i as f32)).collect();
        let out = gaussian_blur(&row, 5, 1, 1);
        // A 1-pixel-high image: the kernel's middle row [2 4 2]/8 (ends [4 2]/6).
        assert_eq!(out[2], Vec3::splat(2.0));
        assert_eq!(out[0], Vec3::splat(2.0 / 6.0));
        assert_eq!(
            seam_free_blur(&row, &[0; 5], &[false; 5], 5, 1, &SeamFreeParams::default()),
            gaussian_blur(&row, 5, 1, DEFAULT_PASSES)
        );
    }
}
