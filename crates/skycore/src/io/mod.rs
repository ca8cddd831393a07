//! File formats of the library.

pub mod image;
pub mod skyb;
