//! Vision: an RGB image of the object from the paper's 6-array (camera and
//! point-light positions), by sphere tracing its SDF with Blinn-Phong shading,
//! hard shadows, a Fresnel-weighted blend for transparent materials, and
//! camera noise.

use super::catalogue::Object;
use super::material::Grain;
use super::params::SampleParams;
use super::rng::{hash_str, value_noise, Rng};
use super::shape::Vec3;
use image::RgbImage;

/// Vertical field of view of the camera (degrees).
pub const FOV_DEG: f32 = 50.0;
const AMBIENT: f32 = 0.16;
const NOISE_SIGMA: f32 = 1.5 / 255.0;

pub fn render(object: &Object, params: &SampleParams, size: u32, rng: &mut Rng) -> RgbImage {
    let shape = &object.shape;
    let look = appearance_constants(object);
    let eye = params.camera;
    let forward = (-eye).normalize();
    let right = forward.cross(&Vec3::y()).normalize();
    let up = right.cross(&forward);
    let half = (FOV_DEG.to_radians() / 2.0).tan();
    let pixel_angle = 2.0 * half / size as f32;
    let mut img = RgbImage::new(size, size);
    for py in 0..size {
        for px in 0..size {
            let u = ((px as f32 + 0.5) / size as f32 * 2.0 - 1.0) * half;
            let v = (1.0 - (py as f32 + 0.5) / size as f32 * 2.0) * half;
            let dir = (forward + right * u + up * v).normalize();
            let background = backdrop(py as f32 / size as f32);
            let mut colour = background;
            if let Some((t0, t1)) = shape.bound_interval(&eye, &dir) {
                let eps = (t0 * pixel_angle * 0.5).max(2e-5);
                if let Some(t) = shape.march(&eye, &dir, t0, t1, eps, 96) {
                    let p = eye + dir * t;
                    let n = shape.normal(&p);
                    let shaded = shade(object, &look, &p, &n, &dir, &params.light);
                    let fresnel = (1.0 - n.dot(&-dir).abs()).powi(3);
                    let opacity = look.opacity + (1.0 - look.opacity) * fresnel;
                    for c in 0..3 {
                        colour[c] = opacity * shaded[c] + (1.0 - opacity) * background[c] * 0.9;
                    }
                }
            }
            let mut rgb = [0u8; 3];
            for c in 0..3 {
                rgb[c] = to_srgb8(colour[c] + NOISE_SIGMA * rng.noise());
            }
            img.put_pixel(px, py, image::Rgb(rgb));
        }
    }
    img
}

struct Look {
    opacity: f32,
    specular: f32,
    shininess: f32,
    grain: Grain,
    seed: u64,
}

fn appearance_constants(object: &Object) -> Look {
    let a = object.material.appearance();
    Look { opacity: a.opacity, specular: a.specular, shininess: a.shininess, grain: a.grain, seed: hash_str(object.id) }
}

/// A studio backdrop: a soft vertical gradient (linear RGB), from 0 (top) to 1.
fn backdrop(y: f32) -> [f32; 3] {
    let g = 0.36 - 0.14 * y;
    [g, g * 1.01, g * 1.04]
}

fn shade(object: &Object, look: &Look, p: &Vec3, n: &Vec3, dir: &Vec3, light: &Vec3) -> [f32; 3] {
    let shape = &object.shape;
    let to_light = light - p;
    let light_dist = to_light.norm();
    let l = to_light / light_dist;
    let lit = n.dot(&l).max(0.0);
    let shadowed = lit > 0.0
        && shape
            .march(&(p + n * 1e-3), &l, 0.0, shape.bound_radius * 2.5, 3e-4, 32)
            .is_some();
    let visibility = if shadowed { 0.25 } else { 1.0 };
    let h = (l - dir).normalize();
    let spec = if lit > 0.0 { look.specular * n.dot(&h).max(0.0).powf(look.shininess) } else { 0.0 };
    // Surface pattern: wood grain rings, faint mottling elsewhere.
    let pattern = match look.grain {
        Grain::Stripes => 0.85 + 0.15 * ((p.y * 260.0 + 3.0 * value_noise(look.seed, p.x * 60.0, p.y * 20.0, p.z * 60.0)).sin()),
        Grain::Noise => 0.96 + 0.04 * value_noise(look.seed, p.x * 150.0, p.y * 150.0, p.z * 150.0),
    };
    let intensity = 1.6 / (1.0 + 0.15 * light_dist * light_dist);
    let mut out = [0.0; 3];
    for c in 0..3 {
        let albedo = object.colour[c] * pattern;
        out[c] = albedo * (AMBIENT + intensity * lit * visibility) + spec * intensity * visibility;
    }
    out
}

fn to_srgb8(linear: f32) -> u8 {
    let x = linear.clamp(0.0, 1.0);
    let s = if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}
