//! The climate commands end to end: `skycli annual`, `--sky perez` and `--epw` on the lit
//! commands, and their refusals of bad input.

mod common;

use common::{asset, fails, refuse, scratch, skycli};
use std::path::Path;

const EPW: &str = "tmy_45.000_8.000_2005_2023.epw";

fn points(dir: &Path) -> String {
    let p = dir.join("pts.csv");
    std::fs::write(
        &p,
        "x,y,z,nx,ny,nz\n-30,0.75,-10,0,1,0\n500,0.75,500,0,1,0\n-30,2,-17.95,0,0,1\n",
    )
    .unwrap();
    p.display().to_string()
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn annual_writes_hourly_values_metrics_and_a_summary() {
    let d = scratch("climate", "annual");
    let (out, metrics, summary) = (d.join("h.csv"), d.join("m.csv"), d.join("s.json"));
    let (code, stdout, err) = skycli(&[
        "annual",
        &asset("demo.glb"),
        "--epw",
        &asset(EPW),
        "--points",
        &points(&d),
        "--hour-step",
        "25",
        "-o",
        out.to_str().unwrap(),
        "--metrics",
        metrics.to_str().unwrap(),
        "--summary",
        summary.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{err}");
    assert!(stdout.contains("sDA300/50%"), "{stdout}");
    let h = csv(&out);
    assert_eq!(
        h[0].join(","),
        "month,day,hour,sensor,illuminance_lux,sky_lux,sun_lux"
    );
    assert!(
        (h.len() - 1).is_multiple_of(3) && h.len() > 300,
        "{}",
        h.len()
    );
    for r in &h[1..] {
        let v: Vec<f64> = r.iter().map(|x| x.parse().unwrap()).collect();
        assert!((1.0..=12.0).contains(&v[0]) && (1.0..=24.0).contains(&v[2]));
        assert!(v[4] >= 0.0 && (v[4] - v[5] - v[6]).abs() < 0.02, "{r:?}");
    }
    let m = csv(&metrics);
    assert_eq!(
        m[0].join(","),
        "sensor,da300,cda300,udi_fell_short,udi_autonomous,udi_exceeded,hours_ge_1000"
    );
    assert_eq!(m.len(), 4);
    for r in &m[1..] {
        let v: Vec<f64> = r.iter().map(|x| x.parse().unwrap()).collect();
        // The three UDI bins cover every occupied hour.
        assert!((v[3] + v[4] + v[5] - 1.0).abs() < 1e-5, "{r:?}");
        assert!(v[2] >= v[1] - 1e-9, "cDA >= DA: {r:?}");
    }
    // The open-ground sensor (row 2) beats the courtyard wall (row 3).
    assert!(m[2][1].parse::<f64>().unwrap() >= m[3][1].parse::<f64>().unwrap());
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let sda = s["sda300_50"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&sda));
    let df = s["daylight_factor_percent"].as_array().unwrap();
    assert_eq!(df.len(), 3);
    // The open ground's daylight factor is 100% (it sees the whole sky).
    assert!((df[1].as_f64().unwrap() - 100.0).abs() < 0.5, "{df:?}");
}

#[test]
fn the_binary_hourly_output_holds_what_the_csv_does() {
    let d = scratch("climate", "bin");
    let pts = points(&d);
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "annual".to_string(),
            asset("demo.glb"),
            "--epw".into(),
            asset(EPW),
            "--points".into(),
            pts.clone(),
            "--hour-step".into(),
            "97".into(),
            "-o".into(),
            out.display().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let (code, stdout, err) = skycli(&args);
        assert_eq!(code, 0, "{stdout}\n{err}");
    };
    let (c, b) = (d.join("h.csv"), d.join("h.bin"));
    run(&c, &[]);
    run(&b, &["--format", "bin"]);
    let rows = csv(&c);
    let bytes = std::fs::read(&b).unwrap();
    assert_eq!(&bytes[..4], b"SKYA");
    let u = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as usize;
    let (version, n, hours) = (u(4), u(8), u(12));
    assert_eq!((version, n), (1, 3));
    assert_eq!(hours * n, rows.len() - 1);
    assert_eq!(bytes.len(), 16 + hours * (4 + 8 * n));
    for (k, r) in rows[1..].iter().enumerate() {
        let (hour, s) = (k / n, k % n);
        let at = 16 + hour * (4 + 8 * n);
        assert_eq!(bytes[at] as usize, r[0].parse::<usize>().unwrap());
        assert_eq!(bytes[at + 2] as usize, r[2].parse::<usize>().unwrap());
        let f = |i: usize| f32::from_le_bytes(bytes[i..i + 4].try_into().unwrap()) as f64;
        let (sky, sun) = (f(at + 4 + 4 * s), f(at + 4 + 4 * n + 4 * s));
        assert!(
            (sky - r[5].parse::<f64>().unwrap()).abs() <= 0.006,
            "{r:?} vs {sky}"
        );
        assert!(
            (sun - r[6].parse::<f64>().unwrap()).abs() <= 0.006,
            "{r:?} vs {sun}"
        );
    }
}

#[test]
fn a_grid_gets_maps_and_its_points() {
    let d = scratch("climate", "grid");
    let (out, pts, maps) = (d.join("h.csv"), d.join("p.csv"), d.join("maps"));
    let (code, stdout, err) = skycli(&[
        "annual",
        &asset("demo.glb"),
        "--epw",
        &asset(EPW),
        "--grid",
        "paving",
        "--region",
        "-40,-20,-20,0",
        "--spacing",
        "2",
        "--hour-step",
        "97",
        "-o",
        out.to_str().unwrap(),
        "--write-points",
        pts.to_str().unwrap(),
        "--maps",
        maps.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}\n{err}");
    let p = csv(&pts);
    assert_eq!(p[0].join(","), "x,y,z,nx,ny,nz");
    assert_eq!(p.len() - 1, 100, "a 10 x 10 lattice");
    for m in [
        "da300",
        "cda300",
        "udi_autonomous",
        "udi_exceeded",
        "hours_ge_1000",
        "daylight_factor",
    ] {
        for ext in ["png", "svg"] {
            let f = maps.join(format!("{m}.{ext}"));
            assert!(
                std::fs::metadata(&f)
                    .map(|x| x.len() > 100)
                    .unwrap_or(false),
                "{f:?}"
            );
        }
    }
    let svg = std::fs::read_to_string(maps.join("da300.svg")).unwrap();
    assert!(svg.contains("<line") && svg.contains("Daylight autonomy"));
}

#[test]
fn perez_and_weather_hours_drive_the_lit_commands() {
    let d = scratch("climate", "lit");
    let pts = points(&d);
    let run = |extra: &[&str]| -> Vec<f64> {
        let out = d.join("s.csv");
        let demo = asset("demo.glb");
        let mut args = vec!["sensors", &demo, "--points", &pts, "--degree", "8"];
        let o = out.to_str().unwrap().to_string();
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", &o]);
        let (code, stdout, err) = skycli(&args);
        assert_eq!(code, 0, "{args:?}: {stdout}\n{err}");
        csv(&out)[1..]
            .iter()
            .map(|r| r[6].parse().unwrap())
            .collect()
    };
    let given = run(&[
        "--sky",
        "perez",
        "--direct-normal",
        "600",
        "--diffuse-horizontal",
        "120",
        "--sun-altitude",
        "40",
        "--sun-azimuth",
        "200",
    ]);
    // The open sensor sees the whole sky: diffuse illuminance (~120 W/m^2 x ~120 lm/W) plus
    // the sun on the horizontal (~600 x 100 x sin 40°).
    assert!((40_000.0..70_000.0).contains(&given[1]), "{given:?}");
    // Driven by illuminance: the open sensor gets the diffuse illuminance back, plus the sun.
    let lux = run(&[
        "--sky",
        "perez",
        "--direct-normal-illuminance",
        "60000",
        "--diffuse-horizontal-illuminance",
        "15000",
        "--sun-altitude",
        "40",
        "--sun-azimuth",
        "200",
    ]);
    let want = 15_000.0 + 60_000.0 * 40f64.to_radians().sin();
    assert!((lux[1] - want).abs() < 0.01 * want, "{lux:?} vs {want}");
    // One hour of the weather file: 21 June, 13:00 (12:00-13:00 standard time).
    let hour = run(&["--epw", &asset(EPW), "--date", "06-21", "--hour", "13"]);
    assert!(hour[1] > 10_000.0, "{hour:?}");
    // Night: nothing.
    let night = run(&["--epw", &asset(EPW), "--date", "01-10", "--hour", "2"]);
    assert!(night.iter().all(|&e| e == 0.0), "{night:?}");
}

#[test]
fn bad_climate_input_is_refused_with_a_clear_line() {
    let d = scratch("climate", "bad");
    let out = d.join("never.csv");
    let o = out.to_str().unwrap();
    let pts = points(&d);
    let epw = asset(EPW);
    let demo = asset("demo.glb");
    // A truncated weather file, a malformed line, not an EPW at all.
    let text = std::fs::read_to_string(asset(EPW)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let short = d.join("short.epw");
    std::fs::write(&short, lines[..500].join("\n")).unwrap();
    let broken = d.join("broken.epw");
    let mut b: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    b[100] = b[100].replacen(",", ",x", 14);
    std::fs::write(&broken, b.join("\n")).unwrap();
    let junk = d.join("junk.epw");
    std::fs::write(&junk, "hello\n").unwrap();
    for (file, needle) in [
        (short.to_str().unwrap(), "truncated"),
        (broken.to_str().unwrap(), "line 101"),
        (junk.to_str().unwrap(), "LOCATION"),
        ("/nonexistent.epw", "cannot be read"),
    ] {
        refuse(
            common_args(&["annual", &demo, "--epw", file, "--points", &pts, "-o", o]),
            needle,
            &out,
        );
    }
    for (extra, needle) in [
        (vec!["--occupied", "18-8"], "occupied"),
        (vec!["--hour-step", "0"], "hour-step"),
        (vec!["--method", "reference", "--samples", "2"], "samples"),
    ] {
        let mut a = vec![
            "annual",
            demo.as_str(),
            "--epw",
            epw.as_str(),
            "--points",
            pts.as_str(),
            "-o",
            o,
        ];
        a.extend(extra);
        refuse(common_args(&a), needle, &out);
    }
    // The lit commands.
    for (extra, needle) in [
        (
            vec![
                "--sky",
                "perez",
                "--sun-altitude",
                "30",
                "--sun-azimuth",
                "180",
            ],
            "--direct-normal",
        ),
        (
            vec![
                "--sky",
                "perez",
                "--direct-normal",
                "-5",
                "--diffuse-horizontal",
                "100",
                "--sun-altitude",
                "30",
                "--sun-azimuth",
                "180",
            ],
            "direct normal",
        ),
        (
            vec![
                "--sky",
                "perez",
                "--direct-normal",
                "nan",
                "--diffuse-horizontal",
                "100",
                "--sun-altitude",
                "30",
                "--sun-azimuth",
                "180",
            ],
            "direct normal",
        ),
        (
            vec![
                "--direct-normal",
                "500",
                "--diffuse-horizontal",
                "100",
                "--sun-altitude",
                "30",
                "--sun-azimuth",
                "180",
            ],
            "--sky perez",
        ),
        (vec!["--epw", epw.as_str(), "--date", "06-21"], "--hour"),
        (
            vec!["--epw", epw.as_str(), "--date", "02-30", "--hour", "12"],
            "date",
        ),
        (
            vec!["--epw", epw.as_str(), "--date", "06-21", "--hour", "25"],
            "hour",
        ),
        (vec!["--date", "06-21"], "--date needs a place"),
    ] {
        let mut a = vec!["sensors", demo.as_str(), "--points", pts.as_str(), "-o", o];
        a.extend(extra);
        refuse(common_args(&a), needle, &out);
    }
    fails(&["sun", "--epw", &epw], "");
    // Bounce flags.
    for (extra, needle) in [
        (vec!["--bounces", "9"], "bounces"),
        (vec!["--bounces", "2", "--bounce-spacing", "0"], "spacing"),
        (vec!["--bounces", "2", "--gather-rays", "3"], "rays"),
        (vec!["--material", "paving=lambert:0.3"], "--bounces"),
        (
            vec!["--bounces", "1", "--method", "reference", "--paths", "0"],
            "paths",
        ),
    ] {
        let mut a = vec![
            "sensors",
            demo.as_str(),
            "--points",
            pts.as_str(),
            "-o",
            o,
            "--sun-altitude",
            "40",
            "--sun-azimuth",
            "180",
        ];
        a.extend(extra);
        refuse(common_args(&a), needle, &out);
    }
}

#[test]
fn sensors_gain_their_bounced_light() {
    let d = scratch("climate", "bounce");
    let p = d.join("near.csv");
    std::fs::write(
        &p,
        "x,y,z,nx,ny,nz\n-30,0.75,-10,0,1,0\n7,0.75,25,0,1,0\n-30,2,-17.95,0,0,1\n",
    )
    .unwrap();
    let pts = p.display().to_string();
    let run = |extra: &[&str]| -> Vec<Vec<f64>> {
        let out = d.join("b.csv");
        let demo = asset("demo.glb");
        let o = out.to_str().unwrap().to_string();
        let mut args = vec![
            "sensors",
            &demo,
            "--points",
            &pts,
            "--degree",
            "8",
            "--sky",
            "overcast",
            "--sun-altitude",
            "40",
            "--sun-azimuth",
            "180",
            "--bounce-spacing",
            "2",
            "--gather-rays",
            "1024",
        ];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", &o]);
        let (code, stdout, err) = skycli(&args);
        assert_eq!(code, 0, "{args:?}: {stdout}\n{err}");
        let c = csv(&out);
        assert_eq!(
            c[0].join(","),
            "x,y,z,nx,ny,nz,illuminance_lux,sky_lux,sun_lux,indirect_lux"
        );
        c[1..]
            .iter()
            .map(|r| r.iter().map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let direct = run(&[]);
    let bounced = run(&["--bounces", "2"]);
    let brighter = run(&[
        "--bounces",
        "2",
        "--material",
        "brick=lambert:0.9",
        "--material",
        "paving=lambert:0.6",
    ]);
    for i in 0..3 {
        assert_eq!(direct[i][9], 0.0);
        assert!(bounced[i][9] > 0.0, "sensor {i} gets bounced light");
        assert!((bounced[i][6] - direct[i][6] - bounced[i][9]).abs() < 0.01 * bounced[i][6]);
        // Materials stay live: brighter walls and paving reflect more.
        assert!(
            brighter[i][9] > bounced[i][9],
            "sensor {i}: {} vs {}",
            brighter[i][9],
            bounced[i][9]
        );
    }
}

fn common_args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}
