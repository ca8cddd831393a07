//! `skycli timelapse`: one stored basis, a frame per clock step, the sun (NREL SPA) and the
//! sky following the clock — what the method is for: every frame is a weight table and a dot
//! product per pixel, no new visibility.
//!
//! With `--epw FILE --date MM-DD` the frames are that day's daylight hours of the weather file,
//! each under its own Perez sky and sun (at the middle of the hour).
//!
//! Output: `frame_0000.png` ... (one per step), `strip.png` (the frames in a row, scaled to fit
//! 2048 pixels) and `timelapse.png`, an animated PNG (APNG,
//! full colour, looping) of the same frames. All frames share one exposure (by default the
//! automatic exposure of the brightest frame), so dusk darkens as it does to the eye.

use anyhow::{Context, Result, bail};
use skycore::display::auto_exposure;
use skycore::io::image::{png_bytes, tone_mapped};
use skycore::io::skyb::write_atomic;
use skycore::view::{Representation, View};
use std::time::Instant;

use crate::args::TimelapseArgs;
use crate::job::{light_spec, shadings, sun_of};

/// Minutes after midnight of `HH:MM`.
fn minutes(flag: &str, s: &str) -> Result<u32> {
    let bad = || format!("--{flag} '{s}': expected HH:MM (00:00 .. 23:59)");
    let (h, m) = s.trim().split_once(':').with_context(bad)?;
    let (h, m): (u32, u32) = (
        h.parse().ok().with_context(bad)?,
        m.parse().ok().with_context(bad)?,
    );
    if h > 23 || m > 59 {
        bail!(bad());
    }
    Ok(h * 60 + m)
}

/// The clock times of the frames.
fn clock_times(a: &TimelapseArgs) -> Result<Vec<String>> {
    let (Some(from_s), Some(to_s)) = (&a.from, &a.to) else {
        bail!("give --from HH:MM and --to HH:MM (or --epw FILE --date MM-DD)");
    };
    let (from, to) = (minutes("from", from_s)?, minutes("to", to_s)?);
    if to < from {
        bail!("--to {to_s} is before --from {from_s} (a sequence runs within one day)");
    }
    if !(a.step.is_finite() && a.step >= 1.0 && a.step <= 1440.0) {
        bail!(
            "--step {} is invalid: minutes between frames, 1 to 1440",
            a.step
        );
    }
    let n = ((to - from) as f64 / a.step).floor() as usize + 1;
    if n > 1000 {
        bail!("{n} frames is too many (at most 1000): raise --step");
    }
    Ok((0..n)
        .map(|i| {
            let t = from as f64 + a.step * i as f64;
            let t = t.round() as u32;
            format!("{:02}:{:02}", t / 60, t % 60)
        })
        .collect())
}

pub fn run(a: TimelapseArgs) -> Result<()> {
    if a.light.clock.lat.is_none() && a.light.epw.is_none() {
        bail!(
            "timelapse needs the place: --lat, --lon, --date (and --utc-offset), or --epw FILE --date MM-DD"
        );
    }
    if a.light.hour.is_some() {
        bail!("timelapse takes every daylight hour of --date from the weather file, not --hour");
    }
    if a.light.clock.time.is_some() {
        bail!("timelapse takes --from, --to and --step, not --time");
    }
    if a.light.sun_altitude.is_some() || a.light.sun_azimuth.is_some() {
        bail!("timelapse follows the clock: give no --sun-altitude / --sun-azimuth");
    }
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 60.0) {
        bail!("--fps {} is invalid: between 0 and 60", a.fps);
    }
    if let Some(ev) = a.exposure
        && !(ev.is_finite() && (-10.0..=30.0).contains(&ev))
    {
        bail!("--exposure {ev} is invalid: EV100 between -10 and 30");
    }
    // Every frame's light flags first: bad ones fail before the scene loads.
    let mut specs = Vec::new();
    if let Some(path) = &a.light.epw {
        // A frame per daylight hour of the day, the sun at mid-hour, the hour's Perez sky.
        let Some(date) = &a.light.clock.date else {
            bail!("--epw needs --date MM-DD (the day to show)");
        };
        let (month, day) = crate::job::parse_month_day(date)?;
        let epw = skycore::weather::Epw::open(path)?;
        let place = epw.place()?;
        for r in epw
            .records
            .iter()
            .filter(|r| (r.month, r.day) == (month, day))
        {
            let sun = r.sun_at(&place, epw.time_offset_h)?;
            if r.diffuse_horizontal <= 0.0 && !(r.direct_normal > 0.0 && sun.altitude > 0.0) {
                continue;
            }
            let mut light = a.light.clone();
            light.hour = Some(r.hour as i64);
            let angles = skycore::solar::SolarAngles {
                altitude_deg: sun.altitude.to_degrees(),
                apparent_altitude_deg: sun.altitude.to_degrees(),
                azimuth_deg: sun.azimuth.to_degrees(),
            };
            specs.push((
                format!("{month:02}-{day:02} hour {:2}", r.hour),
                angles,
                light_spec(&light, 1)?,
            ));
        }
        if specs.is_empty() {
            bail!(
                "weather file '{}' has no daylight hour on {date}",
                epw.source
            );
        }
    } else {
        for t in &clock_times(&a)? {
            let mut light = a.light.clone();
            light.clock.time = Some(t.clone());
            let angles = sun_of(&light.clock)?;
            specs.push((t.clone(), angles, light_spec(&light, 1)?));
        }
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("output folder '{}'", a.output.display()))?;
    let view = View::open(
        &a.stored.basis,
        a.stored.scene.as_deref(),
        Representation::Stored,
    )?;
    let degree = a.stored.degree.unwrap_or(view.file.basis.degree);
    if degree == 0 || degree > view.file.basis.degree {
        bail!(
            "--degree {degree} is invalid: the basis '{}' holds N = {}",
            a.stored.basis.display(),
            view.file.basis.degree
        );
    }
    let bounces = view.bounces(a.stored.bounces)?;
    let sh = shadings(&view.scene, &a.light.materials)?;
    let relighter = view.relighter(&sh)?;
    let t0 = Instant::now();
    let mut frames = Vec::with_capacity(specs.len());
    for (t, angles, mut spec) in specs {
        spec.degree = degree;
        let (img, _) = view.relight(&relighter, &spec.lighting()?, &sh, bounces)?;
        let surfaces = img.surface.iter().filter(|&&s| s).count().max(1);
        let mean: f64 = (0..img.rgb.len())
            .filter(|&i| img.surface[i])
            .map(|i| img.luminance(i) as f64)
            .sum::<f64>()
            / surfaces as f64;
        eprintln!(
            "{t}  sun {:6.2} deg alt {:6.2} deg az  mean surface {:9.1} cd/m^2",
            angles.altitude_deg, angles.azimuth_deg, mean
        );
        frames.push(img);
    }
    let relight_s = t0.elapsed().as_secs_f64();
    let ev = a.exposure.unwrap_or_else(|| {
        frames
            .iter()
            .map(auto_exposure)
            .fold(f64::NEG_INFINITY, f64::max)
    });
    let (w, h) = (frames[0].width, frames[0].height);
    let mut animation = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut animation, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_animated(frames.len() as u32, 0)?;
        enc.set_frame_delay(1000, (a.fps * 1000.0).round().clamp(1.0, 60_000.0) as u16)?;
        let mut writer = enc.write_header()?;
        for (i, img) in frames.iter().enumerate() {
            let px = tone_mapped(img, ev);
            let path = a.output.join(format!("frame_{i:04}.png"));
            write_atomic(&path, &png_bytes(w, h, &px)?)?;
            let flat: Vec<u8> = px.iter().flatten().copied().collect();
            writer.write_image_data(&flat)?;
        }
        writer.finish()?;
    }
    let anim = a.output.join("timelapse.png");
    write_atomic(&anim, &animation)?;
    let (sw, sh, strip_px) = strip(&frames, ev);
    write_atomic(&a.output.join("strip.png"), &png_bytes(sw, sh, &strip_px)?)?;
    eprintln!(
        "{} frames {w}x{h} at EV100 {ev:.2}, relit in {:.2} s ({:.0} ms a frame) from one basis: {}",
        frames.len(),
        relight_s,
        1e3 * relight_s / frames.len() as f64,
        anim.display()
    );
    Ok(())
}

/// Widest strip written ([`strip`]).
const STRIP_WIDTH: usize = 2048;

/// The frames side by side in one row, each box filtered (in linear light, before tone
/// mapping) by the smallest whole factor that keeps the row within [`STRIP_WIDTH`] pixels.
fn strip(frames: &[skycore::image::Image], ev: f64) -> (usize, usize, Vec<[u8; 3]>) {
    let (w, h) = (frames[0].width, frames[0].height);
    let k = (frames.len() * w).div_ceil(STRIP_WIDTH).max(1);
    let (fw, fh) = ((w / k).max(1), (h / k).max(1));
    let sw = fw * frames.len();
    let mut out = vec![[0u8; 3]; sw * fh];
    for (f, img) in frames.iter().enumerate() {
        let mut small = skycore::image::Image {
            width: fw,
            height: fh,
            rgb: vec![[0.0; 3]; fw * fh],
            surface: vec![true; fw * fh],
        };
        for y in 0..fh {
            for x in 0..fw {
                let mut sum = [0f32; 3];
                for j in 0..k {
                    for i in 0..k {
                        let p = img.rgb[(y * k + j).min(h - 1) * w + (x * k + i).min(w - 1)];
                        for c in 0..3 {
                            sum[c] += p[c];
                        }
                    }
                }
                small.rgb[y * fw + x] = sum.map(|v| v / (k * k) as f32);
            }
        }
        for (y, row) in tone_mapped(&small, ev).chunks(fw).enumerate() {
            out[y * sw + f * fw..y * sw + (f + 1) * fw].copy_from_slice(row);
        }
    }
    (sw, fh, out)
}
