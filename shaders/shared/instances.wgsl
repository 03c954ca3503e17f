// Instancing (src/scene/instances.rs, src/two_level.rs). A mesh that several nodes draw is
// stored once in its own space, after the flat triangles, and each node is an instance with an
// affine map. Triangle ids stay one number: ids below frame.triangle_count are flat triangles,
// then each instance's triangles follow (Instance.first_triangle), so a hit, a path vertex and
// the light table name a triangle as before and the functions here find what it is. With
// INSTANCING off (scenes without instances) they read the flat triangles only.

#import motion

override INSTANCING: bool = false;

fn instanced() -> bool {
    return INSTANCING && frame.instance_count > 0u;
}

// Callers test INSTANCING on its own first, so that a scene without instances carries no code of
// them (src/gpu/prune.rs).
fn is_flat(id: u32) -> bool {
    return !instanced() || id < frame.triangle_count;
}

// The instance that triangle `id` (not flat) belongs to: the last whose first triangle is at or
// before it.
fn instance_of(id: u32) -> u32 {
    var lo = 0u;
    var hi = frame.instance_count;
    while hi - lo > 1u {
        let mid = (lo + hi) / 2u;
        if frame.instances[mid].first_triangle <= id { lo = mid; } else { hi = mid; }
    }
    return lo;
}

// Below this the blended map is taken as singular: its inverse would overflow.
const MIN_DETERMINANT: f32 = 1e-30;

fn has_inverse(inst: Instance) -> bool {
    let m = inst.mesh_from_world;
    return any(m[0].xyz != vec3<f32>(0.0)) || any(m[1].xyz != vec3<f32>(0.0)) || any(m[2].xyz != vec3<f32>(0.0));
}

fn apply(rows: array<vec4<f32>, 3>, p: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(rows[0].xyz, p), dot(rows[1].xyz, p), dot(rows[2].xyz, p)) + vec3<f32>(rows[0].w, rows[1].w, rows[2].w);
}

fn apply_linear(rows: array<vec4<f32>, 3>, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(rows[0].xyz, v), dot(rows[1].xyz, v), dot(rows[2].xyz, v));
}

// Instance j at the path's time. A moving instance's map is blended between the two keys around
// it (as a blend of its mesh's vertices would be: a blend of two turns may mirror or flatten
// the mesh for a while, as it would flat triangles) and inverted; a singular blend gives a zero
// inverse, which the traversal skips (`has_inverse`).
fn instance_now(j: u32) -> Instance {
    var a = frame.instances[j];
    if MOTION {
        if moving() && a.moves != 0u {
            a = frame.instances[j + motion_key * frame.instance_count];
            let b = frame.instances[j + (motion_key + 1u) * frame.instance_count];
            var m: array<vec4<f32>, 3>;
            for (var r = 0u; r < 3u; r++) { m[r] = a.world_from_mesh[r] + motion_blend * (b.world_from_mesh[r] - a.world_from_mesh[r]); }
            // The inverse of the linear part by its adjugate (rows of the inverse are the cross
            // products of its columns over the determinant), then the translation.
            let c0 = vec3<f32>(m[0].x, m[1].x, m[2].x);
            let c1 = vec3<f32>(m[0].y, m[1].y, m[2].y);
            let c2 = vec3<f32>(m[0].z, m[1].z, m[2].z);
            let det = dot(c0, cross(c1, c2));
            let inv_det = select(0.0, 1.0 / det, abs(det) >= MIN_DETERMINANT);
            let r0 = cross(c1, c2) * inv_det;
            let r1 = cross(c2, c0) * inv_det;
            let r2 = cross(c0, c1) * inv_det;
            let t = vec3<f32>(m[0].w, m[1].w, m[2].w);
            a.world_from_mesh = m;
            a.mesh_from_world = array<vec4<f32>, 3>(vec4<f32>(r0, -dot(r0, t)), vec4<f32>(r1, -dot(r1, t)), vec4<f32>(r2, -dot(r2, t)));
        }
    }
    return a;
}

// Where triangle `id` of instance `inst` is in the triangle and shading arrays.
fn mesh_storage(inst: Instance, id: u32) -> u32 {
    return frame.mesh_triangles + inst.mesh_first + (id - inst.first_triangle);
}

// Triangle `id` in world space at the path's time. An instance's triangles are not lights and
// do not move in their own space (p0.w and p1.w 0).
fn triangle_now(id: u32) -> Triangle {
    if INSTANCING {
        if !is_flat(id) {
            let inst = instance_now(instance_of(id));
            let t = triangle_at(mesh_storage(inst, id));
            let m = inst.world_from_mesh;
            return Triangle(vec4<f32>(apply(m, t.p0.xyz), 0.0), vec4<f32>(apply(m, t.p1.xyz), 0.0), vec4<f32>(apply(m, t.p2.xyz), 0.0));
        }
    }
    return flat_triangle_now(id);
}

// Triangle `id`'s shading record (at shutter open in a moving scene).
fn shading_of(id: u32) -> Shading {
    if INSTANCING {
        if !is_flat(id) {
            return shading_at(mesh_storage(frame.instances[instance_of(id)], id));
        }
    }
    return shading_at(id);
}

// Where triangle `id`'s texture coordinates are.
fn uv_index(id: u32) -> u32 {
    if INSTANCING {
        if !is_flat(id) {
            let inst = frame.instances[instance_of(id)];
            return frame.mesh_uvs + inst.mesh_first + (id - inst.first_triangle);
        }
    }
    return id;
}

// The shading normals of triangle `id`'s vertices at the path's time (not unit): `sh` is its
// shading record (shading_of), `tri` the triangle then (triangle_now). An instance's normals go
// to world space by the transpose of its inverse.
fn vertex_normals_now(id: u32, sh: Shading, tri: Triangle) -> array<vec3<f32>, 3> {
    if INSTANCING {
        if !is_flat(id) {
            let w = instance_now(instance_of(id)).mesh_from_world;
            let n0 = unpack_normal(sh.n0);
            let n1 = unpack_normal(sh.n1);
            let n2 = unpack_normal(sh.n2);
            return array<vec3<f32>, 3>(n0.x * w[0].xyz + n0.y * w[1].xyz + n0.z * w[2].xyz,
                                       n1.x * w[0].xyz + n1.y * w[1].xyz + n1.z * w[2].xyz,
                                       n2.x * w[0].xyz + n2.y * w[1].xyz + n2.z * w[2].xyz);
        }
    }
    return flat_vertex_normals_now(id, sh, tri);
}

// Light-sampling density per m² on triangle `id` at the path's time; 0: not a light (as no
// instance's triangle is).
fn light_area_pdf(id: u32) -> f32 {
    if INSTANCING {
        if !is_flat(id) { return 0.0; }
    }
    return flat_light_area_pdf(id);
}
