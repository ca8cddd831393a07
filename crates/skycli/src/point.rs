//! `skycli point`: the method at one calculation point, against the brute-force reference.

use anyhow::{Context, Result, bail};
use glam::DVec3;
use skycore::basis::{BandLayout, basis_vector, sky_luminance};
use skycore::brdf::{Brdf, CookTorrance, GltfPbr};
use skycore::frame::LocalFrame;
use skycore::reference::{ReferenceParams, integrate};
use skycore::sky::{Sky, Sun};
use skycore::visibility::{MarchParams, from_predicate};
use skycore::weights::{Integrand, compute};
use std::time::Instant;

use crate::args::PointArgs;

fn parse_numbers(name: &str, s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|p| {
            let p = p.trim();
            p.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| format!("--{name} '{s}': '{p}' is not a finite number"))
        })
        .collect()
}

/// Parses `lambert:A`, `gltf:B,M,R`, `aluminium:SLOPE`.
fn parse_brdf(s: &str, wavelength: f64) -> Result<Brdf> {
    let (kind, params) = s
        .split_once(':')
        .with_context(|| format!("--brdf '{s}': expected KIND:PARAMS"))?;
    let p = parse_numbers("brdf", params)?;
    let brdf = match (kind, p.as_slice()) {
        ("lambert", [a]) => Brdf::lambert(*a)?,
        ("gltf", [b, m, r]) => Brdf::Gltf(GltfPbr::new(*b, *m, *r)?),
        ("aluminium" | "aluminum", [m]) => {
            Brdf::CookTorrance(CookTorrance::aluminium(wavelength, *m)?)
        }
        _ => bail!(
            "--brdf '{s}': expected lambert:ALBEDO, gltf:BASE,METALLIC,ROUGHNESS or aluminium:SLOPE"
        ),
    };
    Ok(brdf)
}

/// The checked job of `skycli point`.
struct Job {
    frame: LocalFrame,
    view: DVec3,
    sky: Sky,
    brdf: Brdf,
    degrees: Vec<usize>,
    grid: Option<usize>,
    layout: BandLayout,
    canyon: f64,
}

fn job(a: &PointArgs) -> Result<Job> {
    let normal = a.normal;
    let frame = LocalFrame::new(normal).with_context(|| format!("--normal {normal}"))?;
    let view = a.view.unwrap_or(normal);
    if view.length() == 0.0 {
        bail!("--view must not be the zero vector");
    }
    let model = a.sky;
    let sun = Sun::from_degrees(a.sun_altitude, a.sun_azimuth)?;
    let sky = match a.zenith_luminance {
        Some(lz) => Sky::new(model, sun, lz)?,
        None => Sky::with_default_scale(model, sun)?,
    };
    let brdf = parse_brdf(&a.brdf, a.wavelength)?;
    let degrees = a.degree.clone();
    if !(0.0..90.0).contains(&a.canyon_deg) {
        bail!("--canyon-deg {}: must be in [0, 90)", a.canyon_deg);
    }
    Ok(Job {
        frame,
        view,
        sky,
        brdf,
        degrees,
        grid: a.grid,
        layout: BandLayout::uniform(a.bands)?,
        canyon: a.canyon_deg.to_radians(),
    })
}

pub fn run(a: PointArgs) -> Result<()> {
    let job = job(&a)?;
    // Canyon: directions towards the normal's horizontal side, below the canyon elevation.
    let facing = DVec3::new(job.frame.z.x, 0.0, job.frame.z.z);
    let canyon = job.canyon;
    let visible = |d: DVec3| {
        let toward = facing.length() > 1e-9 && d.dot(facing) > 0.0;
        !(toward && d.y.asin() < canyon)
    };
    let (vis, calls) = from_predicate(job.frame.z, &job.layout, MarchParams::default(), visible);
    let it = Integrand::new(job.frame, job.view, &job.sky, &job.brdf);
    let t = Instant::now();
    let reference = integrate(&it, &vis, ReferenceParams::default())?;
    let t_ref = t.elapsed();
    println!(
        "sky {} (Lz {:.1} cd/m^2), {} bands, {calls} visibility tests",
        a.sky,
        job.sky.zenith_luminance(),
        job.layout.len()
    );
    println!(
        "reference: {reference:.4} cd/m^2 ({:.1} ms)",
        t_ref.as_secs_f64() * 1e3
    );
    println!(
        "{:>4} {:>5} {:>6} {:>14} {:>10} {:>11} {:>10}",
        "N", "M", "lobe Q", "cd/m^2", "rel err", "weights us", "basis us"
    );
    for &n in &job.degrees {
        let t = Instant::now();
        let w = compute(&it, n, job.grid)?;
        let tw = t.elapsed();
        let t = Instant::now();
        let b = basis_vector(&vis, n)?;
        let tb = t.elapsed();
        let i = sky_luminance(&w.values, &b);
        let err = if reference != 0.0 {
            (i - reference).abs() / reference.abs()
        } else {
            f64::NAN
        };
        let q = w
            .quadrature
            .lobe_q
            .map_or("-".to_string(), |q| q.to_string());
        println!(
            "{n:>4} {:>5} {q:>6} {i:>14.4} {err:>10.2e} {:>11.1} {:>10.1}",
            w.quadrature.m,
            tw.as_secs_f64() * 1e6,
            tb.as_secs_f64() * 1e6
        );
    }
    Ok(())
}
