//! Dot products of one vector with several others in one pass, the inner loop of a relight
//! (`Relighter::combine`: a pixel's basis vector against the weight vectors of its corners and
//! channels).
//!
//! [`multi_dot`] computes up to [`MAX_DOTS`] products, each in eight independent lanes. On
//! x86-64 CPUs with AVX2 and FMA (checked once at run time) one 8-lane register per product is
//! filled by fused multiply-adds while the shared vector is loaded once per chunk; its sums
//! round differently from the portable loop in the last bits (both within 1e-6 of the f64 sum
//! relative to the sum of the terms' magnitudes); every other CPU runs the portable loop.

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

    #[test]
    #[should_panic]
    fn a_short_weight_vector_is_refused() {
        let b = [1.0f32; 16];
        let w = [1.0f32; 15];
        let mut out = [0.0; 1];
        multi_dot(&[&w], &b, &mut out);
    }
}
