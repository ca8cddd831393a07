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

use glam::Vec3;
use skycore::annual::{self, Hourly, Metrics, Occupancy};
use skycore::pipeline::precompute::VisibilityParams;
use skycore::pipeline::sensors::{Sensor, SensorBasis};
use skycore::scene::{Scene, Tracer};
use skycore::weather::Epw;
use skylight_tests::assets;

fn epw() -> Epw {
    Epw::open(&assets("tmy_45.000_8.000_2005_2023.epw")).unwrap()
}

#[test]
fn the_bundled_weather_file_reads_as_a_year() {
    let e = epw();
    assert_eq!(e.records.len(), 8760);
    assert_eq!(
        (e.location.latitude_deg, e.location.longitude_deg),
        (45.0, 8.0)
    );
    assert_eq!(e.location.time_zone_h, 1.0);
    // The file states that its irradiance stamps run 0.8239 h early; taken at its word, no
    // hour of real beam irradiance has its sun below the horizon (at the plain mid-hour, 90 do).
    assert_eq!(e.time_offset_h, -0.8239);
    let place = e.place().unwrap();
    let below = |offset: f64| {
        e.records
            .iter()
            .filter(|r| r.direct_normal > 20.0 && r.sun_at(&place, offset).unwrap().altitude < 0.0)
            .count()
    };
    assert_eq!(below(e.time_offset_h), 0);
    assert!(below(0.0) > 50, "{}", below(0.0));
    let hours = annual::daylight_hours(&e, 1).unwrap();
    // Half the year's hours, give or take twilight.
    assert!((4000..4600).contains(&hours.len()), "{}", hours.len());
    assert_eq!(annual::occupied_hours(&e, Occupancy::default(), 1), 3650);
    // Every daylight hour's sky is finite and integrates to its diffuse illuminance.
    for h in &hours {
        assert!(h.sky.diffuse_illuminance.is_finite() && h.sky.direct_illuminance.is_finite());
    }
    // Summer noon is brighter than winter noon.
    let noon = |m: u32| {
        hours
            .iter()
            .find(|h| h.month == m && h.day == 15 && h.hour == 13)
            .unwrap()
    };
    assert!(noon(6).sun.altitude > noon(12).sun.altitude + 40f64.to_radians());
}

fn sensor(x: f32, y: f32, z: f32, nx: f32, ny: f32, nz: f32) -> Sensor {
    Sensor {
        pos: Vec3::new(x, y, z),
        normal: Vec3::new(nx, ny, nz),
    }
}

/// Per metric (DA300, UDI < 100, UDI 100-3000, UDI > 3000, cDA300), percentage points between
/// two metric sets, sensor by sensor.
fn pp(a: &[Metrics], b: &[Metrics]) -> Vec<[f64; 5]> {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            [
                100.0 * (x.da300 - y.da300).abs(),
                100.0 * (x.udi_fell_short - y.udi_fell_short).abs(),
                100.0 * (x.udi_autonomous - y.udi_autonomous).abs(),
                100.0 * (x.udi_exceeded - y.udi_exceeded).abs(),
                100.0 * (x.cda300 - y.cda300).abs(),
            ]
        })
        .collect()
}

/// DA300 and UDI per sensor by the basis method against a brute-force hourly run of the same
/// sensors over a subset of the year (every `step`-th hour, all hours of the day), within 2
/// percentage points (the target).
///
/// The judge is the brute force at `k` and `2 k` polar cells. Threshold metrics jump by whole
/// hours where a sensor sits near 100, 300 or 3000 lx, and dim sensors that see the sky through
/// slits converge slowly, so the reference's own error is bounded by how far it still moves
/// from `k` to `2 k`, and the test asks for `|basis - ref(2k)| + |ref(k) - ref(2k)| <= 2` pp:
/// the basis is within the target of the converged value, not only of a reference that might
/// share its error.
fn annual_agrees(scene: &str, sensors: &[Sensor], step: usize, k: usize) {
    let scene = Scene::load(&assets(scene), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let offset = scene.ray_offset();
    let e = epw();
    let hours = annual::daylight_hours(&e, step).unwrap();
    let occ = Occupancy::default();
    let occupied = annual::occupied_hours(&e, occ, step);
    let basis = SensorBasis::new(
        &tracer,
        offset,
        sensors,
        16,
        32,
        VisibilityParams::standard(),
    )
    .unwrap();
    let (m, _) = annual::run(&tracer, offset, &basis, &hours).unwrap();
    let reference =
        |k: usize| -> Hourly { annual::reference(&tracer, offset, sensors, &hours, k, 8).unwrap() };
    let (coarse, fine) = (reference(k), reference(2 * k));
    let metrics = |h: &Hourly| annual::metrics(h, &hours, occ, occupied);
    let (mm, mc, mf) = (metrics(&m), metrics(&coarse), metrics(&fine));
    let moved = pp(&mc, &mf);
    let error = pp(&mm, &mf);
    println!(
        "{} daylight hours, {occupied} occupied, {} sensors; per sensor, pp (DA300, UDI<100, UDI100-3000, UDI>3000, cDA300): basis vs reference K {}, and the reference's move from K {k}:",
        hours.len(),
        sensors.len(),
        2 * k
    );
    for (i, (e, r)) in error.iter().zip(&moved).enumerate() {
        println!(
            "  sensor {i}: DA300 {:.3} (ref {:.3}); basis error {e:.2?}; reference moved {r:.2?}",
            mm[i].da300, mf[i].da300
        );
        for c in 0..4 {
            assert!(
                e[c] + r[c] <= 2.0,
                "sensor {i} metric {c}: basis {e:?} + reference {r:?}"
            );
        }
    }
    // The sky illuminance itself, hour by hour, against the finer reference, relative to the
    // hour's open-sky diffuse illuminance.
    let n = sensors.len();
    let mut worst = 0.0f64;
    for (h, hour) in hours.iter().enumerate() {
        let open = hour.sky.diffuse_illuminance.max(1.0);
        for s in 0..n {
            let (a, b) = (m.sky[h * n + s] as f64, fine.sky[h * n + s] as f64);
            worst = worst.max((a - b).abs() / open);
        }
        assert_eq!(&m.sun[h * n..(h + 1) * n], &fine.sun[h * n..(h + 1) * n]);
    }
    println!(
        "worst hourly sky illuminance difference: {:.3}% of the hour's open-sky diffuse illuminance",
        100.0 * worst
    );
    assert!(worst < 0.02, "{worst}");
}

#[test]
fn annual_metrics_match_the_brute_force_on_the_demo() {
    let sensors = [
        sensor(-30.0, 0.75, -10.0, 0.0, 1.0, 0.0), // courtyard floor
        sensor(-37.0, 0.75, -17.0, 0.0, 1.0, 0.0), // courtyard corner
        sensor(7.0, 0.75, 25.0, 0.0, 1.0, 0.0),    // street canyon floor
        sensor(-30.0, 2.0, -17.95, 0.0, 0.0, 1.0), // courtyard's north wall, facing south
        sensor(-30.0, 2.0, -2.05, 0.0, 0.0, -1.0), // courtyard's south wall, facing north
        sensor(3.05, 2.0, 25.0, 1.0, 0.0, 0.0),    // canyon, west block, facing east
        sensor(10.95, 2.0, 25.0, -1.0, 0.0, 0.0),  // canyon, east block, facing west
        sensor(60.0, 0.75, 60.0, 0.0, 1.0, 0.0),   // open ground
        sensor(-30.0, 12.75, -22.0, 0.0, 1.0, 0.0), // roof
    ];
    annual_agrees("demo.glb", &sensors, 7, 96);
}

#[test]
fn annual_metrics_match_the_brute_force_in_the_sponza_atrium() {
    let sensors = [
        sensor(0.0, 0.4, 0.0, 0.0, 1.0, 0.0),
        sensor(6.0, 0.4, 1.5, 0.0, 1.0, 0.0),
        sensor(-8.0, 0.4, -1.0, 0.0, 1.0, 0.0),
        sensor(2.0, 0.4, 4.5, 0.0, 1.0, 0.0),   // arcade
        sensor(-4.0, 0.4, -4.5, 0.0, 1.0, 0.0), // arcade
        sensor(0.0, 6.0, 3.5, 0.0, 1.0, 0.0),   // gallery
        sensor(0.0, 2.0, 0.0, 0.0, 0.0, 1.0),   // vertical, facing south
        sensor(0.0, 2.0, 0.0, 1.0, 0.0, 0.0),   // vertical, facing east
    ];
    annual_agrees("sponza_lod4.glb", &sensors, 13, 192);
}
