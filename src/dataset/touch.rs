//! Touch: a GelSight-style tactile image. The object's surface (plus a
//! per-material micro-texture) is pressed `d` mm into a flat gel tilted by
//! (theta, phi) from the surface normal; the gel's indentation is smoothed by
//! the elastomer, and its normals are shaded by three coloured lights from
//! three sides (photometric stereo, as Taxim and TACTO do), plus sensor noise.
//! Under sensing conditions the pad may hang over an edge (partial contact),
//! slip (the imprint smeared), differ from gel to gel (tint, light gain and
//! direction), and have a lower resolution.

use super::catalogue::Object;
use super::conditions::{SampleConditions, TouchDraw};
use super::params::{frame, tilt, SampleParams};
use super::rng::Rng;
use super::shape::Vec3;
use super::surface::texture;
use image::RgbImage;

/// Side of the square sensing area (m), as on a GelSight Mini-sized pad.
pub const PAD_SIZE_M: f32 = 0.014;
/// Gel thickness (m): indentation saturates there.
const GEL_THICKNESS_M: f32 = 0.003;
/// Elastomer smoothing (Gaussian sigma, m).
const GEL_BLUR_M: f32 = 0.0001;
const NOISE_SIGMA: f32 = 2.0 / 255.0;
/// Resting gel colour (sRGB 0..1) and light directions (azimuth deg, elevation deg).
const BACKGROUND: [f32; 3] = [0.55, 0.56, 0.60];
const LIGHTS: [(f32, f32); 3] = [(90.0, 35.0), (210.0, 35.0), (330.0, 35.0)];
const LIGHT_GAIN: f32 = 0.9;

/// The gel's indentation depth map (m), row-major size x size, before shading.
pub fn indentation(object: &Object, params: &SampleParams, size: u32) -> Vec<f32> {
    indentation_under(object, params, &SampleConditions::NOMINAL.touch, size)
}

/// The indentation under one sample's touch conditions (edge, slip).
pub fn indentation_under(object: &Object, params: &SampleParams, cond: &TouchDraw, size: u32) -> Vec<f32> {
    let shape = &object.shape;
    let p = params.touch_point;
    let n = shape.normal(&p);
    let m = tilt(&n, params.gel_theta_deg.to_radians(), params.gel_phi_deg.to_radians());
    let (g1, g2) = frame(&m);
    let press = params.gel_depth_mm * 1e-3;
    let (look, seed, relief) = (&object.look, object.seeds.texture, &object.relief);
    // Partial contact: the pad beyond a line is off the object's edge.
    let edge = cond.edge.map(|(angle, share)| (angle.cos(), angle.sin(), (0.5 - share) * PAD_SIZE_M));
    // Only surface heights above the pressed gel (h > -d) touch it, and the
    // tilt and curvature keep the surface within a few mm of the rest plane.
    let start = 0.004f32;
    let n_px = size as usize;
    let mut depth = vec![0.0f32; n_px * n_px];
    for j in 0..n_px {
        for i in 0..n_px {
            let u = ((i as f32 + 0.5) / size as f32 - 0.5) * PAD_SIZE_M;
            let v = ((j as f32 + 0.5) / size as f32 - 0.5) * PAD_SIZE_M;
            if let Some((cx, cy, limit)) = edge {
                if u * cx + v * cy > limit {
                    continue;
                }
            }
            let base = p + g1 * u + g2 * v;
            // March from above the surface down along -m to the surface height h.
            let origin = base + m * start;
            let Some(t) = shape.march(&origin, &-m, 0.0, start + press, 2e-6, 32) else { continue };
            let surface = origin - m * t;
            let h = start - t
                + texture(look, seed, &surface)
                + relief.height(&surface);
            depth[j * n_px + i] = (h + press).clamp(0.0, GEL_THICKNESS_M);
        }
    }
    if cond.shear_mm > 0.0 {
        smear(&mut depth, n_px, cond.shear_mm * 1e-3 / PAD_SIZE_M * size as f32, cond.shear_angle_rad);
    }
    blur(&mut depth, n_px, GEL_BLUR_M / PAD_SIZE_M * size as f32);
    depth
}

/// The studio tactile image (nominal conditions).
pub fn render(object: &Object, params: &SampleParams, size: u32, rng: &mut Rng) -> RgbImage {
    render_under(object, params, &SampleConditions::NOMINAL.touch, size, rng)
}

/// The tactile image under one sample's touch conditions; a lower sensor
/// resolution renders fewer pixels and scales them up to `size`.
pub fn render_under(object: &Object, params: &SampleParams, cond: &TouchDraw, size: u32, rng: &mut Rng) -> RgbImage {
    let sensed = ((size as f32 * cond.resolution).round() as u32).clamp(8, size);
    let img = shade_gel(object, params, cond, sensed, rng);
    if sensed == size {
        img
    } else {
        image::imageops::resize(&img, size, size, image::imageops::FilterType::Triangle)
    }
}

fn shade_gel(object: &Object, params: &SampleParams, cond: &TouchDraw, size: u32, rng: &mut Rng) -> RgbImage {
    let n_px = size as usize;
    let depth = indentation_under(object, params, cond, size);
    let pixel_m = PAD_SIZE_M / size as f32;
    let lights: Vec<Vec3> = LIGHTS
        .iter()
        .map(|&(az, el)| {
            let (az, el) = ((az + cond.light_turn_deg).to_radians(), el.to_radians());
            Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
        })
        .collect();
    let mut img = RgbImage::new(size, size);
    let at = |i: isize, j: isize| depth[(j.clamp(0, n_px as isize - 1) as usize) * n_px + i.clamp(0, n_px as isize - 1) as usize];
    for j in 0..n_px as isize {
        for i in 0..n_px as isize {
            let gx = (at(i + 1, j) - at(i - 1, j)) / (2.0 * pixel_m);
            let gy = (at(i, j + 1) - at(i, j - 1)) / (2.0 * pixel_m);
            // The gel surface is pushed away from the object: z = -depth.
            let normal = Vec3::new(gx, gy, 1.0).normalize();
            let vignette = {
                let (x, y) = (i as f32 / n_px as f32 - 0.5, j as f32 / n_px as f32 - 0.5);
                1.0 - 0.25 * (x * x + y * y)
            };
            let mut rgb = [0u8; 3];
            for c in 0..3 {
                let l = &lights[c];
                let value = BACKGROUND[c] * cond.gel_tint[c] * vignette + LIGHT_GAIN * cond.light_gain * (normal.dot(l) - l.z) + NOISE_SIGMA * rng.noise();
                rgb[c] = (value.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
            }
            img.put_pixel(i as u32, j as u32, image::Rgb(rgb));
        }
    }
    img
}

/// Slip: the imprint dragged `length_px` along `angle` (mean of shifted copies).
fn smear(data: &mut [f32], n: usize, length_px: f32, angle: f32) {
    let taps = (length_px.ceil() as usize).clamp(2, 48);
    let src = data.to_vec();
    let (dx, dy) = (angle.cos() * length_px, angle.sin() * length_px);
    for j in 0..n {
        for i in 0..n {
            let mut sum = 0.0;
            for k in 0..taps {
                let f = k as f32 / (taps - 1) as f32;
                // Clamped at the border: the gel beyond the image moved like its edge.
                let x = (i as f32 - f * dx).round().clamp(0.0, n as f32 - 1.0) as usize;
                let y = (j as f32 - f * dy).round().clamp(0.0, n as f32 - 1.0) as usize;
                sum += src[y * n + x];
            }
            data[j * n + i] = sum / taps as f32;
        }
    }
}

/// In-place separable Gaussian blur with clamped edges.
fn blur(data: &mut [f32], n: usize, sigma_px: f32) {
    if sigma_px < 0.3 {
        return;
    }
    let radius = (3.0 * sigma_px).ceil() as isize;
    let kernel: Vec<f32> = (-radius..=radius).map(|k| (-(k * k) as f32 / (2.0 * sigma_px * sigma_px)).exp()).collect();
    let total: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
    let mut tmp = vec![0.0f32; data.len()];
    let clamp = |x: isize| x.clamp(0, n as isize - 1) as usize;
    for j in 0..n {
        for i in 0..n {
            tmp[j * n + i] = (-radius..=radius).map(|k| kernel[(k + radius) as usize] * data[j * n + clamp(i as isize + k)]).sum();
        }
    }
    for j in 0..n {
        for i in 0..n {
            data[j * n + i] = (-radius..=radius).map(|k| kernel[(k + radius) as usize] * tmp[clamp(j as isize + k) * n + i]).sum();
        }
    }
}
