//! Spectral sampling: the seed's three wavelengths and K samples against K = 81.

#[allow(unused_imports)]
use super::*;

/// Spectral sampling against the 5 nm reference (K = 81): the physical sky's colours at a
/// few suns, and a relit image with spectral materials.
pub(super) fn colour(out: &Path, scene_path: &Path) -> Result<()> {
    use skycore::pipeline::light::{LightSpec, sampling};
    use skycore::sky::{Atmosphere, PhysicalSky, SkySpec};
    use skycore::spectrum::{SamplingMode, chromaticity, srgb_to_xyz};
    let modes = [
        SamplingMode::Seed,
        SamplingMode::Uniform(5),
        SamplingMode::Uniform(9),
        SamplingMode::Uniform(17),
        SamplingMode::Uniform(41),
        SamplingMode::Uniform(81),
    ];
    let name = |m: SamplingMode| match m {
        SamplingMode::Seed => "seed 675/520/460".to_string(),
        SamplingMode::Uniform(k) => format!("K = {k}"),
    };
    // Sky: zenith, solar horizon (5 deg), anti-solar horizon, 90 deg off the sun at 30 deg.
    let mut t = Table::new(&[
        "sun altitude",
        "sampling",
        "sky build (ms)",
        "max luminance error (%)",
        "max chromaticity error Δxy",
        "zenith x, y",
    ]);
    for alt in [60.0, 30.0, 10.0, 3.0] {
        let sun = Sun::from_degrees(alt, 180.0)?;
        let dirs = [
            DVec3::Y,
            Sun::from_degrees(5.0, 180.0)?.direction(),
            Sun::from_degrees(5.0, 0.0)?.direction(),
            Sun::from_degrees(30.0, 90.0)?.direction(),
        ];
        type Probe = (f64, Vec<(f64, (f64, f64))>);
        let probe = |m: SamplingMode| -> Result<Probe> {
            let s = sampling(m)?;
            let t0 = Instant::now();
            let sky = PhysicalSky::new(Atmosphere::default(), sun, s)?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            Ok((
                ms,
                dirs.iter()
                    .map(|&d| {
                        let [r, g, b, y] = sky.rgby(d);
                        (y, chromaticity(srgb_to_xyz([r, g, b])))
                    })
                    .collect(),
            ))
        };
        probe(SamplingMode::Uniform(81))?; // warm the atmosphere tables
        let (_, reference) = probe(SamplingMode::Uniform(81))?;
        for &m in &modes {
            let (ms, v) = probe(m)?;
            let (mut ey, mut exy) = (0f64, 0f64);
            for (a, r) in v.iter().zip(&reference) {
                ey = ey.max((a.0 / r.0 - 1.0).abs());
                exy = exy.max(((a.1.0 - r.1.0).powi(2) + (a.1.1 - r.1.1).powi(2)).sqrt());
            }
            t.row(vec![
                format!("{alt}°"),
                name(m),
                format!("{ms:.1}"),
                pct(ey),
                format!("{exy:.4}"),
                format!("{:.3}, {:.3}", v[0].1.0, v[0].1.1),
            ]);
        }
    }
    t.write(
        out,
        "colour_sky",
        "Physical sky colours by spectral sampling against K = 81 (5 nm): zenith, horizons at 5° towards and away from the sun, 30° at 90° from it; default atmosphere (AOD 0.1)",
    )?;

    // Image: demo overview with brick, tile, concrete and aluminium, physical sky and sun.
    let (w, h) = (128, 105);
    let v = open_view(scene_path, w, h)?;
    let (b, _) = basis(&v, 10, 32)?;
    let shadings: Vec<Shading> = (0..v.scene.materials.len())
        .map(|i| match i % 4 {
            3 => Shading::Aluminium {
                slope: ALUMINIUM_SLOPE,
            },
            k => Shading::Measured { index: k % 3 },
        })
        .collect();
    let relighter = Relighter::new(&v.gbuffer, &b, &v.tracer, v.scene.ray_offset(), &shadings)?;
    let mut t = Table::new(&[
        "sun altitude",
        "sampling",
        "relight (ms)",
        "max channel error (% of Y)",
        "RMS channel error (% of Y)",
    ]);
    for alt in [40.0, 5.0] {
        let render = |m: SamplingMode| -> Result<(Image, f64)> {
            let mut spec = LightSpec::new(
                SkySpec::Model(SkyModel::Physical),
                Sun::from_degrees(alt, 250.0)?,
                10,
            );
            spec.sampling = m;
            let light = spec.lighting()?;
            relighter.relight(&light)?; // warm
            let mut best = f64::INFINITY;
            let mut img = None;
            for _ in 0..3 {
                let t0 = Instant::now();
                let (i, _) = relighter.relight(&light)?;
                best = best.min(t0.elapsed().as_secs_f64());
                img = Some(i);
            }
            Ok((img.context("rendered")?, best * 1e3))
        };
        let (reference, _) = render(SamplingMode::Uniform(81))?;
        for &m in &modes {
            let (img, ms) = render(m)?;
            let (mut worst, mut sum, mut n) = (0f64, 0f64, 0usize);
            for i in 0..img.rgb.len() {
                if !img.surface[i] {
                    continue;
                }
                let y = (reference.luminance(i) as f64).max(1e-6);
                for c in 0..3 {
                    let e = (img.rgb[i][c] as f64 - reference.rgb[i][c] as f64).abs() / y;
                    worst = worst.max(e);
                    sum += e * e;
                    n += 1;
                }
            }
            t.row(vec![
                format!("{alt}°"),
                name(m),
                format!("{ms:.1}"),
                pct(worst),
                pct((sum / n.max(1) as f64).sqrt()),
            ]);
        }
    }
    t.write(
        out,
        "colour_image",
        &format!(
            "Relit demo overview {w}x{h}, N = 10, physical sky + sun, brick / tile / concrete / aluminium, by spectral sampling against K = 81"
        ),
    )
}
