//! glTF animation (spec 3.11 and appendix C): channels that move nodes' translation, rotation
//! and scale, sampled LINEAR (rotations by slerp), STEP or CUBICSPLINE, evaluated at one time to
//! pose the node hierarchy. Morph-target weights are ignored with a warning.

use anyhow::{bail, Context as _, Result};
use glam::{Quat, Vec3};
use std::collections::HashMap;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    Linear,
    Step,
    CubicSpline,
}

/// What a channel moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Property {
    Translation,
    Rotation,
    Scale,
}

/// One channel: a node's property as a function of time.
#[derive(Clone, Debug)]
pub struct Channel {
    pub node: usize,
    pub property: Property,
    pub interpolation: Interpolation,
    /// Key times, seconds, strictly increasing.
    pub times: Vec<f32>,
    /// Per key its value (CUBICSPLINE: in-tangent, value, out-tangent), as xyzw (w unused for
    /// translations and scales).
    pub values: Vec<[f32; 4]>,
}

#[derive(Clone, Debug)]
pub struct Animation {
    pub index: usize,
    pub name: String,
    pub channels: Vec<Channel>,
}

/// A node's animated local transform parts; the parts no channel moves keep the node's own.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    pub translation: Option<Vec3>,
    pub rotation: Option<Quat>,
    pub scale: Option<Vec3>,
}

impl Animation {
    /// The first and last key time over all channels, seconds.
    pub fn time_range(&self) -> (f32, f32) {
        let first = self.channels.iter().map(|c| c.times[0]).fold(f32::INFINITY, f32::min);
        let last = self.channels.iter().map(|c| *c.times.last().unwrap()).fold(f32::NEG_INFINITY, f32::max);
        if self.channels.is_empty() {
            (0.0, 0.0)
        } else {
            (first, last)
        }
    }

    /// Every animated node's pose at time `t` (seconds).
    pub fn pose(&self, t: f32) -> HashMap<usize, Pose> {
        let mut poses: HashMap<usize, Pose> = HashMap::new();
        for c in &self.channels {
            let v = c.sample(t);
            let pose = poses.entry(c.node).or_default();
            match c.property {
                Property::Translation => pose.translation = Some(Vec3::new(v[0], v[1], v[2])),
                // A spline's rotations are normalized after interpolation (appendix C); slerp
                // keeps the keys' unit length.
                Property::Rotation if c.interpolation == Interpolation::CubicSpline => {
                    pose.rotation = Some(Quat::from_array(v).normalize())
                }
                Property::Rotation => pose.rotation = Some(Quat::from_array(v)),
                Property::Scale => pose.scale = Some(Vec3::new(v[0], v[1], v[2])),
            }
        }
        poses
    }

    pub fn describe(&self) -> String {
        let (a, b) = self.time_range();
        format!("{} '{}': {} channels, keys from {a} s to {b} s", self.index, self.name, self.channels.len())
    }
}

impl Channel {
    /// The value at time `t`: held at the first key before it and at the last key after it.
    pub fn sample(&self, t: f32) -> [f32; 4] {
        let n = self.times.len();
        let value = |k: usize| match self.interpolation {
            Interpolation::CubicSpline => self.values[3 * k + 1],
            _ => self.values[k],
        };
        if n == 1 || t <= self.times[0] {
            return value(0);
        }
        if t >= self.times[n - 1] {
            return value(n - 1);
        }
        // The key interval [t_k, t_k+1) holding t.
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let dt = self.times[k + 1] - self.times[k];
        let s = (t - self.times[k]) / dt;
        match self.interpolation {
            Interpolation::Step => value(k),
            // Equal keys hold exactly (a constant channel poses as the node's own transform).
            _ if self.interpolation == Interpolation::Linear && value(k) == value(k + 1) => value(k),
            Interpolation::Linear if self.property == Property::Rotation => {
                Quat::from_array(value(k)).slerp(Quat::from_array(value(k + 1)), s).to_array()
            }
            Interpolation::Linear => {
                let (a, b) = (value(k), value(k + 1));
                [0, 1, 2, 3].map(|i| a[i] + (b[i] - a[i]) * s)
            }
            Interpolation::CubicSpline => {
                // Hermite spline (appendix C): p0 v_k, m0 = dt b_k (out-tangent of k), p1 v_k+1,
                // m1 = dt a_k+1 (in-tangent of k + 1).
                let (s2, s3) = (s * s, s * s * s);
                let (p0, b0) = (self.values[3 * k + 1], self.values[3 * k + 2]);
                let (a1, p1) = (self.values[3 * (k + 1)], self.values[3 * (k + 1) + 1]);
                [0, 1, 2, 3].map(|i| {
                    (2.0 * s3 - 3.0 * s2 + 1.0) * p0[i]
                        + dt * (s3 - 2.0 * s2 + s) * b0[i]
                        + (-2.0 * s3 + 3.0 * s2) * p1[i]
                        + dt * (s3 - s2) * a1[i]
                })
            }
        }
    }
}

/// The document's animations, checked: key times finite, non-negative and strictly increasing,
/// as many values as keys (three per key for CUBICSPLINE), finite values, rotations of non-zero
/// length, one channel per node and property, and no animated node with a matrix.
pub fn load(document: &gltf::Document, buffers: &[Vec<u8>], warnings: &mut Vec<String>) -> Result<Vec<Animation>> {
    document
        .animations()
        .map(|a| {
            let name = a.name().map(str::to_string).unwrap_or_else(|| format!("animation {}", a.index()));
            let what = format!("animation {} ('{name}')", a.index());
            let mut channels: Vec<Channel> = Vec::new();
            for ch in a.channels() {
                let at = format!("{what} channel {}", ch.index());
                if let Some(c) = load_channel(&ch, buffers, &at, warnings)? {
                    if channels.iter().any(|o| o.node == c.node && o.property == c.property) {
                        bail!("{at}: node {} already has a {:?} channel in this animation", c.node, c.property);
                    }
                    channels.push(c);
                }
            }
            Ok(Animation { index: a.index(), name, channels })
        })
        .collect()
}

fn load_channel(
    ch: &gltf::animation::Channel,
    buffers: &[Vec<u8>],
    at: &str,
    warnings: &mut Vec<String>,
) -> Result<Option<Channel>> {
    use gltf::animation::util::ReadOutputs;
    let target = ch.target();
    let node = target.node();
    let property = match target.property() {
        gltf::animation::Property::Translation => Property::Translation,
        gltf::animation::Property::Rotation => Property::Rotation,
        gltf::animation::Property::Scale => Property::Scale,
        gltf::animation::Property::MorphTargetWeights => {
            warnings.push(format!("{at}: morph-target weights are not supported; ignored"));
            return Ok(None);
        }
    };
    if matches!(node.transform(), gltf::scene::Transform::Matrix { .. }) {
        bail!("{at}: animates node {}, which has a matrix (animated nodes must use TRS)", node.index());
    }
    let interpolation = match ch.sampler().interpolation() {
        gltf::animation::Interpolation::Linear => Interpolation::Linear,
        gltf::animation::Interpolation::Step => Interpolation::Step,
        gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
    };
    let reader = ch.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
    let times: Vec<f32> =
        reader.read_inputs().with_context(|| format!("{at}: its key times cannot be read"))?.collect();
    if times.is_empty() {
        bail!("{at}: has no keys");
    }
    if let Some(k) = times.iter().position(|t| !(t.is_finite() && *t >= 0.0)) {
        bail!("{at}: key time {k} is {} (times must be finite and >= 0 s)", times[k]);
    }
    if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
        bail!("{at}: key times are not increasing ({} s then {} s at key {})", times[k], times[k + 1], k + 1);
    }
    let values: Vec<[f32; 4]> =
        match reader.read_outputs().with_context(|| format!("{at}: its values cannot be read"))? {
            ReadOutputs::Translations(v) => v.map(|[x, y, z]| [x, y, z, 0.0]).collect(),
            ReadOutputs::Scales(v) => v.map(|[x, y, z]| [x, y, z, 0.0]).collect(),
            ReadOutputs::Rotations(v) => v.into_f32().collect(),
            ReadOutputs::MorphTargetWeights(_) => unreachable!("weights are skipped above"),
        };
    let per_key = if interpolation == Interpolation::CubicSpline { 3 } else { 1 };
    if values.len() != per_key * times.len() {
        bail!(
            "{at}: {} keys need {} {:?} values ({per_key} per key for {interpolation:?}), the sampler has {}",
            times.len(),
            per_key * times.len(),
            property,
            values.len()
        );
    }
    if let Some(k) = values.iter().position(|v| !v.iter().all(|c| c.is_finite())) {
        bail!("{at}: value {k} is not finite: {:?}", values[k]);
    }
    if property == Property::Rotation {
        // Tangents may be zero; key values are rotations.
        for k in 0..times.len() {
            let q = values[per_key * k + per_key / 2];
            if Quat::from_array(q).length() < 1e-6 {
                bail!("{at}: key {k}'s rotation {q:?} has no length");
            }
        }
    }
    Ok(Some(Channel { node: node.index(), property, interpolation, times, values }))
}

/// The animation `choice` names (a name or an index), or the first; None without animations.
pub fn choose<'a>(animations: &'a [Animation], choice: Option<&str>) -> Result<Option<&'a Animation>> {
    let Some(choice) = choice else { return Ok(animations.first()) };
    let found = animations
        .iter()
        .find(|a| a.name == choice)
        .or_else(|| choice.parse::<usize>().ok().and_then(|i| animations.get(i)));
    match found {
        Some(a) => Ok(Some(a)),
        None if animations.is_empty() => bail!("--animation {choice}: the scene has no animations"),
        None => {
            let names: Vec<String> = animations.iter().map(|a| format!("{} '{}'", a.index, a.name)).collect();
            bail!("--animation {choice}: no such animation (the scene has {})", names.join(", "))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(property: Property, interpolation: Interpolation, times: &[f32], values: &[[f32; 4]]) -> Channel {
        Channel { node: 0, property, interpolation, times: times.to_vec(), values: values.to_vec() }
    }

    #[test]
    fn linear_steps_and_holds_outside_the_keys() {
        let c = channel(Property::Translation, Interpolation::Linear, &[1.0, 3.0], &[[0.0; 4], [2.0, -4.0, 8.0, 0.0]]);
        assert_eq!(c.sample(2.0), [1.0, -2.0, 4.0, 0.0]);
        assert_eq!(c.sample(0.0), [0.0; 4]);
        assert_eq!(c.sample(9.0), [2.0, -4.0, 8.0, 0.0]);
        let s = Channel { interpolation: Interpolation::Step, ..c };
        assert_eq!(s.sample(2.9), [0.0; 4]);
        assert_eq!(s.sample(3.0), [2.0, -4.0, 8.0, 0.0]);
    }

    #[test]
    fn rotations_slerp_at_constant_angular_speed() {
        // Identity to 90 degrees about z: at a quarter of the interval, 22.5 degrees (a linear
        // blend of the quaternions would give 18.4 degrees after normalizing).
        let q1 = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2).to_array();
        let c = channel(Property::Rotation, Interpolation::Linear, &[0.0, 1.0], &[[0.0, 0.0, 0.0, 1.0], q1]);
        let q = Quat::from_array(c.sample(0.25));
        let expected = Quat::from_rotation_z(std::f32::consts::FRAC_PI_8);
        assert!(q.angle_between(expected) < 1e-5, "{q:?} vs {expected:?}");
    }

    #[test]
    fn cubic_splines_follow_their_hermite_form() {
        // Keys at 0 s and 2 s with values 0 and 1, out-tangent 3 at the first, in-tangent -1 at
        // the second: at s = 1/2, p = v0/2 + dt b0/8 + v1/2 - dt a1/8 = 0 + 0.75 + 0.5 + 0.25.
        let v = |x: f32| [x, 0.0, 0.0, 0.0];
        let c = channel(
            Property::Translation,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &[v(9.0), v(0.0), v(3.0), v(-1.0), v(1.0), v(9.0)],
        );
        assert!((c.sample(1.0)[0] - 1.5).abs() < 1e-6, "{}", c.sample(1.0)[0]);
        // At the keys, their values; the tangents outside the interval play no part.
        assert_eq!(c.sample(0.0)[0], 0.0);
        assert_eq!(c.sample(2.0)[0], 1.0);
    }
}
