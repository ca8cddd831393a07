//! The viewer's "Export PNG / EXR" writes the same bytes as `skycli render` run with the
//! command line the viewer reports for those settings.

use std::path::PathBuf;
use std::process::Command;

use skycore::display::FalseColor;
use skycore::material::Shading;
use skyviewer::job::{self, Stage};
use skyviewer::settings::{Exposure, Presentation, Settings};

mod common;

fn scratch() -> PathBuf {
    common::scratch("viewer-export", "export")
}

#[test]
fn viewer_exports_equal_skycli_render_with_the_reported_command() {
    let dir = scratch();
    let demo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.glb");
    let (scene, tracer) = job::load_scene(&demo).unwrap();
    let camera = scene.camera("overview").copied().unwrap();
    let stage = Stage {
        width: 96,
        height: 80,
        degree: 8,
        bands: 16,
        accuracy: skycore::pipeline::precompute::Accuracy::Balanced,
        antialias: skycore::pipeline::precompute::Accuracy::Balanced.antialias(),
        march: false,
        codebook: Some(400),
        bounces: 2,
    };
    let (view, _) = job::load_or_compute(
        Some(&dir),
        &scene,
        &tracer,
        &demo,
        camera,
        &stage,
        None,
        &|_| {},
    )
    .unwrap();
    let brick = scene.material_index("brick").unwrap();
    let metal = scene.material_index("metal").unwrap();
    let mut cases = Vec::new();
    let mut s = Settings::new(&view.scene, 8);
    cases.push(("auto.png", s.clone()));
    s.sun_altitude_deg = 17.5;
    s.sun_azimuth_deg = 131.25;
    s.degree = 6;
    s.view = Presentation::Picture(Exposure::Ev100(13.5));
    s.materials[brick] = Some(Shading::GltfColor {
        base: [0.6, 0.25, 0.125],
        metallic: 0.0,
        roughness: 0.75,
    });
    s.materials[metal] = Some(Shading::Aluminium { slope: 0.2 });
    s.zenith_luminance = Some(6500.0);
    s.sun_illuminance = Some(72_000.0);
    s.bounces = 1;
    cases.push(("fixed.png", s.clone()));
    cases.push(("linear.exr", s.clone()));
    // A weather file's hour: the Perez sky and sun of 21 June, hour 10.
    let epw_path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/tmy_45.000_8.000_2005_2023.epw");
    let epw = skycore::weather::Epw::open(&epw_path).unwrap();
    let r = *epw.record(6, 21, 10).unwrap();
    let sun = epw.sun(&r).unwrap();
    let mut w = s.clone();
    w.weather = Some(skyviewer::settings::WeatherHour {
        path: epw_path,
        month: 6,
        day: 21,
        hour: 10,
        input: r.perez_input(),
    });
    w.sun_altitude_deg = sun.altitude.to_degrees();
    w.sun_azimuth_deg = sun.azimuth.to_degrees();
    w.zenith_luminance = None;
    w.sun_illuminance = None;
    cases.push(("weather.png", w));
    s.view = Presentation::FalseColor(Some(FalseColor::new(100.0, 100_000.0).unwrap()));
    s.sky = skycore::sky::SkyModel::Cie(7);
    s.direct_sun = false;
    cases.push(("false.png", s.clone()));
    s.view = Presentation::FalseColor(None);
    cases.push(("false-auto.png", s));
    for (name, settings) in cases {
        let ours = dir.join(format!("viewer-{name}"));
        let cmd = skyviewer::export_view(&view, &settings, &ours).unwrap();
        // The reported command, with the output renamed.
        let mut args: Vec<String> = cmd.split(' ').skip(1).map(str::to_string).collect();
        let theirs = dir.join(format!("cli-{name}"));
        *args.last_mut().unwrap() = theirs.display().to_string();
        let out = Command::new(env!("CARGO_BIN_EXE_skycli"))
            .args(&args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (a, b) = (
            std::fs::read(&ours).unwrap(),
            std::fs::read(&theirs).unwrap(),
        );
        assert!(a.len() > 100, "{name}");
        assert!(a == b, "{name}: viewer export differs from `{cmd}`");
    }
}
