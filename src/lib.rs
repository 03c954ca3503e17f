pub mod film;
pub mod gpu;
pub mod layout;
pub mod pt;
pub mod scene;
pub mod scene_gpu;
