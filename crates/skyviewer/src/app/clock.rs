//! The clock: place, date and time of day, and the sun they give; or a weather file's hours.

#[allow(unused_imports)]
use super::*;

/// The date, clock and place driving the sun.
#[derive(Clone, Debug, PartialEq)]
pub struct Clock {
    pub enabled: bool,
    pub latitude: f64,
    pub longitude: f64,
    pub utc_offset: f64,
    pub date: String,
    /// Minutes after local midnight.
    pub minutes: f64,
    pub playing: bool,
    /// Simulated minutes per second while playing.
    pub speed: f64,
}

impl Default for Clock {
    fn default() -> Self {
        // Mid-latitude summer: Vienna, 21 June, 10:00 (UTC+2).
        Self {
            enabled: false,
            latitude: 48.21,
            longitude: 16.37,
            utc_offset: 2.0,
            date: "2026-06-21".into(),
            minutes: 600.0,
            playing: false,
            speed: 60.0,
        }
    }
}

impl Clock {
    pub(super) fn time(&self) -> String {
        let m = self.minutes.rem_euclid(1440.0).floor() as u32;
        format!("{:02}:{:02}", m / 60, m % 60)
    }

    /// Sun (altitude, azimuth) in degrees.
    pub(super) fn sun(&self) -> Result<(f64, f64)> {
        let place = Place::new(self.latitude, self.longitude, self.utc_offset)?;
        let a = sun_at(&place, &self.date, &self.time())?;
        Ok((a.altitude_deg, a.azimuth_deg))
    }
}

/// A weather file open in the viewer: a day of the year and an hour pick the record whose sun
/// and Perez sky light the scene.
#[derive(Debug)]
pub struct Weather {
    pub epw: skycore::weather::Epw,
    pub path: PathBuf,
    pub enabled: bool,
    /// 1..=365 (366 in a leap-year file).
    pub day: u32,
    /// Hour-ending stamp, 1..=24.
    pub hour: u32,
    pub playing: bool,
    /// The annual metrics on a floor grid.
    pub study: super::study::Study,
}

impl Weather {
    pub fn open(path: &Path) -> Result<Self> {
        let epw = skycore::weather::Epw::open(path)?;
        Ok(Self {
            epw,
            path: path.to_path_buf(),
            enabled: true,
            day: 172,
            hour: 13,
            playing: false,
            study: Default::default(),
        })
    }

    /// Days in the file.
    pub fn days(&self) -> u32 {
        (self.epw.records.len() / 24).max(1) as u32
    }

    /// The record of the chosen day and hour.
    pub fn record(&self) -> Option<&skycore::weather::Record> {
        let i = (self.day.clamp(1, self.days()) as usize - 1) * 24
            + self.hour.clamp(1, 24) as usize
            - 1;
        self.epw.records.get(i)
    }

    /// The settings' weather hour and the sun (degrees) of the chosen record.
    pub fn hour_settings(&self) -> Result<(crate::settings::WeatherHour, f64, f64)> {
        let r = self
            .record()
            .context("the weather file has no record for that day")?;
        let sun = self.epw.sun(r)?;
        Ok((
            crate::settings::WeatherHour {
                path: self.path.clone(),
                month: r.month,
                day: r.day,
                hour: r.hour,
                input: r.perez_input(),
            },
            sun.altitude.to_degrees(),
            sun.azimuth.to_degrees(),
        ))
    }
}
