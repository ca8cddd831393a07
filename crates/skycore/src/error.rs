//! Typed errors of the library. Every variant names the offending input so that a binary can
//! print it as one clear line.

/// Errors returned by `skycore`.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum Error {
    /// A numeric parameter is NaN, infinite or outside its documented range.
    #[error("{name} = {value} is invalid: {reason}")]
    Parameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// The Fourier degree N is outside `1..=MAX_DEGREE`.
    #[error("degree N = {0} is out of range: it must be between 1 and {max}", max = crate::MAX_DEGREE)]
    Degree(usize),
    /// The weight quadrature grid cannot resolve the requested degree.
    #[error(
        "weight grid M = {m} is too small for degree N = {n}: sin(N a) needs at least M = {min} samples (default rule gives {default})"
    )]
    GridTooSmall {
        m: usize,
        n: usize,
        min: usize,
        default: usize,
    },
    /// A sky description could not be understood.
    #[error(
        "unknown sky '{0}': expected cie:1 .. cie:15, overcast, uniform, physical or hdr:PATH.exr"
    )]
    UnknownSky(String),
    /// A visibility description is malformed (sections out of order, outside [0, pi], ...).
    #[error("invalid visibility: {0}")]
    Visibility(String),
    /// A scene could not be loaded or used (unreadable, not glTF, no triangles, bad camera ...).
    #[error("scene '{path}': {reason}")]
    Scene { path: String, reason: String },
    /// A basis file could not be read or written, or does not match its scene.
    #[error("basis file '{path}': {reason}")]
    Basis { path: String, reason: String },
    /// A weather file could not be read, or one of its lines is malformed.
    #[error("weather file '{path}'{}: {reason}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Weather {
        path: String,
        line: Option<usize>,
        reason: String,
    },
    /// An output file could not be written (nothing is left behind: the temporary file is
    /// removed).
    #[error("output '{path}': cannot write: {reason}")]
    Output { path: String, reason: String },
    /// A setting (a count, size, tolerance, range or degree) outside the values it allows; the
    /// message names the setting, its value and what is allowed.
    #[error("{0}")]
    Setting(String),
    /// A result would exceed a stated limit (memory, sensors, patches, codewords); the message
    /// says which and how to stay under it.
    #[error("{0}")]
    Budget(String),
    /// A date, clock time, UTC offset or solar position that cannot be used.
    #[error("{0}")]
    Clock(String),
    /// A sky that cannot be built from what was given (an HDR image, the Perez irradiances, a
    /// scale the sky takes from elsewhere).
    #[error("{0}")]
    Sky(String),
    /// A camera without a view direction or with a broken frame.
    #[error("{0}")]
    Camera(String),
    /// A material preset or a material index that does not exist or has no shading.
    #[error("{0}")]
    Material(String),
    /// A sensor, or a sensor grid's region, that cannot be used.
    #[error("{0}")]
    Sensor(String),
    /// Nothing to compute on: a view that shows no surface, a grid that finds none, no vectors.
    #[error("{0}")]
    Empty(String),
    /// Parts that do not fit together: a basis file and its scene, a weight table and its view,
    /// a codebook and its indices, bounces asked for and bounces prepared.
    #[error("{0}")]
    Mismatch(String),
    /// An image that cannot be encoded or written in the asked format.
    #[error("{0}")]
    Image(String),
    #[error("cancelled")]
    Cancelled,
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and within `[lo, hi]`.
pub(crate) fn check_range(name: &'static str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if !value.is_finite() {
        return Err(Error::Parameter {
            name,
            value,
            reason: "not a finite number",
        });
    }
    if value < lo || value > hi {
        return Err(Error::Parameter {
            name,
            value,
            reason: "outside its allowed range",
        });
    }
    Ok(value)
}
