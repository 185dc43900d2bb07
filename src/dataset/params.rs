//! Per-sample rendering parameters: the paper's three parameter arrays.
//!
//! - vision: (camera_x, camera_y, camera_z, light_x, light_y, light_z), metres,
//!   object frame (y up); the camera looks at the origin.
//! - audio: contact point (x, y, z) on the surface (m) and force (Fx, Fy, Fz) (N).
//! - touch: contact point (x, y, z) on the surface (m) and the gel's
//!   (theta, phi, d): tilt from the surface normal (degrees, 0..15), tilt
//!   azimuth (degrees, 0..360) and pressing depth (mm, 0.5..2.0).

use super::catalogue::Object;
use super::rng::Rng;
use super::shape::{Shape, Vec3};
use serde::Serialize;

/// How widely parameters vary: the dataset's difficulty knobs, in one place.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Variation {
    /// Camera distance as a multiple of the object's bounding radius.
    pub camera_distance: (f32, f32),
    /// Camera elevation above the horizontal plane (degrees).
    pub camera_elevation_deg: (f32, f32),
    /// Light distance (m) and elevation (degrees).
    pub light_distance_m: (f32, f32),
    pub light_elevation_deg: (f32, f32),
    /// Impact force magnitude (N) and its angle off the inward normal (degrees).
    pub force_n: (f32, f32),
    pub force_cone_deg: f32,
    pub gel_theta_deg: (f32, f32),
    pub gel_depth_mm: (f32, f32),
    /// The touch's contact normal within this many degrees of horizontal (a
    /// grasp on the side); `None`: anywhere on the visible surface.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub touch_contact_elevation_deg: Option<f32>,
    /// The same for the strike that makes the sound (a tap on the side).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub audio_strike_elevation_deg: Option<f32>,
}

impl Default for Variation {
    fn default() -> Self {
        Self {
            camera_distance: (2.3, 3.6),
            camera_elevation_deg: (-10.0, 70.0),
            light_distance_m: (1.0, 3.0),
            light_elevation_deg: (10.0, 85.0),
            force_n: (0.5, 8.0),
            force_cone_deg: 40.0,
            gel_theta_deg: (0.0, 15.0),
            gel_depth_mm: (0.5, 2.0),
            touch_contact_elevation_deg: None,
            audio_strike_elevation_deg: None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleParams {
    pub camera: Vec3,
    pub light: Vec3,
    pub audio_point: Vec3,
    pub force: Vec3,
    pub touch_point: Vec3,
    pub gel_theta_deg: f32,
    pub gel_phi_deg: f32,
    pub gel_depth_mm: f32,
}

impl SampleParams {
    /// Draws one sample's parameters for `object`.
    pub fn draw(object: &Object, variation: &Variation, rng: &mut Rng) -> Self {
        let shape = &object.shape;
        let camera = spherical(
            shape.bound_radius * rng.range(variation.camera_distance.0, variation.camera_distance.1),
            rng.range(0.0, 360.0),
            rng.range(variation.camera_elevation_deg.0, variation.camera_elevation_deg.1),
        );
        let light = spherical(
            rng.range(variation.light_distance_m.0, variation.light_distance_m.1),
            rng.range(0.0, 360.0),
            rng.range(variation.light_elevation_deg.0, variation.light_elevation_deg.1),
        );
        let (audio_point, normal) = contact_point(shape, variation.audio_strike_elevation_deg, rng);
        let inward = -normal;
        let force = tilt(&inward, rng.range(0.0, variation.force_cone_deg).to_radians(), rng.range(0.0, 360.0).to_radians())
            * rng.range(variation.force_n.0, variation.force_n.1);
        let (touch_point, _) = contact_point(shape, variation.touch_contact_elevation_deg, rng);
        Self {
            camera,
            light,
            audio_point,
            force,
            touch_point,
            gel_theta_deg: rng.range(variation.gel_theta_deg.0, variation.gel_theta_deg.1),
            gel_phi_deg: rng.range(0.0, 360.0),
            gel_depth_mm: rng.range(variation.gel_depth_mm.0, variation.gel_depth_mm.1),
        }
    }

    pub fn vision_array(&self) -> [f32; 6] {
        [self.camera.x, self.camera.y, self.camera.z, self.light.x, self.light.y, self.light.z]
    }

    pub fn audio_arrays(&self) -> ([f32; 3], [f32; 3]) {
        (self.audio_point.into(), self.force.into())
    }

    pub fn touch_arrays(&self) -> ([f32; 3], [f32; 3]) {
        (self.touch_point.into(), [self.gel_theta_deg, self.gel_phi_deg, self.gel_depth_mm])
    }
}

/// A point at `radius`, azimuth and elevation (degrees) around the y axis.
pub fn spherical(radius: f32, azimuth_deg: f32, elevation_deg: f32) -> Vec3 {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    Vec3::new(el.cos() * az.cos(), el.sin(), el.cos() * az.sin()) * radius
}

/// Two unit vectors completing `n` to a right-handed orthonormal frame.
pub fn frame(n: &Vec3) -> (Vec3, Vec3) {
    let reference = if n.y.abs() < 0.9 { Vec3::y() } else { Vec3::x() };
    let e1 = reference.cross(n).normalize();
    (e1, n.cross(&e1))
}

/// `axis` tilted by `angle` (rad) towards azimuth `phi` (rad) of its frame.
pub fn tilt(axis: &Vec3, angle: f32, phi: f32) -> Vec3 {
    let (e1, e2) = frame(axis);
    (axis * angle.cos() + (e1 * phi.cos() + e2 * phi.sin()) * angle.sin()).normalize()
}

/// A random point on the visible surface and its outward normal: a ray from a
/// random direction on the bounding sphere, aimed near the centre, marched to
/// the first hit.
pub fn surface_point(shape: &Shape, rng: &mut Rng) -> (Vec3, Vec3) {
    for _ in 0..64 {
        let dir = spherical(1.0, rng.range(0.0, 360.0), (rng.range(-1.0, 1.0)).asin().to_degrees());
        let origin = dir * shape.bound_radius * 1.05;
        let aim = Vec3::new(rng.range(-0.3, 0.3), rng.range(-0.4, 0.4), rng.range(-0.3, 0.3)) * shape.radius;
        let ray = (aim - origin).normalize();
        if let Some(t) = shape.march(&origin, &ray, 0.0, shape.bound_radius * 2.2, 1e-6, 256) {
            let p = origin + ray * t;
            return (p, shape.normal(&p));
        }
    }
    // Unreachable for the catalogue's shapes (the aim lies inside the body's
    // hull); fall back to the top of the bounding box rather than fail.
    (Vec3::new(0.0, shape.height / 2.0, 0.0), Vec3::y())
}

/// Where a strike or a pad lands: anywhere (`surface_point`), or on the side
/// (`side_point`) when its largest elevation is given.
fn contact_point(shape: &Shape, side_deg: Option<f32>, rng: &mut Rng) -> (Vec3, Vec3) {
    match side_deg {
        None => surface_point(shape, rng),
        Some(max_deg) => side_point(shape, max_deg, rng),
    }
}

/// A surface point whose normal lies within `max_deg` of horizontal, as a
/// gripper's pad meets the side of an object: horizontal rays at a random
/// azimuth and height (inside the middle 90% of the object's height) marched
/// to the first hit, the first of up to 256 whose normal qualifies, or else
/// the one nearest to horizontal (a plate's sloped rim may have none).
pub fn side_point(shape: &Shape, max_deg: f32, rng: &mut Rng) -> (Vec3, Vec3) {
    let limit = max_deg.to_radians().sin();
    let mut best: Option<(Vec3, Vec3)> = None;
    for _ in 0..256 {
        let az = rng.range(0.0, std::f32::consts::TAU);
        let dir = Vec3::new(az.cos(), 0.0, az.sin());
        let origin = dir * shape.bound_radius * 1.05 + Vec3::new(0.0, rng.range(-0.45, 0.45) * shape.height, 0.0);
        if let Some(t) = shape.march(&origin, &-dir, 0.0, shape.bound_radius * 2.2, 1e-6, 256) {
            let p = origin - dir * t;
            let n = shape.normal(&p);
            if n.y.abs() <= limit {
                return (p, n);
            }
            if best.is_none_or(|(_, b)| n.y.abs() < b.y.abs()) {
                best = Some((p, n));
            }
        }
    }
    best.unwrap_or_else(|| surface_point(shape, rng))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::catalogue::catalogue;

    #[test]
    fn surface_points_lie_on_the_surface_for_every_object() {
        for object in catalogue() {
            let mut rng = Rng::new(object.label as u64);
            for _ in 0..20 {
                let (p, n) = surface_point(&object.shape, &mut rng);
                assert!(object.shape.distance(&p).abs() < 1e-4, "{}: point off the surface", object.id);
                assert!((n.norm() - 1.0).abs() < 1e-3);
                // The normal points out: stepping along it leaves the solid.
                assert!(object.shape.distance(&(p + n * 1e-3)) > 0.0, "{}", object.id);
            }
        }
    }

    #[test]
    fn side_contacts_and_strikes_land_on_the_side_of_every_procedural_kind() {
        use crate::dataset::procedural;
        let mut seen = std::collections::HashSet::new();
        let side_deg = 20.0;
        for i in 0..120 {
            let object = procedural::object(0, i);
            seen.insert(format!("{:?}", object.shape.family));
            let draw = |touch, strike| {
                let v = Variation { touch_contact_elevation_deg: touch, audio_strike_elevation_deg: strike, ..Variation::default() };
                SampleParams::draw(&object, &v, &mut Rng::new(i as u64))
            };
            let (anywhere, touch_side, strike_side) = (draw(None, None), draw(Some(side_deg), None), draw(None, Some(side_deg)));
            // the pose, light and strike are drawn before the contact and stay; so are the pose and light before the strike
            assert_eq!((anywhere.camera, anywhere.light, anywhere.audio_point), (touch_side.camera, touch_side.light, touch_side.audio_point));
            assert_eq!((anywhere.camera, anywhere.light), (strike_side.camera, strike_side.light));
            let limit_deg = match object.spec.as_ref().map(|s| s.kind) {
                // a plate has no side (its rim slopes at 60 degrees here): it is only
                // touched at its most horizontal hit, which any surface point passes
                Some(procedural::Kind::Plate) => 90.0,
                // a pan's wall slopes just past 20 degrees: the nearest hit
                Some(procedural::Kind::Pan) => 25.0,
                _ => side_deg,
            };
            for p in [touch_side.touch_point, strike_side.audio_point] {
                let n = object.shape.normal(&p);
                assert!(object.shape.distance(&p).abs() < 1e-4);
                assert!(n.y.abs() <= f32::to_radians(limit_deg).sin() + 1e-4, "{}: normal {n:?}", object.id);
            }
            // the force still pushes into the struck surface
            assert!(strike_side.force.dot(&object.shape.normal(&strike_side.audio_point)) < 0.0, "{}", object.id);
        }
        assert!(seen.len() >= 5, "the objects cover the shape families: {seen:?}");
    }

    #[test]
    fn drawn_parameters_respect_the_ranges() {
        let objects = catalogue();
        let v = Variation::default();
        let mut rng = Rng::new(3);
        for o in &objects {
            let s = SampleParams::draw(o, &v, &mut rng);
            let d = s.camera.norm() / o.shape.bound_radius;
            assert!(d >= v.camera_distance.0 - 1e-3 && d <= v.camera_distance.1 + 1e-3);
            assert!((0.0..=15.0).contains(&s.gel_theta_deg));
            assert!((0.5..=2.0).contains(&s.gel_depth_mm));
            let f = s.force.norm();
            assert!(f >= v.force_n.0 * 0.999 && f <= v.force_n.1 * 1.001);
        }
    }
}
