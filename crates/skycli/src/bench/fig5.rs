//! The seed's Figure 5: RMS error of the truncated series at a horizontal point against N.

#[allow(unused_imports)]
use super::*;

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

pub(super) fn fig5(out: &Path) -> Result<()> {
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
