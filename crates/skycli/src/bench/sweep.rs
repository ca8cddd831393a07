//! The sweep: N, bands, weight grid M, grouping lattice and codebook size against time, memory and error.

#[allow(unused_imports)]
use super::*;

pub(super) fn sweep(out: &Path, scene_path: &Path, w: usize, h: usize) -> Result<()> {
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
                e: &ErrorStats| {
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
    // Codebook size (N = 10, gain-shape, the CLI's metric), one stage and with a residual
    // stage of a fifth as many codewords (the default's 2,048 behind 10,000).
    for (k, residual) in [250usize, 1000, 4000]
        .into_iter()
        .flat_map(|k| [(k, 0), (k, k / 5)])
    {
        if k >= surfaces {
            continue;
        }
        let mut q = b10.clone();
        let t0 = Instant::now();
        let (cb, _) = q.quantize(k, residual, vq::SCALE_POWER, true, &|_, _| {})?;
        let qt = t0.elapsed().as_secs_f64();
        let bytes = cb.bytes() as f64;
        q.set_codebook(cb, false)?;
        for (ki, (mat, sh)) in cases.iter().enumerate() {
            let (img, rel, entries) = relight(&v, &q, sh, &lighting(alt, az, 10)?, None, 1.0)?;
            let e = errors(&img, &refs[ki].0)?;
            push(
                &mut t,
                "codebook K",
                if residual > 0 {
                    format!("{k} + {residual} residual")
                } else {
                    k.to_string()
                },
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
