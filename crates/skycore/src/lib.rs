//! # skycore
//!
//! The numerics of sky light by Fourier basis luminances (Dobashi, Kaneda, Yamashita and
//! Nishita 1996; restated with verified conventions in `METHOD.md`, shipped as
//! `docs/METHOD.md`).
//!
//! Sky light at a surface point is `I = ∫∫ H(a, d) f(a, d) da dd` over the sky, in one frame
//! shared by every point (east, north, up: METHOD.md section 9, [`frame::SHARED`]), with the
//! surface's own tangent plane part of the visibility `H`. The method splits that integral into
//!
//! * **basis luminances** `g_lm(p)` ([`basis`]): geometry and visibility only, computed once per
//!   pixel from band-source visibility sections ([`visibility`]);
//! * **weights** `c_lm(sky, brdf, ...)` ([`weights`]): everything that changes when a slider
//!   moves — sun, sky model ([`sky`]), material ([`brdf`], [`material`]), wavelength; for a
//!   Lambertian BRDF three vectors for the whole scene, the normal applied per pixel;
//!
//! and relights with dot products, `I ≈ Σ c_lm g_lm`. A brute-force quadrature of the same
//! integral ([`mod@reference`]) is the ground truth every approximation is measured against.
//!
//! ```
//! use glam::DVec3;
//! use skycore::{basis, brdf::Brdf, frame::LocalFrame, sky::{Sky, SkyModel, Sun}, weights};
//!
//! // An unoccluded roof under the CIE clear sky, sun at 40 deg altitude, due south (the roof's
//! // tangent plane cuts nothing from the sky, so the open sky is its visibility).
//! let sun = Sun::from_degrees(40.0, 180.0).unwrap();
//! let sky = Sky::new(SkyModel::Cie(12), sun, 6000.0).unwrap();
//! let frame = LocalFrame::new(DVec3::Y).unwrap();
//! let brdf = Brdf::lambert(0.5).unwrap();
//! let n = 16;
//! let w = weights::compute(&weights::Integrand::new(frame, DVec3::Y, &sky, &brdf), n, None).unwrap();
//! let vis = basis::Visibility::open(&basis::BandLayout::uniform(32).unwrap());
//! let b = basis::basis_vector(&vis, n).unwrap();
//! let luminance = basis::dot(&w.values, &b); // cd/m^2
//! assert!(luminance > 0.0);
//! ```
//!
//! Conventions (everywhere in this crate): scene frame is glTF's — metres, +Y up, +X east,
//! -Z north. Angles are radians inside; luminance in cd/m^2; BRDFs in 1/sr.

pub mod annual;
pub mod basis;
pub mod bounce;
pub mod brdf;
pub mod display;
pub mod error;
pub mod frame;
pub mod image;
pub mod io;
pub mod kernels;
pub mod material;
pub mod memory;
pub mod pipeline;
pub mod quadrature;
pub mod reference;
pub mod scene;
pub mod sky;
pub mod solar;
pub mod spectrum;
pub mod sun;
#[cfg(any(test, feature = "test-util"))]
#[doc(hidden)]
pub mod test_util;
pub mod view;
pub mod visibility;
pub mod vq;
pub mod weather;
pub mod weights;

pub use error::{Error, Result};

/// Largest Fourier degree N the library accepts (N (N + 1) = 65,792 coefficients per pixel).
pub const MAX_DEGREE: usize = 256;
