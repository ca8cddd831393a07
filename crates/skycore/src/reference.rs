//! The brute-force reference: a dense quadrature of `∫∫ H f da dd` over the same band-source
//! visibility the basis uses (shared frame, tangent-plane cut included), with no Fourier
//! series. It is the ground truth that every
//! approximation of the method is measured against.
//!
//! Each visible rectangle `[a_j, a_j+1] x [d_i-, d_i+]` is integrated with composite
//! Gauss–Legendre of order [`ReferenceParams::order`] on panels no wider than
//! [`ReferenceParams::panel`], refined to `width / 4` within `8 width` of the mirror direction
//! of a glossy lobe. For lobes narrower than [`ReferenceParams::min_lobe`] the core (half
//! vectors within eight lobe widths, at least four panels, of the normal) is integrated by `lobe_q x lobe_q` samples of
//! the microfacet distribution, each tested against `H`, and the tail stays on the panels.

use std::f64::consts::{FRAC_PI_2, PI};

use crate::Result;
use crate::basis::Visibility;
use crate::frame::SHARED;
use crate::quadrature::{composite, gauss_legendre, panel_edges};
use crate::weights::{Integrand, core_angle};

/// Settings of the reference quadrature.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceParams {
    /// Widest panel (radians).
    pub panel: f64,
    /// Gauss–Legendre points per panel and dimension.
    pub order: usize,
    /// Narrower lobes than this are sampled instead of resolved by panels.
    pub min_lobe: f64,
    /// Samples per dimension for sampled lobes.
    pub lobe_q: usize,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        Self {
            panel: PI / 96.0,
            order: 6,
            min_lobe: 4e-3,
            lobe_q: 512,
        }
    }
}

impl ReferenceParams {
    /// The same rule with panels halved and more lobe samples (a convergence check).
    pub fn refined(self) -> Self {
        Self {
            panel: self.panel / 2.0,
            lobe_q: self.lobe_q * 2,
            ..self
        }
    }
}

/// Brute-force `∫∫ H f da dd` for the integrand over the visibility `vis`.
pub fn integrate(
    integrand: &Integrand<'_>,
    vis: &Visibility,
    params: ReferenceParams,
) -> Result<f64> {
    vis.validate()?;
    let rule = gauss_legendre(params.order);
    let width = integrand.brdf.lobe_width();
    let sampled = width.is_some_and(|w| w < params.min_lobe);
    // Mirror direction of the view, for the refinement window.
    let window = match width {
        Some(w) if !sampled && integrand.view.z > 0.0 => {
            // The mirror direction in shared angles (held at the horizon when below it: the
            // lobe's upper part is what the sky lights).
            let v = integrand.view;
            let r = integrand.frame.to_world(glam::DVec3::new(-v.x, -v.y, v.z));
            let r = glam::DVec3::new(r.x, r.y.max(0.0), r.z).normalize_or(crate::frame::UP);
            let (a_r, d_r) = SHARED.angles(r).unwrap_or((FRAC_PI_2, FRAC_PI_2));
            let reach = 8.0 * w;
            let fine = (w / 4.0).min(params.panel);
            let d_reach = if a_r.sin() > 0.1 {
                reach / a_r.sin()
            } else {
                PI
            };
            Some((
                (a_r - reach, a_r + reach, fine),
                (d_r - d_reach, d_r + d_reach, fine),
            ))
        }
        _ => None,
    };
    // Sampled lobes: the core (eight widths, at least four panels) is sampled, the tail stays
    // on the panels.
    let theta_core = core_angle(width.unwrap_or(PI), params.panel);
    let cos_core = theta_core.cos();
    let mut total = 0.0;
    for band in &vis.bands {
        let d_nodes = composite(
            &panel_edges(band.d_lo, band.d_hi, params.panel, window.map(|w| w.1)),
            &rule,
        );
        for &(a0, a1) in &band.sections {
            let a_nodes = composite(
                &panel_edges(a0, a1, params.panel, window.map(|w| w.0)),
                &rule,
            );
            for &(d, wd) in &d_nodes {
                let mut row = 0.0;
                for &(a, wa) in &a_nodes {
                    let f = if sampled {
                        integrand.f_outside_core(a, d, cos_core)
                    } else {
                        integrand.f(a, d)
                    };
                    row += wa * f;
                }
                total += wd * row;
            }
        }
    }
    if sampled {
        total += integrand
            .lobe_samples(params.lobe_q, theta_core)
            .into_iter()
            .filter(|&(a, d, _)| vis.is_visible(a, d))
            .map(|(_, _, v)| v)
            .sum::<f64>();
    }
    Ok(total)
}
