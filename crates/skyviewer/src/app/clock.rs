//! The clock: place, date and time of day, and the sun they give.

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
