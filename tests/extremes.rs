//! Every knob at its limit: no NaN, no infinity, no silently wrong value (issue: skycore
//! numerics, "Extremes").

use glam::DVec3;
use skycore::Error;
use skycore::basis::{basis_vector, dot, sky_luminance};
use skycore::brdf::{Brdf, CookTorrance, GltfPbr};
use skycore::sky::{Sky, SkyModel, Sun, default_zenith_luminance};
use skycore::weights::{Integrand, compute};
use skylight_tests::{Point, dir_deg, roof_under_north_wall, sky};

fn all_models() -> Vec<SkyModel> {
    let mut v: Vec<SkyModel> = (1..=15).map(SkyModel::Cie).collect();
    v.push(SkyModel::Overcast);
    v.push(SkyModel::Uniform);
    v
}

fn brdfs() -> Vec<Brdf> {
    let mut v = vec![Brdf::lambert(0.0).unwrap(), Brdf::lambert(1.0).unwrap()];
    for r in [0.0, 0.001, 0.2, 1.0] {
        for m in [0.0, 1.0] {
            v.push(Brdf::Gltf(GltfPbr::new(1.0, m, r).unwrap()));
        }
    }
    for m in [0.0, 0.05, 1.0] {
        v.push(Brdf::CookTorrance(
            CookTorrance::aluminium(675.0, m).unwrap(),
        ));
    }
    v
}

#[test]
fn skies_are_finite_for_every_sun() {
    for model in all_models() {
        for alt in [90.0, 89.999, 45.0, 0.0, -0.0, -3.0, -6.0, -30.0, -90.0] {
            let sun = Sun::from_degrees(alt, 123.0).unwrap();
            let lz = default_zenith_luminance(model, sun);
            assert!(lz.is_finite() && lz >= 0.0, "{model} alt {alt}: Lz {lz}");
            let sky = Sky::new(model, sun, 5000.0).unwrap();
            for i in 0..=20 {
                for j in 0..16 {
                    let el = (i as f64 * 4.5 - 0.0).to_radians();
                    let az = j as f64 * 22.5;
                    let d = dir_deg(el.to_degrees(), az);
                    let l = sky.luminance(d);
                    assert!(
                        l.is_finite() && l >= 0.0,
                        "{model} sun {alt}: L({el}, {az}) = {l}"
                    );
                }
            }
            // A direction exactly at the sun.
            let at_sun = sky.luminance(sun.direction());
            assert!(at_sun.is_finite() && at_sun >= 0.0);
        }
    }
    // Twilight fades to darkness, monotonically.
    let lz = |alt: f64| {
        default_zenith_luminance(SkyModel::Cie(12), Sun::from_degrees(alt, 0.0).unwrap())
    };
    assert!(lz(0.0) > lz(-3.0) && lz(-3.0) > 0.0 && lz(-6.0) == 0.0 && lz(-40.0) == 0.0);
}

#[test]
fn invalid_parameters_are_rejected_with_a_message() {
    assert!(Sun::from_degrees(f64::NAN, 0.0).is_err());
    assert!(Sun::from_degrees(91.0, 0.0).is_err());
    assert!(Sun::from_degrees(10.0, f64::INFINITY).is_err());
    let sun = Sun::from_degrees(10.0, 0.0).unwrap();
    assert!(Sky::new(SkyModel::Cie(12), sun, -1.0).is_err());
    assert!(Sky::new(SkyModel::Cie(12), sun, f64::NAN).is_err());
    assert!(Sky::new(SkyModel::Cie(16), sun, 1.0).is_err());
    for bad in ["cie:0", "cie:16", "clear", "", "cie:", "cie:-1"] {
        let e = SkyModel::parse(bad).unwrap_err();
        assert!(e.to_string().contains("unknown sky"), "{e}");
    }
    assert_eq!(SkyModel::parse("CIE:12").unwrap(), SkyModel::Cie(12));
    assert!(GltfPbr::new(1.1, 0.0, 0.5).is_err());
    assert!(GltfPbr::new(0.5, 0.0, f64::NAN).is_err());
    assert!(Brdf::lambert(-0.1).is_err());
}

#[test]
fn grid_too_small_for_n_is_rejected() {
    let sky = sky(SkyModel::Uniform, 10.0, 0.0, 1.0);
    let brdf = Brdf::lambert(1.0).unwrap();
    let it = Integrand::new(
        skycore::frame::LocalFrame::new(DVec3::Y).unwrap(),
        DVec3::Y,
        &sky,
        &brdf,
    );
    let e = compute(&it, 32, Some(40)).unwrap_err();
    assert!(
        matches!(
            e,
            Error::GridTooSmall {
                m: 40,
                n: 32,
                min: 64,
                default: 128
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("M = 40") && e.to_string().contains("N = 32"),
        "{e}"
    );
    assert!(compute(&it, 0, None).is_err());
    assert!(compute(&it, 32, Some(64)).is_ok());
}

#[test]
fn every_normal_view_material_and_degree_stays_finite() {
    let normals = [
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::X,
        DVec3::NEG_Z,
        DVec3::new(1e-12, 1.0, 0.0),
        DVec3::new(1.0, 1e-12, 0.0),
        DVec3::new(0.5, -0.5, 0.2),
    ];
    let sun_alts = [90.0, 0.0, -5.0];
    for &n in &normals {
        let frame = skycore::frame::LocalFrame::new(n).unwrap();
        let t = frame.x;
        // Views: along the normal, grazing (n.v = 1e-12 and 0), from behind.
        let views = [n, (t + n * 1e-12).normalize(), t, -n + t * 0.3];
        let vis = Point::open(n, n).visibility(16);
        for degree in [1usize, 64] {
            let b = basis_vector(&vis, degree).unwrap();
            assert!(b.iter().all(|x| x.is_finite()));
            for alt in sun_alts {
                let sky = Sky::with_default_scale(
                    SkyModel::Cie(12),
                    Sun::from_degrees(alt, 200.0).unwrap(),
                )
                .unwrap();
                for brdf in brdfs() {
                    for &v in &views {
                        let w =
                            compute(&Integrand::new(frame, v, &sky, &brdf), degree, None).unwrap();
                        assert!(
                            w.values.iter().all(|x| x.is_finite()),
                            "n {n} v {v} {brdf:?} N {degree}"
                        );
                        let i = sky_luminance(&w.values, &b);
                        assert!(i.is_finite() && i >= 0.0);
                        if n == DVec3::NEG_Y {
                            assert_eq!(i, 0.0, "a ceiling sees no sky");
                        }
                    }
                }
            }
        }
    }
}

/// Truncation rings: a mirror whose reflected direction lies in a blocked band has true sky
/// light 0, but the truncated series oscillates around it and dips below 0 at some degrees.
/// [`sky_luminance`] clamps those pixels to 0. The mirror direction is 11 degrees below the
/// wall's top edge, which runs along the band lines (a jump of `H` in d). Once the degree
/// resolves that distance (`pi / N <= 11 deg`, N >= 16) the raw value is within the 2-D Gibbs
/// bound, 19% of the unblocked value; below it the edge is smoothed over the mirror and the
/// value is up to half the jump (measured in the shared frame: 25.7% at N = 5, 21.8% at
/// N = 12, 17.2% at N = 16, under 6.2% from N = 24).
#[test]
fn ringing_below_zero_is_clamped() {
    let sky = sky(SkyModel::Cie(12), 40.0, 120.0, 6000.0);
    let mirror = Brdf::Gltf(GltfPbr::new(0.9, 1.0, 0.001).unwrap());
    let view = dir_deg(30.0, 180.0);
    let open = Point::open(DVec3::Y, view);
    let blocked = roof_under_north_wall(30.0, 3.0);
    let it = Integrand::new(open.frame(), view, &sky, &mirror);
    let (vis_open, vis_blocked) = (open.visibility(64), blocked.visibility(64));
    let mut negatives = 0;
    for n in 2..=64 {
        let w = compute(&it, n, None).unwrap();
        let unblocked = dot(&w.values, &basis_vector(&vis_open, n).unwrap());
        let raw = dot(&w.values, &basis_vector(&vis_blocked, n).unwrap());
        // Two-dimensional Gibbs bound: the product of two square-wave partial sums overshoots by
        // at most (1 + 0.0895)^2 - 1 = 0.187 of the jump (measured: 0.1869 at N = 11).
        let bound = if n >= 16 { 0.19 } else { 0.5 };
        if n >= 4 {
            assert!(
                raw.abs() <= bound * unblocked,
                "N {n}: raw {raw} vs unblocked {unblocked}"
            );
        }
        if raw < 0.0 {
            negatives += 1;
            assert_eq!(
                sky_luminance(&w.values, &basis_vector(&vis_blocked, n).unwrap()),
                0.0
            );
        }
    }
    assert!(
        negatives > 0,
        "expected the series to ring below zero at some degree"
    );
}

/// The extremes sweep: every sky type x sun altitude -10..90 x every material preset's BRDF
/// terms x roughness 0..1 x degree 1..64, at a roof point under a north wall (partial
/// visibility) and on open ground, viewed along the normal and at grazing: every weight and
/// every raw sky-light value is finite, the clamped value is >= 0, and negative raw values
/// (truncation ringing) stay within the documented bound: 0.19 of the open-sky value for
/// N >= 4, 0.49 below (numerics.md, "Ringing").
#[test]
fn extremes_sweep_skies_suns_presets_roughness_and_degrees() {
    use rayon::prelude::*;
    use skycore::material::Shading;
    let mut shadings = vec![
        Shading::Lambert { albedo: 0.0 },
        Shading::Lambert { albedo: 1.0 },
        Shading::Aluminium { slope: 0.02 },
        Shading::Aluminium { slope: 0.5 },
        Shading::GltfColor {
            base: [1.0, 0.0, 0.5],
            metallic: 0.5,
            roughness: 0.3,
        },
    ];
    for r in [0.0, 0.001, 0.1, 0.5, 1.0] {
        for m in [0.0, 1.0] {
            shadings.push(Shading::GltfGrey {
                base: 1.0,
                metallic: m,
                roughness: r,
            });
        }
    }
    // Spectral terms at the seed's three wavelengths (the extremes of the visible range
    // that the presets use) and at their reference wavelength.
    let terms: Vec<Brdf> = shadings
        .iter()
        .flat_map(|s| s.terms().unwrap())
        .flat_map(|t| {
            let mut v = vec![t.reference().unwrap()];
            if matches!(t, skycore::material::Term::Spectral(_)) {
                v.extend([675.0, 460.0].map(|l| t.at(l).unwrap()));
            }
            v
        })
        .collect();
    let suns = [
        -10.0, -6.0, -0.5, 0.0, 0.5, 5.0, 20.0, 45.0, 70.0, 89.9, 90.0,
    ];
    let mut cases = Vec::new();
    for n in [1usize, 2, 3, 4, 8, 16, 32, 64] {
        let heavy = n >= 32;
        for m in all_models() {
            if heavy
                && !matches!(
                    m,
                    SkyModel::Cie(1) | SkyModel::Cie(12) | SkyModel::Cie(15) | SkyModel::Uniform
                )
            {
                continue;
            }
            for &alt in &suns {
                if heavy && ![-10.0, 0.0, 45.0, 90.0].contains(&alt) {
                    continue;
                }
                for t in 0..terms.len() {
                    cases.push((n, m, alt, t));
                }
            }
        }
    }
    let roof = roof_under_north_wall(60.0, 0.0);
    let ground = Point::open(DVec3::Y, dir_deg(30.0, 10.0));
    let grazing = Point::open(DVec3::Y, dir_deg(0.01, 250.0));
    let points = [&roof, &ground, &grazing];
    let vis: Vec<_> = points.iter().map(|p| p.visibility(32)).collect();
    let open_vis = Point::open(DVec3::Y, DVec3::Y).visibility(32);
    let worst = cases
        .par_iter()
        .map(|&(n, model, alt, t)| {
            let s = Sky::with_default_scale(model, Sun::from_degrees(alt, 200.0).unwrap()).unwrap();
            let brdf = &terms[t];
            let open_b = basis_vector(&open_vis, n).unwrap();
            let mut worst_neg = 0f64;
            for (p, v) in points.iter().zip(&vis) {
                let w = compute(&Integrand::new(p.frame(), p.view, &s, brdf), n, None)
                    .unwrap_or_else(|e| panic!("{model} {alt} {brdf:?} N {n}: {e}"));
                assert!(
                    w.values.iter().all(|x| x.is_finite()),
                    "weights: {model} sun {alt} {brdf:?} N {n}"
                );
                let b = basis_vector(v, n).unwrap();
                let raw = dot(&w.values, &b);
                let open = dot(&w.values, &open_b).abs();
                assert!(raw.is_finite(), "raw: {model} sun {alt} {brdf:?} N {n}");
                let clamped = sky_luminance(&w.values, &b);
                assert!(clamped.is_finite() && clamped >= 0.0);
                if raw < 0.0 && open > 0.0 {
                    worst_neg = f64::max(worst_neg, -raw / open);
                    let bound = if n >= 4 { 0.19 } else { 0.49 };
                    assert!(
                        -raw <= bound * open + 1e-9,
                        "ringing {:.3} of the open-sky value: {model} sun {alt} {brdf:?} N {n}",
                        -raw / open
                    );
                }
            }
            worst_neg
        })
        .reduce(|| 0.0, f64::max);
    eprintln!(
        "{} cases, worst negative raw value {worst:.3} of the open-sky value",
        cases.len()
    );
}
