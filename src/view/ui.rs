//! The viewer's UI: a function of the viewer state (controls change it, readouts show it) that
//! returns what the viewer must do. No Vulkan here, so it is tested headless.

use super::state::{Action, Inspected, IntegratorKind, Status, ViewerState, Zoom};
use crate::film::ToneCurve;
use crate::format::si;
use egui::{Color32, Rect, Sense, Ui, Vec2};

/// The render's image as egui sees it.
#[derive(Clone, Copy, Debug)]
pub struct ShownImage {
    pub texture: egui::TextureId,
    /// Size in pixels.
    pub size: [u32; 2],
}

/// Width of the control panel, in points.
const PANEL_WIDTH: f32 = 250.0;

/// Draws one frame of the UI and returns the actions asked for.
pub fn draw(ui: &mut Ui, state: &mut ViewerState, image: Option<ShownImage>) -> Vec<Action> {
    let mut actions = Vec::new();
    egui::Panel::left("controls").resizable(false).exact_size(PANEL_WIDTH).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| controls(ui, state, &mut actions));
    });
    egui::CentralPanel::default().frame(egui::Frame::NONE).show(ui, |ui| picture(ui, state, image));
    // A changed render setting restarts the render once the control is let go.
    if state.pending != state.active && ui.ctx().dragged_id().is_none() {
        actions.push(Action::Restart(state.pending));
        state.active = state.pending;
    }
    actions
}

fn controls(ui: &mut Ui, state: &mut ViewerState, actions: &mut Vec<Action>) {
    ui.heading("vkmlt");
    ui.separator();
    ui.label("Render (a change restarts)");
    let p = &mut state.pending;
    ui.horizontal(|ui| {
        ui.label("integrator");
        for kind in IntegratorKind::ALL {
            ui.selectable_value(&mut p.integrator, kind, kind.name());
        }
    });
    egui::Grid::new("render settings").num_columns(2).show(ui, |ui| {
        ui.label("max depth");
        ui.add(egui::DragValue::new(&mut p.max_depth).range(1..=1024).speed(0.2));
        ui.end_row();
        if p.integrator == IntegratorKind::Mlt {
            ui.label("chains");
            ui.add(egui::DragValue::new(&mut p.chains).range(1..=1 << 24).speed(64.0));
            ui.end_row();
            ui.label("large step");
            ui.add(egui::DragValue::new(&mut p.large_step).range(0.0..=1.0).speed(0.005).fixed_decimals(3));
            ui.end_row();
        }
    });
    ui.horizontal(|ui| {
        if ui.button(if state.paused { "Resume" } else { "Pause" }).clicked() {
            state.paused = !state.paused;
        }
        if ui.button("Reset").clicked() {
            actions.push(Action::Reset);
        }
    });
    ui.separator();
    ui.label("Display");
    let v = &mut state.view;
    ui.horizontal(|ui| {
        ui.label("exposure");
        ui.add(egui::Slider::new(&mut v.exposure, -10.0..=10.0).suffix(" EV"));
    });
    ui.horizontal(|ui| {
        ui.label("tone curve");
        ui.selectable_value(&mut v.curve, ToneCurve::Linear, "linear");
        ui.selectable_value(&mut v.curve, ToneCurve::Filmic, "filmic");
    });
    ui.horizontal(|ui| {
        ui.label("zoom");
        ui.selectable_value(&mut v.zoom, Zoom::Fit, "fit");
        ui.selectable_value(&mut v.zoom, Zoom::Actual, "1:1");
        if ui.button("center").clicked() {
            v.pan = [0.0, 0.0];
        }
    });
    ui.separator();
    ui.horizontal(|ui| {
        if ui.button("Save EXR").clicked() {
            actions.push(Action::SaveExr);
        }
        if ui.button("Save PNG").clicked() {
            actions.push(Action::SavePng);
        }
    });
    match &state.status {
        Some(Status::Saved(name)) => {
            ui.label(format!("saved {name}"));
        }
        Some(Status::Error(message)) => {
            ui.colored_label(Color32::from_rgb(255, 110, 110), message);
        }
        None => {}
    }
    ui.separator();
    readouts(ui, state);
    ui.separator();
    inspector(ui, state.inspected);
}

fn readouts(ui: &mut Ui, state: &ViewerState) {
    let r = &state.readouts;
    if let Some(done) = r.starting {
        ui.label(format!("starting Metropolis: bootstrap {:.0}%", 100.0 * done));
    }
    let mlt = r.acceptance.is_some();
    // On its own line: device names are long (lavapipe's names its LLVM and vector width).
    ui.label(format!("device: {}", r.device));
    egui::Grid::new("readouts").num_columns(2).show(ui, |ui| {
        let mut row = |name: &str, value: String| {
            ui.label(name);
            ui.monospace(value);
            ui.end_row();
        };
        row("image", format!("{} x {}", r.width, r.height));
        row("elapsed", format!("{:.1} s{}", r.elapsed, if state.paused { " (paused)" } else { "" }));
        if mlt {
            row("mutations/pixel", format!("{:.2}", r.per_pixel));
            let no_light = r.b.is_some_and(|(b, _)| b == 0.0);
            row("mutations/s", if no_light { "none (b = 0: no light found)".into() } else { si(r.rate) });
            row("acceptance", r.acceptance.map_or("-".into(), |a| format!("{a:.3}")));
            row("b", r.b.map_or("-".into(), |(b, e)| format!("{b:.4e} ± {:.1e}", 1.96 * e)));
        } else {
            row("samples/pixel", format!("{:.2}", r.per_pixel));
            row("samples/s", si(r.rate));
        }
        row("guarded", r.guarded.to_string());
        row("UI frames/s", format!("{:.1}", r.frames_per_second));
    });
}

fn inspector(ui: &mut Ui, inspected: Option<Inspected>) {
    ui.label("Pixel under the cursor (linear RGB)");
    match inspected {
        Some(p) => {
            ui.monospace(format!("({}, {})", p.x, p.y));
            ui.monospace(format!("{:.4e} {:.4e} {:.4e}", p.rgb[0], p.rgb[1], p.rgb[2]));
        }
        None => {
            ui.monospace("-");
        }
    }
}

/// Where the image goes in `panel` for the current zoom and pan.
pub fn image_rect(panel: Rect, size: [u32; 2], zoom: Zoom, pan: [f32; 2], pixels_per_point: f32) -> Rect {
    let pixels = Vec2::new(size[0] as f32, size[1] as f32);
    let shown = match zoom {
        Zoom::Fit => pixels * (panel.width() / pixels.x).min(panel.height() / pixels.y),
        Zoom::Actual => pixels / pixels_per_point,
    };
    let center = match zoom {
        Zoom::Fit => panel.center(),
        Zoom::Actual => panel.center() + Vec2::new(pan[0], pan[1]),
    };
    Rect::from_center_size(center, shown)
}

fn picture(ui: &mut Ui, state: &mut ViewerState, image: Option<ShownImage>) {
    let panel = ui.max_rect();
    let response = ui.allocate_rect(panel, Sense::drag());
    let Some(image) = image else {
        ui.painter().text(panel.center(), egui::Align2::CENTER_CENTER, "starting…", Default::default(), Color32::GRAY);
        state.hovered = None;
        return;
    };
    if state.view.zoom == Zoom::Actual && response.dragged() {
        let d = response.drag_delta();
        state.view.pan = [state.view.pan[0] + d.x, state.view.pan[1] + d.y];
    }
    let rect = image_rect(panel, image.size, state.view.zoom, state.view.pan, ui.ctx().pixels_per_point());
    let uv = Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
    ui.painter_at(panel).image(image.texture, rect, uv, Color32::WHITE);
    state.hovered = response.hover_pos().filter(|p| rect.contains(*p)).map(|p| {
        let x = ((p.x - rect.min.x) / rect.width() * image.size[0] as f32) as u32;
        let y = ((p.y - rect.min.y) / rect.height() * image.size[1] as f32) as u32;
        [x.min(image.size[0] - 1), y.min(image.size[1] - 1)]
    });
    if state.hovered.is_none() {
        state.inspected = None;
    }
}
