//! Colour: the physical spectral sky against closed forms, energy balance and published
//! figures; HDR skies against the analytic skies they were made from; the colour pipeline
//! against its brute-force reference. `docs/colour.md` explains every tolerance.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use glam::DVec3;
use skycore::brdf::Brdf;
use skycore::frame::{EAST, LocalFrame, NORTH, UP};
use skycore::sky::hdr::Mapping;
use skycore::sky::{Atmosphere, HdrSky, PhysicalSky, Sky, SkyModel, Sun, SunPath};
use skycore::spectrum::{Sampling, SamplingMode, Tables, cct_mccamy, chromaticity, srgb_to_xyz};
use skycore::weights::{Integrand, compute};

fn dir(alt_deg: f64, az_deg: f64) -> DVec3 {
    let (a, z) = (alt_deg.to_radians(), az_deg.to_radians());
    UP * a.sin() + (NORTH * z.cos() + EAST * z.sin()) * a.cos()
}

fn physical(alt: f64, atm: Atmosphere, k: usize) -> PhysicalSky {
    PhysicalSky::new(
        atm,
        Sun::from_degrees(alt, 180.0).unwrap(),
        Arc::new(Sampling::uniform(k).unwrap()),
    )
    .unwrap()
}

fn xy(sky: &PhysicalSky, d: DVec3) -> (f64, f64) {
    let [r, g, b, _] = sky.rgby(d);
    chromaticity(srgb_to_xyz([r, g, b]))
}

/// Hemispherical integral `∫ f(dir) cos dω` over the upper hemisphere (midpoint rule, fine
/// near the horizon where the physical sky changes fastest).
fn horizontal(mut f: impl FnMut(DVec3) -> f64) -> f64 {
    let (nz, na) = (360, 180);
    let (dz, da) = (FRAC_PI_2 / nz as f64, 2.0 * PI / na as f64);
    let mut s = 0.0;
    for i in 0..nz {
        let z = (i as f64 + 0.5) * dz;
        for j in 0..na {
            let a = (j as f64 + 0.5) * da;
            let d = UP * z.cos() + (NORTH * a.cos() + EAST * a.sin()) * z.sin();
            s += f(d) * z.cos() * z.sin();
        }
    }
    s * dz * da
}

#[test]
fn conservative_rayleigh_atmosphere_sends_about_half_the_scattered_light_down() {
    // No aerosol, no ozone, black ground: nothing is absorbed. Sun at the zenith, 550 nm.
    let atm = Atmosphere {
        aod: 0.0,
        albedo: 0.0,
        altitude: 0.0,
        ozone: 0.0,
    };
    let sky = physical(90.0, atm, 81);
    let k = sky
        .sampling
        .lambdas
        .iter()
        .position(|&l| l == 550.0)
        .unwrap();
    let mut buf = vec![0.0; 81];
    let diffuse = horizontal(|d| {
        sky.samples(d, &mut buf);
        buf[k]
    });
    let e0 = Tables::at(&Tables::get().extraterrestrial, 550.0);
    let sun = SunPath::new(atm, Sun::from_degrees(90.0, 0.0).unwrap())
        .unwrap()
        .unwrap();
    let direct = sun.irradiance(550.0);
    let scattered = e0 - direct;
    // Energy: what reaches the ground never exceeds what entered.
    assert!(direct + diffuse < e0, "{direct} + {diffuse} >= {e0}");
    // Rayleigh scattering is symmetric fore/aft: about half the scattered light goes down
    // (a little more, as multiple scattering of the downward half re-scatters sideways).
    let down = diffuse / scattered;
    eprintln!("down fraction {down:.4}");
    assert!((0.45..0.62).contains(&down), "downward fraction {down:.3}");
    // Optical depth: Bruneton's Rayleigh coefficient gives tau(550) = 0.1084.
    let tau = -(direct / e0).ln();
    assert!((tau - 0.1084).abs() < 0.002, "tau {tau}");
}

#[test]
fn direct_beam_matches_astm_g173_at_air_mass_1_5() {
    // ASTM G173's conditions: sun zenith 48.19 deg, AOD 0.084 at 500 nm (Ångström 1.3 gives
    // 0.0743 at 550 nm), ozone 0.34 atm-cm, sea level. G173's direct spectrum includes the
    // 2.5 deg circumsolar aureole (~1-2%); water vapour bands lie beyond 700 nm.
    let atm = Atmosphere {
        aod: 0.084 * (550.0f64 / 500.0).powf(-1.3),
        albedo: 0.2,
        altitude: 0.0,
        ozone: 340.0,
    };
    let sun = SunPath::new(atm, Sun::from_degrees(90.0 - 48.19, 0.0).unwrap())
        .unwrap()
        .unwrap();
    let t = Tables::get();
    for band in (400..700).step_by(50) {
        let (mut ours, mut astm) = (0.0, 0.0);
        for l in (band..band + 50).step_by(5) {
            ours += sun.irradiance(l as f64);
            astm += Tables::at(&t.direct_am15, l as f64);
        }
        let r = ours / astm - 1.0;
        eprintln!("{band}: {:.2}%", 100.0 * r);
        assert!(r.abs() < 0.06, "{band}-{} nm: {:.1}%", band + 50, 100.0 * r);
    }
}

#[test]
fn clear_sky_illuminances_match_published_figures() {
    let atm = Atmosphere::default();
    for alt in [15.0, 30.0, 45.0, 60.0] {
        let sky = Sky::physical(
            atm,
            Sun::from_degrees(alt, 180.0).unwrap(),
            Sampling::uniform(9).unwrap(),
        )
        .unwrap();
        let diffuse = horizontal(|d| sky.luminance(d));
        // IESNA Lighting Handbook clear sky: E_d = 0.8 + 15.5 sqrt(sin h) klx.
        let ies = 1000.0 * (0.8 + 15.5 * alt.to_radians().sin().sqrt());
        let r = diffuse / ies - 1.0;
        assert!(
            r.abs() < 0.35,
            "{alt} deg: diffuse {diffuse:.0} lx vs IES {ies:.0}"
        );
        // Direct normal illuminance against the CIE 110 / Darula et al. clear-sky formula.
        let dni = SunPath::new(atm, Sun::from_degrees(alt, 0.0).unwrap())
            .unwrap()
            .unwrap()
            .illuminance();
        let cie = skycore::sun::direct_normal_illuminance(alt.to_radians(), 2.75);
        assert!(
            (dni / cie - 1.0).abs() < 0.25,
            "{alt} deg: DNI {dni:.0} lx vs {cie:.0}"
        );
        // Zenith luminance against Karayel et al. (the CIE family's default).
        eprintln!("{alt}: diffuse {diffuse:.0} IES {ies:.0} DNI {dni:.0} CIE {cie:.0}");
        let lz = sky.zenith_luminance();
        let karayel = skycore::sky::default_zenith_luminance(
            SkyModel::Cie(12),
            Sun::from_degrees(alt, 0.0).unwrap(),
        );
        eprintln!("{alt}: Lz {lz:.0} Karayel {karayel:.0}");
        assert!(
            (lz / karayel - 1.0).abs() < 0.4,
            "{alt} deg: Lz {lz:.0} vs {karayel:.0}"
        );
    }
}

#[test]
fn noon_zenith_is_darker_and_bluer_than_the_horizon() {
    let sky = physical(60.0, Atmosphere::default(), 9);
    let (zen, hor) = (UP, dir(3.0, 90.0));
    assert!(sky.luminance(zen) < sky.luminance(hor));
    let ((xz, yz), (xh, yh)) = (xy(&sky, zen), xy(&sky, hor));
    assert!(
        xz < xh && yz < yh,
        "zenith ({xz:.3}, {yz:.3}) horizon ({xh:.3}, {yh:.3})"
    );
    // The zenith of a clear sky is far bluer than D65 (CCT well above 6504 K).
    assert!(cct_mccamy(xz, yz) > 9000.0);
}

#[test]
fn low_sun_reddens_the_beam_and_the_solar_horizon_and_brightens_it_against_the_zenith() {
    let atm = Atmosphere::default();
    let s81 = Sampling::uniform(81).unwrap();
    let beam_cct = |alt: f64| {
        let p = SunPath::new(atm, Sun::from_degrees(alt, 0.0).unwrap())
            .unwrap()
            .unwrap();
        let (x, y) = chromaticity(Tables::get().xyz(|l| p.irradiance(l)));
        cct_mccamy(x, y)
    };
    let (high, mid, low) = (beam_cct(60.0), beam_cct(15.0), beam_cct(4.0));
    eprintln!("beam CCT {high:.0} {mid:.0} {low:.0}");
    // Published: direct sunlight ~5,500-5,800 K at high sun, below ~3,500 K near sunset.
    assert!((5000.0..6500.0).contains(&high), "{high}");
    assert!(high > mid && mid > low, "{high} {mid} {low}");
    assert!(low < 3500.0, "{low}");
    let _ = s81;
    let (hi, lo) = (physical(60.0, atm, 9), physical(4.0, atm, 9));
    let solar_horizon = dir(2.0, 180.0);
    assert!(xy(&lo, solar_horizon).0 > xy(&hi, solar_horizon).0 + 0.03);
    let ratio = |s: &PhysicalSky| s.luminance(solar_horizon) / s.luminance(UP);
    assert!(
        ratio(&lo) > 2.0 * ratio(&hi),
        "{} {}",
        ratio(&lo),
        ratio(&hi)
    );
    assert!(lo.zenith_luminance() < 0.5 * hi.zenith_luminance());
}

#[test]
fn physical_sky_is_finite_and_non_negative_from_minus_10_to_90_degrees() {
    for mode in [SamplingMode::Seed, SamplingMode::Uniform(9)] {
        let sampling = Arc::new(Sampling::new(mode).unwrap());
        let mut buf = vec![0.0; sampling.len()];
        for i in 0..=40 {
            let alt = -10.0 + 2.5 * i as f64;
            let sun = Sun::from_degrees(alt, 135.0).unwrap();
            let sky = PhysicalSky::new(Atmosphere::default(), sun, sampling.clone()).unwrap();
            for a in [-5.0, 0.0, 0.01, 1.0, 10.0, 45.0, 89.99, 90.0] {
                for z in (0..360).step_by(30) {
                    let d = dir(a, z as f64);
                    let v = sky.rgby(d);
                    assert!(
                        v.iter().all(|x| x.is_finite() && *x >= 0.0),
                        "{alt} {a} {z} {v:?}"
                    );
                    sky.samples(d, &mut buf);
                    assert!(buf.iter().all(|x| x.is_finite() && *x >= 0.0));
                    if a <= 0.0 {
                        assert_eq!(v, [0.0; 4]);
                    }
                }
            }
            let sun_light = skycore::sun::SunLight::physical(Atmosphere::default(), sun).unwrap();
            assert_eq!(sun_light.is_some(), alt > 0.0, "{alt}");
        }
    }
}

/// An HDR sky holding `f` sampled at its pixel centres.
fn hdr_of(w: usize, h: usize, mapping: Mapping, f: impl Fn(DVec3) -> f64) -> HdrSky {
    let mut rgb = vec![[0f32; 3]; w * h];
    for y in 0..h {
        for x in 0..w {
            let d = match mapping {
                Mapping::Equirect => {
                    let az = 360.0 * (x as f64 + 0.5) / w as f64;
                    let alt = 90.0 - 180.0 * (y as f64 + 0.5) / h as f64;
                    dir(alt, az)
                }
                Mapping::Fisheye => {
                    let (u, v) = (
                        (x as f64 + 0.5 - 0.5 * w as f64) / (0.5 * w as f64),
                        (y as f64 + 0.5 - 0.5 * h as f64) / (0.5 * h as f64),
                    );
                    let r = (u * u + v * v).sqrt();
                    // North up, east left: u = -sin(az) r, v = -cos(az) r.
                    let az = (-u).atan2(-v).to_degrees();
                    dir(90.0 * (1.0 - r.min(1.0)), az)
                }
            };
            rgb[y * w + x] = [f(d) as f32; 3];
        }
    }
    HdrSky::from_pixels("test".into(), w, h, rgb, Some(mapping), 1.0, 0.0).unwrap()
}

#[test]
fn constant_hdr_sky_equals_the_uniform_sky() {
    let uniform = Sky::new(
        SkyModel::Uniform,
        Sun::from_degrees(30.0, 0.0).unwrap(),
        2500.0,
    )
    .unwrap();
    for mapping in [Mapping::Equirect, Mapping::Fisheye] {
        let (w, h) = match mapping {
            Mapping::Equirect => (64, 32),
            Mapping::Fisheye => (64, 64),
        };
        let hdr = Sky::Hdr(hdr_of(w, h, mapping, |_| 2500.0));
        let brdf = Brdf::lambert(0.7).unwrap();
        for n in [DVec3::Y, DVec3::new(0.3, 0.4, 0.8).normalize(), DVec3::X] {
            let frame = LocalFrame::new(n).unwrap();
            let a = compute(&Integrand::new(frame, n, &uniform, &brdf), 12, None).unwrap();
            let b = compute(&Integrand::new(frame, n, &hdr, &brdf), 12, None).unwrap();
            let scale = a.values.iter().map(|x| x.abs()).fold(0.0, f64::max);
            for (x, y) in a.values.iter().zip(&b.values) {
                assert!((x - y).abs() <= 1e-9 * scale, "{mapping:?} {x} {y}");
            }
        }
    }
}

#[test]
fn hdr_image_of_a_cie_sky_matches_the_analytic_model_to_its_resolution() {
    let sun = Sun::from_degrees(35.0, 200.0).unwrap();
    let cie = Sky::new(SkyModel::Cie(12), sun, 4000.0).unwrap();
    let e_ref = horizontal(|d| cie.luminance(d));
    for (mapping, w, h) in [(Mapping::Equirect, 1024, 512), (Mapping::Fisheye, 512, 512)] {
        let hdr = Sky::Hdr(hdr_of(w, h, mapping, |d| cie.luminance(d)));
        // Illuminance: the image's bilinear interpolation of a smooth sky.
        let e = horizontal(|d| hdr.luminance(d));
        assert!((e / e_ref - 1.0).abs() < 0.003, "{mapping:?} {e} {e_ref}");
        // Luminance away from the sun's cusp (the CIE indicatrix has a kink at chi = 0).
        let mut worst: f64 = 0.0;
        for a in (2..90).step_by(4) {
            for z in (0..360).step_by(7) {
                let d = dir(a as f64, z as f64);
                if d.dot(sun.direction()) > 15f64.to_radians().cos() {
                    continue;
                }
                worst = worst.max((hdr.luminance(d) / cie.luminance(d) - 1.0).abs());
            }
        }
        assert!(worst < 0.01, "{mapping:?} worst {worst}");
        // Rotating the image moves the sky: a 90 deg rotation no longer matches.
        if let Sky::Hdr(s) = &hdr {
            let mut turned = s.clone();
            turned.rotate = FRAC_PI_2;
            let d = dir(20.0, 200.0);
            let back = dir(20.0, 290.0);
            assert!((turned.luminance(back) / s.luminance(d) - 1.0).abs() < 0.01);
        }
    }
}

#[test]
fn hdr_files_are_read_and_bad_ones_are_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("skylight-hdr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("sky.exr");
    let img = skycore::image::Image {
        width: 8,
        height: 4,
        rgb: vec![[100.0, 200.0, 300.0]; 32],
        surface: vec![false; 32],
    };
    skycore::io::image::write(&good, &img, None).unwrap();
    let spec = format!("{},scale=2,rotate=10", good.display());
    let s = HdrSky::open(&spec).unwrap();
    assert_eq!(
        (s.width, s.height, s.mapping, s.scale),
        (8, 4, Mapping::Equirect, 2.0)
    );
    let want = 2.0 * (0.2126 * 100.0 + 0.7152 * 200.0 + 0.0722 * 300.0);
    assert!((s.luminance(UP) - want).abs() < 1e-3);
    let odd = dir.join("odd.exr");
    let img3 = skycore::image::Image {
        width: 3,
        height: 5,
        rgb: vec![[1.0; 3]; 15],
        surface: vec![false; 15],
    };
    skycore::io::image::write(&odd, &img3, None).unwrap();
    let junk = dir.join("junk.exr");
    std::fs::write(&junk, b"not an exr").unwrap();
    let missing = dir.join("missing.exr");
    for (spec, want) in [
        (odd.display().to_string(), "neither"),
        (junk.display().to_string(), "cannot read"),
        (missing.display().to_string(), "no such file"),
        (format!("{},scale=-1", good.display()), "scale"),
        (format!("{},map=cube", good.display()), "map="),
    ] {
        let e = HdrSky::open(&spec).unwrap_err().to_string();
        assert!(e.contains(want), "{spec}: {e}");
    }
    let nan = HdrSky::from_pixels("n".into(), 4, 2, vec![[f32::NAN; 3]; 8], None, 1.0, 0.0);
    assert!(nan.unwrap_err().to_string().contains("not finite"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn demo_under_the_physical_sky_matches_the_brute_force_reference_per_channel() {
    use skycore::material::{REFLECTANCES, Shading};
    use skycore::pipeline::gbuffer::GBuffer;
    use skycore::pipeline::light::LightSpec;
    use skycore::pipeline::relight::Relighter;
    use skycore::scene::{Scene, Tracer};
    use skycore::sky::SkySpec;

    let scene = Scene::load(&skylight_tests::assets("demo.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let camera = *scene.camera("overview").unwrap();
    let g = GBuffer::trace(&scene, &tracer, camera, 48, 40).unwrap();
    let b = skylight_tests::basis_of(&scene, &tracer, &g, 16, 32);
    // Spectral presets on every material: brick, concrete, tile in turn, aluminium last.
    let shadings: Vec<Shading> = (0..scene.materials.len())
        .map(|i| match i % 4 {
            3 => Shading::Aluminium { slope: 0.3 },
            k => Shading::Measured {
                index: k % REFLECTANCES.len(),
            },
        })
        .collect();
    let mut spec = LightSpec::new(
        SkySpec::Model(SkyModel::Physical),
        Sun::from_degrees(25.0, 200.0).unwrap(),
        16,
    );
    spec.direct_sun = false;
    let light = spec.lighting().unwrap();
    let relighter = Relighter::new(&g, &b, &tracer, scene.ray_offset(), &shadings).unwrap();
    let (img, _) = relighter.relight(&light).unwrap();
    let reference = skylight_tests::reference_image(&scene, &tracer, &g, &shadings, &light);
    // Colour: each channel over the pixel's luminance, against the reference's. Level: the
    // luminance, which carries the grey pipeline's errors (truncation of the sharp Mie
    // aureole at N = 16 on the sunlit walls), so it is held to the RMS of the diffuse target
    // and a looser max; the aluminium pixels too, since their lobes are sampled per surface
    // (their colour applied per channel under this sky: measured 2026-12-18, level max 0.52%
    // on them, 2.5% overall, colour 0.62%).
    let (mut colour, mut sum, mut count, mut level) = (0f64, 0f64, 0usize, 0f64);
    let mut alu = 0f64;
    for i in 0..img.rgb.len() {
        if !img.surface[i] {
            assert_eq!(img.rgb[i], reference.rgb[i], "sky pixels show the same sky");
            continue;
        }
        let m = g.surfaces[g.index[i] as usize].material as usize;
        let (y, yi) = (reference.luminance(i) as f64, img.luminance(i) as f64);
        for c in 0..3 {
            let (a, r) = (img.rgb[i][c] as f64, reference.rgb[i][c] as f64);
            colour = colour.max((a / yi - r / y).abs());
        }
        let e = yi / y - 1.0;
        if matches!(shadings[m], Shading::Aluminium { .. }) {
            alu = alu.max(e.abs());
        }
        level = level.max(e.abs());
        sum += e * e;
        count += 1;
    }
    let rms = (sum / count as f64).sqrt();
    assert!(colour < 0.015, "colour {:.3}%", 100.0 * colour);
    assert!(rms < 0.01, "level rms {:.3}%", 100.0 * rms);
    assert!(level < 0.05, "level max {:.3}%", 100.0 * level);
    eprintln!("colour {colour:.4} level rms {rms:.4} max {level:.4} (aluminium {alu:.4})");
}
