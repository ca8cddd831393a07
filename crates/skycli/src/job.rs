//! Stage two of argument handling: raw flags into checked values (scene, camera, lighting,
//! shadings), shared by the scene commands.

use anyhow::{Context, Result, bail};
use chrono::Datelike;
use indicatif::{ProgressBar, ProgressStyle};
use skycore::material::Shading;
use skycore::pipeline::light::LightSpec;
use skycore::pipeline::light::Lighting;
use skycore::scene::{Camera, Scene, Tracer};
use skycore::sky::perez::{DEFAULT_DEW_POINT, PerezInput};
use skycore::sky::{Atmosphere, SkyModel, SkySpec, Sun, check_zenith_luminance};
use skycore::sun::SunLight;
use skycore::weather::Epw;
use std::path::Path;

use crate::args::{ClockArgs, LightArgs, MaterialOverride, ViewArgs};
use skycore::solar::{Place, SolarAngles, sun_at};

/// Loads a scene and builds its BVH.
pub fn load_scene(path: &Path, north_deg: f64) -> Result<(Scene, Tracer)> {
    let scene = Scene::load(path, north_deg)?;
    let tracer = Tracer::new(&scene)?;
    Ok((scene, tracer))
}

/// The camera the view flags name.
pub fn camera(view: &ViewArgs, scene: &Scene) -> Result<Camera> {
    match (&view.camera, &view.eye, &view.target) {
        (Some(name), _, _) => scene.camera(name).copied().with_context(|| {
            let names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
            format!(
                "scene '{}' has no camera '{name}' (it has: {})",
                scene.source,
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            )
        }),
        (None, Some(eye), Some(target)) => Ok(Camera::look_at(*eye, *target, view.fov)?),
        _ => match scene.cameras.first() {
            Some(c) => Ok(c.camera),
            None => bail!(
                "scene '{}' defines no camera: give --eye X,Y,Z --target X,Y,Z [--fov DEG]",
                scene.source
            ),
        },
    }
}

/// Sky, sun and degree from the light flags.
pub fn lighting(light: &LightArgs, degree: usize) -> Result<Lighting> {
    let spec = light_spec(light, degree)?;
    Ok(spec.lighting()?)
}

/// The checked lighting settings of the light flags.
pub fn light_spec(light: &LightArgs, degree: usize) -> Result<LightSpec> {
    if light.clock.lat.is_none() && light.epw.is_none() && light.clock.date.is_some() {
        bail!("--date needs a place: --lat and --lon (date YYYY-MM-DD), or --epw (date MM-DD)");
    }
    if light.clock.time.is_some() && light.clock.lat.is_none() {
        bail!("--time needs --lat, --lon and --date (with --epw, give --hour instead)");
    }
    let weather = match &light.epw {
        Some(path) => Some(epw_hour(light, path)?),
        None => None,
    };
    let (sky_name, spec) = match &light.sky {
        Some(s) => (s.text.as_str(), s.spec.clone()),
        None if weather.is_some() => ("perez", None),
        None => ("cie:12", Some(SkySpec::Model(SkyModel::Cie(12)))),
    };
    let perez = spec.is_none();
    let by_illuminance =
        light.direct_normal_illuminance.is_some() || light.diffuse_horizontal_illuminance.is_some();
    if !perez
        && (light.direct_normal.is_some()
            || light.diffuse_horizontal.is_some()
            || light.dew_point.is_some()
            || by_illuminance)
    {
        bail!(
            "--direct-normal, --diffuse-horizontal (or their -illuminance forms) and --dew-point drive the Perez sky: give --sky perez"
        );
    }
    let (alt, az) = match (&weather, light.sun_altitude, light.sun_azimuth) {
        (Some((_, sun)), _, _) => (sun.altitude.to_degrees(), sun.azimuth.to_degrees()),
        _ if light.clock.lat.is_some() => {
            let a = sun_of(&light.clock)?;
            (a.altitude_deg, a.azimuth_deg)
        }
        (None, Some(a), Some(z)) => (a, z),
        (None, None, None)
            if matches!(
                spec,
                Some(SkySpec::Model(SkyModel::Uniform) | SkySpec::Hdr(_))
            ) && light.sun_illuminance.is_none() =>
        {
            (45.0, 180.0)
        }
        _ => bail!(
            "--sun-altitude and --sun-azimuth (or --lat, --lon, --date, --time, or --epw with --date and --hour) are required for sky '{sky_name}' (its luminance or its sun depends on the sun's position)"
        ),
    };
    let sun = Sun::from_degrees(alt, az)?;
    let sky = if let Some(spec) = spec {
        spec
    } else {
        let input = match &weather {
            Some((input, _)) => *input,
            None if by_illuminance => {
                let (Some(dn), Some(dh)) = (
                    light.direct_normal_illuminance,
                    light.diffuse_horizontal_illuminance,
                ) else {
                    bail!(
                        "give both --direct-normal-illuminance and --diffuse-horizontal-illuminance"
                    );
                };
                let day = match (&light.clock.date, light.clock.lat) {
                    (Some(d), Some(_)) => skycore::solar::parse_date(d)?.ordinal() as f64,
                    _ => 172.0,
                };
                PerezInput::from_illuminance(
                    dn,
                    dh,
                    light.dew_point.unwrap_or(DEFAULT_DEW_POINT),
                    day,
                    (90.0 - alt.max(0.0)).to_radians(),
                )
                .context("--direct-normal-illuminance or --diffuse-horizontal-illuminance")?
            }
            None => {
                let (Some(dn), Some(dh)) = (light.direct_normal, light.diffuse_horizontal) else {
                    bail!(
                        "sky 'perez' needs --direct-normal W_M2 and --diffuse-horizontal W_M2 (or --epw FILE --date MM-DD --hour H)"
                    );
                };
                let day = match (&light.clock.date, light.clock.lat) {
                    (Some(d), Some(_)) => skycore::solar::parse_date(d)?.ordinal() as f64,
                    _ => 172.0,
                };
                PerezInput {
                    direct_normal: dn,
                    diffuse_horizontal: dh,
                    dew_point: light.dew_point.unwrap_or(DEFAULT_DEW_POINT),
                    day_of_year: day,
                }
            }
        };
        input
            .check()
            .context("--direct-normal, --diffuse-horizontal or --dew-point")?;
        SkySpec::Perez(input)
    };
    if let Some(e) = light.sun_illuminance {
        SunLight::with_illuminance(sun, e).with_context(|| format!("--sun-illuminance {e}"))?;
    }
    if let Some(lz) = light.zenith_luminance {
        check_zenith_luminance(lz).with_context(|| format!("--zenith-luminance {lz}"))?;
    }
    let atmosphere = Atmosphere {
        aod: light.aod,
        albedo: light.albedo,
        altitude: light.site_altitude,
        ozone: light.ozone,
    };
    atmosphere
        .check()
        .context("--aod, --albedo, --site-altitude or --ozone")?;
    Ok(LightSpec {
        sky,
        sun,
        direct_sun: !light.no_sun,
        zenith_luminance: light.zenith_luminance,
        sun_illuminance: light.sun_illuminance,
        atmosphere,
        sampling: light.spectral_samples,
        degree,
    })
}

/// One hour of a weather file (`--epw`, `--date MM-DD`, `--hour H`): its Perez input and its
/// sun at the middle of the hour.
pub fn epw_hour(light: &LightArgs, path: &Path) -> Result<(PerezInput, Sun)> {
    let (Some(date), Some(hour)) = (&light.clock.date, light.hour) else {
        bail!("--epw needs --date MM-DD and --hour H (the hour-ending stamp, 1..24)");
    };
    let (month, day) = parse_month_day(date)?;
    if !(1..=24).contains(&hour) {
        bail!("--hour {hour} is invalid: EPW hours are hour-ending stamps 1..24");
    }
    let epw = Epw::open(path)?;
    let r = epw.record(month, day, hour as u32)?;
    let sun = epw.sun(r)?;
    Ok((r.perez_input(), sun))
}

/// Parses `MM-DD`.
pub fn parse_month_day(s: &str) -> Result<(u32, u32)> {
    let bad = || anyhow::anyhow!("--date '{s}' is invalid: with --epw give MM-DD, e.g. 06-21");
    let (m, d) = s.trim().split_once('-').ok_or_else(bad)?;
    let (m, d): (u32, u32) = (m.parse().map_err(|_| bad())?, d.parse().map_err(|_| bad())?);
    if chrono::NaiveDate::from_ymd_opt(2024, m, d).is_none() {
        return Err(bad());
    }
    Ok((m, d))
}

/// The sun of a place and local time.
pub fn sun_of(c: &ClockArgs) -> Result<SolarAngles> {
    let (Some(lat), Some(lon), Some(date), Some(time)) = (c.lat, c.lon, &c.date, &c.time) else {
        bail!("give --lat, --lon, --date YYYY-MM-DD and --time HH:MM together");
    };
    let place = Place::new(lat, lon, c.utc_offset)?;
    Ok(sun_at(&place, date, time)?)
}

/// Shading per scene material, with `NAME=PRESET` overrides.
pub fn shadings(scene: &Scene, overrides: &[MaterialOverride]) -> Result<Vec<Shading>> {
    let mut out: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    for o in overrides {
        let i = scene.material_index(&o.name).with_context(|| {
            let names: Vec<&str> = scene.materials.iter().map(|m| m.name.as_str()).collect();
            format!(
                "--material '{}': scene has no material '{}' (it has: {})",
                o.text,
                o.name,
                names.join(", ")
            )
        })?;
        out[i] = o.shading.clone();
    }
    Ok(out)
}

/// A progress bar over `total` items (hidden when quiet or not a terminal).
pub fn progress(total: usize, quiet: bool, what: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {elapsed} (eta {eta})")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message(what.to_string());
    bar
}
