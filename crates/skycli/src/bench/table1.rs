//! The seed's Table 1 in spirit: per-image times of the method and of the reference, with the error.

#[allow(unused_imports)]
use super::*;

pub(super) fn table1(out: &Path, scene_path: &Path, w: usize, h: usize) -> Result<()> {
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
