//! Object geometry as signed distance functions (SDF) in the object frame:
//! metres, y up, the object centred on the origin.
//!
//! Vessels, bowls, plates and bottles are solids of revolution of a closed
//! polygon in the (radius, y) half-plane, which gives an exact SDF; handles are
//! tori and boxes are rounded boxes. All parts are 1-Lipschitz, so sphere
//! tracing is safe.

use nalgebra::{Vector2, Vector3};

pub type Vec3 = Vector3<f32>;

/// The family decides which vibration modes the object has (see `audio`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    Vessel,
    Bowl,
    Plate,
    Pan,
    Bottle,
    Box,
}

#[derive(Clone, Debug)]
pub enum Part {
    /// Solid of revolution about +y of a closed polygon of (radius, y) points,
    /// with the polygon's bounding box (max radius, min y, max y) for a cheap
    /// lower bound far from the surface.
    Revolved { edges: Vec<Edge>, r_max: f32, y_min: f32, y_max: f32 },
    /// Rounded box.
    RoundBox { centre: Vec3, half: Vec3, radius: f32 },
    /// Torus in the x-y plane (a handle ring), around `centre`.
    Handle { centre: Vec3, major: f32, minor: f32 },
}

#[derive(Clone, Debug)]
pub struct Shape {
    pub family: Family,
    pub parts: Vec<Part>,
    /// Radius of a sphere around the origin that contains the whole object.
    pub bound_radius: f32,
    /// Height (y extent) of the main body, for mode shapes.
    pub height: f32,
    /// Largest horizontal radius (or half width) of the main body.
    pub radius: f32,
    /// Wall (or plate) thickness, for modal frequencies.
    pub thickness: f32,
}

impl Part {
    fn distance(&self, p: &Vec3) -> f32 {
        match self {
            Part::Revolved { edges, r_max, y_min, y_max } => {
                let rho = (p.x * p.x + p.z * p.z).sqrt();
                // Distance to the bounding cylinder is a lower bound of the
                // true distance; far away it is all sphere tracing needs.
                let dr = (rho - r_max).max(0.0);
                let dy = (y_min - p.y).max(p.y - y_max).max(0.0);
                let bound = (dr * dr + dy * dy).sqrt();
                if bound > 0.25 * (y_max - y_min).max(*r_max) {
                    return bound;
                }
                polygon_distance(&Vector2::new(rho, p.y), edges)
            }
            Part::RoundBox { centre, half, radius } => {
                let d = (p - centre).abs() - half + Vec3::repeat(*radius);
                let outside = Vec3::new(d.x.max(0.0), d.y.max(0.0), d.z.max(0.0)).norm();
                outside + d.x.max(d.y).max(d.z).min(0.0) - radius
            }
            Part::Handle { centre, major, minor } => {
                let q = p - centre;
                let ring = (q.x * q.x + q.y * q.y).sqrt() - major;
                (ring * ring + q.z * q.z).sqrt() - minor
            }
        }
    }
}

/// One polygon edge from `start` to `start + dir`, with 1 / |dir|^2 precomputed.
#[derive(Clone, Debug)]
pub struct Edge {
    start: Vector2<f32>,
    dir: Vector2<f32>,
    inv_len2: f32,
    /// Edges on the axis of revolution are not surfaces (see `polygon_distance`).
    on_axis: bool,
}

fn edges_of(v: &[Vector2<f32>]) -> Vec<Edge> {
    (0..v.len())
        .map(|i| {
            let j = (i + v.len() - 1) % v.len();
            let dir = v[j] - v[i];
            Edge { start: v[i], dir, inv_len2: 1.0 / dir.dot(&dir), on_axis: v[i].x == 0.0 && v[j].x == 0.0 }
        })
        .collect()
}

/// Exact signed distance to a closed polygon (negative inside). Edges lying on
/// the axis of revolution (radius 0 at both ends) are not surfaces: they are
/// skipped for the distance but still count for the inside test.
fn polygon_distance(p: &Vector2<f32>, edges: &[Edge]) -> f32 {
    let mut d2 = f32::INFINITY;
    let mut sign = 1.0f32;
    for edge in edges {
        let e = edge.dir;
        let w = p - edge.start;
        if !edge.on_axis {
            let t = (w.dot(&e) * edge.inv_len2).clamp(0.0, 1.0);
            let b = w - e * t;
            d2 = d2.min(b.dot(&b));
        }
        let c1 = p.y >= edge.start.y;
        let c2 = p.y < edge.start.y + e.y;
        let c3 = e.x * w.y > e.y * w.x;
        if (c1 && c2 && c3) || (!c1 && !c2 && !c3) {
            sign = -sign;
        }
    }
    sign * d2.sqrt()
}

impl Shape {
    pub fn distance(&self, p: &Vec3) -> f32 {
        self.parts.iter().map(|part| part.distance(p)).fold(f32::INFINITY, f32::min)
    }

    /// Outward unit normal at (or near) the surface, by the tetrahedron technique.
    pub fn normal(&self, p: &Vec3) -> Vec3 {
        let h = 1e-4;
        let k = [Vec3::new(1.0, -1.0, -1.0), Vec3::new(-1.0, -1.0, 1.0), Vec3::new(-1.0, 1.0, -1.0), Vec3::new(1.0, 1.0, 1.0)];
        let n = k.iter().fold(Vec3::zeros(), |acc, kk| acc + kk * self.distance(&(p + kk * h)));
        let len = n.norm();
        if len > 0.0 { n / len } else { Vec3::y() }
    }

    /// First intersection of the ray origin + t dir (dir unit) with the surface,
    /// for t in [t_min, t_max]; `None` if it misses.
    pub fn march(&self, origin: &Vec3, dir: &Vec3, t_min: f32, t_max: f32, eps: f32, max_steps: usize) -> Option<f32> {
        let mut t = t_min;
        for _ in 0..max_steps {
            let d = self.distance(&(origin + dir * t));
            if d < eps {
                return Some(t);
            }
            t += d;
            if t > t_max {
                return None;
            }
        }
        None
    }

    /// Entry and exit distances of a ray through the bounding sphere.
    pub fn bound_interval(&self, origin: &Vec3, dir: &Vec3) -> Option<(f32, f32)> {
        let b = origin.dot(dir);
        let c = origin.dot(origin) - self.bound_radius * self.bound_radius;
        let disc = b * b - c;
        if disc <= 0.0 {
            return None;
        }
        let s = disc.sqrt();
        let (t0, t1) = (-b - s, -b + s);
        (t1 > 0.0).then_some((t0.max(0.0), t1))
    }
}

fn v2(r: f32, y: f32) -> Vector2<f32> {
    Vector2::new(r, y)
}

fn revolved(profile: Vec<Vector2<f32>>) -> Part {
    let r_max = profile.iter().map(|q| q.x).fold(0.0, f32::max);
    let y_min = profile.iter().map(|q| q.y).fold(f32::INFINITY, f32::min);
    let y_max = profile.iter().map(|q| q.y).fold(f32::NEG_INFINITY, f32::max);
    Part::Revolved { edges: edges_of(&profile), r_max, y_min, y_max }
}

/// Bounding radius of a set of parts, computed from their extents.
fn bound_of(parts: &[Part]) -> f32 {
    let mut r: f32 = 0.0;
    for part in parts {
        let pr = match part {
            Part::Revolved { edges, .. } => edges.iter().map(|e| e.start.norm()).fold(0.0, f32::max),
            Part::RoundBox { centre, half, .. } => (centre.abs() + half).norm(),
            Part::Handle { centre, major, minor } => centre.norm() + major + minor,
        };
        r = r.max(pr);
    }
    r * 1.02
}

/// Builders for the shape families. All dimensions in metres; y runs from
/// -height/2 to +height/2.
pub mod build {
    use super::*;

    fn finish(family: Family, parts: Vec<Part>, height: f32, radius: f32, thickness: f32) -> Shape {
        let bound_radius = bound_of(&parts);
        Shape { family, parts, bound_radius, height, radius, thickness }
    }

    /// An open cylinder-like vessel (cup, mug, can, pot), optionally tapered,
    /// with an optional side handle on +x.
    pub fn vessel(bottom_r: f32, top_r: f32, height: f32, wall: f32, handle: bool) -> Shape {
        let y0 = -height / 2.0;
        let y1 = height / 2.0;
        let profile = vec![
            v2(0.0, y0),
            v2(bottom_r, y0),
            v2(top_r, y1),
            v2(top_r - wall, y1),
            v2(bottom_r - wall, y0 + wall),
            v2(0.0, y0 + wall),
        ];
        let mut parts = vec![revolved(profile)];
        if handle {
            let major = height * 0.28;
            parts.push(Part::Handle {
                centre: Vec3::new((bottom_r + top_r) / 2.0 + major * 0.35, 0.0, 0.0),
                major,
                minor: wall * 1.2,
            });
        }
        finish(Family::Vessel, parts, height, bottom_r.max(top_r), wall)
    }

    /// A closed cylinder (a can).
    pub fn can(radius: f32, height: f32, wall: f32) -> Shape {
        let (y0, y1) = (-height / 2.0, height / 2.0);
        let rim = wall * 2.0;
        let profile = vec![
            v2(0.0, y0),
            v2(radius - rim, y0),
            v2(radius, y0 + rim),
            v2(radius, y1 - rim),
            v2(radius - rim, y1),
            v2(0.0, y1),
        ];
        finish(Family::Vessel, vec![revolved(profile)], height, radius, wall)
    }

    /// A bowl: a spherical-cap shell on a small foot ring.
    pub fn bowl(radius: f32, height: f32, wall: f32) -> Shape {
        let y0 = -height / 2.0;
        let n = 6;
        let theta_max = std::f32::consts::FRAC_PI_2 * 0.95;
        let foot = radius * 0.35;
        let mut outer = vec![v2(0.0, y0), v2(foot, y0)];
        let mut inner = Vec::new();
        for k in 1..=n {
            let th = theta_max * k as f32 / n as f32;
            let r = foot + (radius - foot) * th.sin() / theta_max.sin();
            let y = y0 + height * (1.0 - th.cos()) / (1.0 - theta_max.cos());
            outer.push(v2(r, y));
            inner.push(v2(r - wall, y.max(y0 + wall)));
        }
        inner.reverse();
        let mut profile = outer;
        profile.extend(inner);
        profile.push(v2(foot - wall, y0 + wall));
        profile.push(v2(0.0, y0 + wall));
        finish(Family::Bowl, vec![revolved(profile)], height, radius, wall)
    }

    /// A plate: a flat well with a sloped rim.
    pub fn plate(radius: f32, height: f32, wall: f32) -> Shape {
        let (y0, y1) = (-height / 2.0, height / 2.0);
        let well = radius * 0.62;
        let profile = vec![
            v2(0.0, y0),
            v2(well, y0),
            v2(radius, y1),
            v2(radius - 1.5 * wall, y1),
            v2(well - 0.5 * wall, y0 + wall),
            v2(0.0, y0 + wall),
        ];
        finish(Family::Plate, vec![revolved(profile)], height, radius, wall)
    }

    /// A pan: a shallow vessel with a long straight handle along +x.
    pub fn pan(radius: f32, height: f32, wall: f32, handle_len: f32) -> Shape {
        let base = vessel(radius * 0.88, radius, height, wall, false);
        let mut parts = base.parts;
        parts.push(Part::RoundBox {
            centre: Vec3::new(radius + handle_len / 2.0 - wall, height * 0.3, 0.0),
            half: Vec3::new(handle_len / 2.0, wall * 1.2, radius * 0.1),
            radius: wall * 0.8,
        });
        finish(Family::Pan, parts, height, radius, wall)
    }

    /// A bottle: body, shoulder, neck (closed: the opening is too small to see into).
    pub fn bottle(body_r: f32, neck_r: f32, height: f32, wall: f32, shoulder: f32) -> Shape {
        let (y0, y1) = (-height / 2.0, height / 2.0);
        let ys = y0 + height * shoulder;
        let yn = y0 + height * (shoulder + 0.2).min(0.9);
        let profile = vec![
            v2(0.0, y0),
            v2(body_r * 0.92, y0),
            v2(body_r, y0 + wall * 3.0),
            v2(body_r, ys),
            v2(neck_r, yn),
            v2(neck_r, y1 - wall),
            v2(neck_r * 1.15, y1),
            v2(0.0, y1),
        ];
        finish(Family::Bottle, vec![revolved(profile)], height, body_r, wall)
    }

    /// A vase: a waisted vessel with a flared lip.
    pub fn vase(radius: f32, height: f32, wall: f32) -> Shape {
        let (y0, y1) = (-height / 2.0, height / 2.0);
        let at = |f: f32| y0 + height * f;
        let outer = [(0.55, 0.0), (1.0, 0.35), (0.9, 0.6), (0.42, 0.85), (0.6, 1.0)];
        let mut profile = vec![v2(0.0, y0)];
        profile.extend(outer.iter().map(|&(r, f)| v2(radius * r, if f == 1.0 { y1 } else { at(f) })));
        profile.extend(outer.iter().rev().map(|&(r, f)| v2(radius * r - wall, if f == 0.0 { y0 + wall } else if f == 1.0 { y1 } else { at(f) })));
        profile.push(v2(0.0, y0 + wall));
        finish(Family::Vessel, vec![revolved(profile)], height, radius, wall)
    }

    /// A closed box with rounded edges; `wall` is its panel thickness.
    pub fn boxed(half: Vec3, rounding: f32, wall: f32) -> Shape {
        let parts = vec![Part::RoundBox { centre: Vec3::zeros(), half, radius: rounding }];
        finish(Family::Box, parts, half.y * 2.0, half.x.max(half.z), wall)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vessel_is_hollow_and_bounded() {
        let mug = build::vessel(0.04, 0.04, 0.09, 0.004, true);
        // Inside the wall: negative; in the cavity and outside: positive.
        assert!(mug.distance(&Vec3::new(0.038, 0.0, 0.0)) < 0.0);
        assert!(mug.distance(&Vec3::new(0.0, 0.0, 0.0)) > 0.0);
        assert!(mug.distance(&Vec3::new(0.2, 0.0, 0.0)) > 0.0);
        // The axis of revolution is not a surface.
        assert!(mug.distance(&Vec3::new(0.0, -0.044, 0.0)) < 0.0);
        // Every point of the surface lies inside the bounding sphere.
        for k in 0..64 {
            let a = k as f32 * 0.1;
            let p = Vec3::new(a.cos(), (a * 0.7).sin(), a.sin()) * mug.bound_radius;
            assert!(mug.distance(&p) >= -1e-6);
        }
    }

    #[test]
    fn march_hits_a_sphere_like_bowl_from_outside() {
        let bowl = build::bowl(0.07, 0.06, 0.004);
        let origin = Vec3::new(0.0, -0.5, 0.0);
        let t = bowl.march(&origin, &Vec3::y(), 0.0, 1.0, 1e-5, 200).expect("hit");
        assert!((origin.y + t + 0.03).abs() < 1e-3, "hit the foot at y=-h/2, got {}", origin.y + t);
        let n = bowl.normal(&(origin + Vec3::y() * t));
        assert!(n.y < -0.9, "normal points down, got {n:?}");
    }
}
