//! Dot products of one vector with several others in one pass, the inner loop of a relight
//! (`Relighter::combine`: a pixel's basis vector against the weight vectors of its corners and
//! channels).
//!
//! [`multi_dot`] computes up to [`MAX_DOTS`] products, each in eight independent lanes. On
//! x86-64 CPUs with AVX2 and FMA (checked once at run time) one 8-lane register per product is
//! filled by fused multiply-adds while the shared vector is loaded once per chunk; its sums
//! round differently from the portable loop in the last bits (both within 1e-6 of the f64 sum
//! relative to the sum of the terms' magnitudes); every other CPU runs the portable loop.
//!
//! The weights' inner loops live here too, each with the same two paths: [`row_projection`]
//! (a grid row on the sines) and [`conductor_channels`] (a bare conductor's kept values
//! against the sky's samples at a row of grid points).

use crate::brdf::FresnelBank;

/// Most products one call computes (four corners times three channels).
pub const MAX_DOTS: usize = 12;

/// `out[k] = Σ_i ws[k][i] b[i]` for `k < ws.len() <= MAX_DOTS`; every `ws[k]` has `b`'s length.
pub fn multi_dot(ws: &[&[f32]], b: &[f32], out: &mut [f32]) {
    assert!(ws.len() <= MAX_DOTS && out.len() >= ws.len());
    assert!(ws.iter().all(|w| w.len() == b.len()));
    macro_rules! by_count {
        ($($k:literal)*) => {
            match ws.len() {
                0 => {}
                $($k => {
                    let ws: &[&[f32]; $k] = ws.try_into().expect("length checked");
                    out[..$k].copy_from_slice(&dispatch::<$k>(ws, b));
                })*
                _ => unreachable!("at most MAX_DOTS"),
            }
        };
    }
    by_count!(1 2 3 4 5 6 7 8 9 10 11 12);
}

fn dispatch<const K: usize>(ws: &[&[f32]; K], b: &[f32]) -> [f32; K] {
    #[cfg(target_arch = "x86_64")]
    {
        if fma_available() {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time just above).
            return unsafe { multi_dot_fma::<K>(ws, b) };
        }
    }
    kernel::<K>(ws, b)
}

/// Asks the CPU to bring `v` into its caches (a hint: no effect on results; nothing on
/// targets without a prefetch instruction here).
#[inline]
pub fn prefetch(v: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    for line in (0..v.len()).step_by(16) {
        // SAFETY: SSE is part of x86_64; a prefetch of an address inside the slice reads
        // nothing and cannot fault.
        unsafe {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            _mm_prefetch::<_MM_HINT_T0>(v.as_ptr().add(line).cast::<i8>());
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = v;
}

/// Whether this CPU runs the AVX2 + FMA loop (detected once).
#[cfg(target_arch = "x86_64")]
fn fma_available() -> bool {
    use std::sync::OnceLock;
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    })
}

/// The AVX2 + FMA loop: two 8-lane accumulator registers per product (even and odd chunks,
/// so that few products still keep both FMA units busy), the shared vector loaded once per
/// chunk, the last partial chunk by a masked load.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn multi_dot_fma<const K: usize>(ws: &[&[f32]; K], b: &[f32]) -> [f32; K] {
    use std::arch::x86_64::{
        __m256, _mm_add_ps, _mm_add_ss, _mm_cvtss_f32, _mm_movehl_ps, _mm_shuffle_ps,
        _mm256_add_ps, _mm256_castps256_ps128, _mm256_extractf128_ps, _mm256_fmadd_ps,
        _mm256_loadu_ps, _mm256_maskload_ps, _mm256_setr_epi32, _mm256_setzero_ps,
    };
    let n = b.len();
    let chunks = n / 8;
    let mut even: [__m256; K] = [_mm256_setzero_ps(); K];
    let mut odd: [__m256; K] = [_mm256_setzero_ps(); K];
    let mut c = 0;
    while c + 2 <= chunks {
        let at = c * 8;
        // SAFETY: `at + 16 <= n`, and every `ws[k]` has `n` values (checked by the caller).
        let (b0, b1) = unsafe {
            (
                _mm256_loadu_ps(b.as_ptr().add(at)),
                _mm256_loadu_ps(b.as_ptr().add(at + 8)),
            )
        };
        for k in 0..K {
            // SAFETY: as above.
            let (w0, w1) = unsafe {
                (
                    _mm256_loadu_ps(ws[k].as_ptr().add(at)),
                    _mm256_loadu_ps(ws[k].as_ptr().add(at + 8)),
                )
            };
            even[k] = _mm256_fmadd_ps(w0, b0, even[k]);
            odd[k] = _mm256_fmadd_ps(w1, b1, odd[k]);
        }
        c += 2;
    }
    if c < chunks {
        let at = c * 8;
        // SAFETY: `at + 8 <= n`, as above.
        let b0 = unsafe { _mm256_loadu_ps(b.as_ptr().add(at)) };
        for k in 0..K {
            // SAFETY: as above.
            let w0 = unsafe { _mm256_loadu_ps(ws[k].as_ptr().add(at)) };
            even[k] = _mm256_fmadd_ps(w0, b0, even[k]);
        }
    }
    let rest = n - chunks * 8;
    if rest > 0 {
        let at = chunks * 8;
        let lane = |i: i32| if i < rest as i32 { -1 } else { 0 };
        let mask = _mm256_setr_epi32(
            lane(0),
            lane(1),
            lane(2),
            lane(3),
            lane(4),
            lane(5),
            lane(6),
            lane(7),
        );
        // SAFETY: the mask enables only lanes `at + i < n`; masked lanes are not read.
        let b0 = unsafe { _mm256_maskload_ps(b.as_ptr().add(at), mask) };
        for k in 0..K {
            // SAFETY: as above.
            let w0 = unsafe { _mm256_maskload_ps(ws[k].as_ptr().add(at), mask) };
            odd[k] = _mm256_fmadd_ps(w0, b0, odd[k]);
        }
    }
    let mut out = [0f32; K];
    for k in 0..K {
        let v = _mm256_add_ps(even[k], odd[k]);
        let lo = _mm256_castps256_ps128(v);
        let hi = _mm256_extractf128_ps::<1>(v);
        let s4 = _mm_add_ps(lo, hi);
        let s2 = _mm_add_ps(s4, _mm_movehl_ps(s4, s4));
        let s1 = _mm_add_ss(s2, _mm_shuffle_ps::<0b01>(s2, s2));
        out[k] = _mm_cvtss_f32(s1);
    }
    out
}

/// The portable loop: each product in eight independent lanes (which the compiler vectorises),
/// the shared vector's chunk read once for all of them.
#[inline(always)]
fn kernel<const K: usize>(ws: &[&[f32]; K], b: &[f32]) -> [f32; K] {
    let n = b.len();
    let chunks = n / 8;
    let mut out = [0f32; K];
    for (o, w) in out.iter_mut().zip(ws) {
        let mut a = [0f32; 8];
        for (x, y) in w[..chunks * 8].chunks_exact(8).zip(b.chunks_exact(8)) {
            for j in 0..8 {
                a[j] += x[j] * y[j];
            }
        }
        let tail: f32 = (chunks * 8..n).map(|i| w[i] * b[i]).sum();
        *o = ((a[0] + a[4]) + (a[1] + a[5])) + ((a[2] + a[6]) + (a[3] + a[7])) + tail;
    }
    out
}

/// Lanes of a [`row_projection`] block: its tables' rows are padded to a multiple of this.
pub const PROJECTION_LANES: usize = 4;

/// `out[c * nl + l] = Σ_j row[j][c] table[j * nl + l]` for `l < nl` and every channel `c`: one
/// row of a separable transform (the weights' `Σ_j sin(l a_j) f_c(a_j, d_k)`), `nl` a multiple
/// of [`PROJECTION_LANES`], the sum taken in the order of `j` for every `l` (rows that are zero
/// in every channel skipped: they add nothing). On x86-64 CPUs with AVX2 and FMA (checked
/// once) each step is a fused multiply-add, elsewhere a multiply and an add, so the two differ
/// in the last bits; the vector width changes nothing else.
pub fn row_projection<const C: usize>(row: &[[f64; C]], table: &[f64], nl: usize, out: &mut [f64]) {
    assert!(nl > 0 && nl.is_multiple_of(PROJECTION_LANES));
    assert!(table.len() >= row.len() * nl && out.len() >= C * nl);
    macro_rules! by_blocks {
        ($($b:literal)*) => {
            match nl / PROJECTION_LANES {
                $($b => projection_dispatch::<C, $b>(row, table, out),)*
                _ => projection_wide::<C>(row, table, nl, out),
            }
        };
    }
    by_blocks!(1 2 3 4 5 6);
}

fn projection_dispatch<const C: usize, const B: usize>(
    row: &[[f64; C]],
    table: &[f64],
    out: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if fma_available() {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time just above).
            return unsafe { projection_fma::<C, B>(row, table, out) };
        }
    }
    projection_blocks::<C, B, false>(row, table, out)
}

/// [`projection_blocks`] compiled for AVX2 + FMA.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn projection_fma<const C: usize, const B: usize>(
    row: &[[f64; C]],
    table: &[f64],
    out: &mut [f64],
) {
    projection_blocks::<C, B, true>(row, table, out)
}

/// The projection with its `C x B` blocks of sums in registers (`nl = 4 B`).
#[inline(always)]
fn projection_blocks<const C: usize, const B: usize, const FMA: bool>(
    row: &[[f64; C]],
    table: &[f64],
    out: &mut [f64],
) {
    const L: usize = PROJECTION_LANES;
    let nl = B * L;
    let mut acc = [[[0f64; L]; B]; C];
    for (x, t) in row.iter().zip(table.chunks_exact(nl)) {
        if x.iter().all(|&v| v == 0.0) {
            continue;
        }
        let mut tb = [[0f64; L]; B];
        for (b, chunk) in tb.iter_mut().zip(t.chunks_exact(L)) {
            b.copy_from_slice(chunk);
        }
        for c in 0..C {
            let xc = x[c];
            for b in 0..B {
                for i in 0..L {
                    acc[c][b][i] = if FMA {
                        tb[b][i].mul_add(xc, acc[c][b][i])
                    } else {
                        acc[c][b][i] + xc * tb[b][i]
                    };
                }
            }
        }
    }
    for (c, blocks) in acc.iter().enumerate() {
        for (b, lanes) in blocks.iter().enumerate() {
            out[c * nl + b * L..c * nl + (b + 1) * L].copy_from_slice(lanes);
        }
    }
}

/// The projection for long rows (`nl > 24`), its sums in `out` (the order of `j` kept, as in
/// [`projection_blocks`]; always a multiply and an add).
fn projection_wide<const C: usize>(row: &[[f64; C]], table: &[f64], nl: usize, out: &mut [f64]) {
    out[..C * nl].fill(0.0);
    for (x, t) in row.iter().zip(table.chunks_exact(nl)) {
        if x.iter().all(|&v| v == 0.0) {
            continue;
        }
        for c in 0..C {
            let xc = x[c];
            for (o, &tv) in out[c * nl..(c + 1) * nl].iter_mut().zip(t) {
                *o += xc * tv;
            }
        }
    }
}

/// `out[j][c] = A_j Σ_s F_s(x_j) tinted[(3 j + c) K + s]` for every point `j < out.len()` of a
/// row, from a bare conductor's kept pairs `kernel[2 j] = A_j` (its lobe geometry) and
/// `kernel[2 j + 1] = x_j` (the position of its `v·h` on `bank`, [`FresnelBank::position`]),
/// `F_s(x) = values_s + t steps_s` the bank's interpolation ([`FresnelBank::rows`]), `K` the
/// bank's length; zero where `A_j` is. Sums in four lanes (samples `s ≡ i mod 4`, then the
/// rest), a fused
/// multiply-add on x86-64 CPUs with AVX2 and FMA (checked once).
pub fn conductor_channels(
    kernel: &[f32],
    bank: &FresnelBank,
    tinted: &[f64],
    out: &mut [[f64; 3]],
) {
    let k = bank.len();
    assert!(k > 0 && kernel.len() >= out.len() * 2 && tinted.len() >= out.len() * 3 * k);
    #[cfg(target_arch = "x86_64")]
    {
        if fma_available() {
            // SAFETY: the CPU has AVX2 and FMA (checked at run time just above).
            return unsafe { conductor_fma(kernel, bank, tinted, out) };
        }
    }
    conductor_lanes::<false>(kernel, bank, tinted, out)
}

/// [`conductor_channels`] with AVX2 + FMA: each four samples' reflectances and their products
/// with the three channels in 4-lane registers (the lanes of [`conductor_lanes`], summed in
/// its order).
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn conductor_fma(kernel: &[f32], bank: &FresnelBank, tinted: &[f64], out: &mut [[f64; 3]]) {
    use std::arch::x86_64::{
        _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };
    const L: usize = 4;
    let k = bank.len();
    let whole = k / L * L;
    for ((o, ax), t) in out
        .iter_mut()
        .zip(kernel.chunks_exact(2))
        .zip(tinted.chunks_exact(3 * k))
    {
        let a = f64::from(ax[0]);
        if a == 0.0 {
            *o = [0.0; 3];
            continue;
        }
        let (values, steps, u) = bank.rows(f64::from(ax[1]));
        let uu = _mm256_set1_pd(u);
        let mut acc = [_mm256_setzero_pd(); 3];
        let mut i = 0;
        while i < whole {
            // SAFETY: `i + 4 <= whole <= k`: `values` and `steps` hold `k` values, each
            // channel's run of `t` too.
            unsafe {
                let f = _mm256_fmadd_pd(
                    uu,
                    _mm256_loadu_pd(steps.as_ptr().add(i)),
                    _mm256_loadu_pd(values.as_ptr().add(i)),
                );
                for (c, acc) in acc.iter_mut().enumerate() {
                    *acc = _mm256_fmadd_pd(f, _mm256_loadu_pd(t.as_ptr().add(c * k + i)), *acc);
                }
            }
            i += L;
        }
        for (c, acc) in acc.iter().enumerate() {
            let mut lanes = [0f64; L];
            // SAFETY: four f64 into a four-lane array.
            unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), *acc) };
            let mut sum = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]);
            for s in whole..k {
                sum = u.mul_add(steps[s], values[s]).mul_add(t[c * k + s], sum);
            }
            o[c] = a * sum;
        }
    }
}

/// [`conductor_channels`]' loop.
#[inline(always)]
fn conductor_lanes<const FMA: bool>(
    kernel: &[f32],
    bank: &FresnelBank,
    tinted: &[f64],
    out: &mut [[f64; 3]],
) {
    const L: usize = 4;
    let k = bank.len();
    let whole = k / L * L;
    let madd = |a: f64, b: f64, acc: f64| if FMA { a.mul_add(b, acc) } else { acc + a * b };
    for ((o, ax), t) in out
        .iter_mut()
        .zip(kernel.chunks_exact(2))
        .zip(tinted.chunks_exact(3 * k))
    {
        let a = f64::from(ax[0]);
        if a == 0.0 {
            *o = [0.0; 3];
            continue;
        }
        let (values, steps, u) = bank.rows(f64::from(ax[1]));
        let mut acc = [[0f64; L]; 3];
        for (i, (v, d)) in values[..whole]
            .chunks_exact(L)
            .zip(steps[..whole].chunks_exact(L))
            .enumerate()
        {
            let f: [f64; L] = std::array::from_fn(|x| madd(u, d[x], v[x]));
            for (c, acc) in acc.iter_mut().enumerate() {
                let tc = &t[c * k + i * L..c * k + (i + 1) * L];
                for x in 0..L {
                    acc[x] = madd(f[x], tc[x], acc[x]);
                }
            }
        }
        for (c, acc) in acc.iter().enumerate() {
            let mut sum = (acc[0] + acc[2]) + (acc[1] + acc[3]);
            for s in whole..k {
                sum = madd(madd(u, steps[s], values[s]), t[c * k + s], sum);
            }
            o[c] = a * sum;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against f64 sums, for every count and for lengths around the chunk size, on both
    /// loops.
    #[test]
    fn multi_dot_matches_f64_sums_at_every_count_and_length() {
        let mut rng = crate::vq::Rng::new(0x2545_f491_4f6c_dd1d);
        let mut next = || rng.uniform() * 2.0 - 1.0;
        for len in [0, 1, 7, 8, 9, 16, 30, 110, 111, 272] {
            let b: Vec<f32> = (0..len).map(|_| next() as f32).collect();
            let ws: Vec<Vec<f32>> = (0..MAX_DOTS)
                .map(|_| (0..len).map(|_| next() as f32).collect())
                .collect();
            for k in 0..=MAX_DOTS {
                let slices: Vec<&[f32]> = ws[..k].iter().map(Vec::as_slice).collect();
                let mut out = [f32::NAN; MAX_DOTS];
                multi_dot(&slices, &b, &mut out);
                let plain: Vec<f32> = match k {
                    0 => vec![],
                    _ => {
                        let mut o = [0f32; MAX_DOTS];
                        macro_rules! p {
                            ($($n:literal)*) => { match k { $($n => o[..$n].copy_from_slice(&kernel::<$n>(slices[..$n].try_into().unwrap(), &b)),)* _ => unreachable!() } };
                        }
                        p!(1 2 3 4 5 6 7 8 9 10 11 12);
                        o[..k].to_vec()
                    }
                };
                for i in 0..k {
                    let exact: f64 = ws[i]
                        .iter()
                        .zip(&b)
                        .map(|(&x, &y)| x as f64 * y as f64)
                        .sum();
                    let scale: f64 = ws[i]
                        .iter()
                        .zip(&b)
                        .map(|(&x, &y)| (x as f64 * y as f64).abs())
                        .sum();
                    let tol = 1e-6 * scale.max(1e-30);
                    assert!(
                        (out[i] as f64 - exact).abs() <= tol,
                        "len {len} k {k} #{i}: {} vs {exact}",
                        out[i]
                    );
                    assert!(
                        (plain[i] as f64 - exact).abs() <= tol,
                        "portable len {len} k {k} #{i}"
                    );
                }
                assert!(
                    out[k..].iter().all(|v| v.is_nan()),
                    "only the first k written"
                );
            }
        }
    }

    /// Against sums in the order of `j` with exact products (`mul_add` of the f64 sum), for
    /// one and three channels, widths in registers and beyond, rows with zero channels, on
    /// the dispatched loop and the portable one.
    #[test]
    fn row_projection_matches_plain_sums() {
        let mut rng = crate::vq::Rng::new(0x9e37_79b9_7f4a_7c15);
        let mut next = || rng.uniform() * 2.0 - 1.0;
        fn check<const C: usize>(rows: usize, nl: usize, next: &mut impl FnMut() -> f64) {
            let row: Vec<[f64; C]> = (0..rows)
                .map(|j| match j % 5 {
                    3 => [0.0; C],
                    _ => std::array::from_fn(|_| next()),
                })
                .collect();
            let table: Vec<f64> = (0..rows * nl).map(|_| next()).collect();
            let mut out = vec![f64::NAN; C * nl + 3];
            row_projection(&row, &table, nl, &mut out);
            let mut portable = vec![0.0; C * nl];
            if nl / PROJECTION_LANES <= 6 {
                macro_rules! p {
                    ($($b:literal)*) => {
                        match nl / PROJECTION_LANES {
                            $($b => projection_blocks::<C, $b, false>(&row, &table, &mut portable),)*
                            _ => unreachable!(),
                        }
                    };
                }
                p!(1 2 3 4 5 6);
            } else {
                projection_wide::<C>(&row, &table, nl, &mut portable);
            }
            for c in 0..C {
                for l in 0..nl {
                    let terms = row
                        .iter()
                        .enumerate()
                        .map(|(j, x)| x[c] * table[j * nl + l]);
                    let exact: f64 = terms.clone().sum();
                    let scale: f64 = terms.map(f64::abs).sum::<f64>().max(1e-300);
                    let (got, port) = (out[c * nl + l], portable[c * nl + l]);
                    assert!(
                        (got - exact).abs() <= 1e-14 * scale,
                        "C {C} rows {rows} nl {nl} ({c}, {l}): {got} vs {exact}"
                    );
                    assert!((port - exact).abs() <= 1e-14 * scale, "portable");
                }
            }
            assert!(
                out[C * nl..].iter().all(|v| v.is_nan()),
                "only C nl written"
            );
        }
        for rows in [0, 1, 2, 7, 70, 129] {
            for nl in [4, 8, 12, 24, 28, 64] {
                check::<1>(rows, nl, &mut next);
                check::<3>(rows, nl, &mut next);
            }
        }
    }

    /// Against f64 sums of each index's table value times the tinted sky, at positions over
    /// the whole table (its ends included) and zero geometry, on both loops.
    #[test]
    fn conductor_channels_match_each_table() {
        use crate::brdf::{Complex, FresnelTable};
        let mut rng = crate::vq::Rng::new(0x2f1a_9bc3_55e7_0d41);
        let mut next = || rng.uniform();
        for k in [1, 4, 17] {
            let etas: Vec<Complex> = (0..k)
                .map(|s| crate::brdf::aluminium_nk(380.0 + 400.0 * s as f64 / k as f64))
                .collect();
            let bank = FresnelBank::of(&etas);
            let points = 40;
            let cosines: Vec<f64> = (0..points)
                .map(|j| match j {
                    0 => 0.0,
                    1 => 1.0,
                    _ => next(),
                })
                .collect();
            let geometry: Vec<f64> = (0..points)
                .map(|j| if j % 7 == 3 { 0.0 } else { 3.0 * next() })
                .collect();
            let kernel: Vec<f32> = (0..points)
                .flat_map(|j| [geometry[j] as f32, FresnelBank::position(cosines[j]) as f32])
                .collect();
            let tinted: Vec<f64> = (0..points * 3 * k).map(|_| next() * 2.0 - 1.0).collect();
            let mut out = vec![[f64::NAN; 3]; points];
            conductor_channels(&kernel, &bank, &tinted, &mut out);
            let mut portable = vec![[f64::NAN; 3]; points];
            conductor_lanes::<false>(&kernel, &bank, &tinted, &mut portable);
            for j in 0..points {
                let c = f64::from(kernel[2 * j + 1]) / 4096.0;
                for ch in 0..3 {
                    let terms = (0..k).map(|s| {
                        f64::from(kernel[2 * j])
                            * FresnelTable::of(etas[s]).at(c)
                            * tinted[(3 * j + ch) * k + s]
                    });
                    let exact: f64 = terms.clone().sum();
                    let scale: f64 = terms.map(f64::abs).sum::<f64>();
                    let tol = 1e-13 * scale;
                    assert!(
                        (out[j][ch] - exact).abs() <= tol,
                        "k {k} point {j}: {} vs {exact}",
                        out[j][ch]
                    );
                    assert!((portable[j][ch] - exact).abs() <= tol, "portable");
                }
            }
        }
    }

    #[test]
    #[should_panic]
    fn a_projection_width_off_the_lanes_is_refused() {
        let mut out = [0.0; 6];
        row_projection::<1>(&[[1.0]], &[1.0; 6], 6, &mut out);
    }

    #[test]
    #[should_panic]
    fn a_short_weight_vector_is_refused() {
        let b = [1.0f32; 16];
        let w = [1.0f32; 15];
        let mut out = [0.0; 1];
        multi_dot(&[&w], &b, &mut out);
    }
}
