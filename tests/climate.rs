//! Climate-based daylight: the Perez all-weather sky against Radiance's `gendaylit`, the EPW
//! reader, and the annual study against a brute-force hourly run.

use skycore::sky::Sun;
use skycore::sky::perez::{PerezInput, PerezParams, PerezSky, direction, relative_illuminance};
use std::f64::consts::{FRAC_PI_2, PI};

/// One row of `data/perez_gendaylit.csv` (see `data/perez_gendaylit.sh`).
struct Case {
    altitude: f64,
    input: PerezInput,
    epsilon: f64,
    delta: f64,
    water: f64,
    coefficients: [f64; 5],
    direct_efficacy: f64,
    diffuse_efficacy: f64,
}

fn gendaylit_cases() -> Vec<Case> {
    let text = include_str!("data/perez_gendaylit.csv");
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            assert_eq!(v.len(), 14, "{l}");
            Case {
                altitude: v[0],
                input: PerezInput {
                    direct_normal: v[1],
                    diffuse_horizontal: v[2],
                    dew_point: v[3],
                    day_of_year: 0.0,
                },
                epsilon: v[4],
                delta: v[5],
                water: v[6],
                coefficients: [v[7], v[8], v[9], v[10], v[11]],
                direct_efficacy: v[12],
                diffuse_efficacy: v[13],
            }
        })
        .collect()
}

/// The Perez sky against 30 cases of Radiance's `gendaylit` (the reference implementation of
/// Perez's own group's co-authors at Fraunhofer ISE, with the paper's Table 1 in its source):
/// sky condition, coefficients, both efficacies, and the absolute luminance over the sky
/// within 1% (the target); coefficients to the 6 decimals gendaylit prints.
#[test]
fn perez_sky_matches_gendaylit() {
    let cases = gendaylit_cases();
    assert!(cases.len() >= 30);
    let mut worst_luminance = 0.0f64;
    let mut worst_efficacy = 0.0f64;
    for c in &cases {
        let sun = Sun::from_degrees(c.altitude, 180.0).unwrap();
        let sky = PerezSky::new(c.input, sun).unwrap();
        let p = sky.params.expect("diffuse light");
        let what = format!(
            "alt {} dn {} dh {} td {}",
            c.altitude, c.input.direct_normal, c.input.diffuse_horizontal, c.input.dew_point
        );
        if c.epsilon < 11.9 {
            assert!(
                (p.epsilon - c.epsilon).abs() < 2e-4 * c.epsilon,
                "{what}: epsilon {} vs {}",
                p.epsilon,
                c.epsilon
            );
        } else {
            assert_eq!(p.bin, 7, "{what}");
        }
        // gendaylit prints 4 decimals (with -ang it takes day 0, as the cases here do).
        assert!(
            (p.delta - c.delta).abs() < 1e-4,
            "{what}: delta {} vs {}",
            p.delta,
            c.delta
        );
        assert!(
            (p.water - c.water).abs() < 1e-4,
            "{what}: water {} vs {}",
            p.water,
            c.water
        );
        for (k, (ours, theirs)) in p.coefficients.iter().zip(c.coefficients).enumerate() {
            assert!(
                (ours - theirs).abs() < 1e-5 + 1e-6 * theirs.abs(),
                "{what}: coefficient {k}: {ours} vs {theirs}"
            );
        }
        let de = (p.diffuse_efficacy() - c.diffuse_efficacy).abs() / c.diffuse_efficacy;
        worst_efficacy = worst_efficacy.max(de);
        if c.input.direct_normal > 0.0 {
            let e = (p.direct_efficacy() - c.direct_efficacy).abs() / c.direct_efficacy;
            worst_efficacy = worst_efficacy.max(e);
            let lux = c.input.direct_normal * c.direct_efficacy;
            assert!(
                (sky.direct_illuminance - lux).abs() < 0.01 * lux,
                "{what}: sun {} vs {lux}",
                sky.direct_illuminance
            );
        }
        // Absolute luminance: gendaylit's coefficients and diffuse illuminance, normalised by a
        // converged quadrature (gendaylit's own 145-point sum is coarser; the luminance it
        // writes differs from the converged one by that sum's error).
        let theirs = PerezParams {
            coefficients: c.coefficients,
            ..p
        };
        let sun_dir = direction(FRAC_PI_2 - c.altitude.to_radians(), PI);
        let scale = c.input.diffuse_horizontal * c.diffuse_efficacy
            / relative_illuminance(&theirs, sun_dir, 1024);
        for i in 0..18 {
            for j in 0..36 {
                let zeta = (i as f64 * 5.0 + 2.5).to_radians();
                let dir = direction(zeta, (j as f64 * 10.0).to_radians());
                let gamma = dir.dot(sun_dir).clamp(-1.0, 1.0).acos();
                let want = scale * theirs.relative(dir.y, gamma);
                let got = sky.luminance(dir);
                worst_luminance = worst_luminance.max((got - want).abs() / want);
            }
        }
    }
    println!(
        "worst luminance error {:.4}%, worst efficacy error {:.4}%",
        100.0 * worst_luminance,
        100.0 * worst_efficacy
    );
    assert!(worst_efficacy < 0.01, "efficacy {worst_efficacy}");
    assert!(worst_luminance < 0.01, "luminance {worst_luminance}");
}
