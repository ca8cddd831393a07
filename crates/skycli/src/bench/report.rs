//! Output helpers of the studies: CSV and markdown tables, and a plain SVG line chart.

#[allow(unused_imports)]
use super::*;

pub(super) struct Table {
    pub(super) header: Vec<String>,
    pub(super) rows: Vec<Vec<String>>,
}

impl Table {
    pub(super) fn new(header: &[&str]) -> Self {
        Self {
            header: header.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    pub(super) fn row(&mut self, r: Vec<String>) {
        self.rows.push(r);
    }

    pub(super) fn write(&self, out: &Path, name: &str, title: &str) -> Result<()> {
        let mut csv = self.header.join(",") + "\n";
        let mut md = format!("### {title}\n\n{}\n\n", stamp());
        md += &format!("| {} |\n", self.header.join(" | "));
        md += &format!("|{}\n", "---|".repeat(self.header.len()));
        for r in &self.rows {
            csv += &(r.join(",") + "\n");
            md += &format!("| {} |\n", r.join(" | "));
        }
        skycore::io::skyb::write_atomic(&out.join(format!("{name}.csv")), csv.as_bytes())?;
        skycore::io::skyb::write_atomic(&out.join(format!("{name}.md")), md.as_bytes())?;
        Ok(())
    }
}

/// A line chart as SVG: `series` of (name, points); log-scaled axes where asked.
pub(super) fn svg_chart(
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

pub(super) fn fmt_tick(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-2) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

pub(super) fn write_svg(out: &Path, name: &str, svg: &str) -> Result<()> {
    Ok(skycore::io::skyb::write_atomic(
        &out.join(format!("{name}.svg")),
        svg.as_bytes(),
    )?)
}
