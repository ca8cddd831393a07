//! Plan-view false-colour maps of a sensor grid's annual metrics (`skycli annual --maps`):
//! one PNG and one SVG per metric, north up (the scene frame's -Z), each grid cell a square of
//! the grid's spacing in the colour of its value, the grid's outline (cell edges without a
//! neighbour) in black, and a legend bar with ticks. A grid on several levels (heights more
//! than 1 m apart) gets one map per level, `NAME_level0` the lowest.

use anyhow::{Context, Result};
use skycore::annual::Metrics;
use skycore::io::skyb::write_atomic;
use skycore::pipeline::sensors::Sensor;
use std::collections::HashSet;
use std::fmt::Write as _;
use std::path::Path;

#[cfg(test)]
use skycore::display::VIRIDIS;
use skycore::display::viridis as colour;

/// One map: a title, its unit and scale, a value per sensor.
#[derive(Clone)]
struct Layer<'a> {
    name: &'a str,
    title: &'a str,
    max: f64,
    /// Tick labels at 0, max/4, ... of the scale.
    unit: &'a str,
    percent: bool,
    values: Vec<f64>,
}

/// Writes every map into `dir` (created if missing).
pub fn write_maps(
    dir: &Path,
    sensors: &[Sensor],
    spacing: f64,
    metrics: &[Metrics],
    daylight_factor: Option<&[f64]>,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("--maps folder '{}'", dir.display()))?;
    let mut layers = vec![
        Layer {
            name: "da300",
            title: "Daylight autonomy DA300",
            max: 1.0,
            unit: "% of occupied hours",
            percent: true,
            values: metrics.iter().map(|m| m.da300).collect(),
        },
        Layer {
            name: "cda300",
            title: "Continuous daylight autonomy cDA300",
            max: 1.0,
            unit: "% of occupied hours",
            percent: true,
            values: metrics.iter().map(|m| m.cda300).collect(),
        },
        Layer {
            name: "udi_autonomous",
            title: "Useful daylight illuminance 100-3000 lx",
            max: 1.0,
            unit: "% of occupied hours",
            percent: true,
            values: metrics.iter().map(|m| m.udi_autonomous).collect(),
        },
        Layer {
            name: "udi_exceeded",
            title: "UDI exceeded, above 3000 lx",
            max: 1.0,
            unit: "% of occupied hours",
            percent: true,
            values: metrics.iter().map(|m| m.udi_exceeded).collect(),
        },
        Layer {
            name: "hours_ge_1000",
            title: "Occupied hours of direct sun >= 1000 lx (ASE: > 250 h)",
            max: nice_max(
                metrics
                    .iter()
                    .map(|m| m.hours_ge_1000 as f64)
                    .fold(0.0, f64::max),
            ),
            unit: "hours",
            percent: false,
            values: metrics.iter().map(|m| m.hours_ge_1000 as f64).collect(),
        },
    ];
    if let Some(df) = daylight_factor {
        layers.push(Layer {
            name: "daylight_factor",
            title: "Daylight factor, CIE overcast sky",
            max: nice_max(df.iter().copied().fold(0.0, f64::max)),
            unit: "%",
            percent: false,
            values: df.to_vec(),
        });
    }
    let levels = levels(sensors);
    for (k, members) in levels.iter().enumerate() {
        let at: Vec<Sensor> = members.iter().map(|&i| sensors[i]).collect();
        let plan = Plan::new(&at, spacing);
        let suffix = if levels.len() > 1 {
            format!("_level{k}")
        } else {
            String::new()
        };
        for layer in &layers {
            let one = Layer {
                values: members.iter().map(|&i| layer.values[i]).collect(),
                ..*layer
            };
            let name = format!("{}{suffix}", layer.name);
            write_atomic(&dir.join(format!("{name}.svg")), plan.svg(&one).as_bytes())?;
            write_atomic(&dir.join(format!("{name}.png")), &plan.png(&one)?)?;
        }
    }
    Ok(())
}

/// Sensors grouped into levels, lowest first: sorted by height, split where two heights
/// differ by more than 1 m (a floor's slope or a decimated mesh stays one level).
fn levels(sensors: &[Sensor]) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..sensors.len()).collect();
    order.sort_by(|&a, &b| sensors[a].pos.y.total_cmp(&sensors[b].pos.y));
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut last = f32::NEG_INFINITY;
    for i in order {
        let y = sensors[i].pos.y;
        if out.is_empty() || y - last > 1.0 {
            out.push(Vec::new());
        }
        out.last_mut().expect("pushed").push(i);
        last = y;
    }
    for l in &mut out {
        l.sort_unstable();
    }
    out
}

/// 1, 2 or 5 times a power of ten at or above `x` (at least 1).
fn nice_max(x: f64) -> f64 {
    if !(x.is_finite() && x > 1.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&v| v >= x)
        .unwrap_or(10.0 * p)
}

/// The grid's cells in plan: lattice indices and the drawing's frame.
struct Plan {
    /// (column, row) per sensor, row 0 at the north.
    cells: Vec<(i64, i64)>,
    occupied: HashSet<(i64, i64)>,
    cols: i64,
    rows: i64,
    /// Origin (west, north) of cell (0, 0) in metres.
    spacing: f64,
    west: f64,
    north: f64,
}

impl Plan {
    fn new(sensors: &[Sensor], spacing: f64) -> Self {
        let west = sensors
            .iter()
            .map(|s| s.pos.x as f64)
            .fold(f64::INFINITY, f64::min);
        let north = sensors
            .iter()
            .map(|s| s.pos.z as f64)
            .fold(f64::INFINITY, f64::min);
        let cells: Vec<(i64, i64)> = sensors
            .iter()
            .map(|s| {
                (
                    ((s.pos.x as f64 - west) / spacing).round() as i64,
                    ((s.pos.z as f64 - north) / spacing).round() as i64,
                )
            })
            .collect();
        let cols = cells.iter().map(|c| c.0).max().unwrap_or(0) + 1;
        let rows = cells.iter().map(|c| c.1).max().unwrap_or(0) + 1;
        Self {
            occupied: cells.iter().copied().collect(),
            cells,
            cols,
            rows,
            spacing,
            west: west - spacing / 2.0,
            north: north - spacing / 2.0,
        }
    }

    /// Pixels per cell so that the map is about 800 pixels across its larger side.
    fn cell_px(&self) -> i64 {
        (800 / self.cols.max(self.rows)).clamp(2, 40)
    }

    /// Edges of the outline: (x0, y0, x1, y1) in cell units.
    fn outline(&self) -> Vec<(i64, i64, i64, i64)> {
        let mut e = Vec::new();
        for &(c, r) in &self.occupied {
            if !self.occupied.contains(&(c, r - 1)) {
                e.push((c, r, c + 1, r));
            }
            if !self.occupied.contains(&(c, r + 1)) {
                e.push((c, r + 1, c + 1, r + 1));
            }
            if !self.occupied.contains(&(c - 1, r)) {
                e.push((c, r, c, r + 1));
            }
            if !self.occupied.contains(&(c + 1, r)) {
                e.push((c + 1, r, c + 1, r + 1));
            }
        }
        e.sort_unstable();
        e
    }

    fn label(layer: &Layer, v: f64) -> String {
        if layer.percent {
            format!("{:.0}", 100.0 * v)
        } else if layer.max <= 5.0 {
            format!("{v:.1}")
        } else {
            format!("{v:.0}")
        }
    }

    fn svg(&self, layer: &Layer) -> String {
        let px = self.cell_px();
        let (w, h) = (self.cols * px, self.rows * px);
        let (margin, legend) = (20, 70);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{}" height="{}" font-family="sans-serif" font-size="12">"#,
            w + 2 * margin,
            h + 2 * margin + legend + 20
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{margin}" y="15">{} ({}; north up, {} m cells, x {:.1}..{:.1} m, z {:.1}..{:.1} m)</text>"#,
            layer.title,
            layer.unit,
            self.spacing,
            self.west,
            self.west + self.cols as f64 * self.spacing,
            self.north,
            self.north + self.rows as f64 * self.spacing
        );
        let top = margin + 10;
        for (&(c, r), &v) in self.cells.iter().zip(&layer.values) {
            let [cr, cg, cb] = colour(v / layer.max);
            let _ = writeln!(
                s,
                r#"<rect x="{}" y="{}" width="{px}" height="{px}" fill="rgb({cr},{cg},{cb})"><title>{}</title></rect>"#,
                margin + c * px,
                top + r * px,
                Self::label(layer, v)
            );
        }
        for (x0, y0, x1, y1) in self.outline() {
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="black" stroke-width="1.5"/>"#,
                margin + x0 * px,
                top + y0 * px,
                margin + x1 * px,
                top + y1 * px
            );
        }
        // Legend.
        let (ly, lw) = (top + h + 20, (w).clamp(200, 600));
        for i in 0..100 {
            let [cr, cg, cb] = colour((i as f64 + 0.5) / 100.0);
            let _ = writeln!(
                s,
                r#"<rect x="{:.2}" y="{ly}" width="{:.2}" height="14" fill="rgb({cr},{cg},{cb})"/>"#,
                margin as f64 + i as f64 * lw as f64 / 100.0,
                lw as f64 / 100.0 + 0.3
            );
        }
        for t in 0..=4 {
            let v = layer.max * t as f64 / 4.0;
            let x = margin as f64 + lw as f64 * t as f64 / 4.0;
            let _ = writeln!(
                s,
                r#"<line x1="{x:.1}" y1="{ly}" x2="{x:.1}" y2="{}" stroke="black"/><text x="{x:.1}" y="{}" text-anchor="middle">{}</text>"#,
                ly + 18,
                ly + 32,
                Self::label(layer, v)
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{margin}" y="{}">{}</text></svg>"#,
            ly + 50,
            layer.unit
        );
        s
    }

    fn png(&self, layer: &Layer) -> Result<Vec<u8>> {
        let px = self.cell_px();
        let (w, h) = (self.cols * px, self.rows * px);
        let (margin, legend) = (10i64, 30i64);
        let (iw, ih) = ((w + 2 * margin) as u32, (h + 2 * margin + legend) as u32);
        let mut img = image::RgbImage::from_pixel(iw, ih, image::Rgb([255, 255, 255]));
        for (&(c, r), &v) in self.cells.iter().zip(&layer.values) {
            let col = image::Rgb(colour(v / layer.max));
            for y in 0..px {
                for x in 0..px {
                    img.put_pixel(
                        (margin + c * px + x) as u32,
                        (margin + r * px + y) as u32,
                        col,
                    );
                }
            }
        }
        let black = image::Rgb([0, 0, 0]);
        for (x0, y0, x1, y1) in self.outline() {
            let (ax, ay, bx, by) = (
                margin + x0 * px,
                margin + y0 * px,
                margin + x1 * px,
                margin + y1 * px,
            );
            for x in ax..=bx {
                for y in ay..=by {
                    let (x, y) = (x.min(iw as i64 - 1) as u32, y.min(ih as i64 - 1) as u32);
                    img.put_pixel(x, y, black);
                }
            }
        }
        // Legend bar (the SVG carries the labels).
        let ly = (margin + h + 10) as u32;
        let lw = (w as u32).max(10);
        for x in 0..lw {
            let col = image::Rgb(colour((x as f64 + 0.5) / lw as f64));
            for y in ly..(ly + 12).min(ih) {
                img.put_pixel(margin as u32 + x, y, col);
            }
        }
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .context("encoding a map PNG")?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_run_from_purple_to_yellow() {
        assert_eq!(colour(0.0), VIRIDIS[0]);
        assert_eq!(colour(1.0), VIRIDIS[8]);
        assert_eq!(colour(f64::NAN), VIRIDIS[0]);
        assert_eq!(nice_max(0.3), 1.0);
        assert_eq!(nice_max(260.0), 500.0);
        assert_eq!(nice_max(1000.0), 1000.0);
    }
}
