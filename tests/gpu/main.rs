//! Integration tests on the GPU (lavapipe on CI). One binary, so one device and one pipeline
//! cache serve them all.

#[path = "../common/mod.rs"]
mod common;

mod analytic;
mod bdpt;
mod bvh_traversal;
mod cornell;
mod instancing;
mod layout;
mod metropolis;
mod motion;
mod paging;
mod shard;
mod textures;
mod viewer;
