//! What the viewer shows and what its controls change: plain data, so the UI is a function of it.

use crate::film::ToneCurve;

pub use crate::integrator::IntegratorKind;

/// The settings a render is made with; changing any of them restarts it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderSettings {
    pub integrator: IntegratorKind,
    pub chains: u32,
    /// Probability of a large step per mutation.
    pub large_step: f32,
    /// Most path segments, the camera segment included.
    pub max_depth: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Zoom {
    /// The whole image in the window.
    Fit,
    /// One image pixel per screen pixel.
    Actual,
}

/// How the image is shown (no restart).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewSettings {
    /// Stops: pixel values are multiplied by 2^exposure.
    pub exposure: f32,
    pub curve: ToneCurve,
    pub zoom: Zoom,
    /// Offset of the image from the centre of its panel, in points (1:1 zoom).
    pub pan: [f32; 2],
}

/// The render's figures, refreshed every frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Readouts {
    pub device: String,
    pub width: u32,
    pub height: u32,
    /// Seconds spent rendering (pauses and restarts excluded).
    pub elapsed: f64,
    /// Samples per pixel (pt) or mutations per pixel (mlt).
    pub per_pixel: f64,
    /// Samples/s (pt) or mutations/s (mlt) over the last second or so.
    pub rate: f64,
    /// Metropolis only.
    pub acceptance: Option<f64>,
    /// Metropolis only: b and its standard error.
    pub b: Option<(f64, f64)>,
    pub guarded: u64,
    /// Frames per second of the window.
    pub frames_per_second: f64,
    /// A Metropolis restart under way: the share of its bootstrap done.
    pub starting: Option<f64>,
}

/// The linear RGB of the pixel under the cursor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inspected {
    pub x: u32,
    pub y: u32,
    pub rgb: [f32; 3],
}

/// What the UI asks the viewer to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Start again with these settings.
    Restart(RenderSettings),
    /// Start again with the current settings.
    Reset,
    SaveExr,
    SavePng,
}

#[derive(Clone, Debug)]
pub struct ViewerState {
    /// The settings of the render running now.
    pub active: RenderSettings,
    /// The settings being edited; they replace `active` (a restart) once no control is dragged.
    pub pending: RenderSettings,
    pub view: ViewSettings,
    pub paused: bool,
    pub readouts: Readouts,
    /// The image pixel under the cursor, set by the UI.
    pub hovered: Option<[u32; 2]>,
    /// Its value, read back by the viewer.
    pub inspected: Option<Inspected>,
    /// The last thing saved, or the last error, shown under the controls.
    pub status: Option<Status>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    Saved(String),
    Error(String),
}

impl ViewerState {
    pub fn new(settings: RenderSettings, view: ViewSettings) -> Self {
        ViewerState {
            active: settings,
            pending: settings,
            view,
            paused: false,
            readouts: Readouts::default(),
            hovered: None,
            inspected: None,
            status: None,
        }
    }
}
