//! Raw command-line flags (stage one); each command turns them into a checked job before any
//! work starts, so bad input fails in milliseconds.

use clap::{Args, Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "skycli",
    version,
    about = "Sky light by Fourier basis luminances (Dobashi et al. 1996)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Sky light at one point: basis method at each degree vs the brute-force reference.
    Point(PointArgs),
}

#[derive(Args, Debug)]
pub struct PointArgs {
    /// Surface normal, scene frame (+Y up, +X east, -Z north): X,Y,Z.
    #[arg(long, default_value = "0,1,0", allow_hyphen_values = true)]
    pub normal: String,
    /// Direction from the point towards the eye, scene frame: X,Y,Z (default: the normal).
    #[arg(long, allow_hyphen_values = true)]
    pub view: Option<String>,
    /// Sky: cie:1 .. cie:15, overcast, uniform.
    #[arg(long, default_value = "cie:12")]
    pub sky: String,
    /// Sun altitude above the horizon, degrees.
    #[arg(long, default_value_t = 45.0, allow_hyphen_values = true)]
    pub sun_altitude: f64,
    /// Sun azimuth, degrees clockwise from north.
    #[arg(long, default_value_t = 180.0, allow_hyphen_values = true)]
    pub sun_azimuth: f64,
    /// Zenith luminance in cd/m^2 (default: see skycore::sky::default_zenith_luminance).
    #[arg(long, allow_hyphen_values = true)]
    pub zenith_luminance: Option<f64>,
    /// Reflectance: lambert:ALBEDO, gltf:BASE,METALLIC,ROUGHNESS or aluminium:SLOPE.
    #[arg(long, default_value = "lambert:0.6")]
    pub brdf: String,
    /// Wavelength in nm (used by aluminium's complex index).
    #[arg(long, default_value_t = 675.0)]
    pub wavelength: f64,
    /// Degrees N to evaluate, comma separated.
    #[arg(long, default_value = "4,10,16,32")]
    pub degree: String,
    /// Weight grid M (default: the documented rule from N and the lobe width).
    #[arg(long)]
    pub grid: Option<usize>,
    /// Number of band sources.
    #[arg(long, default_value_t = 32)]
    pub bands: usize,
    /// An occluding wall: the horizon is blocked below this elevation (degrees) over the
    /// azimuths facing the normal, as a street canyon would (0: open sky).
    #[arg(long, default_value_t = 0.0)]
    pub canyon_deg: f64,
}
