//! `vkmlt view`: a window showing the render converge. Between frames the render advances by a
//! short slice; the film is tonemapped on the GPU into the image egui draws, on the same device.

use super::common::{MltArgs, SceneArgs, Session};
use anyhow::{anyhow, bail, Context as _, Result};
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
use vkmlt::film::ToneCurve;
use vkmlt::gpu::{Context, FrameOutcome, GpuError, Presenter, WindowTarget};
use vkmlt::output::Format;
use vkmlt::view::display::Display;
use vkmlt::view::progressive::Progressive;
use vkmlt::view::state::{Action, Inspected, IntegratorKind, RenderSettings, Status, ViewSettings, ViewerState, Zoom};
use vkmlt::view::ui::{self, ShownImage};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

/// Render time per frame, seconds: leaves room for the UI within 1/20 s on lavapipe.
const SLICE_SECONDS: f64 = 0.03;
/// Frames/s is averaged over this many seconds.
const FPS_WINDOW_SECONDS: f64 = 1.0;

#[derive(Args, Debug)]
pub struct ViewArgs {
    #[command(flatten)]
    pub scene: SceneArgs,
    #[arg(long, value_enum, default_value = "mlt")]
    pub integrator: IntegratorKind,
    #[command(flatten)]
    pub mlt: MltArgs,
    /// Metropolis chains run in parallel [default: 65536 on a GPU, 16384 on a CPU device].
    #[arg(long, allow_negative_numbers = true)]
    pub chains: Option<u32>,
    /// Exposure at start, in stops.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    #[arg(long, value_enum, default_value = "linear")]
    pub tonemap: ToneCurve,
    /// Where "Save EXR" writes (and "Save PNG", with .png) [default: SCENE_STEM.exr here].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Close after this many frames (for tests and scripted screenshots).
    #[arg(long)]
    pub frames: Option<u64>,
}

pub fn run(args: ViewArgs) -> Result<()> {
    // Checked before a window opens; the bootstrap's default is set once the image size is known.
    args.mlt.check(args.chains)?;
    if let Some(exr) = &args.output {
        let png = exr.with_extension("png");
        vkmlt::output::check_outputs(
            &[&args.scene.scene],
            &[("-o", Format::Exr, Some(exr)), ("its PNG", Format::Png, Some(&png))],
        )?;
    }
    let no_display = ["DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"].iter().all(|v| std::env::var_os(v).is_none());
    if no_display {
        bail!(
            "cannot open a window: no display is set (DISPLAY or WAYLAND_DISPLAY); `vkmlt render` renders without one"
        );
    }
    let event_loop = EventLoop::new().map_err(|e| {
        // winit's message carries its source location: keep what it says, not where.
        let text = e.to_string();
        let reason = text.rsplit_once(": ").map_or(text.as_str(), |(_, r)| r).trim_end_matches('.');
        anyhow!("cannot open a window on this display ({reason}); `vkmlt render` renders without one")
    })?;
    let mut app = App { args, viewer: None, error: None, summary: None };
    event_loop.run_app(&mut app).context("the window's event loop failed")?;
    if let Some(summary) = app.summary {
        println!("{summary}");
    }
    match app.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

struct App {
    args: ViewArgs,
    viewer: Option<Viewer>,
    error: Option<anyhow::Error>,
    /// What the viewer did, printed when it closes.
    summary: Option<String>,
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.viewer.is_some() {
            return;
        }
        match Viewer::new(event_loop, &self.args) {
            Ok(v) => self.viewer = Some(v),
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        let Some(viewer) = &mut self.viewer else { return };
        let response = viewer.egui_input.on_window_event(&viewer.window, &event);
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::RedrawRequested => match viewer.frame(&self.args) {
                Ok(done) if done => event_loop.exit(),
                Ok(_) => {}
                Err(e) => {
                    self.error = Some(e);
                    event_loop.exit();
                }
            },
            _ if response.repaint => viewer.window.request_redraw(),
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let Some(viewer) = &self.viewer else { return };
        // Rendering: draw continuously. Paused: only when input or egui asks for it.
        if viewer.state.paused {
            event_loop.set_control_flow(ControlFlow::Wait);
        } else {
            event_loop.set_control_flow(ControlFlow::Poll);
            viewer.window.request_redraw();
        }
    }

    fn exiting(&mut self, _: &ActiveEventLoop) {
        self.summary = self.viewer.as_ref().map(Viewer::summary);
        // Vulkan objects go before the window they draw to.
        self.viewer = None;
    }
}

/// Everything a running viewer holds; fields drop in order, the window last.
struct Viewer {
    presenter: Presenter,
    display: Display,
    texture: egui::TextureId,
    progressive: Progressive,
    /// The progressive render's generation the display is bound to.
    shown_generation: u64,
    session: Session,
    state: ViewerState,
    egui: egui::Context,
    egui_input: egui_winit::State,
    frames: u64,
    opened: Instant,
    fps_since: (Instant, u64),
    output: PathBuf,
    window: Arc<Window>,
}

fn window_target(window: &Window) -> Result<WindowTarget> {
    let display = window.display_handle().map_err(|e| anyhow!("the window has no display handle: {e}"))?;
    let handle = window.window_handle().map_err(|e| anyhow!("the window has no handle: {e}"))?;
    Ok(WindowTarget { display: display.as_raw(), window: handle.as_raw() })
}

impl Viewer {
    fn new(event_loop: &ActiveEventLoop, args: &ViewArgs) -> Result<Self> {
        let scene_path = args.scene.scene.display().to_string();
        let mut window = None;
        let session = Session::open_with(&args.scene, |choice| {
            let attributes = Window::default_attributes()
                .with_title(format!("vkmlt: {scene_path}"))
                .with_inner_size(winit::dpi::LogicalSize::new(1024.0, 720.0));
            let w = Arc::new(event_loop.create_window(attributes).context("cannot create a window")?);
            let ctx = Context::for_window(choice, window_target(&w)?).map_err(|e| match e {
                GpuError::NoPresentation(m) => anyhow!("{m}; `vkmlt render` renders without a window"),
                e => e.into(),
            });
            window = Some(w);
            ctx
        })?;
        let window = window.expect("the device was opened for the window");
        let mlt = session.mlt_settings(&args.mlt, args.chains)?;
        let settings = RenderSettings {
            integrator: args.integrator,
            chains: mlt.chains,
            large_step: args.mlt.large_step,
            max_depth: args.scene.max_depth,
        };
        let progressive =
            Progressive::new(&session.ctx, &session.buffers, &session.frame, session.features, mlt, settings)?;
        let display = Display::new(&session.ctx, &progressive.integrator, session.width, session.height)?;
        let mut presenter = Presenter::new(&session.ctx)?;
        let texture = presenter.register(&display.image)?;
        let view = ViewSettings { exposure: args.exposure, curve: args.tonemap, zoom: Zoom::Fit, pan: [0.0, 0.0] };
        let mut state = ViewerState::new(settings, view);
        state.readouts.device = session.ctx.info.name.clone();
        let egui = egui::Context::default();
        let egui_input = egui_winit::State::new(
            egui.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(presenter.max_texture_side()),
        );
        let output = args.output.clone().unwrap_or_else(|| {
            let stem = args.scene.scene.file_stem().map(|s| s.to_string_lossy().into_owned());
            PathBuf::from(format!("{}.exr", stem.unwrap_or_else(|| "vkmlt".into())))
        });
        Ok(Viewer {
            presenter,
            display,
            texture,
            shown_generation: progressive.generation,
            progressive,
            session,
            state,
            egui,
            egui_input,
            frames: 0,
            opened: Instant::now(),
            fps_since: (Instant::now(), 0),
            output,
            window,
        })
    }

    /// One frame: a render slice, the UI, the display. Returns true once `--frames` are done.
    fn frame(&mut self, args: &ViewArgs) -> Result<bool> {
        if !self.state.paused || self.progressive.starting().is_some() {
            // A failed Metropolis start leaves the previous render on show; the window stays.
            let starting = self.progressive.starting().is_some();
            match self.progressive.slice(SLICE_SECONDS) {
                Err(e) if starting => {
                    self.state.status = Some(Status::Error(format!("{e:#}")));
                    self.state.active = self.progressive.settings;
                    self.state.pending = self.progressive.settings;
                }
                result => result?,
            }
        }
        if self.progressive.generation != self.shown_generation {
            self.display.rebind(&self.progressive.integrator)?;
            self.shown_generation = self.progressive.generation;
        }
        self.update_readouts()?;
        let input = self.egui_input.take_egui_input(&self.window);
        let shown = ShownImage { texture: self.texture, size: [self.session.width, self.session.height] };
        let mut actions = Vec::new();
        let mut output = self.egui.run_ui(input, |ui| actions = ui::draw(ui, &mut self.state, Some(shown)));
        self.egui_input.handle_platform_output(&self.window, output.platform_output);
        for action in actions {
            self.act(action, args);
        }
        let primitives = self.egui.tessellate(output.shapes, output.pixels_per_point);
        let size = self.window.inner_size();
        let (display, progressive, view) = (&mut self.display, &self.progressive, self.state.view);
        let outcome = self.presenter.frame(
            [size.width, size.height],
            &mut output.textures_delta,
            &primitives,
            output.pixels_per_point,
            |rec| display.record(rec, &progressive.integrator, view.exposure, view.curve),
        )?;
        if outcome == FrameOutcome::Presented {
            self.frames += 1;
        }
        Ok(args.frames.is_some_and(|n| self.frames >= n))
    }

    /// One line on what the window showed and how fast it rendered.
    fn summary(&self) -> String {
        let seconds = self.opened.elapsed().as_secs_f64();
        let r = self.progressive.readouts();
        let unit = self.progressive.settings.integrator.step_unit();
        let (per_pixel, rate) = (format!("{unit}/pixel"), format!("{unit}/s"));
        let starting = match self.progressive.starting() {
            Some(done) => format!(" (Metropolis still starting: bootstrap {:.0}%)", 100.0 * done),
            None => String::new(),
        };
        format!(
            "view: {} frames in {seconds:.2} s ({:.1} frames/s); {} {:.2} {per_pixel} in {:.2} s of rendering, {} {rate}, {} guarded{starting}",
            self.frames,
            self.frames as f64 / seconds,
            self.progressive.settings.integrator.name(),
            r.per_pixel,
            r.elapsed,
            vkmlt::format::si(r.per_pixel * self.progressive.pixels() as f64 / r.elapsed.max(1e-9)),
            r.guarded,
        )
    }

    fn update_readouts(&mut self) -> Result<()> {
        let device = std::mem::take(&mut self.state.readouts.device);
        let fps = self.state.readouts.frames_per_second;
        self.state.readouts =
            vkmlt::view::state::Readouts { device, frames_per_second: fps, ..self.progressive.readouts() };
        let (since, frames) = self.fps_since;
        let seconds = since.elapsed().as_secs_f64();
        if seconds >= FPS_WINDOW_SECONDS {
            self.state.readouts.frames_per_second = (self.frames - frames) as f64 / seconds;
            self.fps_since = (Instant::now(), self.frames);
        }
        self.state.inspected = match self.state.hovered {
            Some([x, y]) => {
                let rgb = self.progressive.integrator.pixel(y * self.session.width + x)?;
                Some(Inspected { x, y, rgb })
            }
            None => None,
        };
        Ok(())
    }

    fn act(&mut self, action: Action, args: &ViewArgs) {
        let result = match action {
            Action::Restart(settings) => self.restart(settings),
            Action::Reset => self.restart(self.progressive.settings),
            Action::SaveExr => self.save_exr(args).map(|name| self.state.status = Some(Status::Saved(name))),
            Action::SavePng => self.save_png().map(|name| self.state.status = Some(Status::Saved(name))),
        };
        if let Err(e) = result {
            self.state.status = Some(Status::Error(format!("{e:#}")));
        }
    }

    fn restart(&mut self, settings: RenderSettings) -> Result<()> {
        let restarted =
            self.progressive.restart(settings).and_then(|_| self.display.rebind(&self.progressive.integrator));
        if let Err(e) = restarted {
            // Keep showing the render that runs, with its settings.
            self.state.active = self.progressive.settings;
            self.state.pending = self.progressive.settings;
            return Err(e.into());
        }
        self.state.status = None;
        Ok(())
    }

    fn save_exr(&self, args: &ViewArgs) -> Result<String> {
        let integrator = &self.progressive.integrator;
        let metadata = self.session.metadata(
            &args.scene,
            self.progressive.settings.max_depth,
            self.progressive.elapsed,
            integrator,
        )?;
        integrator.image()?.write_exr(&self.output, &metadata)?;
        Ok(self.output.display().to_string())
    }

    fn save_png(&self) -> Result<String> {
        let path = self.output.with_extension("png");
        let view = self.state.view;
        self.progressive.integrator.image()?.write_png(&path, view.exposure, view.curve)?;
        Ok(path.display().to_string())
    }
}
