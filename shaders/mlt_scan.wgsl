// Inclusive prefix sum of the bootstrap contributions, in one workgroup: each invocation sums a
// contiguous run, the runs' totals are scanned in workgroup memory, then each run is written.

struct ScanInfo {
    count: u32,
}

@group(0) @binding(8) var<storage, read> contributions: array<f32>;
@group(0) @binding(10) var<storage, read_write> cdf: array<f32>;

// Per-dispatch parameters (see src/gpu/shader.rs DISPATCH_PARAMS_BINDING).
@group(0) @binding(31) var<storage, read> scan_info: ScanInfo;
var<workgroup> totals: array<f32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) t: u32) {
    let n = scan_info.count;
    let run = (n + 255u) / 256u;
    let start = min(t * run, n);
    let end = min(start + run, n);
    var sum = 0.0;
    for (var i = start; i < end; i++) { sum += contributions[i]; }
    totals[t] = sum;
    workgroupBarrier();
    // Hillis-Steele scan of the 256 run totals.
    for (var offset = 1u; offset < 256u; offset *= 2u) {
        var add = 0.0;
        if t >= offset { add = totals[t - offset]; }
        workgroupBarrier();
        totals[t] += add;
        workgroupBarrier();
    }
    var acc = totals[t] - sum;
    for (var i = start; i < end; i++) {
        acc += contributions[i];
        cdf[i] = acc;
    }
}
