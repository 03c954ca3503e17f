// The path sampler: primary samples in, one camera path with next-event estimation and MIS out.
//
// Every random number comes from `primary_sample(dim)`, which the kernel defines (hashing for the
// path tracer, a chain's state for Metropolis). The budget of dimensions is fixed:
//   0, 1                    film position in [0,1)^2 (x right, y down)
//   2                       in moving scenes only: the path's time (motion.wgsl)
//   C + 7 (k - 1) + j       at the k-th surface vertex (C = CAMERA_DIMS + time_dims()):
//                           j = 0 light pick, 1-2 light point, 3 lobe, 4-5 direction,
//                           6 Russian roulette.

#import lights
#import camera
#import bsdf
#import textures
#import media

const CAMERA_DIMS: u32 = 2u;
const DIMS_PER_VERTEX: u32 = 7u;

struct PathSample {
    film: vec2<f32>,       // where on the film, [0,1)^2
    radiance: vec3<f32>,   // linear RGB
    rays: u32,             // rays traced, shadow rays included
    tail: vec3<f32>,       // the part of radiance past max_segments (sample_path's delta_tail)
}

fn vertex_dim(vertex: u32, j: u32) -> u32 {
    return CAMERA_DIMS + time_dims() + DIMS_PER_VERTEX * (vertex - 1u) + j;
}


// A path of at most `max_segments` (<= frame.max_depth) segments; with `delta_tail`, also the
// longer ones, up to frame.max_depth segments, that have at most `max_segments` past the
// camera's leading delta bounces (an emitter, or a surface lit directly, seen through smooth
// glass or reflected by it: mlt.wgsl rendered_apart).
fn sample_path(max_segments: u32, delta_tail: bool) -> PathSample {
    if time_dims() > 0u { set_path_time(primary_sample(CAMERA_DIMS)); }
    let film = vec2<f32>(primary_sample(0u), primary_sample(1u));
    var origin = camera_position();
    var dir = camera_direction(film);
    var beta = vec3<f32>(1.0);
    var radiance = vec3<f32>(0.0);
    var rays = 0u;
    var prev_pdf = 0.0;        // solid-angle density of the BSDF sample that made `dir`; < 0: delta
    var medium = frame.camera_medium;  // of the segment traced last (media.wgsl)
    var leaving = MEDIUM_OF_PATH;      // medium_beside of the vertex the ray leaves, along it
    var prefix = 0u;                   // delta_tail: vertices 1 .. prefix bounced by delta lobes
    var tail = vec3<f32>(0.0);         // what paths of more than max_segments segments gave
    let last = select(max_segments, frame.max_depth, delta_tail);
    // `depth` counts segments: the one traced in this iteration is segment `depth`.
    for (var depth = 1u; depth <= last; depth++) {
        let hit = intersect(origin, dir, 3.0e38, false);
        rays++;
        if hit.triangle == NO_HIT { break; }
        let s = surface_at(hit, dir);
        if USE_TRANSMISSION {
            medium = segment_medium(leaving, medium_beside(s.material, s.ng, -dir), medium);
            beta *= medium_transmittance(medium, hit.t);   // dir is unit
        }
        let m = material_at(s.material, hit.triangle, hit.b1, hit.b2);
        let wo_world = -dir;

        // Emission reached by this segment: weighted against light sampling, except for the
        // camera segment, which light sampling cannot make.
        if s.light_area_pdf > 0.0 {
            var e = beta * emitted(m, s.ng, wo_world);
            if depth > 1u {
                let dist2 = hit.t * hit.t;     // dir is unit length
                let light_pdf = s.light_area_pdf * dist2 / abs(dot(s.ng, dir));
                // After a smooth reflection or refraction light sampling had no chance: weight 1.
                e *= select(mis_weight(prev_pdf, light_pdf), 1.0, prev_pdf < 0.0);
            }
            radiance += e;
            if depth > max_segments { tail += e; }
        }
        if depth == last { break; }

        let f = frame_around(s.ns);
        let wo = to_local(f, wo_world);
        // n_inside / n_outside on the side the path arrived from.
        let eta = select(1.0 / m.ior, m.ior, s.front);

        // Next-event estimation: segment depth + 1 toward a point on a light, if it keeps
        // within max_segments past the delta prefix.
        if depth - prefix < max_segments {
            let ls = sample_light(primary_sample(vertex_dim(depth, 0u)),
                                  vec2<f32>(primary_sample(vertex_dim(depth, 1u)), primary_sample(vertex_dim(depth, 2u))),
                                  s.position);
            // Reflection only: the light must be on the side the path arrived from, by the
            // geometric normal and by the shading normal (as BSDF sampling keeps its samples:
            // below the shading hemisphere a refracting BSDF evaluates its transmission lobe,
            // and wi.z < 0 made the contribution negative).
            if ls.pdf > 0.0 && dot(ls.wi, s.ng_facing) > 0.0 && max3(ls.le) > 0.0 && ls.cos_light > 0.0 {
                let wi = to_local(f, ls.wi);
                let fr = bsdf_eval(m, wo, wi, eta, false);
                if wi.z > 0.0 && max3(fr) > 0.0 {
                    let start = offset_origin(s.position, s.error, s.ng_facing, ls.wi);
                    rays++;
                    if unoccluded(start, light_target(ls)) {
                        // Delta lights cannot be hit by BSDF samples: no MIS.
                        var w = 1.0;
                        if ls.kind == LIGHT_AREA {
                            w = mis_weight(ls.pdf * ls.dist2 / ls.cos_light, bsdf_pdf(m, wo, wi, eta));
                        }
                        var c = beta * fr * wi.z * ls.le * (w * ls.cos_light / (ls.dist2 * ls.pdf));
                        if USE_TRANSMISSION { c *= light_sample_transmittance(s.material, s.ng, ls, medium); }
                        radiance += c;
                        if depth >= max_segments { tail += c; }
                    }
                }
            }
        }

        // Continue by sampling the BSDF.
        let bs = bsdf_sample(m, wo, eta, primary_sample(vertex_dim(depth, 3u)),
                             vec2<f32>(primary_sample(vertex_dim(depth, 4u)), primary_sample(vertex_dim(depth, 5u))), false);
        if bs.pdf <= 0.0 { break; }
        let wi_world = to_world(f, bs.wi);
        // Reflections stay on the geometric side the path came from, refractions cross it.
        if (dot(wi_world, s.ng_facing) > 0.0) != (bs.wi.z > 0.0) { break; }
        if delta_tail {
            if bs.delta && prefix + 1u == depth { prefix = depth; }
            if depth + 1u - prefix > max_segments { break; }
        }
        beta *= bs.weight;
        if frame.rr_depth > 0u && depth >= frame.rr_depth {
            let q = min(max3(beta), 0.95);
            if primary_sample(vertex_dim(depth, 6u)) >= q { break; }
            beta /= q;
        }
        origin = offset_origin(s.position, s.error, s.ng_facing, wi_world);
        dir = wi_world;
        // Light sampling makes neither smooth events nor refractions (it samples lights on the
        // side the path arrived from), so emitters reached after them are weighted 1.
        let refracted = bs.wi.z < 0.0;
        prev_pdf = select(bs.pdf, -1.0, bs.delta || refracted);
        if USE_TRANSMISSION { leaving = medium_beside(s.material, s.ng, wi_world); }
    }
    return PathSample(film, radiance, rays, tail);
}
