//! A physically based clear sky: Rayleigh and Mie scattering and ozone absorption in a
//! spherical atmosphere, single and multiple scattering, at any wavelength in 380..780 nm.
//!
//! ## Atmosphere (Bruneton 2017's reference parameters unless stated)
//!
//! | quantity | value |
//! |---|---|
//! | ground radius, top of atmosphere | 6,360 km, 6,460 km |
//! | Rayleigh scattering at sea level | `1.24062e-6 / λ_µm^4` m^-1, scale height 8 km, phase `3 (1 + c^2) / 16π` |
//! | aerosol (Mie) extinction | optical depth `aod` at 550 nm (default 0.1), Ångström exponent 1.3, scale height 1.2 km, single-scattering albedo 0.9, Cornette–Shanks phase, g = 0.8 |
//! | ozone | `ozone` Dobson units (default 300) in a tent profile from 10 to 40 km peaking at 25 km; absorption coefficients of Bird and Riordan 1986 |
//! | ground | Lambertian, albedo `albedo` (default 0.2) |
//! | sun | ASTM G173 extraterrestrial spectrum at 1 AU, a point source |
//!
//! The observer stands `altitude` metres above the ground (default 0).
//!
//! ## Method
//!
//! * **Transmittance** along any ray is `exp(-Σ_species σ(λ) C)` with the column densities
//!   `C` of the three species, which do not depend on wavelength: one table of columns from
//!   any point to the top of the atmosphere serves every wavelength (64 radii x 256
//!   directions, Bruneton's parametrisation that resolves the horizon; rays that hit the
//!   ground see no sun).
//! * **Multiple scattering**: Hillaire 2020's approximation. For every altitude and sun
//!   angle, second-order light `L2` and the transfer factor `f_ms` are averaged over 64
//!   directions with an isotropic phase (ground bounce included), and all orders sum as
//!   `Ψ = L2 / (1 - f_ms)`, a table of 32 x 32 per wavelength. It depends on the atmosphere
//!   only, so it is cached across sun positions.
//! * **Sky radiance**: a march of 40 steps (denser near the eye) along each view of a table
//!   over altitude (48 rows, `alt = t^2 π / 2`, dense at the horizon) and azimuth from the
//!   sun (64 columns over 0..π; the sky is symmetric about the sun's vertical). The single
//!   scattering phase functions are factored out — the scattering angle is constant along a
//!   view ray — so the table holds smooth integrals and the Rayleigh and Mie phases are
//!   applied exactly per direction: the circumsolar aureole is not blurred by the table.
//!
//! Validation (`docs/colour.md`, tests in `tests/colour.rs`): the optically thin limit
//! against its closed form, energy balance, the direct beam against ASTM G173's AM1.5
//! spectrum, horizontal illuminances against published clear-sky figures, and the colour
//! shifts at low sun.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::{Arc, Mutex, OnceLock};

use glam::DVec3;
use rayon::prelude::*;

use super::Sun;
use crate::error::check_range;
use crate::frame::{EAST, NORTH, UP};
use crate::spectrum::{Sampling, Tables};
use crate::{Error, Result};

pub const EARTH_RADIUS: f64 = 6_360_000.0;
pub const TOP_RADIUS: f64 = 6_460_000.0;
const RAYLEIGH_SCALE: f64 = 8_000.0;
const MIE_SCALE: f64 = 1_200.0;
/// Rayleigh scattering at sea level times λ^4 (m^-1 µm^4).
const RAYLEIGH_K: f64 = 1.24062e-6;
const MIE_G: f64 = 0.8;
const MIE_ALBEDO: f64 = 0.9;
pub const ANGSTROM_EXPONENT: f64 = 1.3;
const OZONE_PEAK: f64 = 25_000.0;
const OZONE_HALF_WIDTH: f64 = 15_000.0;

/// The parameters of the physical sky.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Atmosphere {
    /// Aerosol optical depth at 550 nm (0..=3): 0.05 very clear, 0.1 clear, 0.3 hazy, 1 polluted.
    pub aod: f64,
    /// Ground albedo (0..=1).
    pub albedo: f64,
    /// Observer altitude above the ground (m, 0..=10,000).
    pub altitude: f64,
    /// Total ozone column (Dobson units, 0..=600).
    pub ozone: f64,
}

impl Default for Atmosphere {
    fn default() -> Self {
        Self {
            aod: 0.1,
            albedo: super::DEFAULT_GROUND_ALBEDO,
            altitude: 0.0,
            ozone: 300.0,
        }
    }
}

impl Atmosphere {
    /// Checks every parameter's range.
    pub fn check(&self) -> Result<()> {
        check_range("aerosol optical depth", self.aod, 0.0, 3.0)?;
        check_range("ground albedo", self.albedo, 0.0, 1.0)?;
        check_range("observer altitude (m)", self.altitude, 0.0, 10_000.0)?;
        check_range("ozone (DU)", self.ozone, 0.0, 600.0)?;
        Ok(())
    }

    /// Scattering and extinction coefficients at sea level (per unit density) at `lambda` nm.
    pub fn coefficients(&self, lambda: f64) -> Coefficients {
        let um = lambda / 1000.0;
        let rayleigh = RAYLEIGH_K / um.powi(4);
        let mie_ext = self.aod * (lambda / 550.0).powf(-ANGSTROM_EXPONENT) / MIE_SCALE;
        // Dobson units to atm-cm, spread over the tent's column (its peak density times 15 km).
        let ozone =
            Tables::at(&Tables::get().ozone, lambda) * (self.ozone / 1000.0) / OZONE_HALF_WIDTH;
        Coefficients {
            rayleigh,
            mie_sca: mie_ext * MIE_ALBEDO,
            mie_ext,
            ozone,
        }
    }

    fn key(&self) -> [u64; 4] {
        [self.aod, self.albedo, self.altitude, self.ozone].map(f64::to_bits)
    }
}

/// Per-density coefficients at one wavelength (m^-1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coefficients {
    pub rayleigh: f64,
    pub mie_sca: f64,
    pub mie_ext: f64,
    /// Ozone absorption per unit of the tent profile's density.
    pub ozone: f64,
}

impl Coefficients {
    /// Optical depth of columns `[rayleigh, mie, ozone]`.
    #[inline]
    pub fn depth(&self, c: [f64; 3]) -> f64 {
        self.rayleigh * c[0] + self.mie_ext * c[1] + self.ozone * c[2]
    }
}

/// Densities `[rayleigh, mie, ozone]` at height `h` (m) above the ground.
#[inline]
fn densities(h: f64) -> [f64; 3] {
    let h = h.max(0.0);
    [
        (-h / RAYLEIGH_SCALE).exp(),
        (-h / MIE_SCALE).exp(),
        (1.0 - (h - OZONE_PEAK).abs() / OZONE_HALF_WIDTH).max(0.0),
    ]
}

/// Rayleigh phase function (1/sr).
#[inline]
pub fn rayleigh_phase(c: f64) -> f64 {
    3.0 * (1.0 + c * c) / (16.0 * PI)
}

/// Cornette–Shanks phase function with `g = 0.8` (1/sr).
#[inline]
pub fn mie_phase(c: f64) -> f64 {
    let g = MIE_G;
    let g2 = g * g;
    3.0 * (1.0 - g2) * (1.0 + c * c) / (8.0 * PI * (2.0 + g2) * (1.0 + g2 - 2.0 * g * c).powf(1.5))
}

/// Distance from radius `r` along direction cosine `mu` to the sphere of radius `radius`
/// (outward), or `None` when the ray misses it.
#[inline]
fn distance_to(r: f64, mu: f64, radius: f64) -> Option<f64> {
    let disc = r * r * (mu * mu - 1.0) + radius * radius;
    (disc >= 0.0).then(|| -r * mu + disc.sqrt())
}

/// Whether the ray from `(r, mu)` hits the ground.
#[inline]
fn hits_ground(r: f64, mu: f64) -> bool {
    mu < 0.0 && r * r * (1.0 - mu * mu) < EARTH_RADIUS * EARTH_RADIUS
}

/// Distance to the ground along a ray that hits it.
#[inline]
fn distance_to_ground(r: f64, mu: f64) -> f64 {
    let disc = (r * r * (mu * mu - 1.0) + EARTH_RADIUS * EARTH_RADIUS).max(0.0);
    (-r * mu - disc.sqrt()).max(0.0)
}

const COL_NR: usize = 64;
const COL_NMU: usize = 256;

/// Column densities from any point to the top of the atmosphere (module docs).
struct ColumnTable {
    values: Vec<[f64; 3]>,
}

impl ColumnTable {
    fn get() -> &'static ColumnTable {
        static T: OnceLock<ColumnTable> = OnceLock::new();
        T.get_or_init(|| {
            let h = (TOP_RADIUS * TOP_RADIUS - EARTH_RADIUS * EARTH_RADIUS).sqrt();
            let values = (0..COL_NR * COL_NMU)
                .into_par_iter()
                .map(|i| {
                    let (ir, imu) = (i / COL_NMU, i % COL_NMU);
                    let rho = h * ir as f64 / (COL_NR - 1) as f64;
                    let r = (rho * rho + EARTH_RADIUS * EARTH_RADIUS).sqrt();
                    let (dmin, dmax) = (TOP_RADIUS - r, rho + h);
                    let d = dmin + (dmax - dmin) * imu as f64 / (COL_NMU - 1) as f64;
                    let mu = if d <= 0.0 {
                        1.0
                    } else {
                        ((h * h - rho * rho - d * d) / (2.0 * r * d)).clamp(-1.0, 1.0)
                    };
                    integrate_columns(r, mu, d, 256)
                })
                .collect();
            ColumnTable { values }
        })
    }

    /// Columns from `(r, mu)` to the top, or `None` when the ray hits the ground.
    fn lookup(&self, r: f64, mu: f64) -> Option<[f64; 3]> {
        if hits_ground(r, mu) {
            return None;
        }
        let r = r.clamp(EARTH_RADIUS, TOP_RADIUS);
        let h = (TOP_RADIUS * TOP_RADIUS - EARTH_RADIUS * EARTH_RADIUS).sqrt();
        let rho = (r * r - EARTH_RADIUS * EARTH_RADIUS).max(0.0).sqrt();
        let d = distance_to(r, mu, TOP_RADIUS).unwrap_or(0.0);
        let (dmin, dmax) = (TOP_RADIUS - r, rho + h);
        let xmu = if dmax > dmin {
            ((d - dmin) / (dmax - dmin)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let fr = (rho / h).clamp(0.0, 1.0) * (COL_NR - 1) as f64;
        let fm = xmu * (COL_NMU - 1) as f64;
        let (ir, im) = (
            (fr as usize).min(COL_NR - 2),
            (fm as usize).min(COL_NMU - 2),
        );
        let (tr, tm) = (fr - ir as f64, fm - im as f64);
        let v = |a: usize, b: usize| self.values[a * COL_NMU + b];
        let mut out = [0.0; 3];
        for (s, o) in out.iter_mut().enumerate() {
            *o = (1.0 - tr) * ((1.0 - tm) * v(ir, im)[s] + tm * v(ir, im + 1)[s])
                + tr * ((1.0 - tm) * v(ir + 1, im)[s] + tm * v(ir + 1, im + 1)[s]);
        }
        Some(out)
    }
}

/// Columns along `d` metres from `(r, mu)` by the midpoint rule with `steps` steps.
fn integrate_columns(r: f64, mu: f64, d: f64, steps: usize) -> [f64; 3] {
    let dt = d / steps as f64;
    let mut c = [0.0; 3];
    for j in 0..steps {
        let t = (j as f64 + 0.5) * dt;
        let rt = (t * t + 2.0 * r * mu * t + r * r).sqrt();
        let rho = densities(rt - EARTH_RADIUS);
        for s in 0..3 {
            c[s] += rho[s] * dt;
        }
    }
    c
}

const MS_NR: usize = 32;
const MS_NMU: usize = 32;
const MS_DIRS: usize = 64;
const MS_STEPS: usize = 20;

/// `Ψ_ms[(ir * MS_NMU + imu) * K + k]` (module docs).
struct MultipleScattering {
    values: Vec<f64>,
    k: usize,
}

impl MultipleScattering {
    /// The table of `atm` at `lambdas`, cached (the last eight atmospheres).
    fn get(atm: &Atmosphere, lambdas: &[f64]) -> Arc<MultipleScattering> {
        type Cache = Mutex<Vec<(([u64; 4], Vec<u64>), Arc<MultipleScattering>)>>;
        static CACHE: OnceLock<Cache> = OnceLock::new();
        let key = (atm.key(), lambdas.iter().map(|l| l.to_bits()).collect());
        let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
        if let Some((_, t)) = cache
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .find(|(k, _)| *k == key)
        {
            return t.clone();
        }
        let t = Arc::new(Self::compute(atm, lambdas));
        let mut c = cache.lock().unwrap_or_else(|e| e.into_inner());
        if c.len() >= 8 {
            c.remove(0);
        }
        c.push((key, t.clone()));
        t
    }

    fn compute(atm: &Atmosphere, lambdas: &[f64]) -> Self {
        let k = lambdas.len();
        let coefs: Vec<Coefficients> = lambdas.iter().map(|&l| atm.coefficients(l)).collect();
        let cols = ColumnTable::get();
        // Fibonacci sphere.
        let dirs: Vec<DVec3> = (0..MS_DIRS)
            .map(|i| {
                let y = 1.0 - 2.0 * (i as f64 + 0.5) / MS_DIRS as f64;
                let phi = i as f64 * PI * (3.0 - 5f64.sqrt());
                let s = (1.0 - y * y).sqrt();
                DVec3::new(s * phi.cos(), y, s * phi.sin())
            })
            .collect();
        let values: Vec<f64> = (0..MS_NR * MS_NMU)
            .into_par_iter()
            .flat_map_iter(|cell| {
                let (ir, imu) = (cell / MS_NMU, cell % MS_NMU);
                let r = EARTH_RADIUS
                    + (TOP_RADIUS - EARTH_RADIUS) * (ir as f64 / (MS_NR - 1) as f64).powi(2);
                let r = r.min(TOP_RADIUS - 1.0);
                let mu_s = -1.0 + 2.0 * imu as f64 / (MS_NMU - 1) as f64;
                let sun = DVec3::new((1.0 - mu_s * mu_s).max(0.0).sqrt(), mu_s, 0.0);
                let x = DVec3::new(0.0, r, 0.0);
                let mut l2 = vec![0.0; k];
                let mut fms = vec![0.0; k];
                let mut t = vec![0.0; k];
                for w in &dirs {
                    let mu = w.y;
                    let ground = hits_ground(r, mu);
                    let d = if ground {
                        distance_to_ground(r, mu)
                    } else {
                        distance_to(r, mu, TOP_RADIUS).unwrap_or(0.0)
                    };
                    let dt = d / MS_STEPS as f64;
                    let mut col = [0.0; 3];
                    for j in 0..MS_STEPS {
                        let p = x + *w * ((j as f64 + 0.5) * dt);
                        let rp = p.length();
                        let rho = densities(rp - EARTH_RADIUS);
                        let half = rho.map(|v| v * 0.5 * dt);
                        let mid = [col[0] + half[0], col[1] + half[1], col[2] + half[2]];
                        let sun_col = cols.lookup(rp, p.dot(sun) / rp);
                        for (kk, c) in coefs.iter().enumerate() {
                            let tv = (-c.depth(mid)).exp();
                            let ss = c.rayleigh * rho[0] + c.mie_sca * rho[1];
                            let ts = sun_col.map_or(0.0, |sc| (-c.depth(sc)).exp());
                            l2[kk] += tv * ss * ts * dt / (4.0 * PI);
                            fms[kk] += tv * ss * dt;
                        }
                        for s in 0..3 {
                            col[s] += rho[s] * dt;
                        }
                    }
                    if ground && atm.albedo > 0.0 {
                        let p = x + *w * d;
                        let n = p.normalize();
                        let mu_g = n.dot(sun);
                        if mu_g > 0.0 {
                            let sun_col = cols.lookup(EARTH_RADIUS, mu_g);
                            for (kk, c) in coefs.iter().enumerate() {
                                let tv = (-c.depth(col)).exp();
                                let ts = sun_col.map_or(0.0, |sc| (-c.depth(sc)).exp());
                                l2[kk] += tv * ts * mu_g * atm.albedo / PI;
                            }
                        }
                    }
                }
                for kk in 0..k {
                    let (a, f) = (l2[kk] / MS_DIRS as f64, fms[kk] / MS_DIRS as f64);
                    t[kk] = a / (1.0 - f).max(1e-3);
                }
                t
            })
            .collect();
        Self { values, k }
    }

    /// `Ψ_ms` at radius `r` and sun cosine `mu_s` for sample `kk`.
    #[inline]
    fn lookup(&self, r: f64, mu_s: f64, out: &mut [f64]) {
        let fr = ((r - EARTH_RADIUS) / (TOP_RADIUS - EARTH_RADIUS))
            .clamp(0.0, 1.0)
            .sqrt()
            * (MS_NR - 1) as f64;
        let fm = (mu_s.clamp(-1.0, 1.0) + 1.0) * 0.5 * (MS_NMU - 1) as f64;
        let (ir, im) = ((fr as usize).min(MS_NR - 2), (fm as usize).min(MS_NMU - 2));
        let (tr, tm) = (fr - ir as f64, fm - im as f64);
        let k = self.k;
        let at = |a: usize, b: usize| (a * MS_NMU + b) * k;
        let (c00, c01, c10, c11) = (
            at(ir, im),
            at(ir, im + 1),
            at(ir + 1, im),
            at(ir + 1, im + 1),
        );
        let v = &self.values;
        for (kk, o) in out.iter_mut().enumerate().take(k) {
            *o = (1.0 - tr) * ((1.0 - tm) * v[c00 + kk] + tm * v[c01 + kk])
                + tr * ((1.0 - tm) * v[c10 + kk] + tm * v[c11 + kk]);
        }
    }
}

const VIEW_NT: usize = 48;
const VIEW_NPHI: usize = 64;
const VIEW_STEPS: usize = 40;

/// The physical sky for one sun and one spectral sampling.
#[derive(Clone, Debug)]
pub struct PhysicalSky {
    pub atmosphere: Atmosphere,
    pub sun: Sun,
    pub sampling: Arc<Sampling>,
    /// Multiplies every radiance (1: absolute; set to match a given zenith luminance).
    pub scale: f64,
    /// Per node `[rayleigh, mie, multiple]`, K values each: `node * 3K + part * K + k`.
    spectral: Arc<Vec<f64>>,
    /// Per node `[part][R, G, B, Y]`.
    projected: Arc<Vec<[[f64; 4]; 3]>>,
    sun_dir: DVec3,
    /// Horizontal unit vector towards the sun's azimuth and the one 90 degrees clockwise.
    sun_east: (DVec3, DVec3),
}

impl PartialEq for PhysicalSky {
    fn eq(&self, o: &Self) -> bool {
        self.atmosphere == o.atmosphere
            && self.sun == o.sun
            && self.sampling == o.sampling
            && self.scale == o.scale
    }
}

impl PhysicalSky {
    /// Builds the sky of `atmosphere` under `sun`, sampled at `sampling`'s wavelengths.
    pub fn new(atmosphere: Atmosphere, sun: Sun, sampling: Arc<Sampling>) -> Result<Self> {
        atmosphere.check()?;
        let k = sampling.len();
        let t = Tables::get();
        let coefs: Vec<Coefficients> = sampling
            .lambdas
            .iter()
            .map(|&l| atmosphere.coefficients(l))
            .collect();
        let e0: Vec<f64> = sampling
            .lambdas
            .iter()
            .map(|&l| Tables::at(&t.extraterrestrial, l))
            .collect();
        let ms = MultipleScattering::get(&atmosphere, &sampling.lambdas);
        let cols = ColumnTable::get();
        let r0 = EARTH_RADIUS + atmosphere.altitude;
        let (sh, ch) = sun.altitude.sin_cos();
        let sun_local = DVec3::new(ch, sh, 0.0);
        let spectral: Vec<f64> = (0..VIEW_NT * VIEW_NPHI)
            .into_par_iter()
            .flat_map_iter(|node| {
                let (it, ip) = (node / VIEW_NPHI, node % VIEW_NPHI);
                let alt = (it as f64 / (VIEW_NT - 1) as f64).powi(2) * FRAC_PI_2;
                let phi = PI * ip as f64 / (VIEW_NPHI - 1) as f64;
                let v = DVec3::new(alt.cos() * phi.cos(), alt.sin(), alt.cos() * phi.sin());
                let mut out = vec![0.0; 3 * k];
                let d = distance_to(r0, v.y, TOP_RADIUS).unwrap_or(0.0);
                let x = DVec3::new(0.0, r0, 0.0);
                let mut col = [0.0; 3];
                let mut psi = vec![0.0; k];
                let mut prev_t = 0.0;
                for j in 0..VIEW_STEPS {
                    let s = (j as f64 + 0.5) / VIEW_STEPS as f64;
                    let t_mid = d * s * s;
                    let dt = 2.0 * d * s / VIEW_STEPS as f64;
                    let p = x + v * t_mid;
                    let rp = p.length();
                    let rho = densities(rp - EARTH_RADIUS);
                    // Columns to the midpoint: the previous ones plus the density here times
                    // the distance since the previous midpoint.
                    for sp in 0..3 {
                        col[sp] += rho[sp] * (t_mid - prev_t);
                    }
                    prev_t = t_mid;
                    let mu_s = p.dot(sun_local) / rp;
                    let sun_col = cols.lookup(rp, mu_s);
                    ms.lookup(rp, mu_s, &mut psi);
                    for (kk, c) in coefs.iter().enumerate() {
                        let tv = (-c.depth(col)).exp() * e0[kk] * dt;
                        let ts = sun_col.map_or(0.0, |sc| (-c.depth(sc)).exp());
                        let (sr, sm) = (c.rayleigh * rho[0], c.mie_sca * rho[1]);
                        out[kk] += tv * ts * sr;
                        out[k + kk] += tv * ts * sm;
                        out[2 * k + kk] += tv * (sr + sm) * psi[kk];
                    }
                }
                out
            })
            .collect();
        let projected = spectral
            .chunks_exact(3 * k)
            .map(|node| {
                let mut p = [[0.0; 4]; 3];
                for (part, row) in p.iter_mut().enumerate() {
                    let s = &node[part * k..(part + 1) * k];
                    let [r, g, b] = sampling.rgb(s);
                    *row = [r, g, b, sampling.luminance(s)];
                }
                p
            })
            .collect();
        let (sa, ca) = sun.azimuth.sin_cos();
        let toward = NORTH * ca + EAST * sa;
        Ok(Self {
            atmosphere,
            sun,
            sampling,
            scale: 1.0,
            spectral: Arc::new(spectral),
            projected: Arc::new(projected),
            sun_dir: sun.direction(),
            sun_east: (toward, UP.cross(toward)),
        })
    }

    /// Table cell and bilinear factors of a world direction (above the horizon), and the
    /// cosine of its angle to the sun.
    #[inline]
    fn locate(&self, dir: DVec3) -> Option<([usize; 4], [f64; 4], f64)> {
        if dir.y <= 0.0 {
            return None;
        }
        let alt = dir.y.clamp(0.0, 1.0).asin();
        let ft = (alt / FRAC_PI_2).sqrt() * (VIEW_NT - 1) as f64;
        let (toward, side) = self.sun_east;
        let phi = dir.dot(side).abs().atan2(dir.dot(toward));
        let fp = (phi / PI).clamp(0.0, 1.0) * (VIEW_NPHI - 1) as f64;
        let (it, ip) = (
            (ft as usize).min(VIEW_NT - 2),
            (fp as usize).min(VIEW_NPHI - 2),
        );
        let (tt, tp) = (ft - it as f64, fp - ip as f64);
        let n = |a: usize, b: usize| a * VIEW_NPHI + b;
        Some((
            [n(it, ip), n(it, ip + 1), n(it + 1, ip), n(it + 1, ip + 1)],
            [
                (1.0 - tt) * (1.0 - tp),
                (1.0 - tt) * tp,
                tt * (1.0 - tp),
                tt * tp,
            ],
            dir.dot(self.sun_dir).clamp(-1.0, 1.0),
        ))
    }

    /// Linear sRGB and luminance `[R, G, B, Y]` (cd/m^2) along a unit world direction.
    #[inline]
    pub fn rgby(&self, dir: DVec3) -> [f64; 4] {
        let Some((nodes, w, c)) = self.locate(dir) else {
            return [0.0; 4];
        };
        let phase = [rayleigh_phase(c), mie_phase(c), 1.0];
        let mut out = [0.0; 4];
        for (n, wn) in nodes.iter().zip(w) {
            let p = &self.projected[*n];
            for part in 0..3 {
                let f = wn * phase[part] * self.scale;
                for ch in 0..4 {
                    out[ch] += f * p[part][ch];
                }
            }
        }
        out
    }

    /// Luminance (cd/m^2) along a unit world direction; 0 below the horizon.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        self.rgby(dir)[3]
    }

    /// Spectral radiance samples (W m^-2 sr^-1 nm^-1) along a unit world direction.
    pub fn samples(&self, dir: DVec3, out: &mut [f64]) {
        out.fill(0.0);
        let Some((nodes, w, c)) = self.locate(dir) else {
            return;
        };
        let k = self.sampling.len();
        let phase = [rayleigh_phase(c), mie_phase(c), 1.0];
        for (n, wn) in nodes.iter().zip(w) {
            let node = &self.spectral[n * 3 * k..(n + 1) * 3 * k];
            for part in 0..3 {
                let f = wn * phase[part] * self.scale;
                for (o, v) in out.iter_mut().zip(&node[part * k..(part + 1) * k]) {
                    *o += f * v;
                }
            }
        }
    }

    /// Scales the sky so that its zenith luminance is `lz` cd/m^2 (no change when the
    /// unscaled zenith is dark and `lz > 0`: there is no colour to scale).
    pub fn scale_to_zenith(&mut self, lz: f64) {
        self.scale = 1.0;
        let natural = self.zenith_luminance();
        if natural > 0.0 {
            self.scale = lz / natural;
        } else if lz == 0.0 {
            self.scale = 0.0;
        }
    }

    /// Zenith luminance (cd/m^2).
    pub fn zenith_luminance(&self) -> f64 {
        self.luminance(UP)
    }
}

/// The direct sun through an atmosphere: optical depths along the sun's path, from which its
/// spectral irradiance follows at any wavelength.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SunPath {
    pub atmosphere: Atmosphere,
    /// Columns `[rayleigh, mie, ozone]` from the observer to the top towards the sun.
    pub columns: [f64; 3],
}

impl SunPath {
    /// The path to the sun at `sun`, or `None` when the ground hides it.
    pub fn new(atmosphere: Atmosphere, sun: Sun) -> Result<Option<Self>> {
        atmosphere.check()?;
        if !sun.altitude.is_finite() {
            return Err(Error::Sky("sun altitude is not finite".into()));
        }
        let r0 = EARTH_RADIUS + atmosphere.altitude;
        Ok(ColumnTable::get()
            .lookup(r0, sun.altitude.sin())
            .filter(|_| sun.altitude > 0.0)
            .map(|columns| Self {
                atmosphere,
                columns,
            }))
    }

    /// Direct normal spectral irradiance (W m^-2 nm^-1) at `lambda` nm.
    pub fn irradiance(&self, lambda: f64) -> f64 {
        let c = self.atmosphere.coefficients(lambda);
        Tables::at(&Tables::get().extraterrestrial, lambda) * (-c.depth(self.columns)).exp()
    }

    /// Direct normal illuminance (lux), from the full 5 nm table.
    pub fn illuminance(&self) -> f64 {
        Tables::get().photometric(|l| self.irradiance(l))
    }
}
