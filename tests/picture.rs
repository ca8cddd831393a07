//! Pictures a designer would show (issue 19): what a view ray sees beyond the model, filtered
//! textures and anti-aliasing, each against an independent answer.

use skycore::io::image::tone_mapped;
use skycore::material::Shading;
use skycore::pipeline::gbuffer::{GBuffer, SKY};
use skycore::pipeline::light::{Backdrop, Lighting};
use skycore::pipeline::relight::Relighter;
use skycore::scene::{Scene, Tracer};
use skycore::sky::{CIE_TYPES, Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use skylight_tests::{basis_of, demo_view, demo_view_antialiased};
use std::f64::consts::PI;

#[test]
fn the_ground_is_lit_by_the_whole_sky_and_the_sun() {
    // The ground's quadrature against the dense one, every CIE type, low to high suns.
    let sampling = skycore::pipeline::light::default_sampling();
    let mut worst: f64 = 0.0;
    for k in 1..=CIE_TYPES.len() as u8 {
        for alt in [2.0, 10.0, 30.0, 60.0, 89.0] {
            let sun = Sun::from_degrees(alt, 135.0).unwrap();
            let sky = Sky::with_default_scale(SkyModel::Cie(k), sun).unwrap();
            let dense = sky.horizontal_illuminance();
            let rgb = sky.horizontal_rgb(&sampling, 96);
            for c in rgb {
                worst = worst.max((c / dense - 1.0).abs());
            }
        }
    }
    assert!(
        worst < 1e-3,
        "ground irradiance off by {:.4}%",
        100.0 * worst
    );

    // Closed form: a uniform sky of luminance L gives E = pi L, so the ground shows a L, plus
    // a / pi E_vn sin(altitude) of an unshadowed sun.
    let sun = Sun::from_degrees(30.0, 180.0).unwrap();
    let (l, a, e_vn) = (1000.0, 0.3, 80_000.0);
    let mut light = Lighting::new(Sky::new(SkyModel::Uniform, sun, l).unwrap(), None, 10);
    light.ground = a;
    for c in Backdrop::new(&light).ground() {
        assert!(
            (c / (a * l) - 1.0).abs() < 1e-4,
            "sky-lit ground {c} vs {}",
            a * l
        );
    }
    light.sun = SunLight::with_illuminance(sun, e_vn).unwrap();
    let want = a * l + a / PI * e_vn * 0.5;
    for c in Backdrop::new(&light).ground() {
        assert!(
            (c / want - 1.0).abs() < 1e-4,
            "sun-lit ground {c} vs {want}"
        );
    }
    // An albedo outside [0, 1] is refused by name.
    let mut spec = skycore::pipeline::light::LightSpec::new(
        skycore::sky::SkySpec::Model(SkyModel::Cie(12)),
        sun,
        10,
    );
    for bad in [1.5, -0.1, f64::NAN] {
        spec.atmosphere.albedo = bad;
        let e = spec.lighting().unwrap_err().to_string();
        assert!(e.contains("ground albedo"), "{bad}: {e}");
    }
    // Above the horizon the backdrop is the sky itself.
    let up = glam::DVec3::new(0.3, 0.8, -0.2).normalize();
    assert_eq!(Backdrop::new(&light).rgb(up), [l as f32; 3]);
}

#[test]
fn a_full_sphere_hdr_sky_shows_its_own_lower_half_beyond_the_model() {
    use skycore::sky::HdrSky;
    use skycore::sky::hdr::Mapping;
    // A 2:1 image: rows above the middle 1000 cd/m^2, below it 50 (a photographed ground).
    let (w, h) = (16, 8);
    let rgb: Vec<[f32; 3]> = (0..w * h)
        .map(|i| {
            if i / w < h / 2 {
                [1000.0; 3]
            } else {
                [50.0; 3]
            }
        })
        .collect();
    let full = HdrSky::from_pixels(
        "full.exr".into(),
        w,
        h,
        rgb,
        Some(Mapping::Equirect),
        1.0,
        0.0,
    )
    .unwrap();
    let light = Lighting::new(Sky::Hdr(full.clone()), None, 6);
    let b = Backdrop::new(&light);
    let down = glam::DVec3::new(0.2, -0.7, 0.3).normalize();
    let up = glam::DVec3::new(0.2, 0.7, 0.3).normalize();
    assert!((b.rgb(down)[1] - 50.0).abs() < 1e-3, "{:?}", b.rgb(down));
    assert!((b.rgb(up)[1] - 1000.0).abs() < 1e-3);
    // It lights nothing: the sky is still 0 below the horizon.
    assert_eq!(light.sky.luminance(down), 0.0);
    // An upper-hemisphere image (4:1) has no lower half: the ground of stated albedo shows.
    let (w, h) = (16, 4);
    let half = HdrSky::from_pixels(
        "half.exr".into(),
        w,
        h,
        vec![[1000.0; 3]; w * h],
        Some(Mapping::Equirect),
        1.0,
        0.0,
    )
    .unwrap();
    assert!(!half.has_lower_half());
    let light = Lighting::new(Sky::Hdr(half), None, 6);
    let b = Backdrop::new(&light);
    // Uniform 1000 cd/m^2: the ground shows 0.2 x 1000 (within the image's bilinear edge).
    let g = b.rgb(down)[1];
    assert!((g / 200.0 - 1.0).abs() < 0.01, "{g}");
}

#[test]
fn the_demo_overview_has_no_black_beyond_the_ground() {
    // The overview looks over the edge of the 2 km paving: below the horizon the picture shows
    // the ground beyond, above it the sky; nothing is black (issue 19: <= 0.1% of the PNG).
    let (scene, tracer, g) = demo_view(128, 105);
    let escaped: Vec<usize> = (0..g.index.len()).filter(|&i| g.index[i] == SKY).collect();
    let below = escaped.iter().filter(|&&i| g.ray(i).y < 0.0).count();
    assert!(
        below > 100,
        "the view sees beyond the ground ({below} pixels)"
    );
    let (img, light) = relit_demo(&scene, &tracer, &g, 6, 16);
    let backdrop = Backdrop::new(&light);
    for &i in &escaped {
        assert_eq!(img.rgb[i], backdrop.rgb(g.ray(i)), "pixel {i}");
    }
    let png = tone_mapped(&img, skycore::display::auto_exposure(&img));
    let black = png.iter().filter(|p| **p == [0, 0, 0]).count();
    assert!(
        black * 1000 <= png.len(),
        "{black} of {} pixels are pure black",
        png.len()
    );
}

/// Base colour luminance (Rec. 709 weights) of a linear RGB triple.
fn lum(c: [f32; 3]) -> f64 {
    0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64
}

/// Per pixel of `g` that sees the demo's paving whole: the paving's base colour averaged over
/// `s` x `s` sub-pixel rays, each traced through the BVH and sampled at full resolution
/// without filtering (the box filter the footprint sampling approximates). `None` where a
/// sub-ray meets anything but the paving.
fn box_filtered_paving(scene: &Scene, tracer: &Tracer, g: &GBuffer, s: usize) -> Vec<Option<f64>> {
    use rayon::prelude::*;
    let paving = scene.material_index("paving").expect("the demo has paving");
    let eye = g.camera.eye.as_vec3();
    (0..g.index.len())
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % g.width, i / g.width);
            let mut sum = 0.0;
            for j in 0..s * s {
                let dir = g
                    .camera
                    .ray(x * s + j % s, y * s + j / s, g.width * s, g.height * s)
                    .as_vec3();
                let h = tracer.closest(eye, dir)?;
                if scene.triangle_material[h.triangle] as usize != paving {
                    return None;
                }
                sum += lum(scene.base_color(h.triangle, h.bary));
            }
            Some(sum / (s * s) as f64)
        })
        .collect()
}

/// Relative errors of `got` against `want` where both exist, sorted.
fn sorted_errors(got: &[Option<f64>], want: &[Option<f64>]) -> Vec<f64> {
    let mut e: Vec<f64> = got
        .iter()
        .zip(want)
        .filter_map(|(a, b)| Some((a.as_ref()? / b.as_ref()? - 1.0).abs()))
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

fn rms(e: &[f64]) -> f64 {
    (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
}

fn pct(e: &[f64], q: f64) -> f64 {
    e[((e.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn textures_are_filtered_over_the_pixel_footprint() {
    // The demo overview sees its paving from 30 m to the 1 km edge: near slabs span many
    // pixels, far ones many slabs a pixel, where one sample per pixel gives moiré rings.
    let (scene, tracer, g) = demo_view(128, 105);
    let reference = box_filtered_paving(&scene, &tracer, &g, 32);
    // The judge is converged: 32 x 32 sub-rays against 64 x 64.
    let finer = box_filtered_paving(&scene, &tracer, &g, 64);
    let judge = sorted_errors(&reference, &finer);
    let filtered: Vec<Option<f64>> = (0..g.index.len())
        .map(|i| {
            reference[i]?;
            Some(lum(g.surfaces[g.index[i] as usize].base))
        })
        .collect();
    let eye = g.camera.eye.as_vec3();
    let point: Vec<Option<f64>> = (0..g.index.len())
        .map(|i| {
            reference[i]?;
            let h = tracer.closest(eye, g.ray(i).as_vec3())?;
            Some(lum(scene.base_color(h.triangle, h.bary)))
        })
        .collect();
    let (e, p) = (
        sorted_errors(&filtered, &reference),
        sorted_errors(&point, &reference),
    );
    eprintln!(
        "{} paving pixels; judge 32 vs 64: rms {:.2}% p99 {:.2}%; filtered: rms {:.2}% p99 {:.2}% max {:.2}%; one point sample: rms {:.2}% p99 {:.2}% max {:.2}%",
        e.len(),
        100.0 * rms(&judge),
        100.0 * pct(&judge, 0.99),
        100.0 * rms(&e),
        100.0 * pct(&e, 0.99),
        100.0 * pct(&e, 1.0),
        100.0 * rms(&p),
        100.0 * pct(&p, 0.99),
        100.0 * pct(&p, 1.0),
    );
    assert!(e.len() > 5000, "{} paving pixels", e.len());
    assert!(
        rms(&judge) < 0.01 && pct(&judge, 0.99) < 0.03,
        "the judge is converged"
    );
    // One sample per pixel is what the test must catch (measured rms 35%, p99 67%).
    assert!(
        rms(&p) > 0.2,
        "the view has texture detail finer than its pixels"
    );
    // Measured 2026-12-17: rms 1.0%, p99 3.2%, max 6.0% (the judge's own: 0.5%, 2.5%).
    assert!(
        rms(&e) < 0.02 && pct(&e, 0.99) < 0.06 && pct(&e, 1.0) < 0.10,
        "filtered textures against the box filter: rms {:.2}%, p99 {:.2}%, max {:.2}%",
        100.0 * rms(&e),
        100.0 * pct(&e, 0.99),
        100.0 * pct(&e, 1.0)
    );
}

/// The demo overview at `w` x `h` relit at N = 4 (the judge and the judged share the degree)
/// under a CIE clear sky and a 40° sun.
fn demo_image(w: usize, h: usize, antialias: usize) -> (GBuffer, skycore::image::Image) {
    let (scene, tracer, g) = demo_view_antialiased(w, h, antialias);
    let (img, _) = relit_demo(&scene, &tracer, &g, 4, 8);
    (g, img)
}

/// The demo view `g` precomputed at degree `n` with `bands` bands and relit at that degree
/// with the scene's materials under a CIE clear sky and a 40° sun (azimuth 200°).
fn relit_demo(
    scene: &Scene,
    tracer: &Tracer,
    g: &GBuffer,
    n: usize,
    bands: usize,
) -> (skycore::image::Image, Lighting) {
    let b = basis_of(scene, tracer, g, n, bands);
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let relighter = Relighter::new(g, &b, tracer, scene.ray_offset(), &shadings).unwrap();
    let sun = Sun::from_degrees(40.0, 200.0).unwrap();
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        n,
    );
    let (img, _) = relighter.relight(&light).unwrap();
    (img, light)
}

/// Relative luminance errors of `img` against `big` box filtered `k` x `k`, over the pixels
/// where the filtered reference is mostly surface and at least 1% of its mean surface
/// luminance (what `skycli compare --box` judges).
fn against_supersampled(
    img: &skycore::image::Image,
    big: &skycore::image::Image,
    k: usize,
) -> Vec<f64> {
    let (w, h) = (img.width, img.height);
    assert_eq!((big.width, big.height), (w * k, h * k));
    let (mean, covered) = skycore::image::box_filter(
        big.width,
        big.height,
        k,
        |s| big.luminance(s) as f64,
        &big.surface,
    )
    .unwrap();
    let reference: Vec<(f64, bool)> = mean.into_iter().zip(covered).collect();
    let lit: Vec<usize> = (0..w * h).filter(|&i| reference[i].1).collect();
    let mean = lit.iter().map(|&i| reference[i].0).sum::<f64>() / lit.len() as f64;
    let mut e: Vec<f64> = lit
        .iter()
        .filter(|&&i| reference[i].0 >= 0.01 * mean)
        .map(|&i| (img.luminance(i) as f64 / reference[i].0 - 1.0).abs())
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

#[test]
fn edges_are_antialiased_like_a_supersampled_render() {
    // Issue 19's judge at a quarter of its size: the overview at 128 x 105 against the same
    // view rendered at 512 x 420 (one ray a pixel) and box filtered 4 x 4.
    let (_, big) = demo_image(512, 420, 1);
    let (g, aa) = demo_image(128, 105, 3);
    let (_, plain) = demo_image(128, 105, 1);
    let (ea, ep) = (
        against_supersampled(&aa, &big, 4),
        against_supersampled(&plain, &big, 4),
    );
    let centres = g.centre_surfaces();
    eprintln!(
        "{} edge pixels, {} further surfaces ({:.1}% more); anti-aliased: rms {:.2}% p99 {:.2}% max {:.2}%; one ray a pixel: rms {:.2}% p99 {:.2}% max {:.2}%",
        g.edges.len(),
        g.surfaces.len() - centres,
        100.0 * (g.surfaces.len() - centres) as f64 / centres as f64,
        100.0 * rms(&ea),
        100.0 * pct(&ea, 0.99),
        100.0 * pct(&ea, 1.0),
        100.0 * rms(&ep),
        100.0 * pct(&ep, 0.99),
        100.0 * pct(&ep, 1.0),
    );
    // Measured 2026-12-17: anti-aliased rms 3.8%, p99 16.5%; one ray a pixel rms 11.2%, p99
    // 73%. (At the full 512 x 420 against 2048 x 1680, where edges are a quarter of the
    // share of pixels: rms 2.0%, p99 3.9%; docs/picture.md.)
    assert!(
        rms(&ep) > 0.08 && pct(&ep, 0.99) > 0.5,
        "jagged edges are caught"
    );
    assert!(
        rms(&ea) <= 0.045 && pct(&ea, 0.99) <= 0.2 && rms(&ea) < 0.5 * rms(&ep),
        "anti-aliased against supersampled: rms {:.2}%, p99 {:.2}%",
        100.0 * rms(&ea),
        100.0 * pct(&ea, 0.99)
    );
}

#[test]
fn edge_parts_stay_within_their_budget_on_a_real_model() {
    // Sponza's atrium, where 43% of the pixels are edges: with 3 x 3 sub-samples the edge
    // pixels add at most EXTRA_SHARE of the centres' surfaces (beyond what pixels whose centre
    // sees the sky need), and every edge pixel's parts and sky still cover it whole.
    use skycore::pipeline::gbuffer::EXTRA_SHARE;
    let scene = Scene::load(&skylight_tests::assets("sponza_lod4.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let cam = skycore::scene::Camera::sponza_atrium();
    let g = GBuffer::trace_antialiased(&scene, &tracer, cam, 96, 80, 3).unwrap();
    let centres = g.index.iter().filter(|&&i| i != SKY).count();
    let extra = g.surfaces.len() - centres;
    // Pixels whose centre sees the sky keep their largest part whatever the budget.
    let forced = g
        .edges
        .iter()
        .filter(|e| g.index[e.pixel as usize] == SKY && !e.parts.is_empty())
        .count();
    // The view wants more than the budget (1.77x at 256 x 210 unbudgeted), so it is used up.
    let budget = (EXTRA_SHARE * centres as f64) as usize;
    assert_eq!(
        extra,
        budget.max(forced),
        "{extra} extra surfaces for {centres} centres ({forced} forced)"
    );
    for e in &g.edges {
        let cover: f32 = e.parts.iter().map(|p| p.1).sum::<f32>() + e.sky;
        assert!(
            (cover - 1.0).abs() < 1e-5,
            "pixel {} covered {cover}",
            e.pixel
        );
    }
}
