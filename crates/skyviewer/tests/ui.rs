//! The viewer's user interface, rendered headless by egui_kittest on wgpu (Mesa's lavapipe in
//! CI): it opens on the demo scene, the sun slider changes the picture, a material switch
//! changes only that material's pixels, and bad files open an error dialog.

mod common;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use egui::accesskit::Role;
use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};
use skyviewer::app::{App, Options, material_mask};

fn options(input: PathBuf, cache: PathBuf) -> Options {
    Options {
        input: Some(input),
        // Small enough for CI: a 40x32 coarse stage, then 160x128 with 500 codewords.
        width: 160,
        height: 128,
        codebook: Some(500),
        cache: Some(cache),
        cpu_only: false,
        screenshot: None,
        epw: None,
        // No bounce precompute but where a test asks for it (it costs seconds a view).
        bounces: 0,
    }
}

fn harness(opts: Options) -> Harness<'static, App> {
    Harness::builder()
        .with_size(egui::vec2(1100.0, 760.0))
        .wgpu()
        .build_eframe(move |cc| App::new(cc, opts))
}

/// Steps the UI until `done` holds, failing on an error or, with `what`, five minutes after
/// `t0`.
fn step_until(h: &mut Harness<'static, App>, t0: Instant, what: &str, done: &dyn Fn(&App) -> bool) {
    while !done(h.state()) {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "{what}: {:?}, error {:?}",
            h.state().status(),
            h.state().error()
        );
        assert!(
            h.state().error().is_none(),
            "error: {:?}",
            h.state().error()
        );
        h.step();
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Steps the UI until the final stage shows the current settings.
fn settle(h: &mut Harness<'static, App>) {
    step_until(h, Instant::now(), "viewer did not settle", &|a| a.settled());
    // One more pass paints the settled texture.
    h.step();
}

fn image(h: &Harness<'static, App>) -> Vec<[f32; 3]> {
    h.state().image().expect("an image").rgb.clone()
}

#[test]
fn opens_on_the_demo_scene_and_relights_on_the_gpu() {
    let cache = common::scratch("ui-open");
    let mut h = harness(options(common::demo(), cache));
    settle(&mut h);
    let app = h.state();
    assert!(app.on_gpu(), "lavapipe (or a GPU) relights the frames");
    let img = app.image().unwrap();
    assert_eq!((img.width, img.height), (160, 128));
    let surfaces = img.surface.iter().filter(|&&s| s).count();
    assert!(surfaces > 10_000, "{surfaces} surface pixels");
    // The relit picture as the UI draws it, against the stored snapshot.
    let rect = app.picture_rect().expect("a picture is drawn");
    let shot = h.render().expect("render the UI");
    // The whole window, for a look when the snapshot fails.
    let whole = std::env::temp_dir().join("skyviewer-ui-demo.png");
    shot.save(&whole).unwrap();
    eprintln!(
        "window: {} ({}x{}), picture at {rect:?}",
        whole.display(),
        shot.width(),
        shot.height()
    );
    let ppp = shot.width() as f32 / 1100.0;
    let crop = image::imageops::crop_imm(
        &shot,
        (rect.left() * ppp).round() as u32,
        (rect.top() * ppp).round() as u32,
        (rect.width() * ppp).round() as u32,
        (rect.height() * ppp).round() as u32,
    )
    .to_image();
    egui_kittest::image_snapshot_options(
        &crop,
        "demo_overview",
        &SnapshotOptions::default().threshold(2.0),
    );
}

#[test]
fn moving_the_sun_slider_changes_the_picture() {
    let cache = common::scratch("ui-sun");
    let mut h = harness(options(common::demo(), cache));
    settle(&mut h);
    let before = image(&h);
    let alt0 = h.state().settings.sun_altitude_deg;
    h.get_by_role_and_label(Role::Slider, "Sun altitude (°)")
        .set_value_accesskit(15.0);
    h.step();
    assert_eq!(h.state().settings.sun_altitude_deg, 15.0, "from {alt0}");
    settle(&mut h);
    let after = image(&h);
    let changed = before.iter().zip(&after).filter(|(a, b)| a != b).count();
    assert!(
        changed > before.len() / 2,
        "{changed} of {} pixels changed",
        before.len()
    );
}

/// A real model: Sponza (187k triangles) shows its preview stage and relights a sun move
/// there while the later stages are still computing (their precompute takes minutes; the
/// harness drops, and cancels them, once the preview has answered).
#[test]
fn sponza_shows_a_preview_and_relights_it_while_the_full_stage_computes() {
    let cache = common::scratch("ui-sponza");
    let mut opts = options(common::sponza(), cache);
    (opts.width, opts.height) = (256, 210);
    let t0 = Instant::now();
    let mut h = harness(opts);
    step_until(&mut h, t0, "no first picture", &|a| a.current());
    eprintln!(
        "Sponza: first picture after {:.2} s, {:?}",
        t0.elapsed().as_secs_f64(),
        h.state().status()
    );
    let img = h.state().image().expect("a picture").clone();
    assert_eq!(
        (img.width, img.height),
        (32, 27),
        "the preview stage (1/8 of 256 x 210)"
    );
    let before = img.rgb.clone();
    h.get_by_role_and_label(Role::Slider, "Sun altitude (°)")
        .set_value_accesskit(15.0);
    h.step();
    step_until(&mut h, t0, "the sun move did not show", &|a| {
        a.current() && a.image().is_some_and(|i| i.rgb != before)
    });
    assert!(
        !h.state().settled(),
        "the full stage is still computing: the move was answered on an earlier one"
    );
}

#[test]
fn switching_a_material_changes_only_its_pixels() {
    let cache = common::scratch("ui-material");
    let mut h = harness(options(common::demo(), cache));
    settle(&mut h);
    let before = image(&h);
    let view = h.state().view().unwrap().clone();
    let m = view
        .scene
        .material_index("brick")
        .expect("the demo has brick") as u32;
    let mask = material_mask(&view, m);
    assert!(
        mask.iter().filter(|&&x| x).count() > 500,
        "brick is in view"
    );
    h.get_by_role_and_label(Role::ComboBox, "brick").click();
    h.run_steps(2);
    h.get_by_label("aluminium").click();
    h.run_steps(2);
    assert!(
        h.state().settings.materials[m as usize].is_some(),
        "the brick preset was set"
    );
    settle(&mut h);
    let after = image(&h);
    let (mut inside, mut outside) = (0, 0);
    for i in 0..before.len() {
        if before[i] != after[i] {
            if mask[i] {
                inside += 1;
            } else {
                outside += 1;
            }
        }
    }
    assert_eq!(outside, 0, "pixels of other materials changed");
    assert!(inside > 100, "only {inside} brick pixels changed");
}

/// With bounces prepared, the bounces slider brightens the picture, and a material switch
/// changes the light the material reflects onto others: pixels of other materials change too.
#[test]
fn the_bounces_slider_adds_light_and_materials_reflect_onto_others() {
    let cache = common::scratch("ui-bounces");
    let mut opts = options(common::demo(), cache);
    opts.bounces = 2;
    let mut h = harness(opts);
    settle(&mut h);
    assert_eq!(h.state().settings.bounces, 2, "the default applies two");
    let with = image(&h);
    h.get_by_role_and_label(Role::Slider, "Bounces (prepared 2)")
        .set_value_accesskit(0.0);
    h.step();
    settle(&mut h);
    let without = image(&h);
    let lum = |p: &[f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let surface = h.state().image().unwrap().surface.clone();
    let brighter = (0..with.len())
        .filter(|&i| surface[i] && lum(&with[i]) > lum(&without[i]))
        .count();
    let darker = (0..with.len())
        .filter(|&i| surface[i] && lum(&with[i]) < lum(&without[i]) * (1.0 - 1e-5))
        .count();
    let surfaces = surface.iter().filter(|&&s| s).count();
    // Measured: 81% brighter; the rest (roofs that see only the sky) unchanged.
    assert!(
        brighter > surfaces * 3 / 4 && darker == 0,
        "{brighter} of {surfaces} surface pixels brighter with bounces, {darker} darker"
    );
    // Back to two bounces; brick to aluminium (no diffuse part): other pixels get less light.
    h.get_by_role_and_label(Role::Slider, "Bounces (prepared 2)")
        .set_value_accesskit(2.0);
    h.step();
    settle(&mut h);
    let before = image(&h);
    let view = h.state().view().unwrap().clone();
    let m = view.scene.material_index("brick").unwrap() as u32;
    let mask = material_mask(&view, m);
    h.get_by_role_and_label(Role::ComboBox, "brick").click();
    h.run_steps(2);
    h.get_by_label("aluminium").click();
    h.run_steps(2);
    settle(&mut h);
    let after = image(&h);
    let dimmer_elsewhere = (0..before.len())
        .filter(|&i| surface[i] && !mask[i] && lum(&after[i]) < lum(&before[i]))
        .count();
    assert!(
        dimmer_elsewhere > 1000,
        "only {dimmer_elsewhere} pixels of other materials lost the brick's reflected light"
    );
}

#[test]
fn bad_files_open_an_error_dialog_not_a_crash() {
    let dir = common::scratch("ui-bad");
    let corrupt = dir.join("corrupt.skyb");
    std::fs::write(&corrupt, b"SKYB but not really a basis file").unwrap();
    let broken_scene = dir.join("broken.glb");
    std::fs::write(&broken_scene, b"glTF\x02\x00\x00\x00garbage").unwrap();
    for (path, what) in [
        (dir.join("missing.glb"), "no such file"),
        (corrupt, "corrupt.skyb"),
        (broken_scene, "broken.glb"),
        (dir.join("notes.txt"), "no such file"),
    ] {
        let mut h = harness(options(path.clone(), dir.clone()));
        h.step();
        let err = h.state().error().map(str::to_string);
        let err = err.unwrap_or_else(|| panic!("no error for {}", path.display()));
        assert!(err.contains(what), "{}: {err}", path.display());
        h.get_by_label("Error");
        h.get_by_label("OK").click();
        h.step();
        assert!(h.state().error().is_none(), "the dialog closes");
    }
}

#[test]
fn the_cpu_path_shows_the_same_picture_as_the_gpu() {
    let cache = common::scratch("ui-cpu");
    let mut gpu = harness(options(common::demo(), cache.clone()));
    settle(&mut gpu);
    let mut opts = options(common::demo(), cache);
    opts.cpu_only = true;
    let mut cpu = harness(opts);
    settle(&mut cpu);
    assert!(gpu.state().on_gpu() && !cpu.state().on_gpu());
    let (a, b) = (gpu.state().image().unwrap(), cpu.state().image().unwrap());
    assert_eq!(a.surface, b.surface);
    let mut worst = 0f64;
    for i in 0..a.rgb.len() {
        let l = (b.luminance(i) as f64).max(1e-3);
        for ch in 0..3 {
            worst = worst.max((a.rgb[i][ch] as f64 - b.rgb[i][ch] as f64).abs() / l);
        }
    }
    assert!(worst <= 1e-4, "GPU vs CPU picture: {worst:.3e}");
}

#[test]
fn dragging_the_picture_orbits_and_precomputes_the_new_view_without_going_blank() {
    let cache = common::scratch("ui-orbit");
    let mut h = harness(options(common::demo(), cache));
    settle(&mut h);
    let before = h.state().view().unwrap().file.gbuffer.camera;
    let rect = h.state().picture_rect().unwrap();
    let (from, to) = (rect.center(), rect.center() + egui::vec2(60.0, 0.0));
    h.hover_at(from);
    h.step();
    h.drag_at(from);
    h.step();
    for k in 1..=6 {
        h.hover_at(from + (to - from) * (k as f32 / 6.0));
        h.step();
        // The old picture stays up while the camera moves.
        assert!(h.state().image().is_some(), "the picture went blank");
    }
    h.drop_at(to);
    h.step();
    settle(&mut h);
    let after = h.state().view().unwrap().file.gbuffer.camera;
    assert_ne!(
        before.eye, after.eye,
        "the drag moved the camera and a new view was precomputed"
    );
}

#[test]
fn a_weather_file_drives_the_sky_and_its_hour_slider_relights() {
    let dir = common::scratch("weather");
    let mut opts = options(common::demo(), dir);
    opts.epw = Some(common::assets().join("tmy_45.000_8.000_2005_2023.epw"));
    let mut h = harness(opts);
    settle(&mut h);
    let w = h
        .state()
        .settings
        .weather
        .clone()
        .expect("the weather file's hour drives the sky");
    assert_eq!((w.month, w.day, w.hour), (6, 21, 13));
    let noon = image(&h);
    h.state_mut().weather.as_mut().unwrap().hour = 18;
    h.step();
    settle(&mut h);
    assert_eq!(h.state().settings.weather.as_ref().unwrap().hour, 18);
    let evening = image(&h);
    let mean = |v: &[[f32; 3]]| v.iter().map(|p| p[1] as f64).sum::<f64>() / v.len() as f64;
    assert!(
        mean(&evening) < 0.8 * mean(&noon),
        "{} vs {}",
        mean(&evening),
        mean(&noon)
    );
    h.get_by_label("Perez sky and sun from the weather file");
}

#[test]
fn the_year_on_a_floor_grid_draws_over_the_picture() {
    let dir = common::scratch("study");
    let mut opts = options(common::demo(), dir);
    opts.epw = Some(common::assets().join("tmy_45.000_8.000_2005_2023.epw"));
    let mut h = harness(opts);
    settle(&mut h);
    h.state_mut().weather.as_mut().unwrap().study.spacing = 4.0;
    h.get_by_label("Compute the year").click();
    h.step();
    assert!(
        h.state().weather.as_ref().unwrap().study.running.is_some(),
        "the button starts the study"
    );
    let t0 = Instant::now();
    while h.state().weather.as_ref().unwrap().study.result.is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "the study did not finish"
        );
        let w = h.state().weather.as_ref().unwrap();
        assert!(
            w.study.running.is_some(),
            "the study failed: {:?}",
            h.state().error()
        );
        std::thread::sleep(Duration::from_millis(50));
        h.step();
    }
    let r = h
        .state()
        .weather
        .as_ref()
        .unwrap()
        .study
        .result
        .clone()
        .unwrap();
    assert!(r.sensors.len() > 100 && r.metrics.len() == r.sensors.len());
    // The open paving far from the buildings is daylit most occupied hours.
    assert!(r.metrics.iter().any(|m| m.da300 > 0.85));
    h.get_by_label("Show on the picture");
    h.run();
}
