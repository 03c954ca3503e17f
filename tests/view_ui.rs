//! The viewer's UI as a function of its state, headless with plain egui: clicks on controls
//! change the state or ask for actions, readouts show the state, the image is drawn with the
//! render's texture, and the cursor over the image selects the pixel it is over.

use egui::{Event, Modifiers, PointerButton, Pos2, Rect, Shape, TextureId, Vec2};
use vkmlt::film::ToneCurve;
use vkmlt::view::state::{
    Action, Inspected, IntegratorKind, Readouts, RenderSettings, Status, ViewSettings, ViewerState, Zoom,
};
use vkmlt::view::ui::{self, ShownImage};

const SCREEN: Vec2 = Vec2::new(1024.0, 720.0);
const TEXTURE: TextureId = TextureId::User(7);
const IMAGE: [u32; 2] = [256, 128];

fn state() -> ViewerState {
    let settings = RenderSettings { integrator: IntegratorKind::Mlt, chains: 4096, large_step: 0.3, max_depth: 64 };
    let view = ViewSettings { exposure: 0.0, curve: ToneCurve::Linear, zoom: Zoom::Fit, pan: [0.0, 0.0] };
    let mut s = ViewerState::new(settings, view);
    s.readouts = Readouts {
        device: "test device".into(),
        width: IMAGE[0],
        height: IMAGE[1],
        elapsed: 12.5,
        per_pixel: 3.25,
        rate: 123456.0,
        acceptance: Some(0.612),
        b: Some((0.1391, 0.0019)),
        guarded: 0,
        frames_per_second: 24.0,
        starting: None,
    };
    s
}

struct Harness {
    ctx: egui::Context,
    time: f64,
}

/// One frame's output: the texts drawn (with where), the textures of the meshes drawn, where
/// the render's image was drawn, and the actions asked for.
struct Frame {
    texts: Vec<(String, Rect)>,
    textures: Vec<TextureId>,
    image: Option<Rect>,
    actions: Vec<Action>,
}

impl Frame {
    fn find(&self, text: &str) -> Rect {
        self.texts.iter().find(|(t, _)| t == text).map(|(_, r)| *r).unwrap_or_else(|| {
            panic!("no '{text}' drawn; drawn: {:?}", self.texts.iter().map(|t| &t.0).collect::<Vec<_>>())
        })
    }
    fn has(&self, text: &str) -> bool {
        self.texts.iter().any(|(t, _)| t == text)
    }
}

fn collect_texts(shape: &Shape, out: &mut Vec<(String, Rect)>) {
    match shape {
        Shape::Text(t) => out.push((t.galley.text().to_string(), t.visual_bounding_rect())),
        Shape::Vec(v) => v.iter().for_each(|s| collect_texts(s, out)),
        _ => {}
    }
}

impl Harness {
    fn new() -> Self {
        Harness { ctx: egui::Context::default(), time: 0.0 }
    }

    fn frame(&mut self, state: &mut ViewerState, events: Vec<Event>) -> Frame {
        self.time += 1.0 / 30.0;
        let input = egui::RawInput {
            screen_rect: Some(Rect::from_min_size(Pos2::ZERO, SCREEN)),
            time: Some(self.time),
            events,
            ..Default::default()
        };
        let image = ShownImage { texture: TEXTURE, size: IMAGE };
        let mut actions = Vec::new();
        let mut output = self.ctx.run_ui(input, |ui| actions = ui::draw(ui, state, Some(image)));
        // egui (debug builds) insists that texture changes are consumed.
        output.textures_delta.clear();
        let mut texts = Vec::new();
        for clipped in &output.shapes {
            collect_texts(&clipped.shape, &mut texts);
        }
        let primitives = self.ctx.tessellate(output.shapes, output.pixels_per_point);
        let meshes: Vec<_> = primitives
            .iter()
            .filter_map(|p| match &p.primitive {
                egui::epaint::Primitive::Mesh(m) => Some(m),
                _ => None,
            })
            .collect();
        let textures = meshes.iter().map(|m| m.texture_id).collect();
        let image = meshes
            .iter()
            .filter(|m| m.texture_id == TEXTURE)
            .flat_map(|m| m.vertices.iter().map(|v| v.pos))
            .fold(None, |r: Option<Rect>, p| {
                Some(r.map_or(Rect::from_min_max(p, p), |r| r.union(Rect::from_min_max(p, p))))
            });
        Frame { texts, textures, image, actions }
    }

    /// Clicks at `pos` (press in one frame, release in the next); returns the release frame.
    fn click(&mut self, state: &mut ViewerState, pos: Pos2) -> Frame {
        let button =
            |pressed| Event::PointerButton { pos, button: PointerButton::Primary, pressed, modifiers: Modifiers::NONE };
        self.frame(state, vec![Event::PointerMoved(pos), button(true)]);
        self.frame(state, vec![button(false)])
    }

    /// Draws a frame, then clicks the text `label`.
    fn click_text(&mut self, state: &mut ViewerState, label: &str) -> Frame {
        let at = self.frame(state, vec![]).find(label).center();
        self.click(state, at)
    }
}

#[test]
fn readouts_show_the_state() {
    let mut h = Harness::new();
    let mut s = state();
    let f = h.frame(&mut s, vec![]);
    for text in ["device: test device", "256 x 128", "12.5 s", "3.25", "123.456k", "0.612", "24.0", "mutations/s"] {
        assert!(f.has(text), "readout '{text}' missing");
    }
    // b with its 95% interval.
    assert!(f.texts.iter().any(|(t, _)| t.starts_with("1.3910e-1 ±")), "b missing");
    // The path tracer's readouts name samples, not mutations, and leave out acceptance and b.
    s.active.integrator = IntegratorKind::Pt;
    s.pending.integrator = IntegratorKind::Pt;
    (s.readouts.acceptance, s.readouts.b) = (None, None);
    let f = h.frame(&mut s, vec![]);
    assert!(f.has("samples/s") && !f.has("mutations/s") && !f.has("acceptance"));
    s.readouts.starting = Some(0.4);
    assert!(h.frame(&mut s, vec![]).has("starting Metropolis: bootstrap 40%"));
    s.readouts.starting = None;
    s.status = Some(Status::Saved("out.exr".into()));
    assert!(h.frame(&mut s, vec![]).has("saved out.exr"));
    s.inspected = Some(Inspected { x: 3, y: 4, rgb: [0.5, 0.25, 0.125] });
    s.hovered = Some([3, 4]);
    assert!(h.frame(&mut s, vec![]).texts.iter().any(|(t, _)| t == "5.0000e-1 2.5000e-1 1.2500e-1"));
}

#[test]
fn the_image_is_drawn_with_the_render_texture() {
    let mut h = Harness::new();
    let f = h.frame(&mut state(), vec![]);
    assert!(f.textures.contains(&TEXTURE), "no mesh uses the render's texture: {:?}", f.textures);
}

#[test]
fn pause_toggles_and_renames_the_button() {
    let mut h = Harness::new();
    let mut s = state();
    let f = h.click_text(&mut s, "Pause");
    assert!(s.paused && f.actions.is_empty());
    h.click_text(&mut s, "Resume");
    assert!(!s.paused);
}

#[test]
fn render_settings_restart_and_view_settings_do_not() {
    let mut h = Harness::new();
    let mut s = state();
    let f = h.click_text(&mut s, "pt");
    let expected = RenderSettings { integrator: IntegratorKind::Pt, ..state().active };
    assert_eq!(f.actions, vec![Action::Restart(expected)]);
    assert_eq!(s.active, expected);
    // Nothing more once applied.
    assert!(h.frame(&mut s, vec![]).actions.is_empty());

    let f = h.click_text(&mut s, "filmic");
    assert_eq!(s.view.curve, ToneCurve::Filmic);
    assert!(f.actions.is_empty());
    h.click_text(&mut s, "1:1");
    assert_eq!(s.view.zoom, Zoom::Actual);
    assert_eq!(h.click_text(&mut s, "Reset").actions, vec![Action::Reset]);
    assert_eq!(h.click_text(&mut s, "Save EXR").actions, vec![Action::SaveExr]);
    assert_eq!(h.click_text(&mut s, "Save PNG").actions, vec![Action::SavePng]);
}

#[test]
fn the_cursor_over_the_image_selects_its_pixel() {
    let mut h = Harness::new();
    let mut s = state();
    let rect = h.frame(&mut s, vec![]).image.expect("image drawn");
    // Fit: the whole image with its aspect, right of the control panel, touching the sides.
    assert!((rect.width() / rect.height() - 2.0).abs() < 1e-3, "{rect:?}");
    assert!(rect.min.x >= 250.0 && (rect.max.x - SCREEN.x).abs() < 0.5, "{rect:?}");
    // The centre of pixel (200, 30).
    let at = rect.min + Vec2::new((200.5 / 256.0) * rect.width(), (30.5 / 128.0) * rect.height());
    h.frame(&mut s, vec![Event::PointerMoved(at)]);
    assert_eq!(s.hovered, Some([200, 30]));
    // Off the image: nothing selected, and the old value is not shown.
    s.inspected = Some(Inspected { x: 200, y: 30, rgb: [1.0; 3] });
    h.frame(&mut s, vec![Event::PointerMoved(Pos2::new(rect.center().x, rect.min.y - 5.0))]);
    assert_eq!((s.hovered, s.inspected), (None, None));
}

#[test]
fn panning_at_one_to_one_moves_the_image() {
    let mut h = Harness::new();
    let mut s = state();
    s.view.zoom = Zoom::Actual;
    h.frame(&mut s, vec![]);
    let start = Pos2::new(600.0, 300.0);
    let press =
        Event::PointerButton { pos: start, button: PointerButton::Primary, pressed: true, modifiers: Modifiers::NONE };
    h.frame(&mut s, vec![Event::PointerMoved(start), press]);
    for i in 1..=5 {
        h.frame(&mut s, vec![Event::PointerMoved(start + Vec2::new(10.0 * i as f32, 4.0 * i as f32))]);
    }
    assert!(s.view.pan[0] > 20.0 && s.view.pan[1] > 8.0, "pan {:?}", s.view.pan);
    h.click_text(&mut s, "center");
    assert_eq!(s.view.pan, [0.0, 0.0]);
}
