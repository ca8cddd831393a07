//! The Perez all-weather sky (Perez, Seals and Michalsky 1993) driven by measured direct and
//! diffuse irradiance, with the luminous efficacy models of Perez, Ineichen, Seals, Michalsky
//! and Stewart (1990).
//!
//! ## The sky condition (Perez et al. 1990, eqns 1–3)
//!
//! ```text
//! epsilon = ((D + I) / D + k Z^3) / (1 + k Z^3),  k = 1.041, Z the sun's zenith angle (rad)
//! Delta   = D m / (I0 E0)                         I0 = 1367 W/m^2, E0 the orbit's eccentricity factor
//! m       = 1 / (cos Z + 0.15 (93.885 - Z_deg)^-1.253)           Kasten (1966), as Perez used it
//! W       = exp(0.07 Td - 0.075)                  precipitable water (cm) from the dew point Td (°C)
//! ```
//!
//! with `D` the diffuse horizontal and `I` the direct normal irradiance (W/m^2). The clearness
//! `epsilon` picks one of eight bins ([`CLEARNESS_BOUNDS`], overcast 1 to clear > 6.2).
//!
//! ## Luminance distribution (Perez et al. 1993, eqns 1, 6–8, Table 1)
//!
//! `lv(zeta, gamma) = (1 + a exp(b / cos zeta)) (1 + c exp(d gamma) + e cos^2 gamma)` with zeta
//! the element's zenith angle and gamma its angle to the sun; each of `a..e` is
//! `x1 + x2 Z + Delta (x3 + x4 Z)` from the bin's row of [`LUMINANCE_COEFFICIENTS`], except in
//! the overcast bin, where `c = exp((Delta (c1 + c2 Z))^c3) - c4` and
//! `d = -exp(Delta (d1 + d2 Z)) + d3 + Delta d4`.
//!
//! ## Luminous efficacy (Perez et al. 1990, eqns 7–8, Table 4)
//!
//! ```text
//! diffuse: Ev_d / D = a + b W + c cos Z + d ln Delta                     (lm/W)
//! direct:  Ev_n / I = max(0, a + b W + c exp(5.73 Z - 5) + d Delta)
//! ```
//!
//! ## Normalisation
//!
//! The absolute luminance is `L = Ev_d lv / ∫ lv cos zeta dω`: the sky's diffuse horizontal
//! illuminance equals the input's, by a quadrature ([`PerezSky::relative_illuminance`]) that
//! is converged to 5e-4 (tested). The direct sun is a point source of direct normal
//! illuminance `Ev_n` (all of the measured beam, circumsolar included, as Radiance's
//! `gendaylit` puts it into the disc).
//!
//! ## Guards (the same as Radiance's `gendaylit` and `gendaymtx`, which define practice)
//!
//! * `epsilon` is held to `[1, 12)` and `Delta` to `[0.01, 0.6]`, the range of the fits; in
//!   bins 2–5 (`1.065 < epsilon < 2.8`) `Delta >= 0.2` (Perez's own correction);
//! * the sun's zenith angle enters the fits at most at 90° (twilight hours with diffuse light);
//! * `cos zeta` in the gradation is held at `>= 0.01` (Radiance's `perezlum.cal`); where `b > 0`
//!   (clear skies with a low sun and a bright Delta) the gradation `exp(b / cos zeta)` would
//!   grow without bound towards the horizon, and is held at its value at 84° zenith, the lowest
//!   ring of the sky scans the model was fitted to (Radiance holds it at 0.01, where `exp`
//!   reaches 1e11 times the zenith);
//! * negative `lv` (an extrapolated fit) is 0, and a distribution that is 0 everywhere is
//!   replaced by a uniform one (as `gendaymtx` does);
//! * no diffuse light (`D <= 0`) is a black sky; no direct light or a sun below the horizon is
//!   no sun.

use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

use super::Sun;
use crate::error::check_range;
use crate::frame::{EAST, NORTH, UP};
use crate::{Error, Result};

/// The solar constant of the Perez models, W/m^2.
pub const SOLAR_CONSTANT: f64 = 1367.0;

/// The dew point (°C) assumed when none is given: precipitable water 2 cm, the default of
/// Radiance's `gendaylit` (`exp(0.07 * 10.9735 - 0.075) = 2`).
pub const DEFAULT_DEW_POINT: f64 = 10.973_531_15;

/// Lower edges of the eight clearness bins, and the upper edge of the last one used here.
pub const CLEARNESS_BOUNDS: [f64; 9] = [1.0, 1.065, 1.230, 1.500, 1.950, 2.800, 4.500, 6.200, 12.0];

/// Perez et al. 1993, Table 1: per clearness bin, `a1..a4, b1..b4, c1..c4, d1..d4, e1..e4`.
#[rustfmt::skip]
pub const LUMINANCE_COEFFICIENTS: [[f64; 20]; 8] = [
    [1.3525, -0.2576, -0.2690, -1.4366, -0.7670, 0.0007, 1.2734, -0.1233, 2.8000, 0.6004,
     1.2375, 1.0000, 1.8734, 0.6297, 0.9738, 0.2809, 0.0356, -0.1246, -0.5718, 0.9938],
    [-1.2219, -0.7730, 1.4148, 1.1016, -0.2054, 0.0367, -3.9128, 0.9156, 6.9750, 0.1774,
     6.4477, -0.1239, -1.5798, -0.5081, -1.7812, 0.1080, 0.2624, 0.0672, -0.2190, -0.4285],
    [-1.1000, -0.2515, 0.8952, 0.0156, 0.2782, -0.1812, -4.5000, 1.1766, 24.7219, -13.0812,
     -37.7000, 34.8438, -5.0000, 1.5218, 3.9229, -2.6204, -0.0156, 0.1597, 0.4199, -0.5562],
    [-0.5484, -0.6654, -0.2672, 0.7117, 0.7234, -0.6219, -5.6812, 2.6297, 33.3389, -18.3000,
     -62.2500, 52.0781, -3.5000, 0.0016, 1.1477, 0.1062, 0.4659, -0.3296, -0.0876, -0.0329],
    [-0.6000, -0.3566, -2.5000, 2.3250, 0.2937, 0.0496, -5.6812, 1.8415, 21.0000, -4.7656,
     -21.5906, 7.2492, -3.5000, -0.1554, 1.4062, 0.3988, 0.0032, 0.0766, -0.0656, -0.1294],
    [-1.0156, -0.3670, 1.0078, 1.4051, 0.2875, -0.5328, -3.8500, 3.3750, 14.0000, -0.9999,
     -7.1406, 7.5469, -3.4000, -0.1078, -1.0750, 1.5702, -0.0672, 0.4016, 0.3017, -0.4844],
    [-1.0000, 0.0211, 0.5025, -0.5119, -0.3000, 0.1922, 0.7023, -1.6317, 19.0000, -5.0000,
     1.2438, -1.9094, -4.0000, 0.0250, 0.3844, 0.2656, 1.0468, -0.3788, -2.4517, 1.4656],
    [-1.0500, 0.0289, 0.4260, 0.3590, -0.3250, 0.1156, 0.7781, 0.0025, 31.0625, -14.5000,
     -46.1148, 55.3750, -7.2312, 0.4050, 13.3500, 0.6234, 1.5000, -0.6426, 1.8564, 0.5636],
];

/// Perez et al. 1990, Table 4: diffuse luminous efficacy `a, b, c, d` per bin (lm/W).
pub const DIFFUSE_EFFICACY: [[f64; 4]; 8] = [
    [97.24, -0.46, 12.00, -8.91],
    [107.22, 1.15, 0.59, -3.95],
    [104.97, 2.96, -5.53, -8.77],
    [102.39, 5.59, -13.95, -13.90],
    [100.71, 5.94, -22.75, -23.74],
    [106.42, 3.83, -36.15, -28.83],
    [141.88, 1.90, -53.24, -14.03],
    [152.23, 0.35, -45.27, -7.98],
];

/// Perez et al. 1990, Table 4: direct luminous efficacy `a, b, c, d` per bin (lm/W).
pub const DIRECT_EFFICACY: [[f64; 4]; 8] = [
    [57.20, -4.55, -2.98, 117.12],
    [98.99, -3.46, -1.21, 12.38],
    [109.83, -4.90, -1.71, -8.81],
    [110.34, -5.84, -1.99, -4.56],
    [106.36, -3.97, -1.75, -6.16],
    [107.19, -1.25, -1.51, -26.73],
    [105.75, 0.77, -1.26, -34.44],
    [101.18, 1.58, -1.10, -8.29],
];

const KAPPA: f64 = 1.041;

/// `cos 84°`: the lowest ring (6° altitude) of the 145-point sky scans the 1993 model was
/// fitted to. A gradation with `b > 0` grows as `exp(b / cos zeta)` towards the horizon; below
/// that ring it is held at the ring's value instead of being extrapolated.
const LOWEST_FITTED_COS: f64 = 0.104_528_463_267_653_5;

/// Relative optical air mass of Kasten (1966) at zenith angle `z` (rad, held at 90°).
pub fn air_mass(z: f64) -> f64 {
    let z = z.clamp(0.0, FRAC_PI_2);
    1.0 / (z.cos() + 0.15 * (93.885 - z.to_degrees()).powf(-1.253))
}

/// Eccentricity correction factor `(R0 / R)^2` of the Earth's orbit on day `day` of the year
/// (Spencer 1971).
pub fn eccentricity(day: f64) -> f64 {
    let g = 2.0 * PI * (day - 1.0) / 365.0;
    1.00011
        + 0.034221 * g.cos()
        + 0.00128 * g.sin()
        + 0.000719 * (2.0 * g).cos()
        + 0.000077 * (2.0 * g).sin()
}

/// Atmospheric precipitable water (cm) from the surface dew point (°C), Perez et al. 1990 eqn 3.
pub fn precipitable_water(dew_point: f64) -> f64 {
    (0.07 * dew_point - 0.075).exp()
}

/// The clearness bin (0..8) of `epsilon`.
pub fn clearness_bin(epsilon: f64) -> usize {
    CLEARNESS_BOUNDS[1..8]
        .iter()
        .position(|&b| epsilon < b)
        .unwrap_or(7)
}

/// What a weather record gives for one hour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerezInput {
    /// Direct normal irradiance, W/m^2.
    pub direct_normal: f64,
    /// Diffuse horizontal irradiance, W/m^2.
    pub diffuse_horizontal: f64,
    /// Surface dew point, °C ([`DEFAULT_DEW_POINT`] when unknown).
    pub dew_point: f64,
    /// Day of the year, 1..=366 (the orbit's eccentricity in `Delta`).
    pub day_of_year: f64,
}

impl PerezInput {
    /// Irradiances (W/m^2), the default dew point, day 172 (near the June solstice;
    /// [`eccentricity`] is 0.968 there, 1.034 on 1 January).
    pub fn new(direct_normal: f64, diffuse_horizontal: f64) -> Self {
        Self {
            direct_normal,
            diffuse_horizontal,
            dew_point: DEFAULT_DEW_POINT,
            day_of_year: 172.0,
        }
    }

    /// The irradiances whose efficacy models give direct normal illuminance `direct_lux` and
    /// diffuse horizontal illuminance `diffuse_lux` with the sun at zenith angle `zenith` (rad):
    /// the efficacies depend on the sky condition, which depends on the irradiances, so a fixed
    /// point is iterated from 93.3 lm/W (Radiance's 127.5 klx / 1367 W/m^2) until both change by
    /// less than 1e-9 relative (at most 100 steps; a bin boundary can leave two neighbouring
    /// solutions, and the last is kept).
    pub fn from_illuminance(
        direct_lux: f64,
        diffuse_lux: f64,
        dew_point: f64,
        day_of_year: f64,
        zenith: f64,
    ) -> Result<Self> {
        check_range(
            "direct normal illuminance (lux)",
            direct_lux,
            0.0,
            crate::sun::MAX_ILLUMINANCE,
        )?;
        check_range(
            "diffuse horizontal illuminance (lux)",
            diffuse_lux,
            0.0,
            crate::sun::MAX_ILLUMINANCE,
        )?;
        let start = 1000.0 * 127.5 / SOLAR_CONSTANT;
        let mut input = Self {
            direct_normal: direct_lux / start,
            diffuse_horizontal: diffuse_lux / start,
            dew_point,
            day_of_year,
        };
        for _ in 0..100 {
            let Some(p) = PerezParams::from_irradiance(&input, zenith) else {
                break;
            };
            let d = diffuse_lux / p.diffuse_efficacy().max(1.0);
            let e = p.direct_efficacy();
            let i = if e > 0.1 { direct_lux / e } else { 0.0 };
            let done = (d - input.diffuse_horizontal).abs() <= 1e-9 * d.max(1e-9)
                && (i - input.direct_normal).abs() <= 1e-9 * i.max(1e-9);
            input.diffuse_horizontal = d.min(1400.0);
            input.direct_normal = i.min(1400.0);
            if done {
                break;
            }
        }
        input.check()?;
        Ok(input)
    }

    /// Checks every field: irradiances finite, 0..=1400 W/m^2 (the solar constant is 1367);
    /// dew point -100..=60 °C; day 0..=366 (0: 31 December of the year before).
    pub fn check(&self) -> Result<()> {
        check_range(
            "direct normal irradiance (W/m^2)",
            self.direct_normal,
            0.0,
            1400.0,
        )?;
        check_range(
            "diffuse horizontal irradiance (W/m^2)",
            self.diffuse_horizontal,
            0.0,
            1400.0,
        )?;
        check_range("dew point (°C)", self.dew_point, -100.0, 60.0)?;
        check_range("day of year", self.day_of_year, 0.0, 366.0)?;
        Ok(())
    }
}

/// The sky condition of one hour and its distribution's five coefficients.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerezParams {
    /// Sky clearness, held to `[1, 12)`.
    pub epsilon: f64,
    /// Sky brightness, held to `[0.01, 0.6]`.
    pub delta: f64,
    /// Clearness bin, 0 (overcast) ..= 7 (clear).
    pub bin: usize,
    /// The sun's zenith angle the fits use (rad, at most 90°).
    pub zenith: f64,
    /// Precipitable water, cm.
    pub water: f64,
    /// `a, b, c, d, e` of the distribution.
    pub coefficients: [f64; 5],
}

impl PerezParams {
    /// The condition of irradiances `input` with the sun at zenith angle `zenith` (rad);
    /// `None` without diffuse light.
    pub fn from_irradiance(input: &PerezInput, zenith: f64) -> Option<Self> {
        let (i, d) = (input.direct_normal.max(0.0), input.diffuse_horizontal);
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let z = zenith.clamp(0.0, FRAC_PI_2);
        let z3 = KAPPA * z.powi(3);
        let epsilon = ((d + i) / d + z3) / (1.0 + z3);
        let delta = d * air_mass(z) / (SOLAR_CONSTANT * eccentricity(input.day_of_year));
        Some(Self::from_clearness(
            epsilon,
            delta,
            z,
            precipitable_water(input.dew_point),
        ))
    }

    /// The condition of a given clearness and brightness (the guards of the module docs).
    pub fn from_clearness(epsilon: f64, delta: f64, zenith: f64, water: f64) -> Self {
        let epsilon = epsilon.clamp(1.0, CLEARNESS_BOUNDS[8] - 1e-3);
        let delta = delta.clamp(0.01, 0.6);
        let z = zenith.clamp(0.0, FRAC_PI_2);
        let bin = clearness_bin(epsilon);
        let fit_delta = if epsilon > 1.065 && epsilon < 2.8 {
            delta.max(0.2)
        } else {
            delta
        };
        let x = &LUMINANCE_COEFFICIENTS[bin];
        let lin =
            |k: usize| x[4 * k] + x[4 * k + 1] * z + fit_delta * (x[4 * k + 2] + x[4 * k + 3] * z);
        let mut coefficients = [lin(0), lin(1), lin(2), lin(3), lin(4)];
        if bin == 0 {
            coefficients[2] = (fit_delta * (x[8] + x[9] * z)).powf(x[10]).exp() - x[11];
            coefficients[3] = -(fit_delta * (x[12] + x[13] * z)).exp() + x[14] + fit_delta * x[15];
        }
        Self {
            epsilon,
            delta,
            bin,
            zenith: z,
            water,
            coefficients,
        }
    }

    /// The relative luminance `lv` at zenith angle cosine `cos_zeta` and angle `gamma` to the
    /// sun (module docs; never negative).
    #[inline]
    pub fn relative(&self, cos_zeta: f64, gamma: f64) -> f64 {
        let [a, b, c, d, e] = self.coefficients;
        let cg = gamma.cos();
        let held = if b > 0.0 { LOWEST_FITTED_COS } else { 0.01 };
        ((1.0 + a * (b / cos_zeta.max(held)).exp()) * (1.0 + c * (d * gamma).exp() + e * cg * cg))
            .max(0.0)
    }

    /// Diffuse luminous efficacy, lm/W.
    pub fn diffuse_efficacy(&self) -> f64 {
        let [a, b, c, d] = DIFFUSE_EFFICACY[self.bin];
        a + b * self.water + c * self.zenith.cos() + d * self.delta.ln()
    }

    /// Direct luminous efficacy, lm/W.
    pub fn direct_efficacy(&self) -> f64 {
        let [a, b, c, d] = DIRECT_EFFICACY[self.bin];
        (a + b * self.water + c * (5.73 * self.zenith - 5.0).exp() + d * self.delta).max(0.0)
    }
}

/// The Perez sky of one hour, at its absolute scale.
#[derive(Clone, Debug, PartialEq)]
pub struct PerezSky {
    pub input: PerezInput,
    pub sun: Sun,
    /// `None`: no diffuse light (a black sky).
    pub params: Option<PerezParams>,
    /// Diffuse horizontal illuminance, lux (the sky integrates to it).
    pub diffuse_illuminance: f64,
    /// Direct normal illuminance of the sun, lux (0 with the sun below the horizon).
    pub direct_illuminance: f64,
    /// cd/m^2 per unit of `lv`.
    scale: f64,
    /// Towards the sun, held at the horizon when it is below (the distribution's sun).
    sun_dir: DVec3,
}

impl PerezSky {
    /// The sky of irradiances `input` (checked) with the sun at `sun`.
    pub fn new(input: PerezInput, sun: Sun) -> Result<Self> {
        input.check()?;
        let held = Sun::new(sun.altitude.max(0.0), sun.azimuth)?;
        let sun_dir = held.direction();
        let Some(params) = PerezParams::from_irradiance(&input, held.zenith_angle()) else {
            return Ok(Self {
                input,
                sun,
                params: None,
                diffuse_illuminance: 0.0,
                direct_illuminance: 0.0,
                scale: 0.0,
                sun_dir,
            });
        };
        let diffuse_illuminance = input.diffuse_horizontal * params.diffuse_efficacy().max(0.0);
        let direct_illuminance = if sun.altitude > 0.0 {
            (input.direct_normal * params.direct_efficacy()).min(crate::sun::MAX_ILLUMINANCE)
        } else {
            0.0
        };
        let mut params = params;
        let mut relative = relative_illuminance(&params, sun_dir, NORMALISATION_GRID);
        if relative == 0.0 {
            // Every direction extrapolated below zero: a uniform sky of the same illuminance.
            params.coefficients = [0.0; 5];
            relative = PI;
        }
        if !(relative.is_finite() && relative > 0.0) {
            return Err(Error::Sky(format!(
                "Perez sky of direct normal {} W/m^2, diffuse horizontal {} W/m^2: its relative horizontal illuminance is {relative}",
                input.direct_normal, input.diffuse_horizontal
            )));
        }
        Ok(Self {
            input,
            sun,
            params: Some(params),
            diffuse_illuminance,
            direct_illuminance,
            scale: diffuse_illuminance / relative,
            sun_dir,
        })
    }

    /// Luminance (cd/m^2) along the unit world direction `dir`; 0 at and below the horizon.
    #[inline]
    pub fn luminance(&self, dir: DVec3) -> f64 {
        let Some(p) = &self.params else {
            return 0.0;
        };
        let cos_z = dir.y;
        if cos_z <= 0.0 {
            return 0.0;
        }
        let gamma = dir.dot(self.sun_dir).clamp(-1.0, 1.0).acos();
        self.scale * p.relative(cos_z, gamma)
    }

    /// Zenith luminance, cd/m^2.
    pub fn zenith_luminance(&self) -> f64 {
        self.luminance(UP)
    }

    /// `∫ lv cos zeta dω` of this sky's distribution on the default grid.
    pub fn relative_illuminance(&self) -> f64 {
        self.params.as_ref().map_or(0.0, |p| {
            relative_illuminance(p, self.sun_dir, NORMALISATION_GRID)
        })
    }
}

/// Rows in zenith angle of the normalisation quadrature (columns: twice as many over the
/// half-circle of azimuths from the sun's; the sky is symmetric about the sun's vertical).
pub const NORMALISATION_GRID: usize = 96;

/// `∫ lv cos zeta dω` over the upper hemisphere by the midpoint rule on `rows` rows of equal
/// zenith angle and `2 rows` azimuths from the sun's over a half-circle, doubled. (Rows of
/// equal `cos zeta` would be 8° apart at the zenith, where a high sun's corona is.)
pub fn relative_illuminance(p: &PerezParams, sun_dir: DVec3, rows: usize) -> f64 {
    let cols = 2 * rows;
    let (cz_s, sz_s) = (sun_dir.y, (1.0 - sun_dir.y * sun_dir.y).max(0.0).sqrt());
    let cos_phi: Vec<f64> = (0..cols)
        .map(|j| ((j as f64 + 0.5) * PI / cols as f64).cos())
        .collect();
    let dz = FRAC_PI_2 / rows as f64;
    let mut sum = 0.0;
    for i in 0..rows {
        let (s, mu) = ((i as f64 + 0.5) * dz).sin_cos();
        let mut row = 0.0;
        for &cp in &cos_phi {
            let gamma = (mu * cz_s + s * sz_s * cp).clamp(-1.0, 1.0).acos();
            row += p.relative(mu, gamma);
        }
        sum += row * mu * s;
    }
    // dω = sin zeta dzeta dphi; 2 for the mirrored half.
    2.0 * sum * dz * (PI / cols as f64)
}

/// The unit world direction of zenith angle `zeta` and azimuth `az` (clockwise from north).
pub fn direction(zeta: f64, az: f64) -> DVec3 {
    let (s, c) = zeta.sin_cos();
    UP * c + (NORTH * az.cos() + EAST * az.sin()) * s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sky(dn: f64, dh: f64, alt: f64) -> PerezSky {
        PerezSky::new(
            PerezInput::new(dn, dh),
            Sun::from_degrees(alt, 180.0).unwrap(),
        )
        .unwrap()
    }

    /// Dense midpoint in (zeta, azimuth) over the whole hemisphere, straight from `luminance`.
    fn dense_horizontal(s: &PerezSky, nz: usize) -> f64 {
        let na = 2 * nz;
        let (dz, da) = (FRAC_PI_2 / nz as f64, 2.0 * PI / na as f64);
        let mut sum = 0.0;
        for i in 0..nz {
            let z = (i as f64 + 0.5) * dz;
            for j in 0..na {
                let dir = direction(z, (j as f64 + 0.5) * da);
                sum += s.luminance(dir) * z.cos() * z.sin();
            }
        }
        sum * dz * da
    }

    #[test]
    fn the_sky_integrates_to_its_diffuse_illuminance() {
        for (dn, dh, alt) in [
            (800.0, 90.0, 60.0),
            (0.0, 150.0, 25.0),
            (300.0, 200.0, 5.0),
            (650.0, 60.0, 85.0),
        ] {
            let s = sky(dn, dh, alt);
            let e = dense_horizontal(&s, 1024);
            let rel = (e - s.diffuse_illuminance).abs() / s.diffuse_illuminance;
            assert!(
                rel < 5e-4,
                "{dn} {dh} {alt}: {e} vs {} ({rel})",
                s.diffuse_illuminance
            );
        }
    }

    #[test]
    fn the_normalisation_grid_is_converged() {
        for (dn, dh, alt) in [
            (850.0, 80.0, 70.0),
            (500.0, 120.0, 30.0),
            (20.0, 300.0, 10.0),
            (700.0, 50.0, 2.0),
        ] {
            let s = sky(dn, dh, alt);
            let p = s.params.unwrap();
            let fine = relative_illuminance(&p, s.sun_dir, 2048);
            let ours = s.relative_illuminance();
            assert!(
                (ours - fine).abs() < 5e-4 * fine,
                "{dn} {dh} {alt}: {ours} vs {fine}"
            );
        }
    }

    #[test]
    fn extremes_stay_finite_and_physical() {
        // Overcast (epsilon ~ 1), very clear, sun at the horizon, below it, zero diffuse.
        let overcast = sky(0.0, 250.0, 40.0);
        assert_eq!(overcast.params.unwrap().bin, 0);
        assert!((overcast.params.unwrap().epsilon - 1.0).abs() < 1e-12);
        assert_eq!(overcast.direct_illuminance, 0.0);
        let clear = sky(1000.0, 40.0, 60.0);
        assert_eq!(clear.params.unwrap().bin, 7);
        let horizon = sky(200.0, 50.0, 0.0);
        assert_eq!(horizon.direct_illuminance, 0.0);
        assert!(horizon.diffuse_illuminance > 0.0);
        let below = sky(0.0, 10.0, -3.0);
        assert!(below.zenith_luminance() > 0.0);
        let dark = sky(500.0, 0.0, 30.0);
        assert!(dark.params.is_none());
        assert_eq!(dark.zenith_luminance(), 0.0);
        assert_eq!(dark.direct_illuminance, 0.0);
        for s in [&overcast, &clear, &horizon, &below] {
            for i in 0..=90 {
                for j in 0..36 {
                    let l = s.luminance(direction(
                        (i as f64).to_radians(),
                        j as f64 * 10f64.to_radians(),
                    ));
                    assert!(l.is_finite() && l >= 0.0);
                }
            }
        }
        // Every bin and brightness at every zenith: finite, non-negative, integrable.
        for k in 0..8 {
            let eps = 0.5 * (CLEARNESS_BOUNDS[k] + CLEARNESS_BOUNDS[k + 1]);
            for delta in [0.01, 0.1, 0.3, 0.6] {
                for z in [0.0f64, 30.0, 60.0, 80.0, 90.0] {
                    let p = PerezParams::from_clearness(eps, delta, z.to_radians(), 2.0);
                    let e = relative_illuminance(&p, direction(z.to_radians(), 0.0), 64);
                    assert!(
                        e.is_finite() && e >= 0.0,
                        "bin {k} delta {delta} z {z}: {e}"
                    );
                }
            }
        }
    }

    #[test]
    fn bad_input_is_refused() {
        let sun = Sun::from_degrees(30.0, 180.0).unwrap();
        for (dn, dh) in [
            (-5.0, 100.0),
            (100.0, f64::NAN),
            (5000.0, 10.0),
            (f64::INFINITY, 0.0),
        ] {
            assert!(
                PerezSky::new(PerezInput::new(dn, dh), sun).is_err(),
                "{dn} {dh}"
            );
        }
    }

    /// Radiance's `gendaylit -ang ALT 0 -L DN DH -d TD -O 1` (its illuminance input, which
    /// iterates the same fixed point): the sky condition it reaches, to its 4 printed decimals
    /// (it takes day 0 with -ang, as here).
    #[test]
    fn illuminance_input_reaches_gendaylits_sky_condition() {
        let cases = [
            (40.0, 50_000.0, 15_000.0, 11.0, 4.0556, 0.1058),
            (60.0, 80_000.0, 12_000.0, 15.0, 8.4782, 0.0725),
            (20.0, 20_000.0, 20_000.0, 5.0, 1.4572, 0.3531),
            (10.0, 5_000.0, 8_000.0, 0.0, 1.2814, 0.2666),
            (70.0, 90_000.0, 10_000.0, 18.0, 11.8975, 0.0562),
            (30.0, 0.0, 25_000.0, 11.0, 1.0000, 0.3125),
        ];
        for (alt, dn, dh, td, eps, delta) in cases {
            let z = (90.0f64 - alt).to_radians();
            let input = PerezInput::from_illuminance(dn, dh, td, 0.0, z).unwrap();
            let p = PerezParams::from_irradiance(&input, z).unwrap();
            assert!(
                (p.epsilon - eps).abs() < 2e-3 * eps,
                "{alt} {dn} {dh}: epsilon {} vs {eps}",
                p.epsilon
            );
            assert!(
                (p.delta - delta).abs() < 2e-4,
                "{alt} {dn} {dh}: delta {} vs {delta}",
                p.delta
            );
            // And the round trip: the irradiances give back the illuminances.
            let back_d = input.diffuse_horizontal * p.diffuse_efficacy();
            let back_n = input.direct_normal * p.direct_efficacy();
            assert!(
                (back_d - dh).abs() < 1e-6 * dh.max(1.0)
                    && (back_n - dn).abs() < 1e-6 * dn.max(1.0)
            );
        }
        assert!(PerezInput::from_illuminance(-1.0, 100.0, 11.0, 1.0, 0.5).is_err());
        assert!(PerezInput::from_illuminance(f64::NAN, 100.0, 11.0, 1.0, 0.5).is_err());
    }

    #[test]
    fn clearness_bins_follow_the_table() {
        assert_eq!(clearness_bin(1.0), 0);
        assert_eq!(clearness_bin(1.0649), 0);
        assert_eq!(clearness_bin(1.065), 1);
        assert_eq!(clearness_bin(6.2), 7);
        assert_eq!(clearness_bin(11.99), 7);
    }
}
