//! What a scene needs of the kernels, so that they carry nothing more.

use super::Scene;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Features {
    /// Some material has a specular layer or is metallic (else the BRDF is Lambertian only).
    pub specular: bool,
    /// Some material refracts (KHR_materials_transmission).
    pub transmission: bool,
    /// The scene has KHR_lights_punctual lights.
    pub punctual: bool,
    /// Some material reads a texture.
    pub textures: bool,
    /// The scene moves while the shutter is open (motion blur: a time per path).
    pub motion: bool,
    /// The scene has instances of meshes stored once (a two-level BVH).
    pub instancing: bool,
}

impl Features {
    pub fn detect(scene: &Scene) -> Self {
        let used = scene.used_materials();
        // A specular layer matters where the material is not all smooth glass.
        let specular = used.iter().any(|&i| {
            let m = &scene.materials[i as usize];
            let brdf_share = 1.0 - m.transmission * (1.0 - m.metallic);
            m.metallic > 0.0 || (m.specular > 0.0 && brdf_share > 0.0)
        });
        let transmission = used.iter().any(|&i| scene.materials[i as usize].transmission > 0.0);
        let punctual = scene.lights.iter().any(|l| l.intensity.max_element() > 0.0);
        let textures = used.iter().any(|&i| scene.materials[i as usize].textures().next().is_some());
        let instancing = !scene.instancing.instances.is_empty();
        Features { specular, transmission, punctual, textures, motion: scene.motion.is_some(), instancing }
    }

    /// Every material and light feature on: the kernel that renders any static scene without
    /// instances (a moving one also needs `motion`, which changes the primary-sample layout; one
    /// with instances `instancing`, which its traversal needs).
    pub fn all() -> Self {
        Features {
            specular: true,
            transmission: true,
            punctual: true,
            textures: true,
            motion: false,
            instancing: false,
        }
    }

    /// `all()` with the scene's own motion and instancing (kernels that must not change how a
    /// scene is sampled or traced).
    pub fn all_for(scene: &Self) -> Self {
        Features { motion: scene.motion, instancing: scene.instancing, ..Self::all() }
    }

    /// The WGSL `override` values that specialize a kernel to these features.
    pub fn constants(&self) -> Vec<(&'static str, f64)> {
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        vec![
            ("USE_SPECULAR", flag(self.specular)),
            ("USE_TRANSMISSION", flag(self.transmission)),
            ("USE_PUNCTUAL", flag(self.punctual)),
            ("USE_TEXTURES", flag(self.textures)),
            ("MOTION", flag(self.motion)),
            ("INSTANCING", flag(self.instancing)),
        ]
    }

    pub fn describe(&self) -> String {
        let mut parts = vec!["lambertian"];
        if self.specular {
            parts.push("ggx-specular");
        }
        if self.transmission {
            parts.push("dielectric-transmission");
        }
        if self.punctual {
            parts.push("punctual-lights");
        }
        if self.textures {
            parts.push("textures");
        }
        if self.motion {
            parts.push("motion-blur");
        }
        if self.instancing {
            parts.push("instancing");
        }
        parts.join(", ")
    }
}
