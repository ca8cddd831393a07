//! `annual` — a year of the bundled weather file at sensor grids on the demo and in the Sponza
//! atrium: the sensors' precompute, then each stage of the year (suns and Perez skies, weight
//! vectors, sky dot products, sun rays, metrics, the hourly CSV) against the sensor count.

#[allow(unused_imports)]
use super::*;
use skycore::annual::{self, Occupancy};
use skycore::pipeline::sensors::{GridSurfaces, Sensor, SensorBasis, floor_grid};
use skycore::weather::Epw;

/// `count` sensors spread evenly over `grid` (in its order).
fn spread(grid: &[Sensor], count: usize) -> Vec<Sensor> {
    (0..count.min(grid.len()))
        .map(|i| grid[i * grid.len() / count.min(grid.len())])
        .collect()
}

pub(super) fn annual_study(out: &Path) -> Result<()> {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let t = Instant::now();
    let epw = Epw::open(&assets.join("tmy_45.000_8.000_2005_2023.epw"))?;
    let hours = annual::daylight_hours(&epw, 1)?;
    let t_skies = t.elapsed().as_secs_f64();
    let occ = Occupancy::default();
    let occupied = annual::occupied_hours(&epw, occ, 1);
    let mut table = Table::new(&[
        "scene",
        "sensors",
        "daylight hours",
        "sensors' precompute s",
        "EPW + suns + skies s",
        "weights s",
        "sky dot products s",
        "sun rays s",
        "metrics s",
        "hourly CSV s",
        "after the precompute s",
    ]);
    // Demo: the paving of the courtyard, the canyon and the ground around them; Sponza: every
    // horizontal surface (floor, arcades, galleries, roofs).
    let cases = [
        (
            "demo.glb",
            GridSurfaces::Material(0),
            Some([-50.0, -30.0, 25.0, 55.0]),
            0.5,
        ),
        ("sponza_lod4.glb", GridSurfaces::All, None, 0.25),
    ];
    for (name, surfaces, region, spacing) in cases {
        let scene = Scene::load(&assets.join(name), 0.0)?;
        let tracer = Tracer::new(&scene)?;
        let surfaces = match surfaces {
            GridSurfaces::Material(_) => GridSurfaces::Material(
                scene
                    .material_index("paving")
                    .context("demo has no material 'paving'")?,
            ),
            s => s,
        };
        let grid = floor_grid(&scene, &tracer, &surfaces, spacing, 0.75, region, 200_000)?;
        for count in [250, 1000, 4000] {
            let sensors = spread(&grid, count);
            let t = Instant::now();
            let basis = SensorBasis::new(
                &tracer,
                scene.ray_offset(),
                &sensors,
                16,
                32,
                VisibilityParams::standard(),
            )?;
            let t_pre = t.elapsed().as_secs_f64();
            let (hourly, timing) = annual::run(&tracer, scene.ray_offset(), &basis, &hours)?;
            let t = Instant::now();
            let m = annual::metrics(&hourly, &hours, occ, occupied);
            let t_metrics = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let csv = crate::annual::hourly_csv(&hourly, &hours);
            let t_csv = t.elapsed().as_secs_f64();
            std::hint::black_box((&m, csv.len()));
            let after = t_skies + timing.weights + timing.sky + timing.sun + t_metrics + t_csv;
            table.row(vec![
                name.trim_end_matches(".glb").to_string(),
                sensors.len().to_string(),
                hours.len().to_string(),
                format!("{t_pre:.2}"),
                format!("{t_skies:.2}"),
                format!("{:.2}", timing.weights),
                format!("{:.2}", timing.sky),
                format!("{:.2}", timing.sun),
                format!("{t_metrics:.2}"),
                format!("{t_csv:.2}"),
                format!("{after:.2}"),
            ]);
            eprintln!(
                "annual {name} {}: {after:.2} s after a {t_pre:.1} s precompute",
                sensors.len()
            );
        }
    }
    table.write(
        out,
        "annual",
        "A year at sensor grids: every daylight hour of the bundled EPW, Perez sky + sun, N 16, balanced visibility",
    )
}
