//! Stage two of argument handling: raw flags into checked values (scene, camera, lighting,
//! shadings), shared by the scene commands.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use skycore::material::Shading;
use skycore::pipeline::light::LightSpec;
use skycore::pipeline::light::Lighting;
use skycore::scene::{Camera, Scene, Tracer};
use skycore::sky::{Atmosphere, SkyModel, SkySpec, Sun, check_zenith_luminance};
use skycore::spectrum::SamplingMode;
use skycore::sun::SunLight;
use std::path::Path;

use crate::args::{ClockArgs, LightArgs, ViewArgs};
use crate::point::parse_vec3;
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
        (None, Some(eye), Some(target)) => Ok(Camera::look_at(
            parse_vec3("eye", eye)?,
            parse_vec3("target", target)?,
            view.fov,
        )?),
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
    let sky = SkySpec::parse(&light.sky)?;
    let sun_free = matches!(sky, SkySpec::Model(SkyModel::Uniform) | SkySpec::Hdr(_));
    let (alt, az) = match (light.sun_altitude, light.sun_azimuth) {
        _ if light.clock.lat.is_some() => {
            let a = sun_of(&light.clock)?;
            (a.altitude_deg, a.azimuth_deg)
        }
        (Some(a), Some(z)) => (a, z),
        (None, None) if sun_free && light.sun_illuminance.is_none() => (45.0, 180.0),
        _ => bail!(
            "--sun-altitude and --sun-azimuth (or --lat, --lon, --date, --time) are required for sky '{}' (its luminance or its sun depends on the sun's position)",
            light.sky
        ),
    };
    let sun = Sun::from_degrees(alt, az)?;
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
        sampling: SamplingMode::parse(&light.spectral_samples).context("--spectral-samples")?,
        degree,
    })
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
pub fn shadings(scene: &Scene, overrides: &[String]) -> Result<Vec<Shading>> {
    let mut out: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    for o in overrides {
        let (name, preset) = o
            .split_once('=')
            .with_context(|| format!("--material '{o}': expected NAME=PRESET"))?;
        let i = scene.material_index(name.trim()).with_context(|| {
            let names: Vec<&str> = scene.materials.iter().map(|m| m.name.as_str()).collect();
            format!(
                "--material '{o}': scene has no material '{name}' (it has: {})",
                names.join(", ")
            )
        })?;
        out[i] =
            Shading::parse_preset(preset.trim()).with_context(|| format!("--material '{o}'"))?;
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
