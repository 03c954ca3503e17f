pub mod film;
pub mod gpu;
pub mod integrator;
pub mod layout;
pub mod mlt;
pub mod pt;
pub mod scene;
pub mod scene_gpu;
