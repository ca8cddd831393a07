//! `skycli bench`: the speed / accuracy / memory trade, measured (docs/tradeoff.md).
//!
//! Parts (all by default), each writing `OUT/<part>.csv`, `OUT/<part>.md` and SVG plots:
//!
//! * `fig5` — the seed's Figure 5: RMS error of the truncated cosine series of the sky light
//!   luminance function `F(a, d)` at a horizontal point, CIE clear sky, sun 20 / 50 / 80°,
//!   diffuse and aluminium (Cook–Torrance at 675 nm), against N.
//! * `table1` — the seed's Table 1 in spirit: one basis precompute, then per-image times of the
//!   basis method and of the brute-force reference for tiles / aluminium walls under suns at
//!   20, 50 and 10°, with the speed-up and the error, measured in one run.
//! * `sweep` — N, bands, weight grid M, view-grid step and codebook size against precompute
//!   time, relight time, memory and max / RMS / p99 error against the reference.
//! * `scaling` — precompute and relight time against pixel count, triangle count (a generated
//!   city of 1k .. 1M triangles) and N.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use glam::{DVec3, Vec3};
use skycore::brdf::{Brdf, CookTorrance};
use skycore::frame::LocalFrame;
use skycore::image::Image;
use skycore::material::{ALUMINIUM_SLOPE, Shading};
use skycore::pipeline::brute::{self, BruteParams};
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::light::Lighting;
use skycore::pipeline::precompute::{
    BasisImage, LineMethod, PrecomputeParams, VisibilityParams, precompute,
};
use skycore::pipeline::relight::Relighter;
use skycore::scene::{Camera, Material, Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use skycore::vq;
use skycore::weights::Integrand;

use crate::args::{BenchArgs, BenchPart};
use crate::commands::{Stats, stats};
use crate::image_io::Luminance;

/// The machine and date, for every table.
fn stamp() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|x| x.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let date = chrono::DateTime::from_timestamp(secs, 0)
        .map(|d| d.format("%Y-%m-%d").to_string())
        .unwrap_or_default();
    format!(
        "{cpu}, {cores} cores, {date}, skycli {}",
        env!("CARGO_PKG_VERSION")
    )
}

pub fn bench_cmd(a: BenchArgs) -> Result<()> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create output directory '{}'", a.out.display()))?;
    let parts = if a.parts.is_empty() || a.parts.contains(&BenchPart::All) {
        vec![
            BenchPart::Fig5,
            BenchPart::Sweep,
            BenchPart::Scaling,
            BenchPart::Table1,
            BenchPart::Colour,
        ]
    } else {
        a.parts.clone()
    };
    let scene_path = a
        .scene
        .clone()
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.glb"));
    for p in parts {
        let t0 = Instant::now();
        match p {
            BenchPart::Fig5 => fig5(&a.out)?,
            BenchPart::Table1 => table1(&a.out, &scene_path, a.table_width, a.table_height)?,
            BenchPart::Sweep => sweep(&a.out, &scene_path, a.width, a.height)?,
            BenchPart::Scaling => scaling(&a.out, &scene_path)?,
            BenchPart::Colour => colour(&a.out, &scene_path)?,
            BenchPart::All => unreachable!("expanded above"),
        }
        eprintln!("bench {p:?}: {:.1} s", t0.elapsed().as_secs_f64());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Output helpers: CSV, a markdown table, and a plain SVG line chart.

struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn new(header: &[&str]) -> Self {
        Self {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    fn row(&mut self, r: Vec<String>) {
        self.rows.push(r);
    }

    fn write(&self, out: &Path, name: &str, title: &str) -> Result<()> {
        let mut csv = self.header.join(",") + "\n";
        let mut md = format!("### {title}\n\n{}\n\n", stamp());
        md += &format!("| {} |\n", self.header.join(" | "));
        md += &format!("|{}\n", "---|".repeat(self.header.len()));
        for r in &self.rows {
            csv += &(r.join(",") + "\n");
            md += &format!("| {} |\n", r.join(" | "));
        }
        skycore::io::skyb::write_atomic(&out.join(format!("{name}.csv")), csv.as_bytes())
            .map_err(anyhow::Error::msg)?;
        skycore::io::skyb::write_atomic(&out.join(format!("{name}.md")), md.as_bytes())
            .map_err(anyhow::Error::msg)?;
        Ok(())
    }
}

/// A line chart as SVG: `series` of (name, points); log-scaled axes where asked.
fn svg_chart(
    title: &str,
    x_label: &str,
    y_label: &str,
    (log_x, log_y): (bool, bool),
    series: &[(String, Vec<(f64, f64)>)],
) -> String {
    let (w, h, ml, mr, mt, mb) = (640.0, 420.0, 70.0, 170.0, 40.0, 50.0);
    let tx = |x: f64| if log_x { x.max(1e-300).log10() } else { x };
    let ty = |y: f64| if log_y { y.max(1e-300).log10() } else { y };
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.1.iter().copied())
        .filter(|&(x, y)| {
            x.is_finite() && y.is_finite() && (!log_y || y > 0.0) && (!log_x || x > 0.0)
        })
        .collect();
    if pts.is_empty() {
        return String::new();
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in &pts {
        x0 = x0.min(tx(x));
        x1 = x1.max(tx(x));
        y0 = y0.min(ty(y));
        y1 = y1.max(ty(y));
    }
    if log_y {
        (y0, y1) = (y0.floor(), y1.ceil().max(y0.floor() + 1.0));
    } else {
        y0 = y0.min(0.0);
        y1 = if y1 > y0 { y1 * 1.05 } else { y0 + 1.0 };
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let px = |x: f64| ml + (tx(x) - x0) / (x1 - x0) * (w - ml - mr);
    let py = |y: f64| h - mb - (ty(y) - y0) / (y1 - y0) * (h - mt - mb);
    let mut s = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">
<rect width="{w}" height="{h}" fill="white"/>
<text x="{}" y="22" text-anchor="middle" font-size="14">{title}</text>
<line x1="{ml}" y1="{}" x2="{}" y2="{}" stroke="black"/>
<line x1="{ml}" y1="{mt}" x2="{ml}" y2="{}" stroke="black"/>
<text x="{}" y="{}" text-anchor="middle">{x_label}</text>
<text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">{y_label}</text>
"#,
        (w - mr + ml) / 2.0,
        h - mb,
        w - mr,
        h - mb,
        h - mb,
        (w - mr + ml) / 2.0,
        h - 12.0,
        (h - mb + mt) / 2.0,
        (h - mb + mt) / 2.0,
    );
    // Ticks.
    let ticks = |lo: f64, hi: f64, log: bool| -> Vec<f64> {
        if log {
            (lo.floor() as i32..=hi.ceil() as i32)
                .map(|e| 10f64.powi(e))
                .collect()
        } else {
            let step = 10f64.powf(((hi - lo) / 5.0).log10().floor());
            let step = [1.0, 2.0, 5.0]
                .iter()
                .map(|m| m * step)
                .find(|st| (hi - lo) / st <= 8.0)
                .unwrap_or(step * 10.0);
            let mut v = Vec::new();
            let mut t = (lo / step).ceil() * step;
            while t <= hi + 1e-9 {
                v.push(t);
                t += step;
            }
            v
        }
    };
    for t in ticks(y0, y1, log_y) {
        if ty(t) < y0 - 1e-9 || ty(t) > y1 + 1e-9 {
            continue;
        }
        let y = py(t);
        let _ = writeln!(
            s,
            r##"<line x1="{ml}" y1="{y}" x2="{}" y2="{y}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">{}</text>"##,
            w - mr,
            ml - 4.0,
            y + 4.0,
            fmt_tick(t)
        );
    }
    for t in ticks(x0, x1, log_x) {
        if tx(t) < x0 - 1e-9 || tx(t) > x1 + 1e-9 {
            continue;
        }
        let x = px(t);
        let _ = writeln!(
            s,
            r#"<text x="{x}" y="{}" text-anchor="middle">{}</text>"#,
            h - mb + 16.0,
            fmt_tick(t)
        );
    }
    let colours = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
    ];
    for (k, (name, p)) in series.iter().enumerate() {
        let c = colours[k % colours.len()];
        let path: Vec<String> = p
            .iter()
            .filter(|&&(x, y)| x.is_finite() && y.is_finite() && (!log_y || y > 0.0))
            .map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y)))
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline fill="none" stroke="{c}" stroke-width="2" points="{}"/>"#,
            path.join(" ")
        );
        for q in &path {
            let (x, y) = q.split_once(',').expect("x,y");
            let _ = writeln!(s, r#"<circle cx="{x}" cy="{y}" r="3" fill="{c}"/>"#);
        }
        let ly = mt + 16.0 * k as f64 + 8.0;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="2"/><text x="{}" y="{}">{name}</text>"#,
            w - mr + 10.0,
            w - mr + 30.0,
            w - mr + 36.0,
            ly + 4.0
        );
    }
    s += "</svg>\n";
    s
}

fn fmt_tick(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-2) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

fn write_svg(out: &Path, name: &str, svg: &str) -> Result<()> {
    skycore::io::skyb::write_atomic(&out.join(format!("{name}.svg")), svg.as_bytes())
        .map_err(anyhow::Error::msg)
}

// ---------------------------------------------------------------------------------------
// Figure 5.

/// RMS of `F - F_N` over the domain relative to the RMS of `F`, for N = 1..=n_max, where
/// `F(a, d)` is the integral of the integrand from 0 and `F_N` its cosine series with
/// `l, m = 0..=N` (the seed's Eq. 3), both on a `g x g` midpoint grid.
pub fn series_rms(integrand: &Integrand<'_>, g: usize, n_max: usize) -> Vec<f64> {
    let h = PI / g as f64;
    let mut f = vec![0f64; g * g];
    for i in 0..g {
        for j in 0..g {
            f[i * g + j] = integrand.f((i as f64 + 0.5) * h, (j as f64 + 0.5) * h);
        }
    }
    // Cumulative sums: F at the cell centres (half-cell correction by averaging).
    let mut big = vec![0f64; g * g];
    for i in 0..g {
        let mut row = 0.0;
        for j in 0..g {
            row += f[i * g + j] * h * h;
            big[i * g + j] = row + if i > 0 { big[(i - 1) * g + j] } else { 0.0 };
        }
    }
    let cos: Vec<Vec<f64>> = (0..=n_max)
        .map(|l| {
            (0..g)
                .map(|i| (l as f64 * (i as f64 + 0.5) * h).cos())
                .collect()
        })
        .collect();
    // c_lm = eps_l eps_m / pi^2 * sum F cos cos h^2.
    let eps = |l: usize| if l == 0 { 1.0 } else { 2.0 };
    let mut half = vec![0f64; (n_max + 1) * g]; // sum_j F_ij cos(m d_j), [m][i]
    for m in 0..=n_max {
        for i in 0..g {
            half[m * g + i] = (0..g).map(|j| big[i * g + j] * cos[m][j]).sum::<f64>() * h;
        }
    }
    let mut c = vec![0f64; (n_max + 1) * (n_max + 1)];
    for l in 0..=n_max {
        for m in 0..=n_max {
            let s: f64 = (0..g).map(|i| half[m * g + i] * cos[l][i]).sum::<f64>() * h;
            c[l * (n_max + 1) + m] = eps(l) * eps(m) / (PI * PI) * s;
        }
    }
    let norm = (big.iter().map(|x| x * x).sum::<f64>() / (g * g) as f64).sqrt();
    (1..=n_max)
        .map(|n| {
            let mut err = 0.0;
            for i in 0..g {
                for j in 0..g {
                    let mut v = 0.0;
                    for l in 0..=n {
                        let cl = cos[l][i];
                        for m in 0..=n {
                            v += c[l * (n_max + 1) + m] * cl * cos[m][j];
                        }
                    }
                    let e = big[i * g + j] - v;
                    err += e * e;
                }
            }
            (err / (g * g) as f64).sqrt() / norm.max(1e-300)
        })
        .collect()
}

fn fig5(out: &Path) -> Result<()> {
    let n_max = 20;
    let frame = LocalFrame::new(DVec3::Y)?;
    // The viewer stands to the north, 45 deg up, so an aluminium mirror looks south, towards
    // the sun's azimuth (highlights as in the seed's Figure 7).
    let sun_az = 180.0;
    let view = {
        let (alt, az) = (45f64.to_radians(), 0f64.to_radians());
        DVec3::new(alt.cos() * az.sin(), alt.sin(), -alt.cos() * az.cos())
    };
    let brdfs = [
        ("diffuse", Brdf::lambert(1.0)?),
        (
            "aluminium",
            Brdf::CookTorrance(CookTorrance::aluminium(675.0, ALUMINIUM_SLOPE)?),
        ),
    ];
    let mut t = Table::new(&["brdf", "sun_altitude_deg", "N", "rms_error_percent"]);
    for (name, brdf) in &brdfs {
        let mut series = Vec::new();
        for alt in [20.0, 50.0, 80.0] {
            let sky = Sky::with_default_scale(SkyModel::Cie(12), Sun::from_degrees(alt, sun_az)?)?;
            let it = Integrand::new(frame, view, &sky, brdf);
            let e = series_rms(&it, 512, n_max);
            for (k, v) in e.iter().enumerate() {
                t.row(vec![
                    name.to_string(),
                    format!("{alt}"),
                    (k + 1).to_string(),
                    format!("{:.4}", 100.0 * v),
                ]);
            }
            series.push((
                format!("sun {alt}°"),
                e.iter()
                    .enumerate()
                    .map(|(k, v)| ((k + 1) as f64, 100.0 * v))
                    .collect(),
            ));
        }
        write_svg(
            out,
            &format!("fig5_{name}"),
            &svg_chart(
                &format!("Seed Fig. 5: RMS error of F_N, {name}, CIE clear, 675 nm"),
                "degree N",
                "RMS error of F (% of RMS F)",
                (false, true),
                &series,
            ),
        )?;
    }
    t.write(
        out,
        "fig5",
        "Seed Figure 5: RMS error of the cosine series of F at a horizontal point",
    )
}

// ---------------------------------------------------------------------------------------
// Shared: a view of a scene, a precompute, a relight, a reference, errors.

struct View {
    scene: Scene,
    tracer: Tracer,
    gbuffer: GBuffer,
}

fn open_view(scene_path: &Path, w: usize, h: usize) -> Result<View> {
    let scene = Scene::load(scene_path, 0.0)?;
    let tracer = Tracer::new(&scene)?;
    let camera = scene
        .camera("overview")
        .or_else(|| scene.cameras.first().map(|c| &c.camera))
        .copied()
        .context("the scene defines no camera")?;
    let gbuffer = GBuffer::trace(&scene, &tracer, camera, w, h)?;
    Ok(View {
        scene,
        tracer,
        gbuffer,
    })
}

fn basis(v: &View, n: usize, bands: usize) -> Result<(BasisImage, f64)> {
    basis_with(v, n, bands, LineMethod::auto())
}

fn basis_with(v: &View, n: usize, bands: usize, lines: LineMethod) -> Result<(BasisImage, f64)> {
    let t0 = Instant::now();
    let mut p = PrecomputeParams::new(n, bands);
    p.visibility = VisibilityParams {
        lines,
        ..VisibilityParams::standard()
    };
    let b = precompute(&v.tracer, &v.gbuffer, v.scene.ray_offset(), p, &|_, _| {})?;
    Ok((b, t0.elapsed().as_secs_f64()))
}

fn lighting(alt: f64, az: f64, degree: usize) -> Result<Lighting> {
    let sun = Sun::from_degrees(alt, az)?;
    Ok(Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun)?,
        SunLight::for_sky(SkyModel::Cie(12), sun),
        degree,
    ))
}

fn luminance(img: &Image) -> Luminance {
    Luminance {
        width: img.width,
        height: img.height,
        y: (0..img.rgb.len()).map(|i| img.luminance(i)).collect(),
        surface: img.surface.clone(),
    }
}

fn errors(img: &Image, reference: &Image) -> Result<Stats> {
    Ok(stats(&luminance(img), &luminance(reference), 0.01)?.0)
}

/// Relights and returns (image, seconds, weight entries).
fn relight(
    v: &View,
    b: &BasisImage,
    shadings: &[Shading],
    light: &Lighting,
    grid: Option<usize>,
    view_scale: f64,
) -> Result<(Image, f64, usize)> {
    let mut r = Relighter::with_view_step(
        &v.gbuffer,
        b,
        &v.tracer,
        v.scene.ray_offset(),
        shadings,
        view_scale,
    )?;
    r.set_grid(grid);
    // Best of two: the first one also warms caches.
    let mut best = f64::MAX;
    let mut img = None;
    for _ in 0..2 {
        let (i, t) = r.relight(light)?;
        best = best.min(t.total);
        img = Some(i);
    }
    Ok((img.expect("ran"), best, r.entries()))
}

fn reference(v: &View, shadings: &[Shading], light: &Lighting) -> Result<(Image, f64)> {
    let t0 = Instant::now();
    let (img, _) = brute::render(
        &v.tracer,
        &v.gbuffer,
        v.scene.ray_offset(),
        shadings,
        light,
        BruteParams::default(),
        &|_, _| {},
    )?;
    Ok((img, t0.elapsed().as_secs_f64()))
}

fn scene_shadings(s: &Scene) -> Vec<Shading> {
    s.materials.iter().map(Shading::from_material).collect()
}

fn lambert_shadings(s: &Scene) -> Vec<Shading> {
    vec![Shading::Lambert { albedo: 0.5 }; s.materials.len()]
}

fn pct(x: f64) -> String {
    format!("{:.2}", 100.0 * x)
}

// ---------------------------------------------------------------------------------------
// The sweep.

fn sweep(out: &Path, scene_path: &Path, w: usize, h: usize) -> Result<()> {
    let v = open_view(scene_path, w, h)?;
    let (alt, az) = (40.0, 200.0);
    let cases: Vec<(&str, Vec<Shading>)> = vec![
        ("glTF", scene_shadings(&v.scene)),
        ("diffuse", lambert_shadings(&v.scene)),
    ];
    let refs: Vec<(Image, f64)> = cases
        .iter()
        .map(|(_, s)| reference(&v, s, &lighting(alt, az, 1)?))
        .collect::<Result<_>>()?;
    let surfaces = v.gbuffer.surfaces.len();
    let mut t = Table::new(&[
        "knob",
        "value",
        "materials",
        "precompute_s",
        "relight_ms",
        "weight_entries",
        "memory_MB",
        "max_err_pct",
        "rms_err_pct",
        "p99_err_pct",
    ]);
    let push = |t: &mut Table,
                knob: &str,
                value: String,
                mat: &str,
                pre: f64,
                rel: f64,
                entries: usize,
                bytes: f64,
                e: &Stats| {
        t.row(vec![
            knob.into(),
            value,
            mat.into(),
            format!("{pre:.2}"),
            format!("{:.1}", rel * 1e3),
            entries.to_string(),
            format!("{:.2}", bytes / 1e6),
            pct(e.max),
            pct(e.rms),
            pct(e.p99),
        ]);
    };
    let mut plot_n: Vec<(String, Vec<(f64, f64)>)> = vec![
        ("glTF max".into(), vec![]),
        ("glTF RMS".into(), vec![]),
        ("diffuse max".into(), vec![]),
        ("diffuse RMS".into(), vec![]),
    ];
    let mut plot_cost: Vec<(String, Vec<(f64, f64)>)> = vec![
        ("precompute (s)".into(), vec![]),
        ("relight glTF (s)".into(), vec![]),
    ];
    // Degree N (32 bands).
    for n in [2usize, 4, 6, 8, 10, 12, 16, 20, 24, 32] {
        let (b, pre) = basis(&v, n, 32)?;
        for (k, (mat, sh)) in cases.iter().enumerate() {
            let (img, rel, entries) = relight(&v, &b, sh, &lighting(alt, az, n)?, None, 1.0)?;
            let e = errors(&img, &refs[k].0)?;
            push(
                &mut t,
                "N",
                n.to_string(),
                mat,
                pre,
                rel,
                entries,
                (surfaces * skycore::basis::coefficients(n) * 4) as f64,
                &e,
            );
            plot_n[2 * k].1.push((n as f64, 100.0 * e.max));
            plot_n[2 * k + 1].1.push((n as f64, 100.0 * e.rms));
            if k == 0 {
                plot_cost[1].1.push((n as f64, rel));
            }
        }
        plot_cost[0].1.push((n as f64, pre));
    }
    write_svg(
        out,
        "sweep_degree_error",
        &svg_chart(
            "Error against the brute-force reference vs degree N (32 bands)",
            "degree N",
            "relative luminance error (%)",
            (false, true),
            &plot_n,
        ),
    )?;
    write_svg(
        out,
        "sweep_degree_cost",
        &svg_chart(
            "Cost vs degree N",
            "degree N",
            "seconds",
            (false, true),
            &plot_cost,
        ),
    )?;
    // Bands (N = 16).
    let mut plot_b: Vec<(String, Vec<(f64, f64)>)> =
        vec![("glTF max".into(), vec![]), ("diffuse max".into(), vec![])];
    for bands in [8usize, 16, 32, 64] {
        let (b, pre) = basis(&v, 16, bands)?;
        for (k, (mat, sh)) in cases.iter().enumerate() {
            let (img, rel, entries) = relight(&v, &b, sh, &lighting(alt, az, 16)?, None, 1.0)?;
            let e = errors(&img, &refs[k].0)?;
            push(
                &mut t,
                "bands",
                bands.to_string(),
                mat,
                pre,
                rel,
                entries,
                (surfaces * 256 * 4) as f64,
                &e,
            );
            plot_b[k].1.push((bands as f64, 100.0 * e.max));
        }
    }
    write_svg(
        out,
        "sweep_bands_error",
        &svg_chart(
            "Max error vs number of bands (N = 16)",
            "bands",
            "max relative error (%)",
            (true, true),
            &plot_b,
        ),
    )?;
    // Weight grid M and view-grid step (N = 10, glTF).
    let (b10, pre10) = basis(&v, 10, 32)?;
    let gl = &cases[0].1;
    for m in [20usize, 40, 80, 160] {
        let (img, rel, entries) = relight(&v, &b10, gl, &lighting(alt, az, 10)?, Some(m), 1.0)?;
        let e = errors(&img, &refs[0].0)?;
        push(
            &mut t,
            "grid M",
            m.to_string(),
            "glTF",
            pre10,
            rel,
            entries,
            (surfaces * 400) as f64,
            &e,
        );
    }
    for scale in [0.5, 1.0, 2.0, 4.0] {
        let (img, rel, entries) = relight(&v, &b10, gl, &lighting(alt, az, 10)?, None, scale)?;
        let e = errors(&img, &refs[0].0)?;
        push(
            &mut t,
            "view step x",
            format!("{scale}"),
            "glTF",
            pre10,
            rel,
            entries,
            (surfaces * 400) as f64,
            &e,
        );
    }
    // Codebook size (N = 10, gain-shape, the CLI's metric).
    for k in [250usize, 1000, 4000] {
        if k >= surfaces {
            continue;
        }
        let mut q = b10.clone();
        let t0 = Instant::now();
        let (cb, _) = q.quantize(k, vq::SCALE_POWER, true, &|_, _| {})?;
        let qt = t0.elapsed().as_secs_f64();
        let bytes = cb.bytes() as f64;
        q.set_codebook(cb, false)?;
        for (ki, (mat, sh)) in cases.iter().enumerate() {
            let (img, rel, entries) = relight(&v, &q, sh, &lighting(alt, az, 10)?, None, 1.0)?;
            let e = errors(&img, &refs[ki].0)?;
            push(
                &mut t,
                "codebook K",
                k.to_string(),
                mat,
                pre10 + qt,
                rel,
                entries,
                bytes,
                &e,
            );
        }
    }
    for (k, (mat, _)) in cases.iter().enumerate() {
        t.row(vec![
            "reference".into(),
            "brute force".into(),
            mat.to_string(),
            "-".into(),
            format!("{:.0}", refs[k].1 * 1e3),
            "-".into(),
            "-".into(),
            "0".into(),
            "0".into(),
            "0".into(),
        ]);
    }
    t.write(
        out,
        "sweep",
        &format!(
            "Trade-off sweep: demo overview {w}x{h} ({surfaces} surface pixels), CIE clear sky, sun {alt}° / azimuth {az}°, errors against the brute-force reference over lit surface pixels"
        ),
    )
}

// ---------------------------------------------------------------------------------------
// Scaling.

/// A generated city: a ground square and a `k x k` grid of boxes whose faces are subdivided
/// `s x s`: `2 + 10 k^2 s^2` triangles.
pub fn city(k: usize, s: usize) -> Scene {
    let mut tris: Vec<[Vec3; 3]> = Vec::new();
    let r = 10.0 * k as f32;
    tris.push([
        Vec3::new(-r, 0.0, -r),
        Vec3::new(-r, 0.0, r),
        Vec3::new(r, 0.0, r),
    ]);
    tris.push([
        Vec3::new(-r, 0.0, -r),
        Vec3::new(r, 0.0, r),
        Vec3::new(r, 0.0, -r),
    ]);
    let mut quad = |o: Vec3, u: Vec3, v: Vec3| {
        for i in 0..s {
            for j in 0..s {
                let (a, b) = (i as f32 / s as f32, (i + 1) as f32 / s as f32);
                let (c, d) = (j as f32 / s as f32, (j + 1) as f32 / s as f32);
                let p = |x: f32, y: f32| o + u * x + v * y;
                tris.push([p(a, c), p(b, c), p(b, d)]);
                tris.push([p(a, c), p(b, d), p(a, d)]);
            }
        }
    };
    for bx in 0..k {
        for bz in 0..k {
            let x = -r + 20.0 * bx as f32 + 5.0;
            let z = -r + 20.0 * bz as f32 + 5.0;
            let hgt = 8.0 + ((bx * 7 + bz * 13) % 5) as f32 * 6.0;
            let (w, dz) = (10.0, 10.0);
            let (x0, x1, z0, z1) = (x, x + w, z, z + dz);
            // Four walls (outward) and a roof.
            quad(
                Vec3::new(x0, 0.0, z1),
                Vec3::new(w, 0.0, 0.0),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x1, 0.0, z0),
                Vec3::new(-w, 0.0, 0.0),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x0, 0.0, z0),
                Vec3::new(0.0, 0.0, dz),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x1, 0.0, z1),
                Vec3::new(0.0, 0.0, -dz),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x0, hgt, z1),
                Vec3::new(w, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -dz),
            );
        }
    }
    let mut scene = Scene::from_triangles(tris, Material::gltf_default());
    scene.source = format!("city {k}x{k}, {s}x{s} per face");
    scene
}

fn scaling(out: &Path, scene_path: &Path) -> Result<()> {
    let mut t = Table::new(&[
        "series",
        "x",
        "triangles",
        "surface_pixels",
        "N",
        "lines",
        "precompute_s",
        "relight_ms",
    ]);
    let mut pix_pre = Vec::new();
    let mut pix_rel = Vec::new();
    for (w, h) in [(64, 52), (128, 105), (256, 210), (512, 420)] {
        let v = open_view(scene_path, w, h)?;
        let (b, pre) = basis(&v, 10, 32)?;
        let (_, rel, _) = relight(
            &v,
            &b,
            &scene_shadings(&v.scene),
            &lighting(40.0, 200.0, 10)?,
            None,
            1.0,
        )?;
        let s = v.gbuffer.surfaces.len();
        t.row(vec![
            "pixels".into(),
            format!("{w}x{h}"),
            v.scene.triangles.len().to_string(),
            s.to_string(),
            "10".into(),
            format!("{:?}", LineMethod::auto()),
            format!("{pre:.2}"),
            format!("{:.1}", rel * 1e3),
        ]);
        pix_pre.push((s as f64, pre));
        pix_rel.push((s as f64, rel));
    }
    write_svg(
        out,
        "scaling_pixels",
        &svg_chart(
            "Cost vs surface pixels (demo, N = 10, 32 bands)",
            "surface pixels",
            "seconds",
            (true, true),
            &[
                ("precompute".into(), pix_pre),
                ("relight (glTF)".into(), pix_rel),
            ],
        ),
    )?;
    // Triangles: a generated city seen from above, 96 x 80 pixels.
    let mut tri_series: Vec<(String, Vec<(f64, f64)>)> = vec![
        ("precompute, rays".into(), vec![]),
        ("precompute, planes".into(), vec![]),
        ("BVH build".into(), vec![]),
    ];
    for (k, s) in [(10usize, 1usize), (10, 2), (10, 3), (10, 10), (10, 32)] {
        let scene = city(k, s);
        let t0 = Instant::now();
        let tracer = Tracer::new(&scene)?;
        let bvh = t0.elapsed().as_secs_f64();
        let r = 10.0 * k as f64;
        let camera = Camera::look_at(DVec3::new(0.6 * r, 0.9 * r, 1.4 * r), DVec3::ZERO, 50.0)?;
        let g = GBuffer::trace(&scene, &tracer, camera, 96, 80)?;
        let v = View {
            scene,
            tracer,
            gbuffer: g,
        };
        let n = v.scene.triangles.len();
        // Both line methods where plane slicing stays affordable (it is linear in the
        // triangles a plane cuts).
        let methods: &[LineMethod] = if n <= 100_000 {
            &[LineMethod::Rays, LineMethod::Planes]
        } else {
            &[LineMethod::Rays]
        };
        for &m in methods {
            let (b, pre) = basis_with(&v, 10, 32, m)?;
            let light = lighting(40.0, 200.0, 10)?;
            let (_, rel, _) = relight(&v, &b, &scene_shadings(&v.scene), &light, None, 1.0)?;
            t.row(vec![
                "triangles".into(),
                format!("{k}x{k} boxes, {s}x{s}"),
                n.to_string(),
                v.gbuffer.surfaces.len().to_string(),
                "10".into(),
                format!("{m:?}"),
                format!("{pre:.2}"),
                format!("{:.1}", rel * 1e3),
            ]);
            let series = if m == LineMethod::Rays { 0 } else { 1 };
            tri_series[series].1.push((n as f64, pre));
        }
        t.row(vec![
            "BVH build".into(),
            format!("{k}x{k} boxes, {s}x{s}"),
            n.to_string(),
            "-".into(),
            "-".into(),
            "-".into(),
            format!("{bvh:.2}"),
            "-".into(),
        ]);
        tri_series[2].1.push((n as f64, bvh));
    }
    write_svg(
        out,
        "scaling_triangles",
        &svg_chart(
            "Precompute vs triangles (generated city, 96 x 80, N = 10)",
            "triangles",
            "seconds",
            (true, true),
            &tri_series,
        ),
    )?;
    // Relight vs N (demo 256 x 210).
    let v = open_view(scene_path, 256, 210)?;
    let (b, _) = basis(&v, 32, 32)?;
    let mut rel_n = Vec::new();
    for n in [2usize, 4, 8, 10, 16, 24, 32] {
        let (_, rel, _) = relight(
            &v,
            &b,
            &lambert_shadings(&v.scene),
            &lighting(40.0, 200.0, n)?,
            None,
            1.0,
        )?;
        t.row(vec![
            "relight vs n (diffuse, N = 32 stored)".into(),
            n.to_string(),
            v.scene.triangles.len().to_string(),
            v.gbuffer.surfaces.len().to_string(),
            n.to_string(),
            "-".into(),
            "-".into(),
            format!("{:.1}", rel * 1e3),
        ]);
        rel_n.push((n as f64, rel * 1e3));
    }
    write_svg(
        out,
        "scaling_relight_degree",
        &svg_chart(
            "Relight time vs degree n (demo 256 x 210, diffuse)",
            "degree n",
            "milliseconds",
            (false, false),
            &[("relight".into(), rel_n)],
        ),
    )?;
    t.write(out, "scaling", "Scaling of precompute and relight cost")
}

// ---------------------------------------------------------------------------------------
// Table 1.

fn table1(out: &Path, scene_path: &Path, w: usize, h: usize) -> Result<()> {
    if w * h > 512 * 420 {
        bail!("--table-width x --table-height above 512 x 420 would take hours");
    }
    let v = open_view(scene_path, w, h)?;
    let (b, pre) = basis(&v, 10, 32)?;
    let tiles = scene_shadings(&v.scene);
    let walls = ["brick", "concrete", "plaster", "metal"];
    let mut alu = tiles.clone();
    for (i, m) in v.scene.materials.iter().enumerate() {
        if walls.contains(&m.name.as_str())
            || !v
                .scene
                .materials
                .iter()
                .any(|x| walls.contains(&x.name.as_str()))
        {
            alu[i] = Shading::Aluminium {
                slope: ALUMINIUM_SLOPE,
            };
        }
    }
    let mut t = Table::new(&[
        "seed figure",
        "walls",
        "sun",
        "reference_s",
        "basis_relight_s",
        "speed_up",
        "max_err_pct",
        "rms_err_pct",
    ]);
    t.row(vec![
        "basis precompute".into(),
        "-".into(),
        "-".into(),
        "-".into(),
        format!("{pre:.2}"),
        "-".into(),
        "-".into(),
        "-".into(),
    ]);
    for (fig, walls, sh, alt, az) in [
        ("7(a)", "tiles (as authored)", &tiles, 20.0, 100.0),
        ("7(b)", "tiles (as authored)", &tiles, 50.0, 180.0),
        ("7(c)", "tiles (as authored)", &tiles, 10.0, 260.0),
        ("7(d)", "aluminium", &alu, 20.0, 100.0),
        ("7(e)", "aluminium", &alu, 50.0, 180.0),
        ("7(f)", "aluminium", &alu, 10.0, 260.0),
    ] {
        let light = lighting(alt, az, 10)?;
        let (reference, rt) = reference(&v, sh, &light)?;
        let (img, bt, _) = relight(&v, &b, sh, &light, None, 1.0)?;
        let e = errors(&img, &reference)?;
        t.row(vec![
            fig.into(),
            walls.into(),
            format!("{alt}° / az {az}°"),
            format!("{rt:.1}"),
            format!("{bt:.3}"),
            format!("{:.0}x", rt / bt),
            pct(e.max),
            pct(e.rms),
        ]);
        eprintln!("table1 {fig}: reference {rt:.1} s, basis {bt:.3} s");
    }
    t.write(
        out,
        "table1",
        &format!(
            "Seed Table 1 in spirit: demo overview {w}x{h} ({} surface pixels), N = 10, 32 bands, raw basis, CIE clear sky + sun",
            v.gbuffer.surfaces.len()
        ),
    )
}

/// Spectral sampling against the 5 nm reference (K = 81): the physical sky's colours at a
/// few suns, and a relit image with spectral materials.
fn colour(out: &Path, scene_path: &Path) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_error_falls_with_degree_and_is_small_for_a_smooth_function() {
        // Uniform sky on a Lambert surface: F is smooth, the error must fall monotonically
        // and be small by N = 8.
        let frame = LocalFrame::new(DVec3::Y).unwrap();
        let sky = Sky::new(
            SkyModel::Uniform,
            Sun::from_degrees(45.0, 0.0).unwrap(),
            1000.0,
        )
        .unwrap();
        let brdf = Brdf::lambert(1.0).unwrap();
        let it = Integrand::new(frame, DVec3::Y, &sky, &brdf);
        let e = series_rms(&it, 128, 10);
        for w in e.windows(2) {
            assert!(w[1] <= w[0] * 1.0001, "{e:?}");
        }
        assert!(e[7] < 0.01, "{e:?}");
    }

    #[test]
    fn city_has_the_promised_triangle_count() {
        assert_eq!(city(2, 3).triangles.len(), 2 + 10 * 4 * 9);
    }

    #[test]
    fn svg_chart_draws_every_series() {
        let s = svg_chart(
            "t",
            "x",
            "y",
            (false, true),
            &[
                ("a".into(), vec![(1.0, 1.0), (2.0, 0.1)]),
                ("b".into(), vec![(1.0, 2.0)]),
            ],
        );
        assert_eq!(s.matches("<polyline").count(), 2);
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
    }
}
