//! What a scene needs of the kernels, so that they carry nothing more.

use super::Scene;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Features {
    /// Some material has a specular layer or is metallic (else the BRDF is Lambertian only).
    pub specular: bool,
}

impl Features {
    pub fn detect(scene: &Scene) -> Self {
        let used: std::collections::HashSet<u32> = scene.triangles.iter().map(|t| t.material).collect();
        let specular = used.iter().any(|&i| {
            let m = &scene.materials[i as usize];
            m.metallic > 0.0 || m.specular > 0.0
        });
        Features { specular }
    }

    /// Every feature on: the kernel that renders any scene.
    pub fn all() -> Self {
        Features { specular: true }
    }

    /// The WGSL `override` values that specialize a kernel to these features.
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        vec![("USE_SPECULAR", if self.specular { 1.0 } else { 0.0 })]
    }

    pub fn describe(&self) -> String {
        let mut parts = vec!["lambertian"];
        if self.specular {
            parts.push("ggx-specular");
        }
        parts.join(", ")
    }
}
