// Test kernel (tests/gpu/layout.rs): dims_for_length of every path length 0 .. arrayLength(&dims),
// for its Rust twin (streams::dims_for_depth) to check.

#import samples

@group(0) @binding(8) var<storage, read_write> dims: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x < arrayLength(&dims) { dims[id.x] = dims_for_length(id.x); }
}
