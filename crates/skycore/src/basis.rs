//! Band sources and basis luminances in the shared frame (METHOD.md sections 3 and 9).
//!
//! Every point uses the same frame ([`crate::frame::SHARED`]: east, north, up): a direction is
//! `s(a, d) = cos a X + sin a (cos d Y + sin d Z)` with `a, d ∈ [0, pi]`, exactly the sky. The
//! surface's own tangent plane is part of the visibility (`H = scene x [n·s >= 0]`, cut on every
//! band line by [`tangent_section`]). The integrand is expanded in `sin(l a) cos(m d)`,
//! `l = 1..N`, `m = 0..N`, and a point stores
//!
//! ```text
//! g_lm = Σ_bands Σ_sections (cos l a_j - cos l a_j+1) / l x (sin m d+ - sin m d-) / m
//!        (the d factor is d+ - d- for m = 0),  stored at index (l - 1)(N + 1) + m
//! ```
//!
//! [`coefficients`]`(N) = N (N + 1)` numbers, with `I ≈ Σ c_lm g_lm`. A fully visible sky gives
//! `g_l0 = 2 pi / l` for odd `l` and 0 otherwise.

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
        for (i, b) in self.bands.iter().enumerate() {
            check_band(i, b.d_lo, b.d_hi, &b.sections).map_err(Error::Visibility)?;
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

/// Band `i`'s ranges, order and finiteness (`Visibility::validate` and the accumulator's
/// bands): the message of the first fault.
fn check_band(
    i: usize,
    d_lo: f64,
    d_hi: f64,
    sections: &[(f64, f64)],
) -> std::result::Result<(), String> {
    let in_range = |x: f64| x.is_finite() && (-1e-12..=PI + 1e-12).contains(&x);
    if !(in_range(d_lo) && in_range(d_hi) && d_lo <= d_hi) {
        return Err(format!("band {i} spans [{d_lo}, {d_hi}]"));
    }
    let mut prev = -1.0;
    for &(a0, a1) in sections {
        if !(in_range(a0) && in_range(a1) && a0 <= a1 && a0 >= prev) {
            return Err(format!(
                "band {i}: section [{a0}, {a1}] is out of [0, pi] or out of order"
            ));
        }
        prev = a1;
    }
    Ok(())
}

/// `cos(l x)` for `l = 0..=n` by the Chebyshev recurrence `c_{l+1} = 2 cos x c_l - c_{l-1}`.
#[inline]
pub(crate) fn cos_multiples(x: f64, n: usize, out: &mut [f64]) {
    let c1 = x.cos();
    out[0] = 1.0;
    if n >= 1 {
        out[1] = c1;
    }
    for l in 2..=n {
        out[l] = 2.0 * c1 * out[l - 1] - out[l - 2];
    }
}

/// `sin(m x)` for `m = 0..=n` by the same recurrence.
#[inline]
fn sin_multiples(x: f64, n: usize, out: &mut [f64]) {
    let (s1, c1) = x.sin_cos();
    out[0] = 0.0;
    if n >= 1 {
        out[1] = s1;
    }
    for m in 2..=n {
        out[m] = 2.0 * c1 * out[m - 1] - out[m - 2];
    }
}

/// Coefficients of a degree-`n` basis vector: `n (n + 1)` (`l = 1..n`, `m = 0..n`).
#[inline]
pub const fn coefficients(n: usize) -> usize {
    n * (n + 1)
}

/// The visible part `[lo, hi]` of the line at tilt `d` above the tangent plane of a surface
/// with unit normal `n` (components in the shared frame: east, north, up), or `None` when the
/// whole line is behind it. On the line `n·s = n_x cos a + (n_y cos d + n_z sin d) sin a`,
/// a sinusoid in `a`, so the part with `n·s >= 0` is one interval of `[0, pi]`.
pub fn tangent_section(n: glam::DVec3, d: f64) -> Option<(f64, f64)> {
    let (p, q) = (n.x, n.y * d.cos() + n.z * d.sin());
    let r = p.hypot(q);
    if r < 1e-15 {
        // The line lies in the tangent plane: it has no solid angle either way.
        return Some((0.0, PI));
    }
    // n·s = r cos(a - phi) >= 0 for |a - phi| <= pi/2 (mod 2 pi).
    let phi = q.atan2(p);
    [phi, phi + 2.0 * PI, phi - 2.0 * PI]
        .into_iter()
        .map(|c| ((c - FRAC_PI_2).max(0.0), (c + FRAC_PI_2).min(PI)))
        .find(|(lo, hi)| hi > lo)
}

/// Receives the bands of one point's visibility as a line method finds them, in order of `d`
/// ([`crate::visibility`]): kept as a [`Visibility`] (`Vec<BandVisibility>`) or folded into a
/// basis vector at once ([`BasisAccumulator`]), which holds no bands.
pub trait BandSink {
    /// Band `[d_lo, d_hi]` with its visible sections (sorted, disjoint, within `[0, pi]`).
    fn band(&mut self, d_lo: f64, d_hi: f64, sections: &[(f64, f64)]);
}

impl BandSink for Vec<BandVisibility> {
    fn band(&mut self, d_lo: f64, d_hi: f64, sections: &[(f64, f64)]) {
        self.push(BandVisibility {
            d_lo,
            d_hi,
            sections: sections.to_vec(),
        });
    }
}

/// A basis vector built band by band ([`basis_vector`] without the [`Visibility`]): the
/// precompute's sink, reused from point to point so that a point allocates nothing. Every band
/// is checked as [`Visibility::validate`] checks it; [`BasisAccumulator::finish`] reports the
/// first bad one.
#[derive(Clone, Debug)]
pub struct BasisAccumulator {
    n: usize,
    /// The bands' sums, before the 1 / l of each row ([`BasisAccumulator::finish`]).
    g: Vec<f64>,
    out: Vec<f64>,
    ca: Vec<f64>,
    a_row: Vec<f64>,
    d_row: Vec<f64>,
    /// `sin(m d)` at the last band's upper edge, which is usually the next band's lower one.
    sin_hi: Vec<f64>,
    last_hi: Option<u64>,
    /// `sin(m k pi / SINE_GRID)`, `k = 0..=SINE_GRID`, `m = 0..=n`, filled on first use: band
    /// edges of power-of-two layouts, halvings and strips lie on this grid.
    grid: Vec<f64>,
    bands: usize,
    bad: Option<String>,
}

/// Steps of [`BasisAccumulator`]'s sine table over `[0, pi]`.
const SINE_GRID: usize = 4096;

impl BasisAccumulator {
    pub fn new(n: usize) -> Result<Self> {
        if n == 0 || n > MAX_DEGREE {
            return Err(Error::Degree(n));
        }
        Ok(Self {
            n,
            g: vec![0.0; coefficients(n)],
            out: Vec::with_capacity(coefficients(n)),
            ca: vec![0.0; n + 1],
            a_row: vec![0.0; n],
            d_row: vec![0.0; n + 1],
            sin_hi: vec![0.0; n + 1],
            last_hi: None,
            grid: Vec::new(),
            bands: 0,
            bad: None,
        })
    }

    /// The degree N.
    pub fn degree(&self) -> usize {
        self.n
    }

    /// The antiderivative of `cos(m d)` at `d`: `sin(m d) / m` (`d` for `m = 0`), `m = 0..=n`,
    /// into `out` (the table comes in as a separate borrow): from the grid when `d` is on it to
    /// within 1e-6 of a step (the edge then moves by under 1e-9 rad, the same for both bands
    /// that share it), else by the recurrence.
    fn sines(grid: &mut Vec<f64>, n: usize, d: f64, out: &mut [f64]) {
        let t = d * (SINE_GRID as f64 / PI);
        let k = t.round();
        if (t - k).abs() < 1e-6 && (0.0..=SINE_GRID as f64).contains(&k) {
            let w = n + 1;
            if grid.is_empty() {
                grid.resize((SINE_GRID + 1) * w, 0.0);
                for (j, row) in grid.chunks_mut(w).enumerate() {
                    Self::antiderivative(j as f64 * (PI / SINE_GRID as f64), n, row);
                }
            }
            let k = k as usize;
            out.copy_from_slice(&grid[k * w..(k + 1) * w]);
        } else {
            Self::antiderivative(d, n, out);
        }
    }

    fn antiderivative(d: f64, n: usize, out: &mut [f64]) {
        sin_multiples(d, n, out);
        out[0] = d;
        for (m, x) in out.iter_mut().enumerate().skip(1) {
            *x /= m as f64;
        }
    }

    /// Starts a new point.
    pub fn clear(&mut self) {
        self.g.iter_mut().for_each(|x| *x = 0.0);
        self.bands = 0;
        self.bad = None;
        self.last_hi = None;
    }

    /// The point's basis vector `g_lm` (index `(l-1)(n+1) + m`), or the first bad band. The
    /// bands keep accumulating after it (the vector is written to its own buffer).
    pub fn finish(&mut self) -> Result<&[f64]> {
        if let Some(why) = &self.bad {
            return Err(Error::Visibility(why.clone()));
        }
        // The bands summed (cos l a0 - cos l a1) x (sin m d1 - sin m d0) / m: the 1 / l of
        // every row.
        let w = self.n + 1;
        self.out.clear();
        for (l, row) in self.g.chunks(w).enumerate() {
            let r = 1.0 / (l + 1) as f64;
            self.out.extend(row.iter().map(|x| x * r));
        }
        Ok(&self.out)
    }
}

impl BandSink for BasisAccumulator {
    fn band(&mut self, d_lo: f64, d_hi: f64, sections: &[(f64, f64)]) {
        let i = self.bands;
        self.bands += 1;
        if self.bad.is_some() {
            return;
        }
        if let Err(why) = check_band(i, d_lo, d_hi, sections) {
            self.bad = Some(why);
            return;
        }
        if sections.is_empty() {
            return;
        }
        let (n, w) = (self.n, self.n + 1);
        self.a_row.iter_mut().for_each(|x| *x = 0.0);
        // Σ_j cos(l a_j) - cos(l a_j+1) by the Chebyshev recurrence, four section ends at a
        // time in independent lanes (the recurrence is serial in l, not across ends).
        let mut ends = sections
            .iter()
            .flat_map(|&(a0, a1)| [(a0, 1.0), (a1, -1.0)]);
        loop {
            let mut c = [0f64; 4];
            let mut sign = [0f64; 4];
            let mut k = 0;
            for (a, sg) in ends.by_ref().take(4) {
                // The dome's own ends (open lines) are common: their cosines are exact.
                c[k] = if a == 0.0 {
                    1.0
                } else if a == PI {
                    -1.0
                } else {
                    a.cos()
                };
                sign[k] = sg;
                k += 1;
            }
            if k == 0 {
                break;
            }
            let (mut t0, mut t1) = ([1f64; 4], c);
            for l in 0..n {
                let mut sum = 0.0;
                for e in 0..4 {
                    sum += sign[e] * t1[e];
                }
                self.a_row[l] += sum;
                let t2: [f64; 4] = std::array::from_fn(|e| 2.0 * c[e] * t1[e] - t0[e]);
                t0 = t1;
                t1 = t2;
            }
            if k < 4 {
                break;
            }
        }
        // sin(m d) at both edges; the lower one is the last band's upper edge when the bands
        // come in order (the same values, bit for bit).
        if self.last_hi == Some(d_lo.to_bits()) {
            std::mem::swap(&mut self.ca, &mut self.sin_hi);
        } else {
            Self::sines(&mut self.grid, n, d_lo, &mut self.ca);
        }
        Self::sines(&mut self.grid, n, d_hi, &mut self.sin_hi);
        self.last_hi = Some(d_hi.to_bits());
        for ((d, hi), lo) in self.d_row.iter_mut().zip(&self.sin_hi).zip(&self.ca) {
            *d = hi - lo;
        }
        for (row, &al) in self.g.chunks_exact_mut(w).zip(&self.a_row) {
            for (x, d) in row.iter_mut().zip(&self.d_row) {
                *x += al * d;
            }
        }
    }
}

/// The basis vector `g_lm` (length [`coefficients`]`(n)`, index `(l-1)(n+1) + m`) of one
/// point (module docs); `vis` must already hold the tangent-plane cut.
pub fn basis_vector(vis: &Visibility, n: usize) -> Result<Vec<f64>> {
    let mut acc = BasisAccumulator::new(n)?;
    for b in &vis.bands {
        acc.band(b.d_lo, b.d_hi, &b.sections);
    }
    acc.finish().map(<[f64]>::to_vec)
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

/// Restricts a degree-`n_stored` vector to degree `n`: its `l <= n, m <= n` block (relighting
/// at a lower degree than was stored).
pub fn truncate(b: &[f64], n_stored: usize, n: usize) -> Result<Vec<f64>> {
    if n == 0 || n > n_stored || b.len() != coefficients(n_stored) {
        return Err(Error::Degree(n));
    }
    let ws = n_stored + 1;
    Ok((0..n)
        .flat_map(|l| b[l * ws..l * ws + n + 1].iter().copied())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_sky_has_only_the_m0_terms_of_odd_l() {
        for n in [1, 2, 7, 64] {
            let vis = Visibility::open(&BandLayout::uniform(32).unwrap());
            let g = basis_vector(&vis, n).unwrap();
            for l in 1..=n {
                for m in 0..=n {
                    let want = if l % 2 == 1 && m == 0 {
                        2.0 * PI / l as f64
                    } else {
                        0.0
                    };
                    let got = g[(l - 1) * (n + 1) + m];
                    assert!((got - want).abs() < 1e-9, "N {n} g_{l}{m} = {got}");
                }
            }
        }
    }

    #[test]
    fn tangent_section_is_where_the_normal_faces_the_line() {
        use glam::DVec3;
        let normals = [
            DVec3::Z,
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::new(0.3, -0.5, -0.8).normalize(),
            DVec3::new(-0.6, -0.2, 0.1).normalize(),
            DVec3::NEG_Z,
        ];
        for n in normals {
            for d in [0.01, 0.7, FRAC_PI_2, 2.0, 3.1] {
                let iv = tangent_section(n, d);
                for k in 0..=200 {
                    let a = PI * k as f64 / 200.0;
                    let s = crate::frame::SHARED.to_local(crate::frame::SHARED.direction(a, d));
                    let ns = n.dot(s);
                    let inside = iv.is_some_and(|(lo, hi)| a >= lo - 1e-12 && a <= hi + 1e-12);
                    assert!(
                        ns.abs() < 1e-9 || inside == (ns > 0.0),
                        "n {n} d {d} a {a}: n.s {ns}, {iv:?}"
                    );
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

    /// `g_lm` summed rectangle by rectangle straight from the closed form (module docs), with
    /// libm's cos and sin at every edge.
    fn direct_sum(vis: &Visibility, n: usize) -> Vec<f64> {
        let w = n + 1;
        let mut g = vec![0.0; coefficients(n)];
        for b in &vis.bands {
            for &(a0, a1) in &b.sections {
                for l in 1..=n {
                    let fa = ((l as f64 * a0).cos() - (l as f64 * a1).cos()) / l as f64;
                    for m in 0..=n {
                        let fd = if m == 0 {
                            b.d_hi - b.d_lo
                        } else {
                            ((m as f64 * b.d_hi).sin() - (m as f64 * b.d_lo).sin()) / m as f64
                        };
                        g[(l - 1) * w + m] += fa * fd;
                    }
                }
            }
        }
        g
    }

    #[test]
    fn accumulated_bands_equal_the_closed_form_on_and_off_the_sine_grid() {
        let mut rng = crate::vq::Rng::new(7);
        for case in 0..40 {
            // Edges on the pi/4096 grid (strips of a power-of-two layout), off it, or mixed;
            // consecutive bands share edges, and every fourth case comes out of order.
            let count = 1 + rng.below(60);
            let mut edges: Vec<f64> = (0..=count)
                .map(|_| match case % 3 {
                    0 => rng.below(4097) as f64 * (PI / 4096.0),
                    1 => rng.uniform() * PI,
                    _ if rng.uniform() < 0.5 => rng.below(4097) as f64 * (PI / 4096.0),
                    _ => rng.uniform() * PI,
                })
                .collect();
            edges.sort_by(f64::total_cmp);
            let mut bands: Vec<BandVisibility> = edges
                .windows(2)
                .map(|e| {
                    let mut a: Vec<f64> =
                        (0..2 * rng.below(4)).map(|_| rng.uniform() * PI).collect();
                    a.sort_by(f64::total_cmp);
                    if rng.uniform() < 0.3 {
                        a.insert(0, 0.0);
                        a.push(PI);
                    }
                    if a.len() % 2 == 1 {
                        a.pop();
                    }
                    BandVisibility {
                        d_lo: e[0],
                        d_hi: e[1],
                        sections: a.chunks(2).map(|p| (p[0], p[1])).collect(),
                    }
                })
                .collect();
            if case % 4 == 3 {
                bands.reverse();
            }
            let vis = Visibility { bands };
            for n in [1, 10, 16] {
                let got = basis_vector(&vis, n).unwrap();
                let want = direct_sum(&vis, n);
                for (x, y) in got.iter().zip(&want) {
                    assert!((x - y).abs() <= 1e-10, "case {case}, n {n}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn a_bad_band_among_good_ones_is_reported_by_its_index() {
        let mut acc = BasisAccumulator::new(4).unwrap();
        acc.band(0.0, 0.5, &[(0.0, 1.0)]);
        acc.band(0.5, 1.0, &[(1.0, 0.5)]);
        acc.band(1.0, 1.5, &[(0.0, 1.0)]);
        let e = acc.finish().unwrap_err().to_string();
        assert!(e.contains("band 1"), "{e}");
        // A new point starts clean, and finishing twice gives the same vector.
        acc.clear();
        acc.band(0.0, PI, &[(0.0, PI)]);
        let once = acc.finish().unwrap().to_vec();
        assert_eq!(acc.finish().unwrap(), &once[..]);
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
        let b: Vec<f64> = (0..12).map(|i| i as f64).collect(); // N = 3: rows of 4
        assert_eq!(
            truncate(&b, 3, 2).unwrap(),
            vec![0.0, 1.0, 2.0, 4.0, 5.0, 6.0]
        );
        assert!(truncate(&b, 3, 4).is_err());
    }
}
