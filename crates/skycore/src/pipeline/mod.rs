//! The scene pipeline (the seed's whole method on a glTF scene, on the CPU with rayon):
//!
//! 1. [`gbuffer`]: primary rays give the surface seen at every pixel;
//! 2. [`precompute`]: band visibility by BVH rays and the basis vector per pixel;
//! 3. [`relight`]: weights for the current sky through a lazily filled table, one dot product
//!    per pixel, plus direct sun with a shadow ray;
//! 4. [`brute`]: the brute-force image every approximation is measured against;
//! 5. [`sensors`]: illuminance at given points by either route.
//!
//! [`shading`] maps materials to weight-table terms; [`light`] turns user settings into the
//! lighting; [`view`] opens a stored view to relight.

pub mod brute;
pub mod gbuffer;
pub mod light;
pub mod precompute;
pub mod relight;
pub mod sensors;
pub mod shading;
pub mod view;
