//! The seven ObjectFolder materials: elastic and damping constants for the
//! modal sound model (KleinPAT's table), and how each looks and feels.

use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    Ceramic,
    Glass,
    Wood,
    Plastic,
    Iron,
    Polycarbonate,
    Steel,
}

/// Physical constants of a material (SI units).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Physical {
    pub density_kg_m3: f32,
    pub youngs_modulus_pa: f32,
    pub poisson_ratio: f32,
    /// Rayleigh damping: mass-proportional term (1/s).
    pub rayleigh_alpha: f32,
    /// Rayleigh damping: stiffness-proportional term (s).
    pub rayleigh_beta: f32,
}

/// How a material looks and what its surface feels like under a gel.
#[derive(Clone, Copy, Debug)]
pub struct Appearance {
    pub specular: f32,
    pub shininess: f32,
    /// 1.0 for opaque materials; transparent ones blend with what is behind.
    pub opacity: f32,
    /// Micro-texture height amplitude (m) and its spatial period (m).
    pub texture_amplitude_m: f32,
    pub texture_period_m: f32,
    /// Texture kind: isotropic noise, or directional grain/brushing.
    pub grain: Grain,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Grain {
    Noise,
    /// Stripes along the object's vertical axis, with noise.
    Stripes,
}

impl Material {
    pub const ALL: [Material; 7] = [
        Material::Ceramic,
        Material::Glass,
        Material::Wood,
        Material::Plastic,
        Material::Iron,
        Material::Polycarbonate,
        Material::Steel,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Material::Ceramic => "ceramic",
            Material::Glass => "glass",
            Material::Wood => "wood",
            Material::Plastic => "plastic",
            Material::Iron => "iron",
            Material::Polycarbonate => "polycarbonate",
            Material::Steel => "steel",
        }
    }

    /// KleinPAT material table (as used by ObjectFolder's modal sound renderer).
    pub fn physical(self) -> Physical {
        let (density_kg_m3, youngs_modulus_pa, poisson_ratio, rayleigh_alpha, rayleigh_beta) = match self {
            Material::Ceramic => (2700.0, 7.2e10, 0.19, 6.0, 1.0e-7),
            Material::Glass => (2600.0, 6.2e10, 0.20, 1.0, 1.0e-7),
            Material::Wood => (750.0, 1.1e10, 0.25, 60.0, 2.0e-6),
            Material::Plastic => (1070.0, 1.4e9, 0.35, 30.0, 1.0e-6),
            Material::Iron => (8000.0, 2.1e11, 0.28, 5.0, 1.0e-7),
            Material::Polycarbonate => (1190.0, 2.4e9, 0.37, 0.5, 4.0e-7),
            Material::Steel => (7850.0, 2.0e11, 0.29, 5.0, 3.0e-8),
        };
        Physical { density_kg_m3, youngs_modulus_pa, poisson_ratio, rayleigh_alpha, rayleigh_beta }
    }

    pub fn appearance(self) -> Appearance {
        let a = |specular, shininess, opacity, amp, period, grain| Appearance {
            specular,
            shininess,
            opacity,
            texture_amplitude_m: amp,
            texture_period_m: period,
            grain,
        };
        match self {
            Material::Ceramic => a(0.55, 60.0, 1.0, 8e-6, 0.6e-3, Grain::Noise),
            Material::Glass => a(0.9, 120.0, 0.35, 2e-6, 0.5e-3, Grain::Noise),
            Material::Wood => a(0.08, 8.0, 1.0, 60e-6, 1.1e-3, Grain::Stripes),
            Material::Plastic => a(0.25, 20.0, 1.0, 20e-6, 0.35e-3, Grain::Noise),
            Material::Iron => a(0.3, 15.0, 1.0, 45e-6, 0.5e-3, Grain::Noise),
            Material::Polycarbonate => a(0.6, 80.0, 0.55, 12e-6, 0.8e-3, Grain::Stripes),
            Material::Steel => a(0.85, 90.0, 1.0, 15e-6, 0.3e-3, Grain::Stripes),
        }
    }
}

impl Physical {
    /// Bending wave speed scale sqrt(E / (rho (1 - nu^2))) in m/s.
    pub fn plate_wave_speed(&self) -> f32 {
        (self.youngs_modulus_pa / (self.density_kg_m3 * (1.0 - self.poisson_ratio * self.poisson_ratio))).sqrt()
    }

    /// Rayleigh modal damping d = (alpha + beta omega^2) / 2 for angular frequency omega.
    pub fn modal_damping(&self, omega: f32) -> f32 {
        0.5 * (self.rayleigh_alpha + self.rayleigh_beta * omega * omega)
    }
}
