//! What the sliders set, turned into the library's lighting and shadings exactly as
//! `skycli render` turns its flags into them, and back into that command line: an export
//! from the viewer equals `skycli render` with [`Settings::render_args`].

use anyhow::Result;
use skycore::display::{FalseColor, auto_exposure};
use skycore::image::Image;
use skycore::material::Shading;
use skycore::pipeline::light::LightSpec;
use skycore::pipeline::light::Lighting;
use skycore::scene::Scene;
use skycore::sky::{Atmosphere, PerezInput, SkyModel, SkySpec, Sun};
use skycore::spectrum::SamplingMode;

/// How the picture is shown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exposure {
    /// Mean surface luminance at 18% grey ([`auto_exposure`]).
    Auto,
    /// Fixed EV100.
    Ev100(f64),
}

/// Tone-mapped picture or false-colour luminance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Presentation {
    Picture(Exposure),
    /// `None`: whole decades around the image ([`FalseColor::auto`]).
    FalseColor(Option<FalseColor>),
}

impl Presentation {
    /// EV100 of a picture (`None` in false colour).
    pub fn ev100(&self, img: &Image) -> Option<f64> {
        match *self {
            Presentation::Picture(Exposure::Auto) => Some(auto_exposure(img)),
            Presentation::Picture(Exposure::Ev100(ev)) => Some(ev),
            Presentation::FalseColor(_) => None,
        }
    }

    /// The false-colour scale of a picture (`None` when tone mapped).
    pub fn false_color(&self, img: &Image) -> Option<FalseColor> {
        match *self {
            Presentation::FalseColor(Some(f)) => Some(f),
            Presentation::FalseColor(None) => Some(FalseColor::auto(img)),
            Presentation::Picture(_) => None,
        }
    }
}

/// One hour of a weather file driving the sky (the Perez sky of its irradiances) and the sun.
#[derive(Clone, Debug, PartialEq)]
pub struct WeatherHour {
    /// The file, for the equivalent `skycli render --epw FILE --date MM-DD --hour H`.
    pub path: std::path::PathBuf,
    pub month: u32,
    pub day: u32,
    /// Hour-ending stamp, 1..=24.
    pub hour: u32,
    pub input: PerezInput,
}

/// Bounces a view applies by default (Radiance's common annual-daylight `-ab 2` is 1 here;
/// two reflections are what most interiors need, docs/bounce.md).
pub const DEFAULT_BOUNCES: usize = 2;
/// Most bounces the viewer prepares and offers.
pub const MAX_VIEW_BOUNCES: usize = 4;

/// Everything that decides one frame besides the stored basis.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub sky: SkyModel,
    /// A weather file's hour instead of `sky` (its sun is in the sun angles).
    pub weather: Option<WeatherHour>,
    /// Degrees above the horizon.
    pub sun_altitude_deg: f64,
    /// Degrees clockwise from north.
    pub sun_azimuth_deg: f64,
    /// Direct sun on (where the sky has a sun disc and the sun is up).
    pub direct_sun: bool,
    /// Zenith luminance in cd/m^2 (`None`: [`skycore::sky::default_zenith_luminance`]).
    pub zenith_luminance: Option<f64>,
    /// Direct normal illuminance of the sun in lux (`None`: [`skycore::sun`]'s clear
    /// atmosphere).
    pub sun_illuminance: Option<f64>,
    /// Degree n used to relight (1..=N of the basis).
    pub degree: usize,
    pub view: Presentation,
    /// Per scene material: `None` keeps the scene's own, else a preset.
    pub materials: Vec<Option<Shading>>,
    /// Parameters of the physical sky.
    pub atmosphere: Atmosphere,
    /// Wavelength sampling.
    pub sampling: SamplingMode,
    /// Diffuse reflections added (at most what the view's basis prepared; 0: direct only).
    pub bounces: usize,
}

impl Settings {
    /// Defaults for a scene whose basis has degree `n`: CIE clear sky, a 40 deg sun in the
    /// south-west, the scene's materials, automatic exposure.
    pub fn new(scene: &Scene, n: usize) -> Self {
        Self::for_materials(scene.materials.len(), n)
    }

    /// [`Settings::new`] for `materials` scene materials.
    pub fn for_materials(materials: usize, n: usize) -> Self {
        Self {
            sky: SkyModel::Cie(12),
            weather: None,
            sun_altitude_deg: 40.0,
            sun_azimuth_deg: 225.0,
            direct_sun: true,
            zenith_luminance: None,
            sun_illuminance: None,
            degree: n,
            view: Presentation::Picture(Exposure::Auto),
            materials: vec![None; materials],
            atmosphere: Atmosphere::default(),
            sampling: SamplingMode::default(),
            bounces: DEFAULT_BOUNCES,
        }
    }

    /// The sky, sun and degree, as `skycli render` makes them from the same flags.
    pub fn lighting(&self) -> Result<Lighting> {
        let spec = LightSpec {
            sky: match &self.weather {
                Some(w) => SkySpec::Perez(w.input),
                None => SkySpec::Model(self.sky),
            },
            sun: Sun::from_degrees(self.sun_altitude_deg, self.sun_azimuth_deg)?,
            direct_sun: self.direct_sun,
            zenith_luminance: self.zenith_luminance,
            sun_illuminance: self.sun_illuminance,
            atmosphere: self.atmosphere,
            sampling: self.sampling,
            degree: self.degree,
        };
        Ok(spec.lighting()?)
    }

    /// Shading of every scene material.
    pub fn shadings(&self, scene: &Scene) -> Vec<Shading> {
        scene
            .materials
            .iter()
            .zip(&self.materials)
            .map(|(m, o)| o.clone().unwrap_or_else(|| Shading::from_material(m)))
            .collect()
    }

    /// EV100 of a picture (`None` in false colour).
    pub fn ev100(&self, img: &Image) -> Option<f64> {
        self.view.ev100(img)
    }

    /// The false-colour scale of a picture (`None` when tone mapped).
    pub fn false_color(&self, img: &Image) -> Option<FalseColor> {
        self.view.false_color(img)
    }

    /// The `skycli render` arguments (after `skycli render BASIS`) that give the same image.
    pub fn render_args(&self, scene: &Scene) -> Vec<String> {
        let mut a = match &self.weather {
            Some(w) => vec![
                "--epw".to_string(),
                w.path.display().to_string(),
                "--date".into(),
                format!("{:02}-{:02}", w.month, w.day),
                "--hour".into(),
                w.hour.to_string(),
            ],
            None => vec![
                "--sky".to_string(),
                self.sky.to_string(),
                "--sun-altitude".into(),
                format!("{}", self.sun_altitude_deg),
                "--sun-azimuth".into(),
                format!("{}", self.sun_azimuth_deg),
            ],
        };
        a.push("--degree".into());
        a.push(self.degree.to_string());
        a.push("--bounces".into());
        a.push(self.bounces.to_string());
        if !self.direct_sun {
            a.push("--no-sun".into());
        }
        if let Some(lz) = self.zenith_luminance {
            a.push("--zenith-luminance".into());
            a.push(format!("{lz}"));
        }
        if let (true, Some(e)) = (self.direct_sun, self.sun_illuminance) {
            a.push("--sun-illuminance".into());
            a.push(format!("{e}"));
        }
        let at = self.atmosphere;
        if self.sky == SkyModel::Physical && self.weather.is_none() {
            for (flag, v) in [
                ("--aod", at.aod),
                ("--albedo", at.albedo),
                ("--site-altitude", at.altitude),
                ("--ozone", at.ozone),
            ] {
                a.push(flag.into());
                a.push(format!("{v}"));
            }
        } else if at.albedo != skycore::sky::DEFAULT_GROUND_ALBEDO {
            a.push("--albedo".into());
            a.push(format!("{}", at.albedo));
        }
        if self.sampling != SamplingMode::default() {
            a.push("--spectral-samples".into());
            a.push(self.sampling.to_string());
        }
        match self.view {
            Presentation::Picture(Exposure::Auto) => {}
            Presentation::Picture(Exposure::Ev100(ev)) => {
                a.push("--exposure".into());
                a.push(format!("{ev}"));
            }
            Presentation::FalseColor(None) => {
                a.push("--false-color".into());
                a.push("auto".into());
            }
            Presentation::FalseColor(Some(f)) => {
                a.push("--false-color".into());
                a.push(format!("{}:{}", f.min, f.max));
            }
        }
        for (m, o) in scene.materials.iter().zip(&self.materials) {
            if let Some(p) = o.as_ref().and_then(Shading::preset) {
                a.push("--material".into());
                a.push(format!("{}={p}", m.name));
            }
        }
        a
    }
}
