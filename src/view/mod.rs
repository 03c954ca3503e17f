//! The interactive viewer's parts that need no window: its state, its UI, the progressive render
//! it runs between frames and the display kernel. The window itself is `vkmlt view`
//! (src/commands/view.rs) with `gpu::Presenter`.

pub mod display;
pub mod progressive;
pub mod state;
pub mod ui;
