//! The scene pipeline (the seed's whole method on a glTF scene, on the CPU with rayon):
//!
//! 1. [`gbuffer`]: primary rays give the surface seen at every pixel;
//! 2. [`precompute`]: band visibility by plane slicing (or BVH rays) and the basis vector per
//!    pixel;
//! 3. [`relight`]: weights for the current sky through a lazily filled table, three dot
//!    products per pixel and term (its normal's components), plus direct sun with a shadow ray;
//! 4. [`brute`]: the brute-force image every approximation is measured against;
//! 5. [`sensors`]: illuminance at given points by either route;
//! 6. [`indirect`]: the bounced light of a view's pixels ([`crate::bounce`]'s patches).
//!
//! [`light`] turns user settings into the lighting. Below this module: [`crate::material`]
//! (materials as weight-table terms), [`crate::weights`], [`crate::basis`], [`crate::image`];
//! above it: [`crate::io`] (files of its data) and [`crate::view`] (a stored view opened to
//! relight).

pub mod brute;
pub mod gbuffer;
pub mod indirect;
pub mod light;
pub mod lobes;
pub mod precompute;
pub mod relight;
pub mod reuse;
pub mod sensors;
