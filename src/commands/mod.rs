pub mod bench;
pub mod common;
pub mod info;
pub mod progress;
pub mod render;
pub mod scale;
pub mod throughput;
pub mod view;
