//! What a long command is doing, on stderr: its phase (compiling kernels, bootstrap N%, starting
//! chains, rendering) and, while rendering, the work done in its own units with an ETA. On a
//! terminal a progress bar; elsewhere (a log, a pipe, CI) plain lines, one per phase and one
//! per tenth of the render.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// A phase of starting a render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Loading the scene, building its BVH and opening the device.
    Loading,
    /// Compiling the kernels and making the buffers.
    Compiling,
    /// Metropolis' bootstrap, with the fraction done.
    Bootstrap(f64),
    /// Estimating b and resampling the chains' starts (compiles the chain kernels).
    StartingChains,
}

/// Positions of the rendering bar: thousandths of the budget.
const BAR_STEPS: u64 = 1000;

pub struct Progress {
    bar: ProgressBar,
    /// Plain lines instead of a bar (stderr is not a terminal).
    plain: bool,
    quiet: bool,
    /// The last tenth of the render (plain) or bootstrap percentage reported.
    last_reported: i64,
    rendering: bool,
    /// Put before every line, e.g. "shard 1/4: ".
    prefix: String,
}

impl Progress {
    /// Nothing is shown when `quiet`.
    pub fn new(quiet: bool) -> Self {
        let plain = !std::io::stderr().is_terminal();
        let bar = if quiet || plain { ProgressBar::hidden() } else { ProgressBar::new_spinner() };
        bar.enable_steady_tick(Duration::from_millis(200));
        Progress { bar, plain, quiet, last_reported: -1, rendering: false, prefix: String::new() }
    }

    /// Every line and message starts with `prefix` (a shard says which it is).
    pub fn with_prefix(mut self, prefix: String) -> Self {
        self.prefix = prefix;
        self
    }

    fn line(&self, text: &str) {
        if self.plain && !self.quiet {
            eprintln!("{}{text}", self.prefix);
        }
    }

    pub fn phase(&mut self, phase: Phase) {
        let text = match phase {
            Phase::Loading => "loading the scene".to_string(),
            Phase::Compiling => "compiling kernels".to_string(),
            Phase::Bootstrap(f) => {
                let percent = (f * 100.0).floor() as i64;
                // Plain output reports every 10%; the bar every percent.
                let step = if self.plain { 10 } else { 1 };
                if percent / step == self.last_reported / step && self.last_reported >= 0 {
                    return;
                }
                self.last_reported = percent;
                format!("bootstrap {percent}%")
            }
            Phase::StartingChains => "starting chains".to_string(),
        };
        self.bar.set_message(format!("{}{text}", self.prefix));
        self.line(&text);
    }

    /// Shows the render's progress: `fraction` of the budget done, `status` its figures in
    /// their units (e.g. "12/64 spp, 110k samples/s").
    pub fn render(&mut self, fraction: f64, status: &str) {
        if !self.rendering {
            self.rendering = true;
            self.last_reported = -1;
            self.bar.set_length(BAR_STEPS);
            let style = ProgressStyle::with_template("{bar:40} rendering {msg}  ETA {eta}")
                .unwrap_or_else(|_| ProgressStyle::default_bar());
            self.bar.set_style(style);
            self.bar.reset_eta();
        }
        let fraction = fraction.clamp(0.0, 1.0);
        self.bar.set_position((fraction * BAR_STEPS as f64) as u64);
        self.bar.set_message(format!("{}{status}", self.prefix));
        let tenth = (fraction * 10.0).floor() as i64;
        if tenth > self.last_reported {
            self.last_reported = tenth;
            self.line(&format!("rendering {}%: {status}", tenth * 10));
        }
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
