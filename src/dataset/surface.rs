//! What an object's surface is like at fingertip scale and how it is finished:
//! relief (ribs, knurling, dimples), the micro-texture of the material, and
//! the finish (matte, glazed, brushed, painted) that sets how it shines.
//!
//! Every function here is a deterministic, continuous function of its
//! parameters, so objects with near parameters feel and look alike.

use super::material::{Appearance, Grain, Material};
use super::rng::value_noise;
use super::shape::Vec3;
use serde::Serialize;
use std::f32::consts::{PI, TAU};

/// Seeds of the noise fields fixed to an object. The paper catalogue keys them
/// by the object id (generator 1.1.0); procedural objects all share one field
/// and no detuning, so their identity follows from their parameters alone.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceSeeds {
    /// Vision mottling and gel micro-texture.
    pub texture: u64,
    /// Per-mode frequency jitter (3%) and phases; `None`: exact frequencies and fixed phases.
    pub modes: Option<u64>,
}

/// The one noise field every procedural object's micro-texture is cut from.
pub const SHARED_TEXTURE_SEED: u64 = 0x5eed_7e47;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReliefKind {
    Smooth,
    /// Parallel sinusoidal ridges.
    Ribs,
    /// Two crossing ridge families (knurling).
    Knurl,
    /// An egg-crate of bumps (embossed dots).
    Dimples,
}

impl ReliefKind {
    pub const ALL: [ReliefKind; 4] = [ReliefKind::Smooth, ReliefKind::Ribs, ReliefKind::Knurl, ReliefKind::Dimples];
}

/// Fingertip-scale relief: height (m) as a function of the surface point.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Relief {
    pub kind: ReliefKind,
    pub amplitude_m: f32,
    pub pitch_m: f32,
    /// Direction of the ridges between the vertical axis (0) and around it (pi/2).
    pub angle_rad: f32,
    /// Radius that turns the azimuth into arc length.
    pub radius_m: f32,
}

impl Relief {
    pub fn ribs(amplitude_m: f32, pitch_m: f32, angle_rad: f32, radius_m: f32) -> Relief {
        Relief { kind: ReliefKind::Ribs, amplitude_m, pitch_m, angle_rad, radius_m }
    }

    pub fn height(&self, p: &Vec3) -> f32 {
        let around = p.z.atan2(p.x) * self.radius_m;
        let along = |angle: f32| angle.cos() * p.y + angle.sin() * around;
        let wave = |s: f32| (TAU * s / self.pitch_m).sin();
        match self.kind {
            ReliefKind::Smooth => 0.0,
            ReliefKind::Ribs => self.amplitude_m * wave(along(self.angle_rad)),
            ReliefKind::Knurl => 0.5 * self.amplitude_m * (wave(along(self.angle_rad)) + wave(along(self.angle_rad + PI / 2.0))),
            ReliefKind::Dimples => self.amplitude_m * wave(along(self.angle_rad)) * wave(along(self.angle_rad + PI / 2.0)),
        }
    }
}

/// Micro-texture height (m) at a surface point, object-fixed.
pub fn texture(look: &Appearance, seed: u64, p: &Vec3) -> f32 {
    let (amplitude, f) = (look.texture_amplitude_m, 1.0 / look.texture_period_m);
    let noise = value_noise(seed, p.x * f, p.y * f, p.z * f) + 0.5 * value_noise(seed ^ 1, p.x * 2.0 * f, p.y * 2.0 * f, p.z * 2.0 * f);
    match look.grain {
        Grain::Noise => amplitude * noise / 1.5,
        Grain::Stripes => amplitude * (0.7 * (p.y * f * TAU + 1.5 * noise).sin() + 0.3 * noise),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Finish {
    Matte,
    Glazed,
    Brushed,
    Painted,
}

impl Finish {
    pub const ALL: [Finish; 4] = [Finish::Matte, Finish::Glazed, Finish::Brushed, Finish::Painted];

    /// The look of `material` under this finish. The finish alone sets the
    /// highlights; the material keeps its transparency (unless painted over),
    /// its wood grain (unless painted) and its micro-texture, which glaze and
    /// paint fill in part.
    pub fn look(self, material: Material) -> Appearance {
        let base = material.appearance();
        let (specular, shininess, texture_scale) = match self {
            Finish::Matte => (0.12, 8.0, 1.0),
            Finish::Glazed => (0.75, 110.0, 0.35),
            Finish::Brushed => (0.5, 40.0, 1.0),
            Finish::Painted => (0.3, 25.0, 0.6),
        };
        let painted = self == Finish::Painted;
        let grain = match (self, material) {
            (Finish::Brushed, _) => Grain::Stripes,
            (Finish::Painted, _) => Grain::Noise,
            _ => base.grain,
        };
        Appearance {
            specular,
            shininess,
            opacity: if painted { 1.0 } else { base.opacity },
            texture_amplitude_m: base.texture_amplitude_m * texture_scale,
            texture_period_m: base.texture_period_m,
            grain,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relief_heights_stay_within_the_amplitude_and_smooth_is_flat() {
        for kind in ReliefKind::ALL {
            let r = Relief { kind, amplitude_m: 50e-6, pitch_m: 1e-3, angle_rad: 0.7, radius_m: 0.04 };
            let hs: Vec<f32> = (0..500).map(|k| r.height(&Vec3::new(0.04 * (k as f32 * 0.01).cos(), k as f32 * 7e-5, 0.04 * (k as f32 * 0.01).sin()))).collect();
            assert!(hs.iter().all(|h| h.abs() <= 50e-6 + 1e-9), "{kind:?}");
            let spread = hs.iter().cloned().fold(f32::MIN, f32::max) - hs.iter().cloned().fold(f32::MAX, f32::min);
            if kind == ReliefKind::Smooth {
                assert_eq!(spread, 0.0);
            } else {
                assert!(spread > 20e-6, "{kind:?}: spread {spread}");
            }
        }
    }

    #[test]
    fn paint_hides_transparency_and_grain_but_not_texture() {
        let glass = Finish::Painted.look(Material::Glass);
        assert_eq!(glass.opacity, 1.0);
        assert!(Finish::Glazed.look(Material::Glass).opacity < 1.0);
        assert_eq!(Finish::Painted.look(Material::Wood).grain, Grain::Noise);
        assert!(Finish::Painted.look(Material::Wood).texture_amplitude_m > 0.0);
        // Two opaque materials under one finish shine alike and feel different.
        let (a, b) = (Finish::Matte.look(Material::Ceramic), Finish::Matte.look(Material::Iron));
        assert_eq!((a.specular, a.shininess, a.opacity), (b.specular, b.shininess, b.opacity));
        assert_ne!(a.texture_amplitude_m, b.texture_amplitude_m);
    }
}
