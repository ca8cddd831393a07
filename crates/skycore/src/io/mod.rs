//! File formats of the library.

pub mod skyb;
