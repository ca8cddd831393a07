//! `skycli annual`: a climate-based study from a weather file (skycore::annual).

use anyhow::{Context, Result, bail};
use skycore::annual::{self, Hourly, Occupancy};
use skycore::io::skyb::write_atomic;
use skycore::pipeline::precompute::PrecomputeParams;
use skycore::pipeline::sensors::{GridSurfaces, Sensor, SensorBasis, floor_grid};
use skycore::scene::north_rotation;
use skycore::weather::Epw;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::args::{AnnualArgs, HourlyFormat, SensorMethod};
use crate::commands::{bands, image_io_check_parent, read_points, visibility};
use crate::job::load_scene;

pub fn run(a: AnnualArgs) -> Result<()> {
    // Every flag and input file first: bad ones fail before any tracing.
    let occupancy = Occupancy::parse(&a.occupied).context("--occupied")?;
    if !(1..=8760).contains(&a.hour_step) {
        bail!("--hour-step {} is invalid: between 1 and 8760", a.hour_step);
    }
    if a.method == SensorMethod::Basis {
        let mut p = PrecomputeParams::new(a.degree, bands(&a.visibility));
        p.visibility = visibility(&a.visibility);
        p.check(0)?;
    } else if !(4..=4096).contains(&a.samples) || !(1..=64).contains(&a.refine) {
        bail!(
            "--samples {} / --refine {} are invalid: polar cells 4..4096, refinement 1..64",
            a.samples,
            a.refine
        );
    }
    for out in [
        Some(&a.output),
        a.metrics.as_ref(),
        a.summary.as_ref(),
        a.write_points.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        image_io_check_parent(out)?;
    }
    if a.grid.is_some()
        && !(a.spacing.is_finite() && a.spacing > 0.0 && a.height.is_finite() && a.height >= 0.0)
    {
        bail!(
            "--spacing {} / --height {} are invalid: a positive spacing and a height of at least 0 m",
            a.spacing,
            a.height
        );
    }
    let t0 = Instant::now();
    let epw = Epw::open(&a.epw)?;
    let given = match &a.points {
        Some(p) => Some(read_points(p, a.north_deg)?),
        None => None,
    };
    let hours = annual::daylight_hours(&epw, a.hour_step)?;
    let occupied = annual::occupied_hours(&epw, occupancy, a.hour_step);
    let t_weather = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let (scene, tracer) = load_scene(&a.scene, a.north_deg)?;
    let offset = scene.ray_offset();
    let t_scene = t1.elapsed().as_secs_f64();
    let points = match (given, &a.grid) {
        (Some(p), _) => p,
        (None, Some(name)) => {
            let surfaces = if name.eq_ignore_ascii_case("all") {
                GridSurfaces::All
            } else {
                GridSurfaces::Material(scene.material_index(name).with_context(|| {
                    let names: Vec<&str> =
                        scene.materials.iter().map(|m| m.name.as_str()).collect();
                    format!(
                        "--grid '{name}': scene has no material '{name}' (it has: {}; or `all`)",
                        names.join(", ")
                    )
                })?)
            };
            let region = a.region;
            let g = floor_grid(
                &scene,
                &tracer,
                &surfaces,
                a.spacing,
                a.height,
                region,
                MAX_SENSORS,
            )
            .with_context(|| format!("--grid '{name}'"))?;
            if let Some(path) = &a.write_points {
                write(path, points_csv(&g, a.north_deg).as_bytes())?;
            }
            g
        }
        (None, None) => bail!("give --points PTS.csv or --grid MATERIAL"),
    };
    let t2 = Instant::now();
    let (hourly, basis, timing) = match a.method {
        SensorMethod::Basis => {
            let basis = SensorBasis::new(
                &tracer,
                offset,
                &points,
                a.degree,
                bands(&a.visibility),
                visibility(&a.visibility),
            )?;
            let t_basis = t2.elapsed().as_secs_f64();
            let (hourly, timing) = annual::run(&tracer, offset, &basis, &hours)?;
            (hourly, Some((basis, t_basis)), Some(timing))
        }
        SensorMethod::Reference => (
            annual::reference(&tracer, offset, &points, &hours, a.samples, a.refine)?,
            None,
            None,
        ),
    };
    let t_year = t2.elapsed().as_secs_f64();
    let t3 = Instant::now();
    let bytes = match a.format {
        HourlyFormat::Csv => hourly_csv(&hourly, &hours),
        HourlyFormat::Bin => hourly_bin(&hourly, &hours),
    };
    write_atomic(&a.output, &bytes)?;
    let metrics = annual::metrics(&hourly, &hours, occupancy, occupied);
    if let Some(path) = &a.metrics {
        write(path, metrics_csv(&metrics).as_bytes())?;
    }
    let df = match &basis {
        Some((b, _)) => Some(annual::daylight_factors(b)?),
        None => None,
    };
    if let Some(dir) = &a.maps {
        crate::plan::write_maps(dir, &points, a.spacing, &metrics, df.as_deref())?;
    }
    let summary = annual::summary(&metrics, df.clone().unwrap_or_default());
    if let Some(path) = &a.summary {
        let json = serde_json::json!({
            "epw": epw.source,
            "site": {
                "city": epw.location.city,
                "latitude_deg": epw.location.latitude_deg,
                "longitude_deg": epw.location.longitude_deg,
                "time_zone_h": epw.location.time_zone_h,
            },
            "method": format!("{:?}", a.method).to_lowercase(),
            "occupied": format!("{}-{}", occupancy.start, occupancy.end),
            "occupied_hours": occupied,
            "daylight_hours": hours.len(),
            "sensors": hourly.sensors,
            "sda300_50": summary.sda300,
            "ase1000_250h": summary.ase1000_250h,
            "mean_da300": summary.mean_da300,
            "mean_udi_autonomous": summary.mean_udi_autonomous,
            "daylight_factor_percent": df,
            "direct_sun_hours": metrics.iter().map(|m| m.direct_sun_hours).collect::<Vec<_>>(),
        });
        write(path, format!("{json:#}\n").as_bytes())?;
    }
    let t_write = t3.elapsed().as_secs_f64();
    println!(
        "annual: {} sensors x {} daylight hours ({} occupied hours, {}-{} local standard time): sDA300/50% {:.1}%, ASE1000,250h {:.1}%, mean DA300 {:.1}%, mean UDI 100-3000 {:.1}%{}",
        hourly.sensors,
        hours.len(),
        occupied,
        occupancy.start,
        occupancy.end,
        100.0 * summary.sda300,
        100.0 * summary.ase1000_250h,
        100.0 * summary.mean_da300,
        100.0 * summary.mean_udi_autonomous,
        df.as_ref()
            .map(|d| format!(
                ", mean daylight factor {:.2}%",
                d.iter().sum::<f64>() / d.len().max(1) as f64
            ))
            .unwrap_or_default()
    );
    if a.timings {
        eprintln!(
            "timings: weather + suns + skies {t_weather:.3} s, scene + BVH {t_scene:.3} s, sensors' basis {:.3} s, year {:.3} s (weights {:.3} s, sky dot products {:.3} s, sun rays {:.3} s), writing {t_write:.3} s",
            basis.as_ref().map_or(0.0, |(_, t)| *t),
            t_year - basis.as_ref().map_or(0.0, |(_, t)| *t),
            timing.map_or(0.0, |t| t.weights),
            timing.map_or(0.0, |t| t.sky),
            timing.map_or(0.0, |t| t.sun),
        );
    }
    Ok(())
}

/// Most sensors a study takes (a grid that would make more asks for a larger spacing).
const MAX_SENSORS: usize = 200_000;

/// Sensors as a points CSV in the model's frame (turned back from the scene's).
fn points_csv(sensors: &[Sensor], north_deg: f64) -> String {
    let back = north_rotation(north_deg).transpose().as_mat3();
    let mut s = String::from("x,y,z,nx,ny,nz\n");
    for x in sensors {
        let (p, n) = (back * x.pos, back * x.normal);
        writeln!(s, "{},{},{},{},{},{}", p.x, p.y, p.z, n.x, n.y, n.z)
            .expect("writing to a String");
    }
    s
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(write_atomic(path, bytes)?)
}

/// `month,day,hour,sensor,illuminance_lux,sky_lux,sun_lux`, lux to two decimals (hours
/// formatted in parallel, digits written directly: the text of a 4,000-sensor year is 17
/// million rows).
pub(crate) fn hourly_csv(h: &Hourly, hours: &[annual::Hour]) -> Vec<u8> {
    use rayon::prelude::*;
    let rows: Vec<Vec<u8>> = hours
        .par_iter()
        .enumerate()
        .map(|(i, stamp)| {
            let mut out = Vec::with_capacity(40 * h.sensors);
            let prefix = format!("{},{},{},", stamp.month, stamp.day, stamp.hour);
            for k in 0..h.sensors {
                let (sky, sun) = (
                    h.sky[i * h.sensors + k] as f64,
                    h.sun[i * h.sensors + k] as f64,
                );
                out.extend_from_slice(prefix.as_bytes());
                push_digits(&mut out, k as u64);
                out.push(b',');
                push_cents(&mut out, sky + sun);
                out.push(b',');
                push_cents(&mut out, sky);
                out.push(b',');
                push_cents(&mut out, sun);
                out.push(b'\n');
            }
            out
        })
        .collect();
    let header = b"month,day,hour,sensor,illuminance_lux,sky_lux,sun_lux\n";
    let mut s = Vec::with_capacity(header.len() + rows.iter().map(Vec::len).sum::<usize>());
    s.extend_from_slice(header);
    for r in rows {
        s.extend_from_slice(&r);
    }
    s
}

/// The compact hourly binary (little-endian): `b"SKYA"`, `u32` version 1, `u32` sensors `n`,
/// `u32` daylight hours `h`; then per hour `u8` month, `u8` day, `u8` hour-ending stamp, `u8` 0,
/// `n` `f32` sky illuminance (lux) and `n` `f32` sun illuminance (lux), sensors in input order.
pub(crate) fn hourly_bin(h: &Hourly, hours: &[annual::Hour]) -> Vec<u8> {
    let n = h.sensors;
    let mut out = Vec::with_capacity(16 + hours.len() * (4 + 8 * n));
    out.extend_from_slice(b"SKYA");
    out.extend_from_slice(&1u32.to_le_bytes());
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out.extend_from_slice(&(hours.len() as u32).to_le_bytes());
    for (i, stamp) in hours.iter().enumerate() {
        out.extend_from_slice(&[stamp.month as u8, stamp.day as u8, stamp.hour as u8, 0]);
        for v in &h.sky[i * n..(i + 1) * n] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in &h.sun[i * n..(i + 1) * n] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// The decimal digits of `v`.
fn push_digits(out: &mut Vec<u8>, mut v: u64) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend_from_slice(&buf[i..]);
}

/// A non-negative value to two decimals (negative and non-finite values write as 0.00).
fn push_cents(out: &mut Vec<u8>, v: f64) {
    let c = if v.is_finite() && v > 0.0 {
        (v * 100.0).round() as u64
    } else {
        0
    };
    push_digits(out, c / 100);
    out.push(b'.');
    out.push(b'0' + (c % 100 / 10) as u8);
    out.push(b'0' + (c % 10) as u8);
}

/// `sensor,da300,cda300,udi_fell_short,udi_autonomous,udi_exceeded,hours_ge_1000`.
fn metrics_csv(m: &[annual::Metrics]) -> String {
    let mut s = String::from(
        "sensor,da300,cda300,udi_fell_short,udi_autonomous,udi_exceeded,hours_ge_1000\n",
    );
    for (i, x) in m.iter().enumerate() {
        writeln!(
            s,
            "{i},{:.6},{:.6},{:.6},{:.6},{:.6},{}",
            x.da300, x.cda300, x.udi_fell_short, x.udi_autonomous, x.udi_exceeded, x.hours_ge_1000
        )
        .expect("writing to a String");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_write_as_format_does() {
        for v in [
            0.0, 0.004, 0.006, 1.0, 12.345, 299.999, 1234.5678, 98765.43, 1e7,
        ] {
            let mut out = Vec::new();
            push_cents(&mut out, v);
            let ours = String::from_utf8(out).unwrap();
            let theirs = format!("{v:.2}");
            let (a, b): (f64, f64) = (ours.parse().unwrap(), theirs.parse().unwrap());
            assert!((a - b).abs() <= 0.01 + 1e-9, "{v}: {ours} vs {theirs}");
        }
        let mut out = Vec::new();
        push_cents(&mut out, f64::NAN);
        push_digits(&mut out, 0);
        push_digits(&mut out, 907);
        assert_eq!(String::from_utf8(out).unwrap(), "0.000907");
    }
}
