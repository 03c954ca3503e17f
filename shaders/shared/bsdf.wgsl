// The glTF 2.0 metallic-roughness BRDF (spec Appendix B): a Lambertian base under a dielectric
// GGX layer mixed by Fresnel (with KHR_materials_specular), blended with a GGX conductor by
// `metallic`. Directions are in the local frame of the shading normal (z up).
//
// KHR_materials_transmission: a share t = transmission (1 - metallic) of the material is a
// dielectric interface with exact Fresnel, refraction tinted by the base color; the rest is the
// BRDF above. Closed meshes thus act as solid glass. At alpha <= SMOOTH_ALPHA the interface is
// smooth (delta reflection and refraction), else a rough GGX dielectric (Walter et al. 2007, as
// pbrt-v4's DielectricBxDF): single scattering, so very rough glass loses some energy. Its
// refraction is still a delta lobe where the IOR is near 1 (`refraction_is_delta`).
//
// `USE_SPECULAR` is false when no material of the scene has a specular layer or metal, and
// `USE_TRANSMISSION` when none refracts: then their code is compiled out.

#import scene

// Scene features (scene::features): no default, so a kernel compiled without their values is an
// error rather than one with every feature on.
override USE_SPECULAR: bool;
override USE_TRANSMISSION: bool;

const PI: f32 = 3.14159265358979;
// At or below this GGX alpha a dielectric interface is smooth (pbrt-v4's "effectively smooth").
const SMOOTH_ALPHA: f32 = 1.0e-3;
const INV_PI: f32 = 0.318309886183791;

// Whether a rough dielectric's refraction is a delta lobe all the same. Through a microfacet
// tilted by theta the refracted direction turns by about theta |ior - 1| from Snell's through the
// surface, so the lobe is about alpha |ior - 1| wide: at ior 1 every microfacet passes light
// straight on, one direction of infinite density (Walter's Jacobian divides by zero). The path
// tracer weights every refraction 1 (its light sampling makes none), but bdpt's MIS weights took
// that vertex for one a connection can make (the floor under a rough ior-1 sphere came out 1%
// darker in bdpt than in pt). Narrower than SMOOTH_ALPHA, the lobe is taken as a delta.
fn refraction_is_delta(m: Material) -> bool {
    return m.alpha * abs(m.ior - 1.0) <= SMOOTH_ALPHA;
}

fn max3(v: vec3<f32>) -> f32 { return max(v.x, max(v.y, v.z)); }

fn luminance(c: vec3<f32>) -> f32 { return dot(c, vec3<f32>(0.2126, 0.7152, 0.0722)); }

struct Frame3 { t: vec3<f32>, b: vec3<f32>, n: vec3<f32> }

// An orthonormal frame around unit n (Duff et al. 2017).
fn frame_around(n: vec3<f32>) -> Frame3 {
    let s = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    return Frame3(vec3<f32>(1.0 + s * n.x * n.x * a, s * b, -s * n.x), vec3<f32>(b, s + n.y * n.y * a, -n.y), n);
}
fn to_local(f: Frame3, v: vec3<f32>) -> vec3<f32> { return vec3<f32>(dot(v, f.t), dot(v, f.b), dot(v, f.n)); }
fn to_world(f: Frame3, v: vec3<f32>) -> vec3<f32> { return v.x * f.t + v.y * f.b + v.z * f.n; }

fn ggx_d(alpha: f32, cos_h: f32) -> f32 {
    let a2 = alpha * alpha;
    let d = cos_h * cos_h * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

// Smith G1 for GGX.
fn ggx_g1(alpha: f32, cos_v: f32) -> f32 {
    let a2 = alpha * alpha;
    return 2.0 * cos_v / (cos_v + sqrt(a2 + (1.0 - a2) * cos_v * cos_v));
}

// Height-correlated Smith visibility G2 / (4 |n.l| |n.v|).
fn ggx_visibility(alpha: f32, cos_o: f32, cos_i: f32) -> f32 {
    let a2 = alpha * alpha;
    let go = cos_i * sqrt(cos_o * cos_o * (1.0 - a2) + a2);
    let gi = cos_o * sqrt(cos_i * cos_i * (1.0 - a2) + a2);
    return 0.5 / (go + gi);
}

fn schlick(f0: vec3<f32>, f90: vec3<f32>, cos_theta: f32) -> vec3<f32> {
    let m = 1.0 - clamp(cos_theta, 0.0, 1.0);
    let m2 = m * m;
    return f0 + (f90 - f0) * (m2 * m2 * m);
}

fn dielectric_f0(m: Material) -> vec3<f32> {
    let r = (m.ior - 1.0) / (m.ior + 1.0);
    return min(vec3<f32>(r * r) * m.specular_color.xyz, vec3<f32>(1.0)) * m.specular;
}

// The share of the material that is a smooth dielectric interface.
fn transmission_share(m: Material) -> f32 {
    if !USE_TRANSMISSION { return 0.0; }
    return m.transmission * (1.0 - m.metallic);
}

// Unpolarized Fresnel reflectance of a dielectric interface; eta = n_transmitted / n_incident,
// cos_i > 0. Total internal reflection gives 1.
fn dielectric_fresnel(cos_i: f32, eta: f32) -> f32 {
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 { return 1.0; }
    let cos_t = sqrt(1.0 - sin2_t);
    let r_parallel = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perpendicular = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    return 0.5 * (r_parallel * r_parallel + r_perpendicular * r_perpendicular);
}

// Value (without the cosine) of the non-delta part of the BSDF for unit local directions, wo
// above the surface (wo.z > 0), wi on either side; eta as in bsdf_sample. `importance`: the
// BSDF for light carried from the lights (the adjoint, Veach ch. 5), whose refraction lacks
// the 1/eta^2 of radiance.
fn bsdf_eval(m: Material, wo: vec3<f32>, wi: vec3<f32>, eta: f32, importance: bool) -> vec3<f32> {
    let t = transmission_share(m);
    var f = (1.0 - t) * brdf_eval(m, wo, wi);
    if USE_TRANSMISSION {
        if t > 0.0 && m.alpha > SMOOTH_ALPHA {
            f += vec3<f32>(t * rough_dielectric_reflection(m.alpha, wo, wi, eta));
            if wi.z < 0.0 && !refraction_is_delta(m) {
                let ft = t * rough_dielectric_transmission(m.alpha, wo, wi, eta) * m.base_color.xyz;
                f += select(ft / (eta * eta), ft, importance);
            }
        }
    }
    return f;
}

// The half vector of refraction from wo (above) to wi (below) through an interface of relative
// index eta (Walter et al. 2007), on wo's side; zero if the pair is not a refraction.
fn refraction_half_vector(wo: vec3<f32>, wi: vec3<f32>, eta: f32) -> vec3<f32> {
    let sum = wi * eta + wo;
    if wo.z <= 0.0 || wi.z >= 0.0 || dot(sum, sum) <= 0.0 { return vec3<f32>(0.0); }
    var h = normalize(sum);
    if h.z < 0.0 { h = -h; }
    // Back-facing microfacets do not refract.
    if dot(h, wo) <= 0.0 || dot(h, wi) >= 0.0 { return vec3<f32>(0.0); }
    return h;
}

// The rough dielectric's refraction (Walter et al. 2007 eq. 21), radiance scaling left out.
fn rough_dielectric_transmission(alpha: f32, wo: vec3<f32>, wi: vec3<f32>, eta: f32) -> f32 {
    let h = refraction_half_vector(wo, wi, eta);
    if h.z <= 0.0 { return 0.0; }
    let cos_oh = dot(wo, h);
    let cos_ih = dot(wi, h);
    let denom = cos_ih + cos_oh / eta;
    let g2 = ggx_visibility(alpha, wo.z, -wi.z) * 4.0 * wo.z * -wi.z;
    let fresnel = dielectric_fresnel(cos_oh, eta);
    return ggx_d(alpha, h.z) * (1.0 - fresnel) * g2 * abs(cos_ih * cos_oh) / (denom * denom * wo.z * -wi.z);
}

// The rough dielectric's reflection (Torrance-Sparrow with exact Fresnel), wo and wi above.
fn rough_dielectric_reflection(alpha: f32, wo: vec3<f32>, wi: vec3<f32>, eta: f32) -> f32 {
    if wo.z <= 0.0 || wi.z <= 0.0 { return 0.0; }
    let h = normalize(wo + wi);
    return ggx_d(alpha, h.z) * ggx_visibility(alpha, wo.z, wi.z) * dielectric_fresnel(dot(wo, h), eta);
}

// The BRDF (glTF metallic-roughness).
fn brdf_eval(m: Material, wo: vec3<f32>, wi: vec3<f32>) -> vec3<f32> {
    if wo.z <= 0.0 || wi.z <= 0.0 { return vec3<f32>(0.0); }
    let diffuse = m.base_color.xyz * INV_PI;
    if !USE_SPECULAR { return diffuse; }
    let h = normalize(wo + wi);
    let voh = dot(wo, h);
    let layer = ggx_d(m.alpha, h.z) * ggx_visibility(m.alpha, wo.z, wi.z);
    let fd = schlick(dielectric_f0(m), vec3<f32>(m.specular), voh);
    let dielectric = mix(diffuse, vec3<f32>(layer), fd);
    let metal = schlick(m.base_color.xyz, vec3<f32>(1.0), voh) * layer;
    return mix(dielectric, metal, m.metallic);
}

// Probability of sampling the specular lobe rather than the diffuse one, from wo alone.
fn specular_probability(m: Material, wo: vec3<f32>) -> f32 {
    if !USE_SPECULAR { return 0.0; }
    let fd = max3(schlick(dielectric_f0(m), vec3<f32>(m.specular), wo.z));
    let spec = mix(fd, 1.0, m.metallic);
    let diff = (1.0 - m.metallic) * (1.0 - fd) * max3(m.base_color.xyz);
    if spec + diff <= 0.0 { return 0.5; }
    return spec / (spec + diff);
}

// Solid-angle density of GGX visible-normal sampling of reflected direction wi.
fn ggx_pdf(alpha: f32, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    let h = normalize(wo + wi);
    return ggx_g1(alpha, wo.z) * ggx_d(alpha, h.z) / (4.0 * wo.z);
}

// Solid-angle density with which bsdf_sample produces wi (either side) by its non-delta lobes.
fn bsdf_pdf(m: Material, wo: vec3<f32>, wi: vec3<f32>, eta: f32) -> f32 {
    let t = transmission_share(m);
    var pdf = (1.0 - t) * brdf_pdf(m, wo, wi);
    if USE_TRANSMISSION {
        if t > 0.0 && m.alpha > SMOOTH_ALPHA {
            if wo.z > 0.0 && wi.z > 0.0 {
                let h = normalize(wo + wi);
                pdf += t * ggx_pdf(m.alpha, wo, wi) * dielectric_fresnel(dot(wo, h), eta);
            }
            if wi.z < 0.0 && !refraction_is_delta(m) {
                let h = refraction_half_vector(wo, wi, eta);
                if h.z > 0.0 {
                    let cos_oh = dot(wo, h);
                    let cos_ih = dot(wi, h);
                    let denom = cos_ih + cos_oh / eta;
                    let d_visible = ggx_g1(m.alpha, wo.z) * ggx_d(m.alpha, h.z) * cos_oh / wo.z;
                    pdf += t * (1.0 - dielectric_fresnel(cos_oh, eta)) * d_visible * abs(cos_ih) / (denom * denom);
                }
            }
        }
    }
    return pdf;
}

fn brdf_pdf(m: Material, wo: vec3<f32>, wi: vec3<f32>) -> f32 {
    if wo.z <= 0.0 || wi.z <= 0.0 { return 0.0; }
    let ps = specular_probability(m, wo);
    var pdf = (1.0 - ps) * wi.z * INV_PI;
    if USE_SPECULAR {
        if ps > 0.0 { pdf += ps * ggx_pdf(m.alpha, wo, wi); }
    }
    return pdf;
}

// Visible GGX normal (Heitz 2018), for an isotropic alpha.
fn sample_ggx_vndf(alpha: f32, wo: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    let vh = normalize(vec3<f32>(alpha * wo.x, alpha * wo.y, wo.z));
    let lensq = vh.x * vh.x + vh.y * vh.y;
    let t1 = select(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(-vh.y, vh.x, 0.0) / sqrt(lensq), lensq > 0.0);
    let t2 = cross(vh, t1);
    let r = sqrt(u.x);
    let phi = 2.0 * PI * u.y;
    let p1 = r * cos(phi);
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * sqrt(max(0.0, 1.0 - p1 * p1)) + s * r * sin(phi);
    let nh = p1 * t1 + p2 * t2 + sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
    return normalize(vec3<f32>(alpha * nh.x, alpha * nh.y, max(1e-6, nh.z)));
}

// A point on the unit disk by the concentric mapping (Shirley and Chiu 1997).
fn sample_concentric(u: vec2<f32>) -> vec2<f32> {
    let d = 2.0 * u - 1.0;
    var r = 0.0;
    var phi = 0.0;
    if d.x != 0.0 || d.y != 0.0 {
        if abs(d.x) > abs(d.y) {
            r = d.x;
            phi = (PI / 4.0) * (d.y / d.x);
        } else {
            r = d.y;
            phi = PI / 2.0 - (PI / 4.0) * (d.x / d.y);
        }
    }
    return vec2<f32>(r * cos(phi), r * sin(phi));
}

// Cosine-weighted hemisphere: the concentric disk lifted onto it (Malley's method).
fn sample_cosine(u: vec2<f32>) -> vec3<f32> {
    let d = sample_concentric(u);
    return vec3<f32>(d.x, d.y, sqrt(max(0.0, 1.0 - d.x * d.x - d.y * d.y)));
}

struct BsdfSample {
    wi: vec3<f32>,
    weight: vec3<f32>,   // f cos / pdf
    pdf: f32,            // solid angle (1 for delta samples); 0: no sample
    delta: bool,         // a smooth reflection or refraction, which light sampling cannot make
}

// The rough dielectric: a visible normal, then reflection with probability F, else refraction
// through it. Weights are f cos / pdf of the chosen event (Walter et al. 2007, eq. 38 and 41).
fn sample_rough_dielectric(m: Material, t: f32, wo: vec3<f32>, eta: f32, u_event: f32, u: vec2<f32>,
                           importance: bool) -> BsdfSample {
    let none = BsdfSample(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, false);
    let h = sample_ggx_vndf(m.alpha, wo, u);
    let cos_oh = dot(wo, h);
    if cos_oh <= 0.0 { return none; }
    let f = dielectric_fresnel(cos_oh, eta);
    let d_visible = ggx_g1(m.alpha, wo.z) * ggx_d(m.alpha, h.z) * cos_oh / wo.z;
    if u_event < f {
        let wi = reflect(-wo, h);
        if wi.z <= 0.0 { return none; }
        // f cos / pdf = G2 / G1(wo) (the Fresnel factor and the choice cancel).
        let g2 = ggx_visibility(m.alpha, wo.z, wi.z) * 4.0 * wo.z * wi.z;
        let weight = vec3<f32>(g2 / ggx_g1(m.alpha, wo.z));
        return BsdfSample(wi, weight, t * f * d_visible / (4.0 * cos_oh), false);
    }
    // Refraction through h: Snell's law about the microfacet.
    let sin2_t = (1.0 - cos_oh * cos_oh) / (eta * eta);
    if sin2_t >= 1.0 { return none; }   // cannot happen when u_event >= F = 1, kept for safety
    let cos_t = sqrt(1.0 - sin2_t);
    if refraction_is_delta(m) {
        // Snell's direction through the surface, weighted as Walter's estimator weights the
        // refraction through h (the choice of h and of refraction averages 1 - F over the facets).
        let wi = smooth_refraction(wo, eta);
        if wi.z >= 0.0 { return none; }
        let g2 = ggx_visibility(m.alpha, wo.z, -wi.z) * 4.0 * wo.z * -wi.z;
        let weight = g2 / ggx_g1(m.alpha, wo.z) * m.base_color.xyz / select(eta * eta, 1.0, importance);
        return BsdfSample(wi, weight, 1.0, true);
    }
    let wi = normalize(-wo / eta + (cos_oh / eta - cos_t) * h);
    if wi.z >= 0.0 { return none; }
    let cos_ih = dot(wi, h);
    let denom = cos_ih + cos_oh / eta;
    let dwh_dwi = abs(cos_ih) / (denom * denom);
    let pdf = (1.0 - f) * d_visible * dwh_dwi;
    let g2 = ggx_visibility(m.alpha, wo.z, -wi.z) * 4.0 * wo.z * -wi.z;
    // f cos / pdf = G2 / G1(wo), scaled by 1/eta^2 for radiance and tinted by the base color.
    let weight = g2 / ggx_g1(m.alpha, wo.z) * m.base_color.xyz / select(eta * eta, 1.0, importance);
    return BsdfSample(wi, weight, t * pdf, false);
}

// Snell's refraction of wo (above) through the surface, where it is not totally reflected.
fn smooth_refraction(wo: vec3<f32>, eta: f32) -> vec3<f32> {
    let cos_t = sqrt(max(0.0, 1.0 - (1.0 - wo.z * wo.z) / (eta * eta)));
    return normalize(vec3<f32>(-wo.x / eta, -wo.y / eta, -cos_t));
}

// Samples wi with one number for the lobe and two for the direction. eta = n_inside / n_outside
// of the side wo is on (the IOR when the ray arrived at the front face, 1/IOR at the back).
// `importance`: the weight is that of the adjoint BSDF (see bsdf_eval).
fn bsdf_sample(m: Material, wo: vec3<f32>, eta: f32, u_lobe_in: f32, u: vec2<f32>, importance: bool) -> BsdfSample {
    let none = BsdfSample(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, false);
    if wo.z <= 0.0 { return none; }
    var u_lobe = u_lobe_in;
    let t = transmission_share(m);
    // Rough glass and the BRDF both reflect: non-delta samples are weighted by the whole BSDF.
    let rough_mixture = t > 0.0 && t < 1.0 && m.alpha > SMOOTH_ALPHA;
    if USE_TRANSMISSION {
        if t > 0.0 {
            if u_lobe < t && m.alpha > SMOOTH_ALPHA {
                let bs = sample_rough_dielectric(m, t, wo, eta, u_lobe / t, u, importance);
                if rough_mixture && !bs.delta && bs.pdf > 0.0 { return mixture_sample(m, wo, bs.wi, eta, importance); }
                return bs;
            }
            if u_lobe < t {
                // Smooth dielectric: reflect with probability F, else refract (both exact, so each
                // weight is the lobe's tint; refraction scales radiance by 1/eta^2).
                let f = dielectric_fresnel(wo.z, eta);
                if u_lobe / t < f {
                    return BsdfSample(vec3<f32>(-wo.x, -wo.y, wo.z), vec3<f32>(1.0), 1.0, true);
                }
                let wi = smooth_refraction(wo, eta);
                return BsdfSample(wi, m.base_color.xyz / select(eta * eta, 1.0, importance), 1.0, true);
            }
            u_lobe = (u_lobe - t) / (1.0 - t);
        }
    }
    var wi: vec3<f32>;
    var specular = false;
    if USE_SPECULAR {
        if u_lobe < specular_probability(m, wo) {
            let h = sample_ggx_vndf(m.alpha, wo, u);
            wi = reflect(-wo, h);
            specular = true;
        }
    }
    if !specular { wi = sample_cosine(u); }
    if USE_TRANSMISSION {
        if rough_mixture { return mixture_sample(m, wo, wi, eta, importance); }
    }
    // The BRDF's own density and value: the lobe choice above cancels (1 - t) in both.
    let pdf = brdf_pdf(m, wo, wi);
    if !(pdf > 0.0) { return none; }
    return BsdfSample(wi, brdf_eval(m, wo, wi) * wi.z / pdf, (1.0 - t) * pdf, false);
}

// A direction wi sampled by one non-delta lobe of a material whose rough dielectric and BRDF can
// both reflect into it: weighted by the whole BSDF over the density of all its non-delta lobes,
// the bsdf_pdf that light sampling and bdpt's reverse densities use. (Each lobe's own value and
// density, unbiased alone, made MIS weights that did not sum to 1: on a rough sphere of
// transmission 0.8 bdpt's floor came out 2% darker than pt's.)
fn mixture_sample(m: Material, wo: vec3<f32>, wi: vec3<f32>, eta: f32, importance: bool) -> BsdfSample {
    let pdf = bsdf_pdf(m, wo, wi, eta);
    if !(pdf > 0.0) { return BsdfSample(vec3<f32>(0.0), vec3<f32>(0.0), 0.0, false); }
    return BsdfSample(wi, bsdf_eval(m, wo, wi, eta, importance) * abs(wi.z) / pdf, pdf, false);
}
