//! Fresnel reflectance: Schlick's approximation (glTF) and the exact unpolarised reflectance of
//! a conductor with complex index `eta = n + i k` seen from air (Born and Wolf, section 14.4).

use std::collections::HashMap;
use std::hash::Hash;
use std::sync::{Arc, Mutex, OnceLock};

/// A complex number, just enough for Fresnel's equations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Complex {
    pub re: f64,
    pub im: f64,
}

impl Complex {
    pub const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, s: f64) -> Self {
        Self::new(self.re * s, self.im * s)
    }
    fn norm2(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
    fn div(self, o: Self) -> Self {
        let d = o.norm2();
        Self::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    /// Principal square root (non-negative real part).
    fn sqrt(self) -> Self {
        let r = self.norm2().sqrt();
        let re = ((r + self.re) * 0.5).max(0.0).sqrt();
        let im = ((r - self.re) * 0.5).max(0.0).sqrt().copysign(self.im);
        Self::new(re, im)
    }
}

/// Schlick's approximation `f0 + (1 - f0)(1 - cos)^5`.
#[inline]
pub fn schlick(f0: f64, cos: f64) -> f64 {
    let m = (1.0 - cos.clamp(0.0, 1.0)).powi(5);
    f0 + (1.0 - f0) * m
}

/// Exact unpolarised Fresnel reflectance of a conductor `eta` for incidence cosine `cos_i`.
pub fn fresnel_conductor(cos_i: f64, eta: Complex) -> f64 {
    let c = cos_i.clamp(0.0, 1.0);
    let sin2 = Complex::new(1.0 - c * c, 0.0);
    let eta2 = eta.mul(eta);
    let cos_t = Complex::new(1.0, 0.0).sub(sin2.div(eta2)).sqrt();
    let ci = Complex::new(c, 0.0);
    let r_par = eta.scale(c).sub(cos_t).div(eta.scale(c).add(cos_t));
    let r_perp = ci.sub(eta.mul(cos_t)).div(ci.add(eta.mul(cos_t)));
    0.5 * (r_par.norm2() + r_perp.norm2())
}

/// A process-wide cache of shared values by key ([`FresnelTable::of`], [`FresnelBank::of`]).
type Cache<K, V> = OnceLock<Mutex<HashMap<K, Arc<V>>>>;

/// The value of `key` in `cache`, made by `make` at its first use (the cache starts over
/// past `capacity` values).
fn shared<K: Eq + Hash, V>(
    cache: &Cache<K, V>,
    key: K,
    capacity: usize,
    make: impl FnOnce() -> V,
) -> Arc<V> {
    let mut cache = cache
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(v) = cache.get(&key) {
        return v.clone();
    }
    if cache.len() >= capacity {
        cache.clear();
    }
    let v = Arc::new(make());
    cache.insert(key, v.clone());
    v
}

/// An index as a cache key (its parts' bits).
fn bits(eta: Complex) -> (u64, u64) {
    (eta.re.to_bits(), eta.im.to_bits())
}

/// Intervals of a [`FresnelTable`] over `cos ∈ [0, 1]`.
pub const FRESNEL_STEPS: usize = 4096;

/// [`fresnel_conductor`] of one index at `FRESNEL_STEPS + 1` evenly spaced cosines, linearly
/// interpolated between them: within 1e-6 of the exact value for aluminium's indices from 300
/// to 2000 nm and for dielectrics (tested), a tenth of the 17 complex divisions and square
/// roots' cost. Only where the same index is evaluated at very many angles (the sun at every
/// pixel of a spectral term, its grid values at a first relight); everything else, the
/// brute-force reference included, takes the exact equations.
#[derive(Debug, PartialEq)]
pub struct FresnelTable {
    values: Vec<f64>,
}

impl FresnelTable {
    fn new(eta: Complex) -> Self {
        Self {
            values: (0..=FRESNEL_STEPS)
                .map(|i| fresnel_conductor(i as f64 / FRESNEL_STEPS as f64, eta))
                .collect(),
        }
    }

    /// The table of `eta`, built at its first use and shared (a spectral sampling has a few
    /// dozen indices a material; the cache starts over past 4,096 of them).
    pub fn of(eta: Complex) -> Arc<FresnelTable> {
        static CACHE: Cache<(u64, u64), FresnelTable> = OnceLock::new();
        shared(&CACHE, bits(eta), 4096, || Self::new(eta))
    }

    /// The interpolated reflectance at `cos_i` (clamped to `[0, 1]`).
    #[inline]
    pub fn at(&self, cos_i: f64) -> f64 {
        let x = cos_i.clamp(0.0, 1.0) * FRESNEL_STEPS as f64;
        let i = (x as usize).min(FRESNEL_STEPS - 1);
        let t = x - i as f64;
        let (a, b) = (self.values[i], self.values[i + 1]);
        a + t * (b - a)
    }
}

/// The [`FresnelTable`]s of several indices side by side (a conductor's spectral samples): at
/// each of the `FRESNEL_STEPS + 1` cosines the `K` reflectances, `values[j K + k]`, and their
/// steps to the next cosine, `steps[j K + k] = values[(j + 1) K + k] - values[j K + k]`; so one
/// position on the tables ([`FresnelBank::position`]) interpolates every index as
/// [`FresnelTable::at`] does, `values + t steps` from two adjacent rows.
#[derive(Debug, PartialEq)]
pub struct FresnelBank {
    k: usize,
    values: Vec<f64>,
    steps: Vec<f64>,
}

impl FresnelBank {
    fn new(etas: &[Complex]) -> Self {
        let tables: Vec<_> = etas.iter().map(|&e| FresnelTable::of(e)).collect();
        let k = tables.len();
        let mut values = Vec::with_capacity((FRESNEL_STEPS + 1) * k);
        for j in 0..=FRESNEL_STEPS {
            values.extend(tables.iter().map(|t| t.values[j]));
        }
        let steps = (0..FRESNEL_STEPS * k)
            .map(|i| values[i + k] - values[i])
            .collect();
        Self { k, values, steps }
    }

    /// The bank of `etas` (in their order), built at its first use and shared (the cache
    /// starts over past 64 banks).
    pub fn of(etas: &[Complex]) -> Arc<FresnelBank> {
        static CACHE: Cache<Vec<(u64, u64)>, FresnelBank> = OnceLock::new();
        let key = etas.iter().map(|&e| bits(e)).collect();
        shared(&CACHE, key, 64, || Self::new(etas))
    }

    /// Indices in the bank.
    pub fn len(&self) -> usize {
        self.k
    }

    /// Whether the bank holds no index.
    pub fn is_empty(&self) -> bool {
        self.k == 0
    }

    /// `cos` (clamped to `[0, 1]`) as a position on the tables, `[0, FRESNEL_STEPS]`.
    #[inline]
    pub fn position(cos: f64) -> f64 {
        cos.clamp(0.0, 1.0) * FRESNEL_STEPS as f64
    }

    /// The rows around position `x` ([`FresnelBank::position`]): values, steps and the
    /// fraction `t` of the step, so that index `k` reflects `values[k] + t steps[k]`.
    #[inline]
    pub fn rows(&self, x: f64) -> (&[f64], &[f64], f64) {
        let j = (x as usize).min(FRESNEL_STEPS - 1);
        let k = self.k;
        (
            &self.values[j * k..(j + 1) * k],
            &self.steps[j * k..(j + 1) * k],
            x - j as f64,
        )
    }

    /// Every row of values and of steps (`FRESNEL_STEPS + 1` and `FRESNEL_STEPS` rows of
    /// [`FresnelBank::len`]).
    pub fn tables(&self) -> (&[f64], &[f64]) {
        (&self.values, &self.steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table against the exact equations at 100,001 cosines, for aluminium at every 10 nm
    /// of its data and for dielectrics of index 1.33 and 1.5.
    #[test]
    fn the_table_is_within_a_millionth_of_the_equations() {
        let mut etas: Vec<Complex> = (30..=200)
            .map(|l| crate::brdf::aluminium_nk(10.0 * l as f64))
            .collect();
        etas.extend([Complex::new(1.33, 0.0), Complex::new(1.5, 0.0)]);
        for eta in etas {
            let t = FresnelTable::of(eta);
            let worst = (0..=100_000)
                .map(|i| {
                    let c = i as f64 / 100_000.0;
                    (t.at(c) - fresnel_conductor(c, eta)).abs()
                })
                .fold(0.0, f64::max);
            assert!(worst < 1e-6, "eta {eta:?}: {worst:e}");
        }
    }

    /// Each index of a bank interpolates as its own table, within rounding.
    #[test]
    fn a_bank_interpolates_as_its_tables() {
        let etas: Vec<Complex> = (0..17)
            .map(|k| crate::brdf::aluminium_nk(380.0 + 25.0 * k as f64))
            .collect();
        let bank = FresnelBank::of(&etas);
        assert_eq!(bank.len(), 17);
        for i in 0..=10_000 {
            let c = i as f64 / 10_000.0;
            let (v, s, t) = bank.rows(FresnelBank::position(c));
            for (k, &eta) in etas.iter().enumerate() {
                let want = FresnelTable::of(eta).at(c);
                assert!((v[k] + t * s[k] - want).abs() < 1e-15, "cos {c}, index {k}");
            }
        }
    }

    #[test]
    fn normal_incidence_closed_form() {
        let eta = Complex::new(0.958, 6.69);
        let want =
            ((eta.re - 1.0).powi(2) + eta.im.powi(2)) / ((eta.re + 1.0).powi(2) + eta.im.powi(2));
        assert!((fresnel_conductor(1.0, eta) - want).abs() < 1e-12);
        assert!(
            (fresnel_conductor(0.0, eta) - 1.0).abs() < 1e-12,
            "grazing reflects all"
        );
    }

    #[test]
    fn dielectric_limit_matches_snell() {
        // k = 0, n = 1.5 at 45 deg: Rs = 0.0920, Rp = 0.00846 (textbook values).
        let r = fresnel_conductor(std::f64::consts::FRAC_1_SQRT_2, Complex::new(1.5, 0.0));
        assert!((r - 0.5 * (0.092_011 + 0.008_466)).abs() < 1e-5, "{r}");
    }
}
