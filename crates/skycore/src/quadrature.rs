//! Quadrature rules shared by the weights, the reference and the tests.

use glam::DVec3;
use std::f64::consts::PI;

/// Gauss–Legendre nodes and weights of `order` points on `[-1, 1]` (Newton on P_n; exact for
/// polynomials of degree `2 order - 1`).
pub fn gauss_legendre(order: usize) -> Vec<(f64, f64)> {
    assert!(order >= 1, "Gauss-Legendre order must be at least 1");
    let n = order;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        // Tricomi's initial guess, then Newton.
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let p = if n == 1 { x } else { p1 };
            let pm1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * p - pm1) / (x * x - 1.0);
            let dx = p / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out
}

/// Composite Gauss–Legendre over `[lo, hi]` split at the sorted `edges` (which must lie in
/// `[lo, hi]`); returns `(node, weight)` pairs.
pub fn composite(edges: &[f64], rule: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(edges.len().saturating_sub(1) * rule.len());
    for w in edges.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b <= a {
            continue;
        }
        let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
        out.extend(rule.iter().map(|&(x, wt)| (mid + half * x, half * wt)));
    }
    out
}

/// Panel edges over `[lo, hi]`: uniform panels no wider than `coarse`, and no wider than `fine`
/// inside `[win_lo, win_hi]`.
pub fn panel_edges(lo: f64, hi: f64, coarse: f64, window: Option<(f64, f64, f64)>) -> Vec<f64> {
    let mut cuts = vec![lo, hi];
    let add_uniform = |a: f64, b: f64, h: f64, cuts: &mut Vec<f64>| {
        if b > a {
            let k = ((b - a) / h).ceil().max(1.0) as usize;
            cuts.extend((1..k).map(|i| a + (b - a) * i as f64 / k as f64));
            cuts.push(a);
            cuts.push(b);
        }
    };
    match window {
        Some((wl, wh, fine)) if wh > lo && wl < hi => {
            let (wl, wh) = (wl.max(lo), wh.min(hi));
            add_uniform(lo, wl, coarse, &mut cuts);
            add_uniform(wl, wh, fine, &mut cuts);
            add_uniform(wh, hi, coarse, &mut cuts);
        }
        _ => add_uniform(lo, hi, coarse, &mut cuts),
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-15);
    cuts
}

/// `∫ g(l) dω` over the local upper hemisphere (`l.z >= 0`), midpoint rule in
/// `(cos theta, phi)` on an `n x 4n` grid. For smooth integrands.
pub fn hemisphere(n: usize, g: impl Fn(DVec3) -> f64) -> f64 {
    let (du, dphi) = (1.0 / n as f64, 2.0 * PI / (4 * n) as f64);
    let mut sum = 0.0;
    for i in 0..n {
        let u = (i as f64 + 0.5) * du;
        let s = (1.0 - u * u).sqrt();
        for j in 0..4 * n {
            let phi = (j as f64 + 0.5) * dphi;
            sum += g(DVec3::new(s * phi.cos(), s * phi.sin(), u));
        }
    }
    sum * du * dphi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        for order in [1, 2, 5, 8, 16] {
            let r = gauss_legendre(order);
            for p in 0..2 * order {
                let got: f64 = r.iter().map(|&(x, w)| w * x.powi(p as i32)).sum();
                let want = if p % 2 == 1 {
                    0.0
                } else {
                    2.0 / (p as f64 + 1.0)
                };
                assert!(
                    (got - want).abs() < 1e-13,
                    "order {order} x^{p}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn hemisphere_cosine_is_pi() {
        let got = hemisphere(256, |l| l.z);
        assert!((got - PI).abs() < 1e-5);
    }

    #[test]
    fn panel_edges_refine_window() {
        let e = panel_edges(0.0, 1.0, 0.25, Some((0.4, 0.6, 0.01)));
        assert_eq!(e[0], 0.0);
        assert_eq!(*e.last().unwrap(), 1.0);
        assert!(
            e.windows(2)
                .all(|w| w[1] > w[0] && w[1] - w[0] <= 0.25 + 1e-12)
        );
        assert!(
            e.windows(2)
                .filter(|w| w[0] >= 0.4 && w[1] <= 0.6)
                .all(|w| w[1] - w[0] <= 0.01 + 1e-12)
        );
    }
}
