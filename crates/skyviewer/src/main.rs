//! `skyviewer [SCENE.glb | BASIS.skyb]`: the interactive viewer (the bundled demo scene
//! without an argument). `--bench` measures a slider move without a window.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use clap::Parser;

use skyviewer::app::{App, Options};

#[derive(Parser, Debug)]
#[command(
    name = "skyviewer",
    version,
    about = "Interactive sky light: drag the sun, switch skies and materials"
)]
struct Args {
    /// Scene (.glb, .gltf) or basis (.skyb); default: the bundled demo scene.
    input: Option<PathBuf>,
    /// Image width of the full stage, pixels.
    #[arg(long, default_value_t = 512)]
    width: usize,
    /// Image height of the full stage, pixels.
    #[arg(long, default_value_t = 420)]
    height: usize,
    /// Codebook size of the full stage (0: raw vectors).
    #[arg(long, default_value_t = 10_000)]
    codebook: usize,
    /// Basis cache directory (default: $XDG_CACHE_HOME/skylight or ~/.cache/skylight).
    #[arg(long, conflicts_with = "no_cache")]
    cache: Option<PathBuf>,
    /// Do not read or write the basis cache.
    #[arg(long)]
    no_cache: bool,
    /// Relight on the CPU even when a GPU adapter is available.
    #[arg(long)]
    cpu: bool,
    /// A weather file (EPW): a day and an hour slider pick the Perez sky and sun of a record.
    #[arg(long)]
    epw: Option<PathBuf>,
    /// Reflections of sky and sun light the full view prepares (0: none, which saves the
    /// bounce precompute; the slider applies 0 up to this).
    #[arg(long, default_value_t = skyviewer::settings::MAX_VIEW_BOUNCES)]
    bounces: usize,
    /// Save a screenshot of the window (PNG) once the full-quality view shows, then quit.
    #[arg(long, value_name = "PNG")]
    screenshot: Option<PathBuf>,
    /// Measure slider moves (CPU weights + sun, GPU passes, CPU path) without a window and
    /// print the numbers; repeats each measurement this many times.
    #[arg(long, value_name = "REPEATS")]
    bench: Option<usize>,
    /// With --bench: the stage measured (0 preview, 1 coarse, 2 full).
    #[arg(long, default_value_t = 2, requires = "bench")]
    bench_stage: usize,
}

fn demo_scene() -> PathBuf {
    // Next to the binary's workspace when run from a checkout, else the working directory.
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo.glb");
    if here.is_file() {
        here
    } else {
        PathBuf::from("assets/demo.glb")
    }
}

fn options(a: &Args) -> anyhow::Result<Options> {
    skycore::pipeline::gbuffer::check_size(a.width, a.height)?;
    if a.bounces > skyviewer::settings::MAX_VIEW_BOUNCES {
        anyhow::bail!(
            "--bounces {} is invalid: 0 .. {}",
            a.bounces,
            skyviewer::settings::MAX_VIEW_BOUNCES
        );
    }
    if a.codebook == 1 || a.codebook > 65_536 {
        anyhow::bail!(
            "--codebook {} is invalid: 0 (raw vectors) or 2..=65536",
            a.codebook
        );
    }
    Ok(Options {
        input: Some(a.input.clone().unwrap_or_else(demo_scene)),
        width: a.width,
        height: a.height,
        codebook: (a.codebook > 0).then_some(a.codebook),
        cache: if a.no_cache {
            None
        } else {
            Some(
                a.cache
                    .clone()
                    .unwrap_or_else(skyviewer::job::default_cache_dir),
            )
        },
        cpu_only: a.cpu,
        screenshot: a.screenshot.clone(),
        epw: a.epw.clone(),
        bounces: a.bounces,
    })
}

fn main() -> ExitCode {
    skycore::memory::keep_freed_memory();
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let opts = match options(&args) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("skyviewer: {e:#}");
            return ExitCode::from(2);
        }
    };
    if let Some(repeats) = args.bench {
        return match skyviewer::bench::run(&opts, repeats.max(1), args.bench_stage) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("skyviewer: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("skylight")
            .with_inner_size([1280.0, 760.0]),
        renderer: eframe::Renderer::Wgpu,
        wgpu_options: egui_wgpu::WgpuConfiguration {
            wgpu_setup: egui_wgpu::WgpuSetup::CreateNew(egui_wgpu::WgpuSetupCreateNew {
                // The adapter's own limits: compute shaders and storage buffers (eframe's
                // default asks for WebGL2's on the GL backend, which have none).
                device_descriptor: Arc::new(|adapter| wgpu::DeviceDescriptor {
                    label: Some("skyviewer"),
                    required_limits: adapter.limits(),
                    ..Default::default()
                }),
                ..egui_wgpu::WgpuSetupCreateNew::without_display_handle()
            }),
            ..Default::default()
        },
        ..Default::default()
    };
    let shot = opts.screenshot.clone();
    let result = eframe::run_native(
        "skylight",
        native,
        Box::new(move |cc| Ok(Box::new(App::new(cc, opts)))),
    );
    match result {
        Ok(()) if shot.as_ref().is_some_and(|p| !p.is_file()) => {
            eprintln!("skyviewer: no screenshot was saved");
            ExitCode::FAILURE
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skyviewer: cannot open a window: {e}");
            ExitCode::FAILURE
        }
    }
}
