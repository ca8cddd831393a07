//! The CPU half of a slider move, off the UI thread: the weight table for the new sky and the
//! direct sun with its shadow rays ([`Relighter::weight_table`], [`Relighter::direct`]), plus
//! the whole image when there is no GPU ([`Relighter::combine`]).
//!
//! One worker serves one view. It keeps its [`Relighter`] (the table layout and per-pixel
//! interpolation) until the materials change, and always answers the newest request: requests
//! that queued up while it worked are skipped, so a fast drag never builds a backlog. Narrow
//! lobes that a material change needs start as drafts (one ray a cluster); while no request
//! waits, the worker traces them in full a step at a time and sends the last request's picture
//! again after each step ([`Frame::lobes_pending`] counts down to 0).

use anyhow::Result;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::time::Instant;

use skycore::image::Image;
use skycore::material::Shading;
use skycore::pipeline::relight::{Relighter, WeightTable};
use skycore::view::View;

use crate::gpu::Recipe;
use crate::settings::Settings;

/// Time a refinement step of drafted narrow lobes takes between requests
/// ([`Relighter::refine_lobes`]): a slider move waits at most about this long for it.
const LOBE_STEP: std::time::Duration = std::time::Duration::from_millis(250);

/// A frame to compute.
#[derive(Clone, Debug)]
pub struct Request {
    pub id: u64,
    pub settings: Settings,
    /// Also combine the image on the CPU (no GPU, or an export).
    pub cpu_image: bool,
}

/// The CPU results of one request.
pub struct Frame {
    pub id: u64,
    pub settings: Settings,
    pub table: WeightTable,
    pub direct: Vec<[f32; 3]>,
    /// The view's new relighting recipe, when the materials changed since the last frame
    /// (always on the first).
    pub recipe: Option<Recipe>,
    pub image: Option<Image>,
    /// Weight-table entries and distinct normals of the view.
    pub entries: usize,
    pub normals: usize,
    /// Seconds: relighter setup (material change), weights, direct sun, CPU combine.
    pub setup_s: f64,
    pub weights_s: f64,
    pub direct_s: f64,
    /// The bounces (0 when none are applied).
    pub indirect_s: f64,
    /// Bounces applied (the settings' count, at most what the view prepared).
    pub bounces: usize,
    pub combine_s: f64,
    /// Surfaces whose narrow lobes are still drafts: more frames of the same request follow
    /// until it is 0.
    pub lobes_pending: usize,
}

/// A relight worker thread of one view.
pub struct Worker {
    requests: Sender<Request>,
    frames: Receiver<Result<Frame>>,
    /// Weight tables shown and done with, back to the worker's relighter
    /// ([`Relighter::recycle`]: a real model's table is tens of MB).
    spent: Sender<WeightTable>,
}

impl Worker {
    /// Starts the worker of `view`; `wake` runs after each frame (a repaint request).
    pub fn start(view: Arc<View>, wake: Arc<dyn Fn() + Send + Sync>) -> Self {
        let (requests, rx) = channel::<Request>();
        let (tx, frames) = channel();
        let (spent, tables) = channel::<WeightTable>();
        std::thread::Builder::new()
            .name("relight".into())
            .spawn(move || {
                let view = view;
                let mut current: Option<(Vec<Shading>, Relighter<'_>)> = None;
                // The last request, while its narrow lobes are still drafts.
                let mut refining: Option<Request> = None;
                loop {
                    let mut req = match refining.take() {
                        // Between requests, trace a little more of the drafted lobes in full
                        // and show the picture again.
                        Some(last) => match rx.try_recv() {
                            Ok(r) => r,
                            Err(TryRecvError::Empty) => {
                                if let (Some((_, r)), Ok(lighting)) =
                                    (&current, last.settings.lighting())
                                {
                                    let _ = r.refine_lobes(&lighting, LOBE_STEP);
                                }
                                last
                            }
                            Err(TryRecvError::Disconnected) => return,
                        },
                        None => match rx.recv() {
                            Ok(r) => r,
                            Err(_) => return,
                        },
                    };
                    // Only the newest request matters.
                    while let Ok(newer) = rx.try_recv() {
                        req = newer;
                    }
                    while let Ok(t) = tables.try_recv() {
                        if let Some((_, r)) = &current {
                            r.recycle(t);
                        }
                    }
                    let r = run(&view, &mut current, req.clone());
                    if current.as_ref().is_some_and(|(_, r)| r.lobes_pending() > 0) {
                        refining = Some(req);
                    }
                    if tx.send(r).is_err() {
                        return;
                    }
                    wake();
                }
            })
            .expect("spawn the relight thread");
        Self {
            requests,
            frames,
            spent,
        }
    }

    /// Hands a frame's weight table back once it is shown, for the next frame to refill.
    pub fn recycle(&self, table: WeightTable) {
        let _ = self.spent.send(table);
    }

    /// Queues a request (the newest one wins).
    pub fn request(&self, r: Request) {
        let _ = self.requests.send(r);
    }

    /// The next finished frame, if any.
    pub fn poll(&self) -> Option<Result<Frame>> {
        self.frames.try_recv().ok()
    }

    /// Waits for the next frame whose narrow lobes are traced in full (tests, benchmarks,
    /// exports): drafts on the way are passed over.
    pub fn wait(&self) -> Option<Result<Frame>> {
        // A material change's recipe comes with its first frame, a draft's.
        let mut recipe = None;
        loop {
            match self.frames.recv().ok()? {
                Ok(mut f) if f.lobes_pending > 0 => {
                    recipe = f.recipe.take().or(recipe);
                    self.recycle(f.table);
                }
                Ok(mut f) => {
                    f.recipe = f.recipe.or(recipe);
                    return Some(Ok(f));
                }
                e => return Some(e),
            }
        }
    }
}

fn run<'v>(
    view: &'v View,
    current: &mut Option<(Vec<Shading>, Relighter<'v>)>,
    req: Request,
) -> Result<Frame> {
    let t0 = Instant::now();
    let shadings = req.settings.shadings(&view.scene);
    let mut recipe = None;
    if current.as_ref().is_none_or(|(s, _)| *s != shadings) {
        let mut r = view.relighter(&shadings)?;
        // Narrow lobes first as drafts, traced in full between requests.
        r.set_progressive_lobes(true);
        recipe = Some(Recipe::of(&r));
        *current = Some((shadings, r));
    }
    let (shadings, relighter) = current.as_ref().expect("set above");
    let setup_s = t0.elapsed().as_secs_f64();
    let lighting = req.settings.lighting()?;
    let t1 = Instant::now();
    let table = relighter.weight_table(&lighting)?;
    let weights_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let mut direct = relighter.direct(&lighting)?;
    let direct_s = t2.elapsed().as_secs_f64();
    let t_ind = Instant::now();
    let bounces = req.settings.bounces.min(view.bounces_prepared());
    if let Some(extra) = view.indirect(&lighting, shadings, bounces)? {
        skycore::pipeline::indirect::add(&mut direct, &extra);
    }
    let indirect_s = t_ind.elapsed().as_secs_f64();
    let t3 = Instant::now();
    let image = if req.cpu_image {
        Some(relighter.combine(&table, &direct)?)
    } else {
        None
    };
    Ok(Frame {
        id: req.id,
        settings: req.settings,
        table,
        direct,
        recipe,
        image,
        entries: relighter.entries(),
        normals: relighter.normals(),
        setup_s,
        weights_s,
        direct_s,
        indirect_s,
        bounces,
        combine_s: t3.elapsed().as_secs_f64(),
        lobes_pending: relighter.lobes_pending(),
    })
}
