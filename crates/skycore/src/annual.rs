//! Climate-based daylight studies: the illuminance at sensors for every daylight hour of a
//! weather file under the Perez all-weather sky, from one basis per sensor, and the annual
//! metrics codes and rating systems ask for.
//!
//! ## How a year is computed
//!
//! 1. **Once per study**: each sensor's basis vector ([`SensorBasis`], the band visibility
//!    traced once).
//! 2. **Per daylight hour** (in parallel): the sun at the middle of the hour, the Perez sky of
//!    the hour's irradiances ([`crate::sky::PerezSky`]), its three Lambert weight vectors
//!    ([`lambert_luminance`]), then per sensor one dot product each for the sky
//!    (`E = pi Σ_c n_c w_c·g`) and a shadow ray for the sun (`E_n max(0, n·s)`).
//!
//! A **daylight hour** is a record with diffuse light (`D > 0`) or with direct light and the
//! sun above the horizon at mid-hour; every other hour is dark (0 lux).
//!
//! ## Metrics ([`Metrics`])
//!
//! Over the occupied hours of the whole year (default 8:00–18:00 local standard time, every
//! day; an hour-ending stamp `h` is occupied when `start < h <= end`), night hours included at
//! 0 lux:
//!
//! | metric | definition |
//! |---|---|
//! | `da300` | daylight autonomy: fraction of occupied hours with `E >= 300 lx` |
//! | `cda300` | continuous DA: mean of `min(E / 300, 1)` |
//! | `udi_fell_short` / `udi_autonomous` / `udi_exceeded` | useful daylight illuminance: fractions with `E < 100`, `100 <= E <= 3000`, `E > 3000` |
//! | `hours_ge_1000` | occupied hours with direct sun `E_sun >= 1000 lx` (for ASE) |
//!
//! and for a grid ([`Summary`]): spatial daylight autonomy sDA300/50% (the fraction of sensors
//! with `da300 >= 0.5`), annual sunlight exposure ASE1000,250h (the fraction with
//! `hours_ge_1000 > 250`), direct sun hours per sensor (all daylight hours with `E_sun > 0`),
//! and the daylight factor under the CIE overcast sky (`100 E / E_open`, the unobstructed
//! horizontal illuminance of the same sky). All illuminance is direct from sky and sun:
//! interreflection is not modelled yet.

use std::time::Instant;

use rayon::prelude::*;
use std::f64::consts::PI;

use crate::pipeline::sensors::{Sensor, SensorBasis, sun_illuminance};
use crate::scene::Tracer;
use crate::sky::{PerezSky, Sky, SkyModel, Sun};
use crate::sun::SunLight;
use crate::weather::Epw;
use crate::weights::lambert_luminance;
use crate::{Error, Result};

/// Occupied hours of every day, local standard time: hour-ending stamps `start < h <= end`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Occupancy {
    pub start: u32,
    pub end: u32,
}

impl Default for Occupancy {
    fn default() -> Self {
        Self { start: 8, end: 18 }
    }
}

impl Occupancy {
    /// Parses `HH-HH` (0 <= start < end <= 24).
    pub fn parse(s: &str) -> Result<Self> {
        let bad = || {
            Error::Setting(format!(
                "occupied hours '{s}' are invalid: expected START-END in whole hours, 0 <= START < END <= 24, e.g. 8-18"
            ))
        };
        let (a, b) = s.trim().split_once('-').ok_or_else(bad)?;
        let start: u32 = a.trim().parse().map_err(|_| bad())?;
        let end: u32 = b.trim().parse().map_err(|_| bad())?;
        if start >= end || end > 24 {
            return Err(bad());
        }
        Ok(Self { start, end })
    }

    /// Whether hour-ending stamp `h` is occupied.
    pub fn contains(&self, hour: u32) -> bool {
        self.start < hour && hour <= self.end
    }
}

/// One daylight hour: its stamp, sun and sky.
#[derive(Clone, Debug)]
pub struct Hour {
    /// Index of the record in the weather file.
    pub record: usize,
    pub month: u32,
    pub day: u32,
    /// Hour-ending stamp, 1..=24.
    pub hour: u32,
    pub sun: Sun,
    pub sky: PerezSky,
}

impl Hour {
    /// The direct sun of the hour, if any.
    pub fn sun_light(&self) -> Result<Option<SunLight>> {
        if self.sky.direct_illuminance > 0.0 {
            SunLight::with_illuminance(self.sun, self.sky.direct_illuminance)
        } else {
            Ok(None)
        }
    }
}

/// The daylight hours (module docs) among every `step`-th record of a weather file (1: the
/// whole year; a step prime to 24, such as 7 or 25, walks through the hours of the day), with
/// their suns and Perez skies.
pub fn daylight_hours(epw: &Epw, step: usize) -> Result<Vec<Hour>> {
    let place = epw.place()?;
    let step = step.max(1);
    let hours: Vec<Option<Hour>> = epw
        .records
        .par_iter()
        .enumerate()
        .filter(|(i, _)| i % step == 0)
        .map(|(i, r)| {
            let sun = r.sun_at(&place, epw.time_offset_h)?;
            let lit = r.diffuse_horizontal > 0.0 || (r.direct_normal > 0.0 && sun.altitude > 0.0);
            if !lit {
                return Ok(None);
            }
            let sky = PerezSky::new(r.perez_input(), sun).map_err(|e| Error::Weather {
                path: epw.source.clone(),
                line: Some(r.line),
                reason: e.to_string(),
            })?;
            Ok(Some(Hour {
                record: i,
                month: r.month,
                day: r.day,
                hour: r.hour,
                sun,
                sky,
            }))
        })
        .collect::<Result<_>>()?;
    Ok(hours.into_iter().flatten().collect())
}

/// Illuminance at every sensor for every daylight hour (lux, `[hour * sensors + sensor]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Hourly {
    pub sensors: usize,
    pub sky: Vec<f32>,
    pub sun: Vec<f32>,
}

impl Hourly {
    pub fn hours(&self) -> usize {
        self.sky.len().checked_div(self.sensors).unwrap_or(0)
    }

    /// Total illuminance of `sensor` in hour `h`.
    pub fn total(&self, h: usize, sensor: usize) -> f64 {
        let i = h * self.sensors + sensor;
        self.sky[i] as f64 + self.sun[i] as f64
    }
}

/// Where the time of a year went (seconds of wall clock).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Timing {
    /// Per-hour skies and weight vectors.
    pub weights: f64,
    /// Dot products.
    pub sky: f64,
    /// Shadow rays.
    pub sun: f64,
}

/// The year by the basis method.
pub fn run(
    tracer: &Tracer,
    offset: f32,
    basis: &SensorBasis,
    hours: &[Hour],
) -> Result<(Hourly, Timing)> {
    let n = basis.sensors.len();
    let t0 = Instant::now();
    let weights: Vec<[Vec<f64>; 3]> = hours
        .par_iter()
        .map(|h| lambert_luminance(&Sky::Perez(h.sky.clone()), basis.degree))
        .collect::<Result<_>>()?;
    let t1 = Instant::now();
    // E = pi Σ_c n_c w_c·g = pi [w_0 w_1 w_2]·[n_0 g, n_1 g, n_2 g]: one dot product of 3 N (N + 1)
    // values per sensor and hour, over blocks of hours so each sensor's vector is read once a
    // block.
    let k3 = 3 * basis.vectors.first().map_or(0, Vec::len);
    let folded = basis.folded();
    let concatenated: Vec<f64> = weights
        .iter()
        .flat_map(|w| w.iter().flatten().copied())
        .collect();
    let mut sky = vec![0f32; hours.len() * n];
    if n > 0 && k3 > 0 {
        sky.par_chunks_mut(n * HOUR_BLOCK)
            .zip(concatenated.par_chunks(k3 * HOUR_BLOCK))
            .for_each(|(out, w)| {
                let block = w.len() / k3;
                for (s, h) in folded.chunks_exact(k3).enumerate() {
                    for b in 0..block {
                        let e = PI * dot4(&w[b * k3..(b + 1) * k3], h);
                        out[b * n + s] = e.max(0.0) as f32;
                    }
                }
            });
    }
    let t2 = Instant::now();
    let suns: Vec<Option<SunLight>> = hours.iter().map(Hour::sun_light).collect::<Result<_>>()?;
    let mut sun = vec![0f32; hours.len() * n];
    sun.par_chunks_mut(n.max(1))
        .zip(&suns)
        .for_each(|(out, s)| {
            if let Some(s) = s {
                for (o, sensor) in out.iter_mut().zip(&basis.sensors) {
                    *o = sun_illuminance(tracer, offset, sensor, s) as f32;
                }
            }
        });
    let t3 = Instant::now();
    Ok((
        Hourly {
            sensors: n,
            sky,
            sun,
        },
        Timing {
            weights: (t1 - t0).as_secs_f64(),
            sky: (t2 - t1).as_secs_f64(),
            sun: (t3 - t2).as_secs_f64(),
        },
    ))
}

/// Hours per block of the sky pass.
const HOUR_BLOCK: usize = 16;

/// A dot product with four independent sums (so the compiler keeps the lanes busy).
#[inline]
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

/// A sensor's visible sky by brute force: the directions of a hemisphere grid about its
/// normal (`k` polar by `2 k` azimuth cells, cells on a visibility edge split into
/// `refine^2`) whose rays reach the sky, each with its weight `cos dω`. Traced once, it
/// integrates any sky without a basis: the independent judge of [`run`].
#[derive(Clone, Debug, PartialEq)]
pub struct VisibleSky {
    /// (world direction, `cos theta dω`).
    pub samples: Vec<(glam::DVec3, f64)>,
}

impl VisibleSky {
    pub fn trace(
        tracer: &Tracer,
        offset: f32,
        s: &Sensor,
        k: usize,
        refine: usize,
    ) -> Result<Self> {
        if !(4..=4096).contains(&k) || !(1..=64).contains(&refine) {
            return Err(Error::Setting(format!(
                "reference grid {k} x {refine} is invalid: polar cells 4..4096, refinement 1..64"
            )));
        }
        let n = s.normal.as_dvec3().normalize();
        let frame = crate::frame::LocalFrame::new(n)?;
        let origin = glam::Vec3A::from(s.pos + s.normal * offset);
        let (dt, dp) = (
            0.5 * std::f64::consts::PI / k as f64,
            std::f64::consts::PI / k as f64,
        );
        let cells = 2 * k;
        let dir = |theta: f64, phi: f64| {
            let (st, ct) = theta.sin_cos();
            let (sp, cp) = phi.sin_cos();
            (frame.to_world(glam::DVec3::new(st * cp, st * sp, ct)), ct)
        };
        // Visible = the ray reaches the sky and the direction is above the horizon.
        let sees =
            |d: glam::DVec3| d.y > 0.0 && tracer.sees_sky(origin, glam::Vec3A::from(d.as_vec3()));
        let mut state = vec![false; k * cells];
        for i in 0..k {
            for j in 0..cells {
                let (d, _) = dir((i as f64 + 0.5) * dt, (j as f64 + 0.5) * dp);
                state[i * cells + j] = sees(d);
            }
        }
        let mut samples = Vec::new();
        for i in 0..k {
            for j in 0..cells {
                let c = i * cells + j;
                let neighbours = [
                    (i > 0).then(|| (i - 1) * cells + j),
                    (i + 1 < k).then(|| (i + 1) * cells + j),
                    Some(i * cells + (j + cells - 1) % cells),
                    Some(i * cells + (j + 1) % cells),
                ];
                let edge = refine > 1 && neighbours.iter().flatten().any(|&m| state[m] != state[c]);
                if !edge {
                    if state[c] {
                        let theta = (i as f64 + 0.5) * dt;
                        let (d, ct) = dir(theta, (j as f64 + 0.5) * dp);
                        samples.push((d, ct * theta.sin() * dt * dp));
                    }
                    continue;
                }
                let (sdt, sdp) = (dt / refine as f64, dp / refine as f64);
                for u in 0..refine {
                    let theta = i as f64 * dt + (u as f64 + 0.5) * sdt;
                    for v in 0..refine {
                        let (d, ct) = dir(theta, j as f64 * dp + (v as f64 + 0.5) * sdp);
                        if sees(d) {
                            samples.push((d, ct * theta.sin() * sdt * sdp));
                        }
                    }
                }
            }
        }
        Ok(Self { samples })
    }

    /// Sky illuminance (lux) of `sky` on the sensor.
    pub fn illuminance(&self, sky: &Sky) -> f64 {
        self.samples
            .iter()
            .map(|&(d, w)| sky.luminance(d) * w)
            .sum()
    }
}

/// The year (or the `hours` of it given) by brute force, for checking [`run`]: each sensor's visible sky traced once ([`VisibleSky`]), each hour's sky
/// summed over it, the sun by the same shadow ray as the basis method.
pub fn reference(
    tracer: &Tracer,
    offset: f32,
    sensors: &[Sensor],
    hours: &[Hour],
    k: usize,
    refine: usize,
) -> Result<Hourly> {
    let sensors = crate::pipeline::sensors::checked(sensors)?;
    let visible: Vec<VisibleSky> = sensors
        .par_iter()
        .map(|s| VisibleSky::trace(tracer, offset, s, k, refine))
        .collect::<Result<_>>()?;
    let n = sensors.len();
    let mut sky = vec![0f32; hours.len() * n];
    let mut sun = vec![0f32; hours.len() * n];
    let rows: Vec<(Vec<f32>, Vec<f32>)> = hours
        .par_iter()
        .map(|h| {
            let s = Sky::Perez(h.sky.clone());
            let light = h.sun_light()?;
            Ok((
                visible.iter().map(|v| v.illuminance(&s) as f32).collect(),
                sensors
                    .iter()
                    .map(|x| {
                        light
                            .as_ref()
                            .map_or(0.0, |l| sun_illuminance(tracer, offset, x, l))
                            as f32
                    })
                    .collect(),
            ))
        })
        .collect::<Result<_>>()?;
    for (h, (a, b)) in rows.into_iter().enumerate() {
        sky[h * n..(h + 1) * n].copy_from_slice(&a);
        sun[h * n..(h + 1) * n].copy_from_slice(&b);
    }
    Ok(Hourly {
        sensors: n,
        sky,
        sun,
    })
}

/// The annual metrics of one sensor (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Metrics {
    pub da300: f64,
    pub cda300: f64,
    pub udi_fell_short: f64,
    pub udi_autonomous: f64,
    pub udi_exceeded: f64,
    pub hours_ge_1000: u32,
    /// Daylight hours with direct sun on the sensor (occupied or not).
    pub direct_sun_hours: u32,
}

/// The metrics of every sensor over `occupied_hours` occupied hours of the year, of which the
/// daylight ones are the `hours` (stamps) with illuminance `hourly`.
pub fn metrics(
    hourly: &Hourly,
    hours: &[Hour],
    occupancy: Occupancy,
    occupied_hours: usize,
) -> Vec<Metrics> {
    let n = hourly.sensors;
    let occ = occupied_hours.max(1) as f64;
    (0..n)
        .into_par_iter()
        .map(|s| {
            let (mut da, mut cda, mut short, mut auto, mut exceeded) =
                (0usize, 0.0, 0usize, 0usize, 0usize);
            let (mut ge1000, mut sun_hours, mut lit) = (0u32, 0u32, 0usize);
            for (h, stamp) in hours.iter().enumerate() {
                let sun = hourly.sun[h * n + s] as f64;
                if sun > 0.0 {
                    sun_hours += 1;
                }
                if !occupancy.contains(stamp.hour) {
                    continue;
                }
                lit += 1;
                let e = hourly.total(h, s);
                if e >= 300.0 {
                    da += 1;
                }
                cda += (e / 300.0).min(1.0);
                if e < 100.0 {
                    short += 1;
                } else if e <= 3000.0 {
                    auto += 1;
                } else {
                    exceeded += 1;
                }
                if sun >= 1000.0 {
                    ge1000 += 1;
                }
            }
            // Occupied hours without daylight fall short of every threshold.
            short += occupied_hours.saturating_sub(lit);
            Metrics {
                da300: da as f64 / occ,
                cda300: cda / occ,
                udi_fell_short: short as f64 / occ,
                udi_autonomous: auto as f64 / occ,
                udi_exceeded: exceeded as f64 / occ,
                hours_ge_1000: ge1000,
                direct_sun_hours: sun_hours,
            }
        })
        .collect()
}

/// Occupied hours among every `step`-th record of a weather file.
pub fn occupied_hours(epw: &Epw, occupancy: Occupancy, step: usize) -> usize {
    let step = step.max(1);
    epw.records
        .iter()
        .enumerate()
        .filter(|(i, r)| i % step == 0 && occupancy.contains(r.hour))
        .count()
}

/// The grid's summary.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// Fraction of sensors with DA300 >= 50%.
    pub sda300: f64,
    /// Fraction of sensors with more than 250 occupied hours of direct sun >= 1000 lx.
    pub ase1000_250h: f64,
    pub mean_da300: f64,
    pub mean_udi_autonomous: f64,
    /// Per sensor, percent.
    pub daylight_factor: Vec<f64>,
}

/// The daylight factor (percent) of every sensor under the CIE overcast sky (module docs).
pub fn daylight_factors(basis: &SensorBasis) -> Result<Vec<f64>> {
    let sky = Sky::new(SkyModel::Overcast, Sun::from_degrees(45.0, 180.0)?, 1000.0)?;
    let open = sky.horizontal_illuminance();
    let w = lambert_luminance(&sky, basis.degree)?;
    let mut e = vec![0.0; basis.sensors.len()];
    basis.sky_illuminance(&w, &mut e);
    Ok(e.into_iter().map(|x| 100.0 * x / open).collect())
}

/// Summarises the metrics of a grid.
pub fn summary(m: &[Metrics], daylight_factor: Vec<f64>) -> Summary {
    let n = m.len().max(1) as f64;
    Summary {
        sda300: m.iter().filter(|x| x.da300 >= 0.5).count() as f64 / n,
        ase1000_250h: m.iter().filter(|x| x.hours_ge_1000 > 250).count() as f64 / n,
        mean_da300: m.iter().map(|x| x.da300).sum::<f64>() / n,
        mean_udi_autonomous: m.iter().map(|x| x.udi_autonomous).sum::<f64>() / n,
        daylight_factor,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn occupancy_parses_and_counts_hour_ending_stamps() {
        let o = Occupancy::parse("8-18").unwrap();
        assert_eq!(o, Occupancy::default());
        assert!(!o.contains(8));
        assert!(o.contains(9) && o.contains(18));
        assert!(!o.contains(19));
        assert_eq!((1..=24).filter(|&h| o.contains(h)).count(), 10);
        for bad in ["", "8", "18-8", "8-25", "a-b", "8-8"] {
            assert!(Occupancy::parse(bad).is_err(), "{bad}");
        }
    }
}
