//! Weather files in EnergyPlus format (EPW): the site and the hourly irradiance a
//! climate-based study needs.
//!
//! Layout (EnergyPlus "Auxiliary Programs", weather file format): eight header lines, the
//! first `LOCATION,city,state,country,source,WMO,latitude,longitude,time zone,elevation` and
//! the last `DATA PERIODS,...,start M/D,end M/D`; then one line per hour with 35 fields, of
//! which this reader uses (0-based)
//!
//! | field | what | missing |
//! |---|---|---|
//! | 0..3 | year, month, day, hour (1..=24) | — |
//! | 7 | dew point, °C | 99.9 |
//! | 13, 14, 15 | global horizontal, direct normal, diffuse horizontal irradiance, W/m^2 | 9999 |
//! | 16, 17, 18 | the same as illuminance, lux | 999999 |
//! | 19 | zenith luminance, cd/m^2 | 9999 |
//!
//! **Time stamps end the hour**: hour `h` covers `(h - 1, h]` local *standard* time (the
//! header's time zone, no daylight saving), and its irradiances are that hour's means; the sun
//! of a record is taken at the middle of its hour, `h - 0.5` ([`Epw::sun`]).
//!
//! **Irradiance time offset**: files made from reanalysis data (Weather Analytics' ERA files,
//! such as the bundled one) state in a comment line `Irradiance Time Offset (h): X`, the stamp
//! minus the true time of the irradiance. The sun is then taken at `h - 0.5 - X`. For the
//! bundled file (`X = -0.8239`) that is what the data say: with the offset no hour of direct
//! normal irradiance above 20 W/m^2 has its sun below the horizon; without it, 90 do.
//!
//! Checks: every field used must parse and lie in its physical range; records must follow one
//! another hour by hour; the file must run to the end of its data period. Irradiances a little
//! below zero (down to -20 W/m^2, sensor offsets at night) read as 0. Every error names the
//! file and the line.

use std::path::Path;

use crate::sky::Sun;
use crate::sky::perez::{DEFAULT_DEW_POINT, PerezInput};
use crate::solar::{Place, angles_with, moment};
use crate::{Error, Result};
use chrono::{Datelike, NaiveDate, NaiveTime};

/// The site of a weather file.
#[derive(Clone, Debug, PartialEq)]
pub struct Location {
    pub city: String,
    /// Degrees north.
    pub latitude_deg: f64,
    /// Degrees east.
    pub longitude_deg: f64,
    /// Hours of local standard time ahead of UTC.
    pub time_zone_h: f64,
    /// Metres above sea level.
    pub elevation_m: f64,
}

/// One hour of a weather file.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// 1-based line in the file.
    pub line: usize,
    pub year: i32,
    pub month: u32,
    pub day: u32,
    /// Hour-ending stamp, 1..=24.
    pub hour: u32,
    /// °C (`None`: missing).
    pub dew_point: Option<f64>,
    /// W/m^2.
    pub global_horizontal: f64,
    /// W/m^2.
    pub direct_normal: f64,
    /// W/m^2.
    pub diffuse_horizontal: f64,
    /// Lux (`None`: missing).
    pub global_illuminance: Option<f64>,
    pub direct_illuminance: Option<f64>,
    pub diffuse_illuminance: Option<f64>,
    /// cd/m^2 (`None`: missing).
    pub zenith_luminance: Option<f64>,
}

/// A weather file.
#[derive(Clone, Debug, PartialEq)]
pub struct Epw {
    /// Where it was read from (for messages).
    pub source: String,
    pub location: Location,
    /// Hours the irradiance stamps run ahead of the true time (module docs; 0 if the file
    /// states none).
    pub time_offset_h: f64,
    pub records: Vec<Record>,
}

impl Epw {
    /// Reads and checks a file.
    pub fn open(path: &Path) -> Result<Self> {
        let source = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| Error::Weather {
            path: source.clone(),
            line: None,
            reason: format!("cannot be read ({e})"),
        })?;
        let text = String::from_utf8_lossy(&bytes);
        Self::parse(&text, &source)
    }

    /// Parses and checks the text of a file; `source` names it in errors.
    pub fn parse(text: &str, source: &str) -> Result<Self> {
        let fail = |line: Option<usize>, reason: String| Error::Weather {
            path: source.to_string(),
            line,
            reason,
        };
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let Some((_, first)) = lines.next() else {
            return Err(fail(None, "is empty".into()));
        };
        let location = parse_location(first).map_err(|r| fail(Some(1), r))?;
        // Header up to and including DATA PERIODS.
        let mut period_end = None;
        let mut header_done = false;
        let mut time_offset_h = 0.0;
        for (n, l) in lines.by_ref() {
            if l.starts_with("COMMENTS")
                && let Some((_, v)) = l.split_once("Irradiance Time Offset (h):")
            {
                time_offset_h = v
                    .trim()
                    .trim_matches(|c: char| c == ',' || c == '"')
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite() && x.abs() <= 12.0)
                    .ok_or_else(|| {
                        fail(
                            Some(n),
                            format!(
                                "irradiance time offset '{}' is not a number of hours (-12..12)",
                                v.trim()
                            ),
                        )
                    })?;
            }
            if l.starts_with("DATA PERIODS") {
                period_end = Some(parse_period_end(l).map_err(|r| fail(Some(n), r))?);
                header_done = true;
                break;
            }
            if n > 20 {
                break;
            }
        }
        if !header_done {
            return Err(fail(
                None,
                "has no DATA PERIODS header line: not an EPW file, or its header is truncated"
                    .into(),
            ));
        }
        let mut records: Vec<Record> = Vec::with_capacity(8784);
        for (n, l) in lines {
            if l.trim().is_empty() {
                continue;
            }
            let r = parse_record(l, n).map_err(|r| fail(Some(n), r))?;
            if let Some(prev) = records.last()
                && !follows(prev, &r)
            {
                return Err(fail(
                    Some(n),
                    format!(
                        "{}/{} hour {} does not follow {}/{} hour {} of line {} (records must be consecutive hours)",
                        r.month, r.day, r.hour, prev.month, prev.day, prev.hour, prev.line
                    ),
                ));
            }
            records.push(r);
        }
        let Some(last) = records.last() else {
            return Err(fail(None, "has no hourly records after its header".into()));
        };
        if let Some((m, d)) = period_end
            && (last.month, last.day, last.hour) != (m, d, 24)
        {
            return Err(fail(
                Some(last.line),
                format!(
                    "is truncated: its data period ends {m}/{d} hour 24 but the last record is {}/{} hour {}",
                    last.month, last.day, last.hour
                ),
            ));
        }
        Ok(Self {
            source: source.to_string(),
            location,
            time_offset_h,
            records,
        })
    }

    /// The sun of record `r` at the middle of its hour, `hour - 0.5 - time_offset_h` local
    /// standard time at the file's site (geometric altitude, NREL SPA).
    pub fn sun(&self, r: &Record) -> Result<Sun> {
        r.sun_at(&self.place()?, self.time_offset_h)
    }

    /// The site as a [`Place`] whose clock is local standard time.
    pub fn place(&self) -> Result<Place> {
        let mut p = Place::new(
            self.location.latitude_deg,
            self.location.longitude_deg,
            self.location.time_zone_h,
        )?;
        p.elevation_m = self.location.elevation_m.clamp(-500.0, 9000.0);
        Ok(p)
    }

    /// The record of `month`/`day`, hour-ending `hour`.
    pub fn record(&self, month: u32, day: u32, hour: u32) -> Result<&Record> {
        self.records
            .iter()
            .find(|r| (r.month, r.day, r.hour) == (month, day, hour))
            .ok_or_else(|| Error::Weather {
                path: self.source.clone(),
                line: None,
                reason: format!("has no record for {month:02}-{day:02} hour {hour} (hour-ending stamps run 1..24)"),
            })
    }
}

impl Record {
    /// The date of the record (its own year).
    pub fn date(&self) -> Option<NaiveDate> {
        NaiveDate::from_ymd_opt(self.year, self.month, self.day)
    }

    /// Day of the year, 1..=366.
    pub fn day_of_year(&self) -> f64 {
        self.date().map_or(1.0, |d| d.ordinal() as f64)
    }

    /// The sun at the middle of the record's hour less `offset_h`, `hour - 0.5 - offset_h`
    /// local standard time at `place` (geometric altitude, NREL SPA).
    pub fn sun_at(&self, place: &Place, offset_h: f64) -> Result<Sun> {
        let date = self.date().ok_or_else(|| {
            Error::Clock(format!(
                "line {}: {}-{}-{} is not a date",
                self.line, self.year, self.month, self.day
            ))
        })?;
        let midnight = moment(place, date, NaiveTime::MIN)?;
        let seconds = ((self.hour as f64 - 0.5 - offset_h) * 3600.0).round() as i64;
        let at = midnight + chrono::Duration::seconds(seconds);
        let a = angles_with(place, &at, 1013.25, 15.0, None)?;
        Sun::from_degrees(a.altitude_deg, a.azimuth_deg)
    }

    /// The Perez sky's input of this hour (the default dew point where it is missing).
    pub fn perez_input(&self) -> PerezInput {
        PerezInput {
            direct_normal: self.direct_normal,
            diffuse_horizontal: self.diffuse_horizontal,
            dew_point: self.dew_point.unwrap_or(DEFAULT_DEW_POINT),
            day_of_year: self.day_of_year(),
        }
    }
}

fn parse_location(l: &str) -> std::result::Result<Location, String> {
    let f: Vec<&str> = l.split(',').map(str::trim).collect();
    if f.first() != Some(&"LOCATION") {
        return Err("the first line must be the LOCATION header: not an EPW file".into());
    }
    if f.len() < 10 {
        return Err(format!(
            "LOCATION has {} fields, expected 10 (city, state, country, source, WMO, latitude, longitude, time zone, elevation)",
            f.len()
        ));
    }
    let num = |i: usize, what: &str, lo: f64, hi: f64| -> std::result::Result<f64, String> {
        let v: f64 = f[i]
            .parse()
            .map_err(|_| format!("LOCATION {what} '{}' is not a number", f[i]))?;
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err(format!("LOCATION {what} {v} is outside {lo}..{hi}"));
        }
        Ok(v)
    };
    Ok(Location {
        city: f[1].to_string(),
        latitude_deg: num(6, "latitude", -90.0, 90.0)?,
        longitude_deg: num(7, "longitude", -180.0, 180.0)?,
        time_zone_h: num(8, "time zone", -12.0, 14.0)?,
        elevation_m: num(9, "elevation", -1000.0, 9000.0)?,
    })
}

/// The end `M/D` of the first data period.
fn parse_period_end(l: &str) -> std::result::Result<(u32, u32), String> {
    let f: Vec<&str> = l.split(',').map(str::trim).collect();
    let end = f.get(6).ok_or("DATA PERIODS has no end date")?;
    let (m, d) = end
        .split_once('/')
        .ok_or_else(|| format!("DATA PERIODS end '{end}' is not M/D"))?;
    let m: u32 = m
        .trim()
        .parse()
        .map_err(|_| format!("DATA PERIODS end '{end}' is not M/D"))?;
    let d: u32 = d
        .trim()
        .parse()
        .map_err(|_| format!("DATA PERIODS end '{end}' is not M/D"))?;
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) {
        return Err(format!("DATA PERIODS end '{end}' is not a date"));
    }
    Ok((m, d))
}

/// Days in `month` (February 29 allowed: TMY files mix years).
fn days_in(month: u32) -> u32 {
    [31, 29, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31][month as usize - 1]
}

fn parse_record(l: &str, line: usize) -> std::result::Result<Record, String> {
    let f: Vec<&str> = l.split(',').map(str::trim).collect();
    if f.len() < 20 {
        return Err(format!(
            "has {} fields, expected 35 (the line is truncated or not an hourly record)",
            f.len()
        ));
    }
    let int = |i: usize, what: &str, lo: i64, hi: i64| -> std::result::Result<i64, String> {
        let v: i64 = f[i]
            .parse()
            .map_err(|_| format!("{what} '{}' (field {}) is not an integer", f[i], i + 1))?;
        if !(lo..=hi).contains(&v) {
            return Err(format!(
                "{what} {v} (field {}) is outside {lo}..{hi}",
                i + 1
            ));
        }
        Ok(v)
    };
    let real = |i: usize, what: &str| -> std::result::Result<f64, String> {
        let v: f64 = f[i]
            .parse()
            .map_err(|_| format!("{what} '{}' (field {}) is not a number", f[i], i + 1))?;
        if !v.is_finite() {
            return Err(format!("{what} {v} (field {}) is not finite", i + 1));
        }
        Ok(v)
    };
    let year = int(0, "year", 1800, 2200)? as i32;
    let month = int(1, "month", 1, 12)? as u32;
    let day = int(2, "day", 1, 31)? as u32;
    if day > days_in(month) {
        return Err(format!("{month}/{day} is not a date"));
    }
    let hour = int(3, "hour", 1, 24)? as u32;
    let dew = real(7, "dew point")?;
    let dew_point = if dew >= 99.9 {
        None
    } else if (-90.0..=70.0).contains(&dew) {
        Some(dew)
    } else {
        return Err(format!("dew point {dew} °C (field 8) is outside -90..70"));
    };
    let irradiance = |i: usize, what: &str| -> std::result::Result<f64, String> {
        let v = real(i, what)?;
        if v >= 9999.0 {
            return Err(format!(
                "{what} (field {}) is missing (9999): a study needs every hour's irradiance",
                i + 1
            ));
        }
        if !(-20.0..=1400.0).contains(&v) {
            return Err(format!(
                "{what} {v} W/m^2 (field {}) is outside -20..1400",
                i + 1
            ));
        }
        Ok(v.max(0.0))
    };
    let optional =
        |i: usize, what: &str, missing: f64| -> std::result::Result<Option<f64>, String> {
            let v = real(i, what)?;
            if v >= missing {
                Ok(None)
            } else if v < -20.0 {
                Err(format!("{what} {v} (field {}) is negative", i + 1))
            } else {
                Ok(Some(v.max(0.0)))
            }
        };
    Ok(Record {
        line,
        year,
        month,
        day,
        hour,
        dew_point,
        global_horizontal: irradiance(13, "global horizontal irradiance")?,
        direct_normal: irradiance(14, "direct normal irradiance")?,
        diffuse_horizontal: irradiance(15, "diffuse horizontal irradiance")?,
        global_illuminance: optional(16, "global horizontal illuminance", 999_999.0)?,
        direct_illuminance: optional(17, "direct normal illuminance", 999_999.0)?,
        diffuse_illuminance: optional(18, "diffuse horizontal illuminance", 999_999.0)?,
        zenith_luminance: optional(19, "zenith luminance", 9999.0)?,
    })
}

/// Whether `next` is the hour after `prev` (a new year after 12/31 is not: one year a file).
fn follows(prev: &Record, next: &Record) -> bool {
    if prev.hour < 24 {
        return (next.month, next.day, next.hour) == (prev.month, prev.day, prev.hour + 1);
    }
    if next.hour != 1 {
        return false;
    }
    // February 28 may be followed by 29 or by March 1.
    let (m, d) = (prev.month, prev.day);
    let same_month = next.month == m && next.day == d + 1;
    let next_month =
        next.day == 1 && next.month == m + 1 && (d == days_in(m) || (m == 2 && d == 28));
    same_month || next_month
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "LOCATION,Here,-,XX,src,000,45.0,8.0,1,250\nDESIGN CONDITIONS,0\nTYPICAL/EXTREME PERIODS,0\nGROUND TEMPERATURES,0\nHOLIDAYS/DAYLIGHT SAVING,No,0,0,0\nCOMMENTS 1,x\nCOMMENTS 2,y\nDATA PERIODS,1,1,Data,Sunday, 1/ 1,1/ 1\n";

    fn row(day: u32, hour: u32, dni: &str) -> String {
        format!(
            "2018,1,{day},{hour},0,flags,2.0,1.2,94,99870,9999,9999,283,100,{dni},50,999999,999999,999999,9999,257,0.7,99,99,9999,99999,9,999999999,999,0.999,999,99,999,999,99\n"
        )
    }

    fn day(hours: u32) -> String {
        let mut s = HEADER.to_string();
        for h in 1..=hours {
            s += &row(1, h, "300");
        }
        s
    }

    #[test]
    fn reads_a_day() {
        let e = Epw::parse(&day(24), "t.epw").unwrap();
        assert_eq!(e.records.len(), 24);
        assert_eq!(e.location.latitude_deg, 45.0);
        assert_eq!(e.location.time_zone_h, 1.0);
        let r = e.record(1, 1, 13).unwrap();
        assert_eq!((r.direct_normal, r.diffuse_horizontal), (300.0, 50.0));
        assert_eq!(r.direct_illuminance, None);
        assert_eq!(r.dew_point, Some(1.2));
        assert_eq!(r.line, 9 + 12);
    }

    #[test]
    fn the_sun_is_at_the_middle_of_the_hour() {
        // Hour 13 covers 12:00-13:00 standard time: the sun at 12:30, past solar noon at
        // 8° E in zone +1 (solar noon near 12:30 - 0:32 + equation of time), so west of south.
        let e = Epw::parse(&day(24), "t.epw").unwrap();
        let place = e.place().unwrap();
        assert_eq!(e.time_offset_h, 0.0);
        let r13 = e.sun(e.record(1, 1, 13).unwrap()).unwrap();
        let r12 = e.sun(e.record(1, 1, 12).unwrap()).unwrap();
        let spa = crate::solar::sun_at(&place, "2018-01-01", "12:30").unwrap();
        assert!((r13.altitude.to_degrees() - spa.altitude_deg).abs() < 1e-9);
        assert!((r13.azimuth.to_degrees() - spa.azimuth_deg).abs() < 1e-9);
        assert!(r12.azimuth < r13.azimuth);
        // A stated offset moves the sun: -0.5 h puts hour 13 at 13:00.
        let shifted = HEADER.replace("COMMENTS 2,y", "COMMENTS 2,Irradiance Time Offset (h):-0.5");
        let mut s = shifted;
        for h in 1..=24 {
            s += &row(1, h, "300");
        }
        let e = Epw::parse(&s, "t.epw").unwrap();
        assert_eq!(e.time_offset_h, -0.5);
        let at13 = crate::solar::sun_at(&place, "2018-01-01", "13:00").unwrap();
        let s13 = e.sun(e.record(1, 1, 13).unwrap()).unwrap();
        assert!((s13.azimuth.to_degrees() - at13.azimuth_deg).abs() < 1e-9);
        // The last hour of the day crosses midnight without trouble.
        assert!(e.sun(e.record(1, 1, 24).unwrap()).unwrap().altitude < 0.0);
    }

    #[test]
    fn bad_files_name_the_line() {
        let err = |text: &str| Epw::parse(text, "bad.epw").unwrap_err().to_string();
        assert!(err("").contains("is empty"));
        assert!(err("hello\n").contains("LOCATION"));
        assert!(err("LOCATION,a,b,c,d,e,95,8,1,250\n").contains("latitude"));
        // Truncated: the period runs to 1/1 hour 24.
        let e = err(&day(13));
        assert!(e.contains("truncated") && e.contains("line 21"), "{e}");
        // A line cut short.
        let mut s = day(3);
        s += "2018,1,1,4,0,flags,2.0\n";
        let e = err(&s);
        assert!(e.contains("line 12") && e.contains("fields"), "{e}");
        // A missing irradiance.
        let mut s = day(3);
        s += &row(1, 4, "9999");
        let e = err(&s);
        assert!(
            e.contains("line 12") && e.contains("direct normal") && e.contains("missing"),
            "{e}"
        );
        // Not a number, out of range, a gap.
        let mut s = day(3);
        s += &row(1, 4, "abc");
        assert!(err(&s).contains("not a number"));
        let mut s = day(3);
        s += &row(1, 4, "-300");
        assert!(err(&s).contains("outside"));
        let mut s = day(3);
        s += &row(1, 6, "100");
        assert!(err(&s).contains("does not follow"));
        // No header end.
        assert!(err("LOCATION,a,b,c,d,e,45,8,1,250\n2018,1,1,1\n").contains("DATA PERIODS"));
    }

    proptest::proptest! {
        /// Any cut, any byte changed, any line dropped: an error or a file, never a panic.
        #[test]
        fn mangled_files_never_panic(cut in 0usize..4000, at in 0usize..4000, byte in 0u8..=255, drop in 0usize..40) {
            let mut text = day(24).into_bytes();
            if at < text.len() {
                text[at] = byte;
            }
            text.truncate(cut.max(1));
            let text = String::from_utf8_lossy(&text).into_owned();
            let mut lines: Vec<&str> = text.lines().collect();
            if drop < lines.len() {
                lines.remove(drop);
            }
            let _ = Epw::parse(&lines.join("\n"), "fuzz.epw");
        }
    }

    #[test]
    fn tiny_negative_irradiance_reads_as_zero() {
        let mut s = HEADER.to_string();
        for h in 1..=24 {
            s += &row(1, h, "-0.00");
        }
        let e = Epw::parse(&s, "t.epw").unwrap();
        assert_eq!(e.records[0].direct_normal, 0.0);
    }
}
