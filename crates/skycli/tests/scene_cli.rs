//! The scene commands end to end on the demo scene: precompute, render, reference, compare,
//! sensors; and every kind of bad input as one line on stderr with exit status 1.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::{asset, fails, skycli};

fn scratch(name: &str) -> PathBuf {
    common::scratch("test", name)
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = skycli(args);
    assert_eq!(code, 0, "{args:?}\n{out}\n{err}");
    out
}

const DIFFUSE: [&str; 10] = [
    "--material",
    "paving=lambert:0.4",
    "--material",
    "brick=lambert:0.4",
    "--material",
    "concrete=lambert:0.5",
    "--material",
    "plaster=lambert:0.7",
    "--material",
    "metal=lambert:0.8",
];

#[test]
fn precompute_render_and_compare_with_the_reference() {
    let d = scratch("e2e");
    let p = |n: &str| d.join(n).display().to_string();
    let demo = asset("demo.glb");
    let view = ["--camera", "street", "--width", "48", "--height", "40"];
    let sun = ["--sun-altitude", "50", "--sun-azimuth", "160"];
    let mut a = vec!["precompute", &demo];
    a.extend(view);
    let basis = p("v.skyb");
    a.extend(["--degree", "16", "--bands", "32", "-o", &basis, "--quiet"]);
    ok(&a);

    let (exr, png, refx) = (p("m.exr"), p("m.png"), p("r.exr"));
    let mut r = vec!["render", basis.as_str(), "--timings", "-o", &exr];
    r.extend(sun);
    r.extend(DIFFUSE);
    let (code, _, err) = skycli(&r);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("relight"),
        "--timings prints the stages: {err}"
    );
    let mut r = vec!["render", basis.as_str(), "-o", &png, "--degree", "10"];
    r.extend(sun);
    ok(&r);
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (48, 40));

    let mut f = vec![
        "reference",
        &demo,
        "-o",
        &refx,
        "--quiet",
        "--samples",
        "48",
    ];
    f.extend(view);
    f.extend(sun);
    f.extend(DIFFUSE);
    ok(&f);
    let heat = p("heat.png");
    let out = ok(&["compare", &exr, &refx, "--heatmap", &heat]);
    let max: f64 = out
        .split("max ")
        .nth(1)
        .and_then(|s| s.split('%').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no max in '{out}'"));
    // Diffuse target at N = 16, 32 bands: 2% (the reference at K = 48 adds up to ~0.7%).
    assert!(max < 2.0, "{out}");
    assert!(Path::new(&heat).is_file());
    // An image against itself: zero.
    let same = ok(&["compare", &refx, &refx]);
    assert!(same.contains("max 0.0000%"), "{same}");
}

#[test]
fn sensors_write_one_row_per_point_in_order() {
    let d = scratch("sensors");
    let pts = d.join("p.csv");
    std::fs::write(
        &pts,
        "x,y,z,nx,ny,nz\n0,200,0,0,1,0\n7,0,25,0,1,0\n3.01,5,25,1,0,0\n0,200,0,0,0,1\n",
    )
    .unwrap();
    let out = d.join("o.csv").display().to_string();
    let demo = asset("demo.glb");
    ok(&[
        "sensors",
        &demo,
        "--points",
        pts.to_str().unwrap(),
        "--sky",
        "uniform",
        "--zenith-luminance",
        "1000",
        "-o",
        &out,
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(text.starts_with("x,y,z,nx,ny,nz,illuminance_lux"), "{text}");
    assert_eq!(rows.len(), 4);
    // High above the scene: pi L on a roof, pi L / 2 on a wall; in input order.
    assert!(
        (rows[0][6] / (std::f64::consts::PI * 1000.0) - 1.0).abs() < 1e-3,
        "{text}"
    );
    assert!(
        (rows[3][6] / (std::f64::consts::PI * 500.0) - 1.0).abs() < 2e-3,
        "{text}"
    );
    assert_eq!(rows[2][..3], [3.01, 5.0, 25.0]);
    // The canyon floor sees less sky than the open roof, more than the canyon wall's foot.
    assert!(rows[1][6] < rows[0][6] && rows[2][6] < rows[1][6], "{text}");
    // Sun on: the total includes it (cie:12, sun high).
    let out2 = d.join("o2.csv").display().to_string();
    ok(&[
        "sensors",
        &demo,
        "--points",
        pts.to_str().unwrap(),
        "--sun-altitude",
        "60",
        "--sun-azimuth",
        "180",
        "-o",
        &out2,
    ]);
    let t2 = std::fs::read_to_string(&out2).unwrap();
    let first: Vec<f64> = t2
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        (first[6] - first[7] - first[8]).abs() < 1e-3 && first[8] > 50_000.0,
        "{t2}"
    );
}

#[test]
fn demo_asset_is_what_the_generator_writes() {
    let d = scratch("demo");
    let out = d.join("demo.glb");
    ok(&["make-demo", "-o", out.to_str().unwrap()]);
    let fresh = std::fs::read(&out).unwrap();
    let committed = std::fs::read(asset("demo.glb")).unwrap();
    assert!(
        fresh == committed,
        "assets/demo.glb is stale: run `skycli make-demo -o assets/demo.glb`"
    );
}

/// Owned arguments from borrowed pieces.
fn argv(parts: &[&str]) -> Vec<String> {
    parts.iter().map(|s| s.to_string()).collect()
}

/// Checks every `(arguments, needle)` case with [`fails`].
fn all_fail(cases: &[(Vec<String>, &str)]) {
    for (args, needle) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        fails(&a, needle);
    }
}

#[test]
fn bad_scenes_and_view_flags_are_one_line_and_nonzero() {
    let d = scratch("bad-scene");
    let p = |n: &str| d.join(n).display().to_string();
    let demo = asset("demo.glb");
    std::fs::write(d.join("junk.glb"), b"this is not a glTF file at all").unwrap();
    std::fs::write(
        d.join("empty.gltf"),
        br#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[]}],"scene":0}"#,
    )
    .unwrap();
    let out = p("o.skyb");
    // The demo at 16 x 12 with `extra` flags.
    let with = |extra: &[&str]| -> Vec<String> {
        let mut a = argv(&["precompute", &demo, "-o", &out]);
        if !extra.contains(&"--width") {
            a.extend(argv(&["--width", "16", "--height", "12"]));
        }
        a.extend(argv(extra));
        a
    };
    all_fail(&[
        (
            argv(&["precompute", &p("missing.glb"), "-o", &out]),
            "no such file",
        ),
        (argv(&["precompute", &p("junk.glb"), "-o", &out]), "glTF"),
        (
            argv(&["precompute", &p("empty.gltf"), "-o", &out]),
            "no triangles",
        ),
        (
            with(&["--eye", "30,10,-30", "--target", "30,40,-30"]),
            "inside geometry",
        ),
        (with(&["--width", "0"]), "image size"),
        (with(&["--degree", "0"]), "degree"),
        (with(&["--degree", "999"]), "degree"),
        (
            argv(&["precompute", &demo, "-o", &out, "--degree", "200"]),
            "GiB",
        ),
        (with(&["--bands", "1"]), "bands"),
        (with(&["--camera", "nowhere"]), "no camera"),
        (with(&["--north-deg", "nan"]), "north"),
        (with(&["--eye", "0,1,0", "--target", "0,1,0"]), "target"),
        (with(&["--strips", "100"]), "strips"),
        (with(&["--antialias", "0"]), "anti-aliasing"),
        (with(&["--antialias", "9"]), "anti-aliasing"),
        (with(&["--reuse-tile", "3"]), "pixel reuse"),
        (with(&["--reuse-tolerance", "nan"]), "pixel reuse"),
        // Flag errors are one line too.
        (
            argv(&["precompute", &demo, "--colour", "red"]),
            "unexpected argument",
        ),
        (
            argv(&["precompute", &demo, "--width", "wide", "-o", &out]),
            "invalid value",
        ),
    ]);
    assert!(!Path::new(&out).exists(), "no basis written by failed runs");
}

#[test]
fn damaged_basis_files_and_bad_render_flags_are_one_line_and_nonzero() {
    let d = scratch("bad-render");
    let p = |n: &str| d.join(n).display().to_string();
    let demo = asset("demo.glb");
    let out = p("o.skyb");
    std::fs::write(d.join("junk.glb"), b"this is not a glTF file at all").unwrap();
    // A good basis, then damaged copies of it.
    ok(&[
        "precompute",
        &demo,
        "-o",
        &out,
        "--width",
        "16",
        "--height",
        "12",
        "--degree",
        "4",
        "--bands",
        "8",
        "--quiet",
    ]);
    let good = std::fs::read(&out).unwrap();
    std::fs::write(p("cut.skyb"), &good[..good.len() / 2]).unwrap();
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 1;
    std::fs::write(p("flip.skyb"), &flipped).unwrap();
    let png = p("x.png");
    let render = |basis: &str, extra: &[&str]| -> Vec<String> {
        let mut a = argv(&["render", basis, "-o", &png, "--sun-altitude", "30"]);
        a.extend(argv(&["--sun-azimuth", "180"]));
        a.extend(argv(extra));
        a
    };
    let sponza = asset("sponza_lod4.glb");
    let sun = ["--sun-altitude", "30", "--sun-azimuth", "0"];
    all_fail(&[
        (render(&p("cut.skyb"), &[]), "truncated"),
        (render(&p("flip.skyb"), &[]), "checksum"),
        (render(&p("missing.skyb"), &[]), "cannot read"),
        (render(&p("junk.glb"), &[]), "magic"),
        (render(&out, &["--scene", &sponza]), "another scene"),
        (render(&out, &["--sky", "cie:0"]), "unknown sky"),
        (render(&out, &["--sky", "sunny"]), "unknown sky"),
        (
            render(&out, &["--material", "marble=lambert:0.5"]),
            "no material 'marble'",
        ),
        (render(&out, &["--material", "brick=velvet"]), "preset"),
        (render(&out, &["--material", "brick=lambert:1.5"]), "albedo"),
        (render(&out, &["--degree", "5"]), "degree"),
        (render(&out, &["--lobe-rule", "fast"]), "lobe rule"),
        (render(&out, &["--zenith-luminance", "nan"]), "zenith"),
        (
            render(&out, &["--sun-illuminance", "-1"]),
            "sun-illuminance",
        ),
        (argv(&["render", &out, "-o", &png]), "sun-altitude"),
        (
            [argv(&["render", &out, "-o", &p("x.tiff")]), argv(&sun)].concat(),
            "image type",
        ),
        (
            [argv(&["render", &out, "-o", &p("nodir/x.png")]), argv(&sun)].concat(),
            "does not exist",
        ),
    ]);
    assert!(!Path::new(&png).exists());
}

#[test]
fn bad_compare_and_sensors_input_is_one_line_and_nonzero() {
    let d = scratch("bad-sensors");
    let p = |n: &str| d.join(n).display().to_string();
    let demo = asset("demo.glb");
    std::fs::write(d.join("junk.glb"), b"this is not a glTF file at all").unwrap();
    std::fs::write(p("pts.csv"), "x,y,z\n1,2,3\n").unwrap();
    std::fs::write(p("pts2.csv"), "x,y,z,nx,ny,nz\n1,2,3,0,0,0\n").unwrap();
    std::fs::write(p("pts3.csv"), "x,y,z,nx,ny,nz\n1,2,x,0,1,0\n").unwrap();
    let sensors = |points: &str| {
        let csv = p("s.csv");
        argv(&[
            "sensors",
            &demo,
            "--points",
            &p(points),
            "-o",
            &csv,
            "--sky",
            "uniform",
        ])
    };
    all_fail(&[
        (argv(&["compare", &p("a.exr"), &p("b.exr")]), "no such file"),
        (argv(&["compare", &p("junk.glb"), &p("junk.glb")]), "EXR"),
        (sensors("pts.csv"), "header"),
        (sensors("pts2.csv"), "normal is zero"),
        (sensors("pts3.csv"), "line 2"),
        (sensors("none.csv"), "cannot read"),
    ]);
    assert!(!Path::new(&p("s.csv")).exists());
}

#[test]
fn quantized_bases_render_and_bad_codebooks_are_refused() {
    let d = scratch("vq");
    let p = |n: &str| d.join(n).display().to_string();
    let demo = asset("demo.glb");
    let view = ["--camera", "overview", "--width", "40", "--height", "32"];
    let sun = ["--sun-altitude", "35", "--sun-azimuth", "190"];
    // Raw + codebook in one file; and a small codebook-only file.
    let mut a = vec![
        "precompute",
        &demo,
        "--degree",
        "6",
        "--bands",
        "16",
        "--quiet",
    ];
    a.extend(view);
    let both = p("both.skyb");
    let mut a1 = a.clone();
    a1.extend(["--codebook", "200", "--keep-raw", "-o", &both]);
    ok(&a1);
    let small = p("small.skyb");
    ok(&[
        "quantize",
        &both,
        "--codebook",
        "100",
        "-o",
        &small,
        "--quiet",
    ]);
    assert!(std::fs::metadata(&small).unwrap().len() < std::fs::metadata(&both).unwrap().len() / 4);
    let (q, r, s) = (p("q.exr"), p("r.exr"), p("s.exr"));
    let render = |basis: &str, out: &str, extra: &[&str]| {
        let mut a = vec!["render", basis, "-o", out];
        a.extend(sun);
        a.extend(extra);
        ok(&a);
    };
    render(&both, &q, &[]);
    render(&both, &r, &["--unquantized"]);
    render(&small, &s, &[]); // traces the G-buffer again
    let out = ok(&["compare", &q, &r]);
    let max: f64 = out
        .split("max ")
        .nth(1)
        .unwrap()
        .split('%')
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(max > 0.0 && max < 50.0, "{out}");
    // Bad codebooks and files.
    let sun_args: Vec<String> = sun.iter().map(|s| s.to_string()).collect();
    fails(
        &["quantize", &both, "--codebook", "0", "-o", &p("x.skyb")],
        "codebook size",
    );
    fails(
        &[
            "quantize",
            &both,
            "--codebook",
            "999999",
            "-o",
            &p("x.skyb"),
        ],
        "codebook size",
    );
    fails(
        &["quantize", &small, "--codebook", "10", "-o", &p("x.skyb")],
        "no raw vectors",
    );
    fails(&["quantize", &both, "-o", &p("x.skyb")], "--codebook");
    let mut u = vec!["render", small.as_str(), "--unquantized", "-o", &r];
    u.extend(sun_args.iter().map(String::as_str));
    fails(&u, "only a codebook");
    assert!(!Path::new(&p("x.skyb")).exists());
}

#[test]
fn a_killed_precompute_never_leaves_a_file_that_loads() {
    // Kill a precompute at random moments over its whole run (loading, tracing, the basis,
    // writing): the target path either does not exist or holds a complete basis that reads
    // back. The moments come from a seed printed here (set SKYLIGHT_KILL_SEED to replay),
    // plus the two ends, 0 ms and past the finish.
    let d = scratch("kill");
    let demo = asset("demo.glb");
    let out = d.join("k.skyb");
    let mut outcomes = (0, 0);
    let seed: u64 = std::env::var("SKYLIGHT_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(1, |t| t.as_nanos() as u64)
        });
    eprintln!("kill moments from SKYLIGHT_KILL_SEED={seed}");
    let mut state = seed | 1;
    let mut delays = vec![0u64, 1500];
    for _ in 0..10 {
        // xorshift64*: uniform in 0..1200 ms.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        delays.push(state.wrapping_mul(0x2545_F491_4F6C_DD1D) % 1200);
    }
    for (i, delay_ms) in delays.iter().enumerate() {
        let _ = std::fs::remove_file(&out);
        let mut child = Command::new(env!("CARGO_BIN_EXE_skycli"))
            .args([
                "precompute",
                &demo,
                "--camera",
                "overview",
                "--width",
                "96",
                "--height",
                "80",
                "--degree",
                "10",
                "--quiet",
                "-o",
            ])
            .arg(&out)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn skycli");
        std::thread::sleep(std::time::Duration::from_millis(*delay_ms));
        let _ = child.kill();
        let _ = child.wait();
        if out.exists() {
            skycore::io::skyb::BasisFile::read(&out).unwrap_or_else(|e| {
                panic!("run {i} (killed at {delay_ms} ms) left a bad file: {e}")
            });
            outcomes.1 += 1;
        } else {
            outcomes.0 += 1;
        }
    }
    // Some runs must have been cut short, or the test proves nothing.
    assert!(outcomes.0 > 0, "{outcomes:?}");
}

#[test]
fn sun_from_place_and_time_drives_render_and_prints_as_json() {
    let d = scratch("sun");
    // Vienna, midsummer, 15:30 CEST.
    const PLACE: [&str; 10] = [
        "--lat",
        "48.21",
        "--lon",
        "16.37",
        "--date",
        "2026-06-21",
        "--time",
        "15:30",
        "--utc-offset",
        "2",
    ];
    let json = ok(&[&["sun", "--json"][..], &PLACE].concat());
    let v: serde_json::Value = serde_json::from_str(json.trim()).unwrap();
    let (alt, app, az) = (
        v["altitude_deg"].as_f64().unwrap(),
        v["apparent_altitude_deg"].as_f64().unwrap(),
        v["azimuth_deg"].as_f64().unwrap(),
    );
    // Vienna, midsummer mid-afternoon: sun high in the south-west.
    assert!(
        (40.0..55.0).contains(&alt) && app > alt && (230.0..260.0).contains(&az),
        "{v}"
    );
    let demo = asset("demo.glb");
    let basis = d.join("b.skyb").display().to_string();
    ok(&[
        "precompute",
        &demo,
        "--width",
        "24",
        "--height",
        "16",
        "--degree",
        "4",
        "--bands",
        "8",
        "--quiet",
        "-o",
        &basis,
    ]);
    let (a, b) = (
        d.join("clock.png").display().to_string(),
        d.join("angles.png").display().to_string(),
    );
    ok(&[&["render", &basis, "-o", &a][..], &PLACE].concat());
    let (alt_s, az_s) = (format!("{alt}"), format!("{az}"));
    ok(&[
        "render",
        &basis,
        "--sun-altitude",
        &alt_s,
        "--sun-azimuth",
        &az_s,
        "-o",
        &b,
    ]);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    fails(
        &[
            "sun",
            "--lat",
            "48",
            "--lon",
            "16",
            "--date",
            "2026-02-30",
            "--time",
            "12:00",
        ],
        "date",
    );
    fails(
        &[
            "sun",
            "--lat",
            "48",
            "--lon",
            "200",
            "--date",
            "2026-02-03",
            "--time",
            "12:00",
        ],
        "longitude",
    );
    fails(
        &[
            "sun",
            "--lat",
            "48",
            "--lon",
            "16",
            "--date",
            "2026-02-03",
            "--time",
            "12:00",
            "--utc-offset",
            "20",
        ],
        "UTC offset",
    );
}

#[test]
fn timelapse_writes_a_frame_per_step_and_an_animated_png_under_the_physical_sky() {
    let d = scratch("timelapse");
    let demo = asset("demo.glb");
    let basis = d.join("b.skyb").display().to_string();
    ok(&[
        "precompute",
        &demo,
        "--width",
        "48",
        "--height",
        "40",
        "--degree",
        "6",
        "--quiet",
        "-o",
        &basis,
    ]);
    let out = d.join("seq");
    let place = [
        "--lat",
        "48.21",
        "--lon",
        "16.37",
        "--date",
        "2026-06-21",
        "--utc-offset",
        "2",
    ];
    let (code, _, err) = skycli(
        &[
            &[
                "timelapse",
                &basis,
                "--sky",
                "physical",
                "--material",
                "brick=brick",
            ][..],
            &place,
            &["--from", "19:00", "--to", "22:00", "--step", "60"],
            &["-o", &out.display().to_string()],
        ]
        .concat(),
    );
    assert_eq!(code, 0, "{err}");
    for i in 0..4 {
        assert!(out.join(format!("frame_{i:04}.png")).is_file(), "frame {i}");
    }
    assert!(!out.join("frame_0004.png").exists());
    let apng = std::fs::read(out.join("timelapse.png")).unwrap();
    let actl = apng
        .windows(4)
        .position(|w| w == b"acTL")
        .expect("animated");
    assert_eq!(&apng[actl + 4..actl + 8], &4u32.to_be_bytes(), "4 frames");
    // The last frame (22:00, sun below the horizon) is darker than the first (19:00).
    let mean = |i: usize| {
        let img = image::open(out.join(format!("frame_{i:04}.png")))
            .unwrap()
            .to_rgb8();
        img.pixels()
            .map(|p| p.0.iter().map(|&c| c as f64).sum::<f64>())
            .sum::<f64>()
    };
    assert!(mean(3) < 0.5 * mean(0));
    let seq = out.display().to_string();
    let base = [&["timelapse", &basis][..], &place, &["-o", &seq]].concat();
    fails(
        &[&base[..], &["--from", "10:00", "--to", "09:00"]].concat(),
        "before --from",
    );
    fails(
        &[&base[..], &["--from", "10:00", "--to", "25:00"]].concat(),
        "--to '25:00'",
    );
    fails(
        &[
            &base[..],
            &["--from", "1:00", "--to", "2:00", "--step", "0"],
        ]
        .concat(),
        "--step",
    );
    fails(
        &[
            &base[..],
            &["--from", "1:00", "--to", "2:00", "--time", "12:00"],
        ]
        .concat(),
        "not --time",
    );
    fails(
        &[
            "timelapse",
            &basis,
            "--from",
            "1:00",
            "--to",
            "2:00",
            "-o",
            &seq,
        ],
        "needs the place",
    );
    // Render with the physical sky in the seed's three-wavelength mode, and bad spectral flags.
    let png = d.join("p.png").display().to_string();
    let sun = ["--sun-altitude", "20", "--sun-azimuth", "250"];
    ok(&[
        &[
            "render",
            &basis,
            "--sky",
            "physical",
            "--spectral-samples",
            "seed",
            "-o",
            &png,
        ][..],
        &sun,
    ]
    .concat());
    fails(
        &[
            &[
                "render",
                &basis,
                "--sky",
                "physical",
                "--spectral-samples",
                "2",
                "-o",
                &png,
            ][..],
            &sun,
        ]
        .concat(),
        "--spectral-samples",
    );
    fails(
        &[
            &[
                "render", &basis, "--sky", "physical", "--aod", "9", "-o", &png,
            ][..],
            &sun,
        ]
        .concat(),
        "aerosol",
    );
    fails(
        &[
            "render",
            &basis,
            "--sky",
            "hdr:/nonexistent.exr",
            "-o",
            &png,
        ],
        "no such file",
    );
}

/// `precompute --bounces` prepares interreflection, `render --bounces` applies up to that (more
/// is refused by name), each bounce brightens the picture, and `reference --bounces` path
/// traces the same light: the relit image and the reference agree on the mean.
#[test]
fn bounced_light_is_prepared_applied_and_checked_against_the_path_tracer() {
    let d = scratch("bounces");
    let p = |n: &str| d.join(n).display().to_string();
    let demo = asset("demo.glb");
    let view = ["--camera", "street", "--width", "40", "--height", "32"];
    let sun = ["--sun-altitude", "50", "--sun-azimuth", "200"];
    let basis = p("b.skyb");
    let mut a = vec!["precompute", &demo];
    a.extend(view);
    a.extend([
        "--bounces",
        "2",
        "--bounce-spacing",
        "1",
        "--gather-rays",
        "256",
    ]);
    a.extend(["-o", &basis, "--quiet"]);
    let (code, _, err) = skycli(&a);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("bounces: up to 2"), "{err}");
    let mean = |path: &str| -> f64 {
        let img = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| vec![0f64; res.width() * res.height()],
            |px: &mut Vec<f64>, pos, (r, g, b, _): (f32, f32, f32, f32)| {
                px[pos.y() * 40 + pos.x()] =
                    0.2126 * r as f64 + 0.7152 * g as f64 + 0.0722 * b as f64
            },
        )
        .unwrap();
        let px = img.layer_data.channel_data.pixels;
        px.iter().sum::<f64>() / px.len() as f64
    };
    let mut means = Vec::new();
    for k in ["0", "1", "2"] {
        let out = p(&format!("k{k}.exr"));
        let mut r = vec![
            "render",
            basis.as_str(),
            "--bounces",
            k,
            "--timings",
            "-o",
            &out,
        ];
        r.extend(sun);
        r.extend(DIFFUSE);
        let (code, _, err) = skycli(&r);
        assert_eq!(code, 0, "{err}");
        assert!(err.contains(&format!("{k} bounces")), "{err}");
        means.push(mean(&out));
    }
    assert!(
        means[0] < means[1] && means[1] < means[2],
        "each bounce adds light: {means:?}"
    );
    assert!(
        means[2] - means[1] < means[1] - means[0],
        "by less each time: {means:?}"
    );
    // The default applies all that was prepared.
    let all = p("all.exr");
    let mut r = vec!["render", basis.as_str(), "-o", &all];
    r.extend(sun);
    r.extend(DIFFUSE);
    assert_eq!(skycli(&r).0, 0);
    assert!((mean(&all) - means[2]).abs() < 1e-9 * means[2]);
    let mut r = vec!["render", basis.as_str(), "--bounces", "3", "-o", &all];
    r.extend(sun);
    fails(&r, "--bounces 3 is more than the basis file");

    // The path-traced reference with the same bounces.
    let refx = p("ref.exr");
    let mut f = vec![
        "reference",
        &demo,
        "-o",
        &refx,
        "--quiet",
        "--samples",
        "32",
    ];
    f.extend(view);
    f.extend(sun);
    f.extend(DIFFUSE);
    f.extend(["--bounces", "2", "--paths", "512"]);
    let (code, _, err) = skycli(&f);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("standard error of the indirect light"),
        "{err}"
    );
    let (m, r) = (means[2], mean(&refx));
    assert!(
        (m / r - 1.0).abs() < 0.02,
        "mean luminance {m} vs reference {r}"
    );
    let mut f2 = f.clone();
    let n = f2.len();
    f2[n - 1] = "0";
    fails(&f2, "--paths 0");
}
