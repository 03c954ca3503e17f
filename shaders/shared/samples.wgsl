// The primary-sample layout of the bidirectional sampler: three interleaved streams (as
// pbrt-v4's MLTSampler::StartStream), so that a Metropolis mutation can change one subpath and
// keep the others. Index i of stream k is dimension STREAMS * i + k. src/mlt/settings.rs has
// the Rust twins of these constants (checked by a test).
//
//   camera stream      0, 1: film position; 2, in moving scenes only: the path's time
//                      (motion.wgsl); then per surface vertex v >= 1 of the camera subpath
//                      CAMERA_VERTEX_DIMS: lobe, direction (2), Russian roulette
//   light stream       LIGHT_START_DIMS for the emitter: pick, point (2), direction (2), side;
//                      then per surface vertex LIGHT_VERTEX_DIMS: lobe, direction (2), Russian roulette
//   connection stream  STRATEGY_DIMS: the strategy of a multiplexed Metropolis proposal; then
//                      per camera vertex v >= 1 CONNECT_DIMS: light pick, point (2)

#import motion

const STREAMS: u32 = 3u;
const STREAM_CAMERA: u32 = 0u;
const STREAM_LIGHT: u32 = 1u;
const STREAM_CONNECT: u32 = 2u;
const FILM_DIMS: u32 = 2u;
const CAMERA_VERTEX_DIMS: u32 = 4u;
const LIGHT_START_DIMS: u32 = 6u;
const LIGHT_VERTEX_DIMS: u32 = 4u;
const STRATEGY_DIMS: u32 = 1u;
const CONNECT_DIMS: u32 = 3u;

fn stream_dim(stream: u32, index: u32) -> u32 {
    return STREAMS * index + stream;
}

// Dimension j of camera surface vertex v (v >= 1).
fn camera_dim(v: u32, j: u32) -> u32 {
    return stream_dim(STREAM_CAMERA, FILM_DIMS + time_dims() + CAMERA_VERTEX_DIMS * (v - 1u) + j);
}

// The path's time (used in moving scenes only).
fn time_dim() -> u32 {
    return stream_dim(STREAM_CAMERA, FILM_DIMS);
}

// Dimension j of the emitter (v = 0) or of light surface vertex v >= 1.
fn light_dim(v: u32, j: u32) -> u32 {
    if v == 0u { return stream_dim(STREAM_LIGHT, j); }
    return stream_dim(STREAM_LIGHT, LIGHT_START_DIMS + LIGHT_VERTEX_DIMS * (v - 1u) + j);
}

// Dimension j of the light sample that connects camera vertex v (v >= 1) to a light.
fn connect_dim(v: u32, j: u32) -> u32 {
    return stream_dim(STREAM_CONNECT, STRATEGY_DIMS + CONNECT_DIMS * (v - 1u) + j);
}

// Dimensions that every strategy of a path of `segments` segments reads: each stream as long as
// its longest use (src/mlt/settings.rs streams::dims_for_depth, its twin, says which; the layout
// test runs both).
fn dims_for_length(segments: u32) -> u32 {
    let inner = max(segments, 1u) - 1u;
    let camera = FILM_DIMS + time_dims() + CAMERA_VERTEX_DIMS * inner;
    let light = LIGHT_START_DIMS + LIGHT_VERTEX_DIMS * (max(segments, 2u) - 2u);
    let connect = STRATEGY_DIMS + CONNECT_DIMS * inner;
    return STREAMS * max(camera, max(light, connect));
}

// The number that picks a multiplexed Metropolis proposal's strategy (shared/bdpt.wgsl).
fn strategy_dim() -> u32 {
    return stream_dim(STREAM_CONNECT, 0u);
}
