//! Band sources and basis luminances (METHOD.md sections 2 and 3; seed Eq. 8).
//!
//! The local dome `d ∈ [0, pi]` is cut into bands; each band's visible sections in `a` are the
//! input. With `A_il = Σ_j (cos(l a_{j+1}) - cos(l a_j))` over band `i`'s sections and
//! `D_im = cos(m d_i+) - cos(m d_i-)`,
//!
//! ```text
//! B_lm = Σ_i A_il D_im,   l, m = 1..N,   stored at index (l - 1) N + (m - 1)
//! ```
//!
//! and `I ≈ Σ w_lm B_lm`. A fully visible hemisphere gives `B_lm = 4` for odd `l, m`, else 0.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::{Error, MAX_DEGREE, Result};

/// The band edges in `d`, from 0 to pi, always including pi/2 (a vertical wall's horizon).
#[derive(Clone, Debug, PartialEq)]
pub struct BandLayout {
    edges: Vec<f64>,
}

impl BandLayout {
    /// `n_band` bands (2..=4096): `ceil(n/2)` equal bands over `[0, pi/2]` and the rest equal
    /// over `[pi/2, pi]`, so pi/2 is always an edge.
    pub fn uniform(n_band: usize) -> Result<Self> {
        if !(2..=4096).contains(&n_band) {
            return Err(Error::Parameter {
                name: "number of bands",
                value: n_band as f64,
                reason: "must be between 2 and 4096",
            });
        }
        let lo = n_band.div_ceil(2);
        let hi = n_band - lo;
        let mut edges: Vec<f64> = (0..lo).map(|i| FRAC_PI_2 * i as f64 / lo as f64).collect();
        edges.extend((0..hi).map(|i| FRAC_PI_2 + FRAC_PI_2 * i as f64 / hi as f64));
        edges.push(PI);
        Ok(Self { edges })
    }

    /// Number of bands.
    pub fn len(&self) -> usize {
        self.edges.len() - 1
    }

    /// Always false (a layout has at least two bands).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// `(d-, d_centre, d+)` of band `i`.
    pub fn band(&self, i: usize) -> (f64, f64, f64) {
        let (lo, hi) = (self.edges[i], self.edges[i + 1]);
        (lo, 0.5 * (lo + hi), hi)
    }
}

/// Visible sections `[a_j, a_j+1]` of one band `[d_lo, d_hi]`.
#[derive(Clone, Debug, PartialEq)]
pub struct BandVisibility {
    pub d_lo: f64,
    pub d_hi: f64,
    /// Sorted, disjoint, within `[0, pi]`.
    pub sections: Vec<(f64, f64)>,
}

/// Band-source visibility of one calculation point.
#[derive(Clone, Debug, PartialEq)]
pub struct Visibility {
    pub bands: Vec<BandVisibility>,
}

impl Visibility {
    /// Every band fully visible (no occluders).
    pub fn open(layout: &BandLayout) -> Self {
        Self {
            bands: (0..layout.len())
                .map(|i| {
                    let (lo, _, hi) = layout.band(i);
                    BandVisibility {
                        d_lo: lo,
                        d_hi: hi,
                        sections: vec![(0.0, PI)],
                    }
                })
                .collect(),
        }
    }

    /// Checks ranges, order and finiteness of every band and section.
    pub fn validate(&self) -> Result<()> {
        let in_range = |x: f64| x.is_finite() && (-1e-12..=PI + 1e-12).contains(&x);
        for (i, b) in self.bands.iter().enumerate() {
            if !(in_range(b.d_lo) && in_range(b.d_hi) && b.d_lo <= b.d_hi) {
                return Err(Error::Visibility(format!(
                    "band {i} spans [{}, {}]",
                    b.d_lo, b.d_hi
                )));
            }
            let mut prev = -1.0;
            for &(a0, a1) in &b.sections {
                if !(in_range(a0) && in_range(a1) && a0 <= a1 && a0 >= prev) {
                    return Err(Error::Visibility(format!(
                        "band {i}: section [{a0}, {a1}] is out of [0, pi] or out of order"
                    )));
                }
                prev = a1;
            }
        }
        Ok(())
    }

    /// `H(a, d)`: whether the band containing `d` has a section containing `a`.
    pub fn is_visible(&self, a: f64, d: f64) -> bool {
        self.bands
            .iter()
            .find(|b| d >= b.d_lo && d <= b.d_hi)
            .is_some_and(|b| b.sections.iter().any(|&(a0, a1)| a >= a0 && a <= a1))
    }
}

/// `cos(l x)` for `l = 0..=n` by the Chebyshev recurrence `c_{l+1} = 2 cos x c_l - c_{l-1}`.
#[inline]
fn cos_multiples(x: f64, n: usize, out: &mut [f64]) {
    let c1 = x.cos();
    out[0] = 1.0;
    if n >= 1 {
        out[1] = c1;
    }
    for l in 2..=n {
        out[l] = 2.0 * c1 * out[l - 1] - out[l - 2];
    }
}

/// The basis vector `B_lm` (length `N^2`, index `(l-1) N + (m-1)`) of one point (seed Eq. 8).
pub fn basis_vector(vis: &Visibility, n: usize) -> Result<Vec<f64>> {
    if n == 0 || n > MAX_DEGREE {
        return Err(Error::Degree(n));
    }
    vis.validate()?;
    let mut b = vec![0.0; n * n];
    let mut ca = vec![0.0; n + 1];
    let mut cb = vec![0.0; n + 1];
    let mut a_row = vec![0.0; n];
    let mut d_row = vec![0.0; n];
    for band in &vis.bands {
        if band.sections.is_empty() {
            continue;
        }
        a_row.iter_mut().for_each(|x| *x = 0.0);
        for &(a0, a1) in &band.sections {
            cos_multiples(a0, n, &mut ca);
            cos_multiples(a1, n, &mut cb);
            for l in 0..n {
                a_row[l] += cb[l + 1] - ca[l + 1];
            }
        }
        cos_multiples(band.d_lo, n, &mut ca);
        cos_multiples(band.d_hi, n, &mut cb);
        for m in 0..n {
            d_row[m] = cb[m + 1] - ca[m + 1];
        }
        for l in 0..n {
            let al = a_row[l];
            if al != 0.0 {
                let row = &mut b[l * n..(l + 1) * n];
                for m in 0..n {
                    row[m] += al * d_row[m];
                }
            }
        }
    }
    Ok(b)
}

/// Plain dot product `Σ w_lm B_lm` (the raw, possibly ringing, truncated series).
#[inline]
pub fn dot(w: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(w.len(), b.len());
    w.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Sky light luminance of a point: [`dot`] clamped at 0.
///
/// Truncating the series rings near the edges of `H` and of narrow lobes, and a point whose
/// visible sky is a thin sliver next to a bright region can come out slightly negative. A
/// luminance cannot be negative, so the pixel is clamped to 0; the size of what was clamped is
/// bounded by the truncation error of the table in METHOD.md (tested in `tests/numerics.rs`).
#[inline]
pub fn sky_luminance(w: &[f64], b: &[f64]) -> f64 {
    dot(w, b).max(0.0)
}

/// Restricts a degree-`n_stored` vector to its leading `n x n` block (relighting at a lower
/// degree than was stored).
pub fn truncate(b: &[f64], n_stored: usize, n: usize) -> Result<Vec<f64>> {
    if n == 0 || n > n_stored || b.len() != n_stored * n_stored {
        return Err(Error::Degree(n));
    }
    Ok((0..n)
        .flat_map(|l| b[l * n_stored..l * n_stored + n].iter().copied())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_hemisphere_is_four_on_odd_indices() {
        for n in [1, 2, 7, 64] {
            let vis = Visibility::open(&BandLayout::uniform(32).unwrap());
            let b = basis_vector(&vis, n).unwrap();
            for l in 1..=n {
                for m in 1..=n {
                    let want = if l % 2 == 1 && m % 2 == 1 { 4.0 } else { 0.0 };
                    let got = b[(l - 1) * n + (m - 1)];
                    assert!((got - want).abs() < 1e-9, "N {n} B_{l}{m} = {got}");
                }
            }
        }
    }

    #[test]
    fn layout_has_the_horizon_edge() {
        for k in [2, 3, 8, 33] {
            let lay = BandLayout::uniform(k).unwrap();
            assert_eq!(lay.len(), k);
            assert!((0..k).any(|i| lay.band(i).2 == FRAC_PI_2));
        }
        assert!(BandLayout::uniform(1).is_err());
    }

    #[test]
    fn rejects_bad_input() {
        let vis = Visibility::open(&BandLayout::uniform(4).unwrap());
        assert_eq!(basis_vector(&vis, 0), Err(Error::Degree(0)));
        assert!(basis_vector(&vis, MAX_DEGREE + 1).is_err());
        let mut bad = vis.clone();
        bad.bands[0].sections = vec![(1.0, 0.5)];
        assert!(basis_vector(&bad, 4).is_err());
        bad.bands[0].sections = vec![(0.0, f64::NAN)];
        assert!(basis_vector(&bad, 4).is_err());
    }

    #[test]
    fn truncation_takes_the_leading_block() {
        let b: Vec<f64> = (0..9).map(|i| i as f64).collect();
        assert_eq!(truncate(&b, 3, 2).unwrap(), vec![0.0, 1.0, 3.0, 4.0]);
        assert!(truncate(&b, 3, 4).is_err());
    }
}
