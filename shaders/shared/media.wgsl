// The media that segments of a path cross (KHR_materials_volume, Beer's law), one rule for the
// path sampler and the bidirectional one, so that every strategy of a path attenuates it alike.
//
// A medium is a material index + 1, or NO_MEDIUM. A surface that refracts bounds its material's
// volume: behind its back face lies the volume, in front of it none (volumes do not nest). A
// segment that ends on such a surface is in the medium of that side, the surface it leaves
// first; a segment between surfaces that do not refract is in the medium its path was in when
// it reached them, tracked from the camera or the light, each in the medium the host found it
// in (src/scene/media.rs: frame.camera_medium, the light table's). So an emitter or the camera
// inside glass is seen through the glass's volume, and so are surfaces inside it, lit from
// outside or from within.

#import lights

const NO_MEDIUM: u32 = 0u;
// medium_beside of a surface that does not refract: the path's medium holds there.
const MEDIUM_OF_PATH: u32 = 0xffffffffu;

// The medium on the side of a surface of `material` (unit front normal ng) that dir points into.
fn medium_beside(material: u32, ng: vec3<f32>, dir: vec3<f32>) -> u32 {
    if !USE_TRANSMISSION || !(material_record(material).transmission > 0.0) { return MEDIUM_OF_PATH; }
    return select(NO_MEDIUM, material + 1u, dot(dir, ng) < 0.0);
}

fn medium_beside_triangle(triangle: u32, ng: vec3<f32>, dir: vec3<f32>) -> u32 {
    return medium_beside(shading_of(triangle).material, ng, dir);
}

// The medium of a segment along dir from surface `start` (MEDIUM_OF_PATH: not one, or one
// that does not refract) to `end` (medium_beside of its end, seen along -dir), on a path
// that was in `path_medium`.
fn segment_medium(start: u32, end: u32, path_medium: u32) -> u32 {
    if start != MEDIUM_OF_PATH { return start; }
    if end != MEDIUM_OF_PATH { return end; }
    return path_medium;
}

// Beer's law over `dist` (along a unit direction) in `medium`.
fn medium_transmittance(medium: u32, dist: f32) -> vec3<f32> {
    if !USE_TRANSMISSION || medium == NO_MEDIUM { return vec3<f32>(1.0); }
    return exp(-material_record(medium - 1u).absorption.xyz * dist);
}

// Beer's law along a light sample's shadow ray from a surface of `material` (unit front normal
// ng) on a path in `path_medium`.
fn light_sample_transmittance(material: u32, ng: vec3<f32>, ls: LightSample, path_medium: u32) -> vec3<f32> {
    var end = MEDIUM_OF_PATH;
    if ls.kind == LIGHT_AREA { end = medium_beside_triangle(ls.source, ls.ng, -ls.wi); }
    let medium = segment_medium(medium_beside(material, ng, ls.wi), end, path_medium);
    let dist = select(sqrt(ls.dist2), 2.0 * frame.scene_extent, ls.kind == LIGHT_DIRECTIONAL);
    return medium_transmittance(medium, dist);
}
