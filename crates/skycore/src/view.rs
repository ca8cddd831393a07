//! A stored view ready to relight: a basis file, its scene and the scene's BVH, checked to
//! belong together (shared by `skycli render` and the viewer).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::io::skyb::BasisFile;
use crate::material::Shading;
use crate::pipeline::gbuffer::GBuffer;
use crate::pipeline::relight::Relighter;
use crate::scene::{Scene, Tracer};
use crate::{Error, Result};

/// Which basis representation a view relights from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Representation {
    /// The codebook when the file holds one, else the raw vectors.
    Stored,
    /// The raw vectors (an error when the file holds only a codebook).
    Unquantized,
}

/// A basis file with its scene.
pub struct View {
    pub scene: Arc<Scene>,
    pub tracer: Arc<Tracer>,
    pub file: BasisFile,
    /// Where the basis was read from.
    pub path: PathBuf,
}

impl View {
    /// Reads `basis` and its scene (`scene`, or the path recorded in the file), checks the
    /// scene hash, and traces the G-buffer again when the file left it out.
    pub fn open(basis: &Path, scene: Option<&Path>, repr: Representation) -> Result<Self> {
        let mut file = BasisFile::read(basis)?;
        match repr {
            Representation::Unquantized => {
                if file.basis.keep_raw_only().is_err() {
                    return Err(Error::Input(format!(
                        "basis file '{}' holds only a codebook (quantize with --keep-raw to keep both)",
                        basis.display()
                    )));
                }
            }
            Representation::Stored => file.basis.keep_codebook_only(),
        }
        let scene_path = scene
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from(&file.scene_path));
        let scene = Scene::load(&scene_path, file.north_deg)?;
        let tracer = Tracer::new(&scene)?;
        Self::from_parts(Arc::new(scene), Arc::new(tracer), file, basis.to_path_buf())
    }

    /// A view from a scene and a basis file made for it (re-tracing a left-out G-buffer).
    pub fn from_parts(
        scene: Arc<Scene>,
        tracer: Arc<Tracer>,
        mut file: BasisFile,
        path: PathBuf,
    ) -> Result<Self> {
        if scene.hash() != file.scene_hash {
            return Err(Error::Input(format!(
                "basis file '{}' was computed for another scene than '{}' (scene hash differs): precompute it again",
                path.display(),
                scene.source
            )));
        }
        if !file.has_gbuffer() {
            let g = &file.gbuffer;
            let mut fresh = GBuffer::trace(&scene, &tracer, g.camera, g.width, g.height)?;
            fresh.snap_normals(file.normal_tolerance_deg.to_radians())?;
            file.attach_gbuffer(fresh)?;
        }
        Ok(Self {
            scene,
            tracer,
            file,
            path,
        })
    }

    /// A relighter of this view with `shadings[i]` for scene material `i`.
    pub fn relighter(&self, shadings: &[Shading]) -> Result<Relighter<'_>> {
        self.relighter_scaled(shadings, 1.0)
    }

    /// [`View::relighter`] with glossy entries grouped on a lattice `scale` times the default
    /// ([`Relighter::with_view_step`]).
    pub fn relighter_scaled(&self, shadings: &[Shading], scale: f64) -> Result<Relighter<'_>> {
        Relighter::with_view_step(
            &self.file.gbuffer,
            &self.file.basis,
            &self.tracer,
            self.file.offset,
            shadings,
            scale,
        )
    }

    /// The shadings the scene's materials ask for.
    pub fn scene_shadings(&self) -> Vec<Shading> {
        self.scene
            .materials
            .iter()
            .map(Shading::from_material)
            .collect()
    }
}
