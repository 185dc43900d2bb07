//! Vision: an RGB image of the object from the paper's 6-array (camera and
//! point-light positions), by sphere tracing its SDF with Blinn-Phong shading,
//! hard shadows, a Fresnel-weighted blend for transparent materials, and
//! camera noise; under sensing conditions also the camera's aim, roll,
//! exposure, white balance, backdrop, background clutter, an occluder in
//! front of the object and motion blur.

use super::catalogue::Object;
use super::conditions::{CameraDraw, SampleConditions};
use super::material::Grain;
use super::params::SampleParams;
use super::rng::{value_noise, Rng};
use super::shape::Vec3;
use image::RgbImage;

/// Vertical field of view of the camera (degrees).
pub const FOV_DEG: f32 = 50.0;
const AMBIENT: f32 = 0.16;

/// The studio image (nominal conditions).
pub fn render(object: &Object, params: &SampleParams, size: u32, rng: &mut Rng) -> RgbImage {
    render_under(object, params, &SampleConditions::NOMINAL.camera, size, rng)
}

/// The image under one sample's camera conditions.
pub fn render_under(object: &Object, params: &SampleParams, cond: &CameraDraw, size: u32, rng: &mut Rng) -> RgbImage {
    let shape = &object.shape;
    let look = Look::of(object);
    let eye = params.camera;
    let (forward, right, up) = camera_axes(&eye, cond, shape.bound_radius);
    let half = (FOV_DEG.to_radians() / 2.0).tan();
    let pixel_angle = 2.0 * half / size as f32;
    // Where the object's centre and bounding sphere land in the image (-1..1).
    let centre = {
        let c = -eye;
        let z = c.dot(&forward);
        (c.dot(&right) / z / half, c.dot(&up) / z / half, shape.bound_radius / z / half)
    };
    let n = size as usize;
    let mut linear = vec![[0.0f32; 3]; n * n];
    for py in 0..size {
        for px in 0..size {
            let u = ((px as f32 + 0.5) / size as f32 * 2.0 - 1.0) * half;
            let v = (1.0 - (py as f32 + 0.5) / size as f32 * 2.0) * half;
            let dir = (forward + right * u + up * v).normalize();
            let background = backdrop(cond, u / half, v / half, py as f32 / size as f32);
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
            if let Some(o) = &cond.occluder {
                let (x, y) = (u / half - centre.0, v / half - centre.1);
                // The occluder's edge crosses the object's disc, hiding `share` of its width.
                let reach = x * o.angle_rad.cos() + y * o.angle_rad.sin();
                if reach > centre.2 * (1.0 - 2.0 * o.share) {
                    let shading = 1.0 - 0.3 * (v / half + 1.0) / 2.0;
                    colour = [o.grey * shading; 3];
                }
            }
            linear[py as usize * n + px as usize] = colour;
        }
    }
    if cond.blur_px > 0.5 {
        motion_blur(&mut linear, n, cond.blur_px * size as f32 / 128.0, cond.blur_angle_rad);
    }
    let gain: [f32; 3] = std::array::from_fn(|c| cond.exposure * cond.white_balance[c]);
    let mut img = RgbImage::new(size, size);
    for (i, colour) in linear.iter().enumerate() {
        let mut rgb = [0u8; 3];
        for c in 0..3 {
            rgb[c] = to_srgb8(colour[c] * gain[c] + cond.noise_sigma * rng.noise());
        }
        img.put_pixel((i % n) as u32, (i / n) as u32, image::Rgb(rgb));
    }
    img
}

/// Camera axes (forward, right, up): looking at the origin, or off it by the
/// aim offset, rolled about the optical axis.
fn camera_axes(eye: &Vec3, cond: &CameraDraw, bound_radius: f32) -> (Vec3, Vec3, Vec3) {
    let forward = (-eye).normalize();
    let right = forward.cross(&Vec3::y()).normalize();
    if cond.aim == (0.0, 0.0) && cond.roll_deg == 0.0 {
        return (forward, right, right.cross(&forward));
    }
    let up = right.cross(&forward);
    let target = (right * cond.aim.0 + up * cond.aim.1) * bound_radius;
    let forward = (target - eye).normalize();
    let (sin_r, cos_r) = cond.roll_deg.to_radians().sin_cos();
    let level = forward.cross(&Vec3::y()).normalize();
    let right = level * cos_r + level.cross(&forward) * sin_r;
    (forward, right, right.cross(&forward))
}

struct Look {
    opacity: f32,
    specular: f32,
    shininess: f32,
    grain: Grain,
    seed: u64,
}

impl Look {
    fn of(object: &Object) -> Look {
        let a = &object.look;
        Look { opacity: a.opacity, specular: a.specular, shininess: a.shininess, grain: a.grain, seed: object.seeds.texture }
    }
}

/// The backdrop at image point (x, y) in -1..1 and row fraction `row` (0 at
/// the top): the studio's soft vertical gradient (linear RGB) times the
/// conditions' gain, with any background clutter.
fn backdrop(cond: &CameraDraw, x: f32, y: f32, row: f32) -> [f32; 3] {
    let g = 0.36 - 0.14 * row;
    let studio = [g, g * 1.01, g * 1.04];
    for blob in &cond.clutter {
        let (dx, dy) = ((x - blob.centre.0) / blob.radii.0, (y - blob.centre.1) / blob.radii.1);
        let r2 = dx * dx + dy * dy;
        if r2 < 1.0 {
            // A rounded thing lit from above: brighter at its top.
            let shading = 0.75 + 0.35 * (dy * 0.5 + 0.5) * (1.0 - r2).sqrt();
            return blob.colour.map(|c| c * shading);
        }
    }
    std::array::from_fn(|c| studio[c] * cond.backdrop[c])
}

/// Linear motion blur of `length` px along `angle` (rad), clamped at the edges.
fn motion_blur(img: &mut [[f32; 3]], n: usize, length: f32, angle: f32) {
    let taps = (length.ceil() as usize).max(2);
    let (dx, dy) = (angle.cos() * length, angle.sin() * length);
    let src = img.to_vec();
    let at = |x: f32, y: f32| src[(y.round().clamp(0.0, n as f32 - 1.0) as usize) * n + x.round().clamp(0.0, n as f32 - 1.0) as usize];
    for j in 0..n {
        for i in 0..n {
            let mut sum = [0.0f32; 3];
            for k in 0..taps {
                let f = k as f32 / (taps - 1) as f32 - 0.5;
                let p = at(i as f32 + f * dx, j as f32 + f * dy);
                for c in 0..3 {
                    sum[c] += p[c];
                }
            }
            img[j * n + i] = sum.map(|s| s / taps as f32);
        }
    }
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
