//! The sun's position from a place, a date and a local clock time, by NREL's Solar Position
//! Algorithm (Reda and Andreas 2004, ±0.0003°) as the `solar-positioning` crate implements it.
//!
//! Angles are degrees at this interface: altitude above the horizon (geometric, and apparent
//! with the standard refraction of 1013.25 hPa and 15 °C), azimuth clockwise from north. The
//! sky models take the geometric altitude (the sun's true direction). ΔT (TT − UT) is the
//! crate's estimate for the date. Below the horizon the altitude is simply negative: callers
//! turn the sun off ([`crate::sun::SunLight::for_sky`]) and the skies fade out.

use chrono::{DateTime, FixedOffset, NaiveDate, NaiveTime, TimeZone};
use solar_positioning::{Location, RefractionCorrection, SolarPositions, delta_t};

use crate::{Error, Result};

/// Where on Earth, and its clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Place {
    /// Degrees north, -90..90.
    pub latitude_deg: f64,
    /// Degrees east, -180..180.
    pub longitude_deg: f64,
    /// Hours the local clock is ahead of UTC, -14..14 (daylight saving included by the
    /// caller: the clock on the wall).
    pub utc_offset_h: f64,
    /// Metres above sea level.
    pub elevation_m: f64,
}

impl Place {
    /// A place at sea level; checks every field.
    pub fn new(latitude_deg: f64, longitude_deg: f64, utc_offset_h: f64) -> Result<Self> {
        let p = Self {
            latitude_deg,
            longitude_deg,
            utc_offset_h,
            elevation_m: 0.0,
        };
        p.check()?;
        Ok(p)
    }

    fn check(&self) -> Result<()> {
        let bad = |what: &str, v: f64, range: &str| {
            Err(Error::Setting(format!(
                "{what} {v} is invalid: it must be between {range}"
            )))
        };
        if !(self.latitude_deg.is_finite() && self.latitude_deg.abs() <= 90.0) {
            return bad("latitude", self.latitude_deg, "-90 and 90 degrees");
        }
        if !(self.longitude_deg.is_finite() && self.longitude_deg.abs() <= 180.0) {
            return bad("longitude", self.longitude_deg, "-180 and 180 degrees");
        }
        if !(self.utc_offset_h.is_finite() && self.utc_offset_h.abs() <= 14.0) {
            return bad("UTC offset", self.utc_offset_h, "-14 and 14 hours");
        }
        if !(self.elevation_m.is_finite() && (-500.0..=9000.0).contains(&self.elevation_m)) {
            return bad("elevation", self.elevation_m, "-500 and 9000 metres");
        }
        Ok(())
    }
}

/// The sun seen from a place at one moment (degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolarAngles {
    /// Topocentric altitude without refraction.
    pub altitude_deg: f64,
    /// With standard atmospheric refraction (what the eye sees).
    pub apparent_altitude_deg: f64,
    /// Clockwise from north, 0..360.
    pub azimuth_deg: f64,
}

/// Parses `YYYY-MM-DD`.
pub fn parse_date(s: &str) -> Result<NaiveDate> {
    NaiveDate::parse_from_str(s.trim(), "%Y-%m-%d").map_err(|e| {
        Error::Clock(format!(
            "date '{s}' is invalid ({e}): expected YYYY-MM-DD, e.g. 2026-06-21"
        ))
    })
}

/// Parses `HH:MM` or `HH:MM:SS` (24-hour clock).
pub fn parse_time(s: &str) -> Result<NaiveTime> {
    NaiveTime::parse_from_str(s.trim(), "%H:%M:%S")
        .or_else(|_| NaiveTime::parse_from_str(s.trim(), "%H:%M"))
        .map_err(|_| {
            Error::Clock(format!(
                "time '{s}' is invalid: expected HH:MM (24-hour clock), e.g. 14:30"
            ))
        })
}

/// The moment a local clock shows `date time` at `place`.
pub fn moment(place: &Place, date: NaiveDate, time: NaiveTime) -> Result<DateTime<FixedOffset>> {
    place.check()?;
    let offset = FixedOffset::east_opt((place.utc_offset_h * 3600.0).round() as i32)
        .ok_or_else(|| Error::Clock(format!("UTC offset {} h is invalid", place.utc_offset_h)))?;
    offset
        .from_local_datetime(&date.and_time(time))
        .single()
        .ok_or_else(|| Error::Clock(format!("local time {date} {time} does not exist")))
}

/// The sun's position at a moment, with SPA's own refraction parameters (hPa, °C) and ΔT
/// (seconds; `None`: the crate's estimate).
pub fn angles_with(
    place: &Place,
    at: &DateTime<FixedOffset>,
    pressure_hpa: f64,
    temperature_c: f64,
    delta_t_s: Option<f64>,
) -> Result<SolarAngles> {
    place.check()?;
    let fail = |e: solar_positioning::Error| Error::Clock(format!("solar position: {e}"));
    let dt = match delta_t_s {
        Some(d) => d,
        None => delta_t::estimate_from_date_like(at).map_err(fail)?,
    };
    let location = Location {
        latitude: place.latitude_deg,
        longitude: place.longitude_deg,
    };
    let spa = SolarPositions::new();
    let geometric = spa
        .at(at, location, place.elevation_m, dt, None)
        .map_err(fail)?;
    let refraction = RefractionCorrection::new(pressure_hpa, temperature_c).map_err(fail)?;
    let apparent = spa
        .at(at, location, place.elevation_m, dt, Some(refraction))
        .map_err(fail)?;
    Ok(SolarAngles {
        altitude_deg: geometric.elevation_angle(),
        apparent_altitude_deg: apparent.elevation_angle(),
        azimuth_deg: geometric.azimuth(),
    })
}

/// The sun's position when the local clock at `place` shows `date` (`YYYY-MM-DD`) `time`
/// (`HH:MM`): standard refraction (1013.25 hPa, 15 °C) for the apparent altitude.
pub fn sun_at(place: &Place, date: &str, time: &str) -> Result<SolarAngles> {
    let at = moment(place, parse_date(date)?, parse_time(time)?)?;
    angles_with(place, &at, 1013.25, 15.0, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The worked example of Reda and Andreas (2004), Table A4.1: Golden, Colorado,
    /// 2003-10-17 12:30:30 local (UTC-7), 1830.14 m, 820 hPa, 11 °C, ΔT = 67 s:
    /// topocentric zenith angle 50.11162°, azimuth 194.34024°.
    #[test]
    fn reproduces_the_spa_papers_worked_example() {
        let place = Place {
            latitude_deg: 39.742476,
            longitude_deg: -105.1786,
            utc_offset_h: -7.0,
            elevation_m: 1830.14,
        };
        let at = moment(
            &place,
            parse_date("2003-10-17").unwrap(),
            parse_time("12:30:30").unwrap(),
        )
        .unwrap();
        let a = angles_with(&place, &at, 820.0, 11.0, Some(67.0)).unwrap();
        assert!(
            (90.0 - a.apparent_altitude_deg - 50.11162).abs() < 1e-3,
            "{a:?}"
        );
        assert!((a.azimuth_deg - 194.34024).abs() < 1e-3, "{a:?}");
        // Refraction lifts the sun by about a minute of arc at 40 degrees.
        let lift = a.apparent_altitude_deg - a.altitude_deg;
        assert!((0.005..0.03).contains(&lift), "{lift}");
    }

    #[test]
    fn polar_day_and_night_leap_day_and_the_date_line() {
        // Midsummer midnight at 78° N (Longyearbyen, UTC+1 in winter time): the sun is up.
        let svalbard = Place::new(78.22, 15.65, 1.0).unwrap();
        assert!(
            sun_at(&svalbard, "2026-06-21", "00:30")
                .unwrap()
                .altitude_deg
                > 5.0
        );
        // Midwinter noon there: it is down.
        assert!(
            sun_at(&svalbard, "2026-12-21", "12:00")
                .unwrap()
                .altitude_deg
                < -5.0
        );
        // A leap day parses and gives a sensible noon sun (Rome, about 90 - 42 - 8 deg).
        let rome = Place::new(41.9, 12.5, 1.0).unwrap();
        let noon = sun_at(&rome, "2028-02-29", "12:15").unwrap();
        assert!((38.0..44.0).contains(&noon.altitude_deg), "{noon:?}");
        assert!((150.0..210.0).contains(&noon.azimuth_deg), "{noon:?}");
        assert!(sun_at(&rome, "2027-02-29", "12:00").is_err());
        // Either side of the date line (0.02° of longitude apart), the same instant gives nearly
        // the same sun.
        let west = Place::new(-17.0, 179.99, 12.0).unwrap();
        let east = Place::new(-17.0, -179.99, -12.0).unwrap();
        let (a, b) = (
            sun_at(&west, "2026-03-02", "10:00").unwrap(),
            sun_at(&east, "2026-03-01", "10:00").unwrap(),
        );
        assert!(
            (a.altitude_deg - b.altitude_deg).abs() < 0.03,
            "{a:?} {b:?}"
        );
        assert!((a.azimuth_deg - b.azimuth_deg).abs() < 0.03, "{a:?} {b:?}");
    }

    #[test]
    fn bad_places_dates_and_times_are_refused() {
        assert!(Place::new(91.0, 0.0, 0.0).is_err());
        assert!(Place::new(0.0, 181.0, 0.0).is_err());
        assert!(Place::new(0.0, 0.0, 15.0).is_err());
        assert!(Place::new(f64::NAN, 0.0, 0.0).is_err());
        let p = Place::new(0.0, 0.0, 0.0).unwrap();
        for (d, t) in [
            ("2026-13-01", "12:00"),
            ("2026-06-21", "25:00"),
            ("yesterday", "12:00"),
        ] {
            assert!(sun_at(&p, d, t).is_err(), "{d} {t}");
        }
    }
}
