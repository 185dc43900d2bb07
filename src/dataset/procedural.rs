//! The procedural catalogue: as many objects as asked, each drawn from
//! physical parameters (shape family and dimensions, material and its
//! constants, colour and finish, relief), so that what an object looks, feels
//! and sounds like follows from those parameters alone.
//!
//! Object `i` of object seed `S` is drawn from its own generator keyed by
//! `(S, i)`, so a larger catalogue extends a smaller one and another seed gives
//! an independent catalogue (novel objects for a model trained on seed 0).
//!
//! About half of the objects are drawn as a *sibling* of the nearest earlier
//! independently drawn object: a copy that differs in one thing only, so that
//! no single modality identifies everything:
//! - `material`: same shape, colour and finish, another material of the same
//!   optical class (told apart by sound and touch);
//! - `colour`: same material, shape and finish, another colour (told apart by sight);
//! - `size` / `wall`: the same look scaled, or with another wall thickness
//!   (told apart by sound).

use super::catalogue::Object;
use super::material::{Material, Physical};
use super::rng::{hash_str, Rng};
use super::shape::{build, Shape, Vec3};
use super::surface::{Finish, Relief, ReliefKind, SurfaceSeeds, SHARED_TEXTURE_SEED};
use serde::Serialize;

/// Version of the procedural catalogue's drawing rules, recorded in manifests.
pub const PROCEDURAL_VERSION: &str = "1.0.0";
/// The same rules plus the material coupling (`material_look`), recorded when it is on.
pub const COUPLED_VERSION: &str = "1.1.0";
/// The coupled rules plus a sibling share other than one half or graded looks
/// (`Rules`), recorded when either is on.
pub const GRADED_VERSION: &str = "1.2.0";
/// The graded rules with the dimensions graded too (`Rules::graded_size`).
pub const GRADED_SIZE_VERSION: &str = "1.3.0";

/// The catalogue's drawing rules beyond the object seed; `Rules::default()`
/// is catalogue 1.0.0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rules {
    /// Percent of independently drawn objects whose colour, finish and relief
    /// follow their material (`material_look`).
    pub coupling_pct: u8,
    /// Percent chance that an object (other than the first) is a sibling of an
    /// earlier one.
    pub sibling_pct: u8,
    /// A coupled object's look, feel and sound inside its material's ranges all
    /// follow one drawn grade, and its wall follows its size (`graded`), so that
    /// what tells two objects of one material apart is seen, felt and heard.
    pub graded: bool,
    /// Under graded rules, the radius, height and the kind's proportion follow
    /// the grade too (inside the kind's ranges), so inside one material and
    /// kind the grade is all that tells objects apart.
    pub graded_size: bool,
}

impl Default for Rules {
    fn default() -> Self {
        Rules { coupling_pct: 0, sibling_pct: 50, graded: false, graded_size: false }
    }
}

impl Rules {
    /// The version of the drawing rules these select.
    pub fn version(&self) -> &'static str {
        if self.graded_size {
            GRADED_SIZE_VERSION
        } else if self.graded || self.sibling_pct != 50 {
            GRADED_VERSION
        } else if self.coupling_pct > 0 {
            COUPLED_VERSION
        } else {
            PROCEDURAL_VERSION
        }
    }
}
const ROLE_STREAM: u64 = 0x401e;
const BASE_STREAM: u64 = 0xba5e;
const SIBLING_STREAM: u64 = 0x5151;
const COUPLING_STREAM: u64 = 0xc0de;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Cup,
    Mug,
    Pot,
    Can,
    Bowl,
    Plate,
    Pan,
    Bottle,
    Vase,
    Box,
}

impl Kind {
    pub const ALL: [Kind; 10] = [Kind::Cup, Kind::Mug, Kind::Pot, Kind::Can, Kind::Bowl, Kind::Plate, Kind::Pan, Kind::Bottle, Kind::Vase, Kind::Box];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Cup => "cup",
            Kind::Mug => "mug",
            Kind::Pot => "pot",
            Kind::Can => "can",
            Kind::Bowl => "bowl",
            Kind::Plate => "plate",
            Kind::Pan => "pan",
            Kind::Bottle => "bottle",
            Kind::Vase => "vase",
            Kind::Box => "box",
        }
    }

    /// Plausible ranges (m) of the main radius (half width for boxes), the
    /// height and the wall, and of the family's extra proportion.
    fn ranges(self) -> [(f32, f32); 4] {
        match self {
            Kind::Cup => [(0.026, 0.04), (0.08, 0.13), (0.002, 0.005), (1.0, 1.3)],
            Kind::Mug => [(0.035, 0.046), (0.08, 0.11), (0.003, 0.006), (1.0, 1.08)],
            Kind::Pot => [(0.07, 0.1), (0.08, 0.14), (0.003, 0.007), (1.0, 1.06)],
            Kind::Can => [(0.025, 0.045), (0.08, 0.16), (0.001, 0.0025), (1.0, 1.0)],
            Kind::Bowl => [(0.06, 0.1), (0.04, 0.08), (0.003, 0.008), (1.0, 1.0)],
            Kind::Plate => [(0.09, 0.14), (0.015, 0.03), (0.004, 0.009), (1.0, 1.0)],
            // Extra: handle length (m).
            Kind::Pan => [(0.08, 0.12), (0.03, 0.055), (0.002, 0.006), (0.1, 0.16)],
            // Extra: neck radius / body radius.
            Kind::Bottle => [(0.028, 0.045), (0.18, 0.3), (0.002, 0.005), (0.3, 0.45)],
            Kind::Vase => [(0.045, 0.075), (0.15, 0.25), (0.004, 0.008), (1.0, 1.0)],
            // Extra: depth / width.
            Kind::Box => [(0.05, 0.1), (0.06, 0.11), (0.003, 0.01), (0.6, 0.9)],
        }
    }

    /// Materials such an object is plausibly made of.
    fn materials(self) -> &'static [Material] {
        use Material::*;
        match self {
            Kind::Pot | Kind::Pan => &[Ceramic, Glass, Iron, Steel],
            Kind::Can => &[Steel, Iron, Plastic],
            _ => &Material::ALL,
        }
    }
}

/// Shape dimensions (m); `extra` is the family's own proportion (see `Kind::ranges`).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Dimensions {
    pub radius_m: f32,
    pub height_m: f32,
    pub wall_m: f32,
    pub extra: f32,
}

/// How a sibling differs from the object it copies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Varies {
    Material,
    Colour,
    Size,
    Wall,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct Sibling {
    /// Catalogue index of the object this one copies.
    pub of: usize,
    pub varies: Varies,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct ReliefSpec {
    pub kind: ReliefKind,
    pub amplitude_m: f32,
    pub pitch_m: f32,
    pub angle_rad: f32,
}

/// Every drawn parameter of one procedural object (recorded in the manifest).
#[derive(Clone, Debug, Serialize)]
pub struct ObjectSpec {
    pub object_seed: u64,
    pub index: usize,
    pub kind: Kind,
    pub dimensions: Dimensions,
    pub material: Material,
    pub physical: Physical,
    pub colour_linear_rgb: [f32; 3],
    pub finish: Finish,
    pub relief: ReliefSpec,
    pub sibling: Option<Sibling>,
}

impl ObjectSpec {
    pub fn shape(&self) -> Shape {
        let Dimensions { radius_m: r, height_m: h, wall_m: w, extra } = self.dimensions;
        match self.kind {
            Kind::Cup | Kind::Pot => build::vessel(r, r * extra, h, w, false),
            Kind::Mug => build::vessel(r, r * extra, h, w, true),
            Kind::Can => build::can(r, h, w),
            Kind::Bowl => build::bowl(r, h, w),
            Kind::Plate => build::plate(r, h, w),
            Kind::Pan => build::pan(r, h, w, extra),
            Kind::Bottle => build::bottle(r, r * extra, h, w, 0.55),
            Kind::Vase => build::vase(r, h, w),
            Kind::Box => build::boxed(Vec3::new(r, h / 2.0, r * extra), (0.12 * h).min(0.01), w),
        }
    }

    /// A stable id from the seed, the index and a digest of the parameters.
    pub fn id(&self) -> String {
        let d = &self.dimensions;
        let p = &self.physical;
        let canonical = format!(
            "{}|{}|{:?}|{:.6}|{:.6}|{:.6}|{:.6}|{:?}|{:.3}|{:.4e}|{:.4}|{:.4e}|{:?}|{:?}|{:?}|{:.3e}|{:.3e}|{:.4}",
            self.object_seed,
            self.index,
            self.kind,
            d.radius_m,
            d.height_m,
            d.wall_m,
            d.extra,
            self.material,
            p.density_kg_m3,
            p.youngs_modulus_pa,
            p.rayleigh_alpha,
            p.rayleigh_beta,
            self.colour_linear_rgb,
            self.finish,
            self.relief.kind,
            self.relief.amplitude_m,
            self.relief.pitch_m,
            self.relief.angle_rad
        );
        format!(
            "s{}_{:04}_{}_{}_{:06x}",
            self.object_seed,
            self.index,
            self.material.name(),
            self.kind.name(),
            hash_str(&canonical) & 0xff_ffff
        )
    }
}

/// Object `index` of the catalogue of `object_seed`.
pub fn object(object_seed: u64, index: usize) -> Object {
    from_spec(spec(object_seed, index))
}

/// Object `index` of the catalogue of `object_seed` under `rules`.
pub fn object_with(object_seed: u64, index: usize, rules: &Rules) -> Object {
    from_spec(spec_with(object_seed, index, rules))
}

/// The object these parameters describe (its label is its index).
pub fn from_spec(spec: ObjectSpec) -> Object {
    let index = spec.index;
    let shape = spec.shape();
    let relief = Relief {
        kind: spec.relief.kind,
        amplitude_m: spec.relief.amplitude_m,
        pitch_m: spec.relief.pitch_m,
        angle_rad: spec.relief.angle_rad,
        radius_m: shape.radius,
    };
    Object {
        id: spec.id(),
        label: index,
        material: spec.material,
        physical: spec.physical,
        look: spec.finish.look(spec.material),
        colour: spec.colour_linear_rgb,
        shape_name: spec.kind.name(),
        relief,
        seeds: SurfaceSeeds { texture: SHARED_TEXTURE_SEED, modes: None },
        shape,
        spec: Some(spec),
    }
}

fn is_sibling(object_seed: u64, index: usize, sibling_pct: u8) -> bool {
    index > 0 && Rng::keyed(&[object_seed, index as u64, ROLE_STREAM]).unit() < sibling_pct as f32 / 100.0
}

/// The drawn parameters of object `index`.
pub fn spec(object_seed: u64, index: usize) -> ObjectSpec {
    spec_with(object_seed, index, &Rules::default())
}

/// The drawn parameters of object `index` under `rules`. A sibling copies its
/// (coupled) original, then varies.
pub fn spec_with(object_seed: u64, index: usize, rules: &Rules) -> ObjectSpec {
    if !is_sibling(object_seed, index, rules.sibling_pct) {
        return coupled(independent(object_seed, index), rules);
    }
    // Object 0 is always independent, so the search ends.
    let of = (0..index).rev().find(|&j| !is_sibling(object_seed, j, rules.sibling_pct)).unwrap_or(0);
    let mut rng = Rng::keyed(&[object_seed, index as u64, SIBLING_STREAM]);
    let mut s = coupled(independent(object_seed, of), rules);
    s.index = index;
    let varies = match rng.next_u64() % 4 {
        0 => Varies::Material,
        1 => Varies::Colour,
        2 => Varies::Size,
        _ => Varies::Wall,
    };
    let varies = match varies {
        Varies::Material => match other_material(&s, &mut rng) {
            Some(m) => {
                s.material = m;
                s.physical = draw_physical(m, &mut rng);
                Varies::Material
            }
            None => {
                s.colour_linear_rgb = other_colour(s.colour_linear_rgb, &mut rng);
                Varies::Colour
            }
        },
        Varies::Colour => {
            s.colour_linear_rgb = other_colour(s.colour_linear_rgb, &mut rng);
            Varies::Colour
        }
        Varies::Size => {
            let f = away_from_one(&mut rng, 0.16, 0.32);
            let d = &mut s.dimensions;
            d.radius_m *= f;
            d.height_m *= f;
            if s.kind == Kind::Pan {
                d.extra *= f;
            }
            Varies::Size
        }
        Varies::Wall => {
            let d = &mut s.dimensions;
            d.wall_m = (d.wall_m * away_from_one(&mut rng, 0.35, 0.7)).min(0.2 * d.radius_m.min(d.height_m));
            Varies::Wall
        }
    };
    s.sibling = Some(Sibling { of, varies });
    s
}

/// A factor in [1 - hi, 1 - lo] or [1 + lo, 1 + hi], either side equally likely.
fn away_from_one(rng: &mut Rng, lo: f32, hi: f32) -> f32 {
    let delta = rng.range(lo, hi);
    if rng.unit() < 0.5 {
        1.0 - delta.min(0.6)
    } else {
        1.0 + delta
    }
}

fn independent(object_seed: u64, index: usize) -> ObjectSpec {
    let mut rng = Rng::keyed(&[object_seed, index as u64, BASE_STREAM]);
    let kind = Kind::ALL[(rng.next_u64() % Kind::ALL.len() as u64) as usize];
    let [r, h, w, e] = kind.ranges();
    let radius_m = rng.range(r.0, r.1);
    let height_m = rng.range(h.0, h.1);
    let dimensions = Dimensions { radius_m, height_m, wall_m: rng.range(w.0, w.1).min(0.2 * radius_m.min(height_m)), extra: rng.range(e.0, e.1) };
    let choices = kind.materials();
    let material = choices[(rng.next_u64() % choices.len() as u64) as usize];
    let physical = draw_physical(material, &mut rng);
    let colour_linear_rgb = hsv(rng.unit(), rng.range(0.05, 0.75), rng.range(0.15, 0.85));
    let finish = Finish::ALL[(rng.next_u64() % 4) as usize];
    let relief = ReliefSpec {
        kind: ReliefKind::ALL[(rng.next_u64() % 4) as usize],
        amplitude_m: rng.range(20e-6, 70e-6),
        pitch_m: rng.range(0.6e-3, 2.4e-3),
        angle_rad: rng.range(0.0, std::f32::consts::PI),
    };
    ObjectSpec { object_seed, index, kind, dimensions, material, physical, colour_linear_rgb, finish, relief, sibling: None }
}

/// With probability `coupling_pct` / 100 (its own stream, so every other draw
/// stays as at 0), an independent object's colour, finish and relief are
/// redrawn from its material's (`material_look`), or, under graded rules,
/// set by one grade together with its constants and wall (`graded`).
fn coupled(mut s: ObjectSpec, rules: &Rules) -> ObjectSpec {
    if rules.coupling_pct == 0 {
        return s;
    }
    let mut rng = Rng::keyed(&[s.object_seed, s.index as u64, COUPLING_STREAM]);
    if rng.unit() < rules.coupling_pct as f32 / 100.0 {
        if rules.graded {
            return graded(s, rng.unit(), rules.graded_size);
        }
        let (colour, finish, relief) = material_look(s.material, &mut rng);
        s.colour_linear_rgb = colour;
        s.finish = finish;
        s.relief = relief;
    }
    s
}

/// The graded object: inside its material's ranges (`material_look_ranges`,
/// `draw_physical`), colour, relief and elastic and damping constants all
/// follow the grade `g` in [0, 1] (as a wood species or an alloy sets how a
/// thing looks, feels and rings together), and the wall follows the radius
/// across its family's ranges, so thickness is not heard apart from size.
/// With `graded_size`, the radius, height and the kind's proportion follow
/// `g` across the kind's ranges first (catalogue 1.3.0).
fn graded(mut s: ObjectSpec, g: f32, graded_size: bool) -> ObjectSpec {
    let lerp = |(lo, hi): (f32, f32), t: f32| lo + (hi - lo) * t;
    let log_lerp = |(lo, hi): (f32, f32), t: f32| (lo.ln() + (hi.ln() - lo.ln()) * t).exp();
    let look = material_look_ranges(s.material);
    // hue and saturation rise with the grade and brightness falls, so every
    // visible channel carries it (grey metals show it in brightness only)
    s.colour_linear_rgb = hsv(lerp(look.hue, g), lerp(look.saturation, g), lerp(look.value, 1.0 - g));
    s.finish = look.finish;
    s.relief = ReliefSpec { kind: look.relief, amplitude_m: lerp(look.amplitude_m, g), pitch_m: lerp(look.pitch_m, g), angle_rad: g * std::f32::consts::PI };
    let table = s.material.physical();
    s.physical = Physical {
        density_kg_m3: table.density_kg_m3 * lerp(DENSITY_SPREAD, g),
        youngs_modulus_pa: table.youngs_modulus_pa * log_lerp(STIFFNESS_SPREAD, g),
        poisson_ratio: table.poisson_ratio,
        rayleigh_alpha: table.rayleigh_alpha * log_lerp(DAMPING_SPREAD, g),
        rayleigh_beta: table.rayleigh_beta * log_lerp(DAMPING_SPREAD, g),
    };
    let [r, h, w, e] = s.kind.ranges();
    let d = &mut s.dimensions;
    if graded_size {
        d.radius_m = lerp(r, g);
        d.height_m = lerp(h, g);
        d.extra = lerp(e, g);
    }
    let size = ((d.radius_m - r.0) / (r.1 - r.0)).clamp(0.0, 1.0);
    d.wall_m = lerp(w, size).min(0.2 * d.radius_m.min(d.height_m));
    s
}

/// What objects of a material usually look and feel like, so that sight and
/// touch carry the material that sound carries: colour ranges (HSV), the
/// finish, and the relief kind with its depth and pitch ranges.
/// Ceramic: pale, glazed, smooth. Glass: pale, glazed, smooth. Wood: brown,
/// matte, fine ribs (grain). Plastic: saturated, matte, dimples. Iron: dark
/// grey, matte, coarse dimples (cast). Polycarbonate: bluish, glazed, ribs.
/// Steel: light grey, brushed, knurling.
pub fn material_look(material: Material, rng: &mut Rng) -> ([f32; 3], Finish, ReliefSpec) {
    let l = material_look_ranges(material);
    let colour = hsv(rng.range(l.hue.0, l.hue.1), rng.range(l.saturation.0, l.saturation.1), rng.range(l.value.0, l.value.1));
    let relief = ReliefSpec {
        kind: l.relief,
        amplitude_m: rng.range(l.amplitude_m.0, l.amplitude_m.1),
        pitch_m: rng.range(l.pitch_m.0, l.pitch_m.1),
        angle_rad: rng.range(0.0, std::f32::consts::PI),
    };
    (colour, l.finish, relief)
}

/// A material's look and feel ranges (HSV colour, finish, relief kind, depth
/// and pitch), which `material_look` draws from and `graded` walks along.
struct LookRanges {
    hue: (f32, f32),
    saturation: (f32, f32),
    value: (f32, f32),
    finish: Finish,
    relief: ReliefKind,
    amplitude_m: (f32, f32),
    pitch_m: (f32, f32),
}

fn material_look_ranges(material: Material) -> LookRanges {
    use Material::*;
    // (hue range, saturation range, value range, finish, relief, amplitude range m, pitch range m)
    let (hue, saturation, value, finish, relief, amplitude_m, pitch_m) = match material {
        Ceramic => ((0.0, 1.0), (0.03, 0.2), (0.72, 0.85), Finish::Glazed, ReliefKind::Smooth, (20e-6, 40e-6), (1.6e-3, 2.4e-3)),
        Glass => ((0.0, 1.0), (0.05, 0.3), (0.6, 0.8), Finish::Glazed, ReliefKind::Smooth, (20e-6, 30e-6), (1.6e-3, 2.4e-3)),
        Wood => ((0.05, 0.1), (0.45, 0.75), (0.25, 0.6), Finish::Matte, ReliefKind::Ribs, (30e-6, 55e-6), (0.6e-3, 1.0e-3)),
        Plastic => ((0.0, 1.0), (0.6, 0.75), (0.5, 0.85), Finish::Matte, ReliefKind::Dimples, (20e-6, 40e-6), (0.6e-3, 1.2e-3)),
        Iron => ((0.0, 1.0), (0.0, 0.08), (0.15, 0.35), Finish::Matte, ReliefKind::Dimples, (50e-6, 70e-6), (1.6e-3, 2.4e-3)),
        Polycarbonate => ((0.5, 0.65), (0.1, 0.4), (0.6, 0.85), Finish::Glazed, ReliefKind::Ribs, (20e-6, 40e-6), (1.6e-3, 2.4e-3)),
        Steel => ((0.0, 1.0), (0.0, 0.06), (0.55, 0.8), Finish::Brushed, ReliefKind::Knurl, (20e-6, 45e-6), (0.6e-3, 1.2e-3)),
    };
    LookRanges { hue, saturation, value, finish, relief, amplitude_m, pitch_m }
}

/// How far an object's constants stray from its material's table (factors):
/// density, Young's modulus, and both Rayleigh terms.
const DENSITY_SPREAD: (f32, f32) = (0.92, 1.08);
const STIFFNESS_SPREAD: (f32, f32) = (0.75, 1.33);
const DAMPING_SPREAD: (f32, f32) = (0.7, 1.4);

/// The material's constants varied inside physical ranges: density +-8%,
/// Young's modulus and both Rayleigh terms log-uniform over about x0.75-1.33 and x0.7-1.4.
fn draw_physical(material: Material, rng: &mut Rng) -> Physical {
    let table = material.physical();
    let log_uniform = |rng: &mut Rng, (lo, hi): (f32, f32)| rng.range(lo.ln(), hi.ln()).exp();
    Physical {
        density_kg_m3: table.density_kg_m3 * rng.range(DENSITY_SPREAD.0, DENSITY_SPREAD.1),
        youngs_modulus_pa: table.youngs_modulus_pa * log_uniform(rng, STIFFNESS_SPREAD),
        poisson_ratio: table.poisson_ratio,
        rayleigh_alpha: table.rayleigh_alpha * log_uniform(rng, DAMPING_SPREAD),
        rayleigh_beta: table.rayleigh_beta * log_uniform(rng, DAMPING_SPREAD),
    }
}

/// Which materials look alike under a finish: paint hides everything;
/// otherwise the transparent ones, wood, and the other opaque ones.
fn optical_class(material: Material, finish: Finish) -> u8 {
    match (finish, material) {
        (Finish::Painted, _) => 0,
        (_, Material::Glass | Material::Polycarbonate) => 1,
        (_, Material::Wood) => 2,
        _ => 3,
    }
}

fn other_material(s: &ObjectSpec, rng: &mut Rng) -> Option<Material> {
    let class = optical_class(s.material, s.finish);
    let options: Vec<Material> =
        s.kind.materials().iter().copied().filter(|&m| m != s.material && optical_class(m, s.finish) == class).collect();
    (!options.is_empty()).then(|| options[(rng.next_u64() % options.len() as u64) as usize])
}

/// A clearly different colour: the hue turned by 70-290 degrees, with enough
/// saturation for the turn to show, at the same brightness.
fn other_colour(rgb: [f32; 3], rng: &mut Rng) -> [f32; 3] {
    let (h, s, v) = to_hsv(rgb);
    hsv((h + rng.range(0.2, 0.8)).fract(), s.max(rng.range(0.4, 0.7)), v)
}

fn hsv(h: f32, s: f32, v: f32) -> [f32; 3] {
    let k = |n: f32| {
        let k = (n + h * 6.0) % 6.0;
        v - v * s * k.min(4.0 - k).clamp(0.0, 1.0)
    };
    [k(5.0), k(3.0), k(1.0)]
}

fn to_hsv([r, g, b]: [f32; 3]) -> (f32, f32, f32) {
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        ((g - b) / d).rem_euclid(6.0) / 6.0
    } else if max == g {
        ((b - r) / d + 2.0) / 6.0
    } else {
        ((r - g) / d + 4.0) / 6.0
    };
    (h, if max > 0.0 { d / max } else { 0.0 }, max)
}

/// How many objects are drawn independently and how many copy an earlier
/// one, by what they vary, from each object's `sibling` (`None`: independent).
pub fn group_counts(siblings: impl IntoIterator<Item = Option<Sibling>>) -> Vec<(&'static str, usize)> {
    let mut counts = [("independent", 0), ("material", 0), ("colour", 0), ("size", 0), ("wall", 0)];
    for sibling in siblings {
        let k = match sibling.map(|s| s.varies) {
            None => 0,
            Some(Varies::Material) => 1,
            Some(Varies::Colour) => 2,
            Some(Varies::Size) => 3,
            Some(Varies::Wall) => 4,
        };
        counts[k].1 += 1;
    }
    counts.to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::catalogue::RuleArgs;
    use crate::dataset::Catalogue;
    use std::collections::HashSet;

    /// Object `index` under `coupling_pct` percent of material coupling, the other rules 1.0.0's.
    fn spec_coupled(object_seed: u64, index: usize, coupling_pct: u8) -> ObjectSpec {
        spec_with(object_seed, index, &Rules { coupling_pct, ..Rules::default() })
    }

    #[test]
    fn coupling_redraws_only_the_look_of_independent_objects_and_follows_the_material() {
        let mut rng = Rng::keyed(&[0]);
        let look = |m: Material, rng: &mut Rng| {
            let (c, f, r) = material_look(m, rng);
            (to_hsv(c), f, r.kind)
        };
        for i in 0..200 {
            let (plain, full, half) = (spec(0, i), spec_coupled(0, i, 100), spec_coupled(0, i, 50));
            assert_eq!(spec_coupled(0, i, 0).id(), plain.id(), "coupling 0 is catalogue 1.0.0");
            for s in [&full, &half] {
                // everything but the look is drawn as at 0 (a material sibling picks its
                // material by the optical class of its original's coupled finish)
                assert_eq!((s.kind, s.dimensions.radius_m), (plain.kind, plain.dimensions.radius_m));
                assert_eq!(s.sibling.map(|x| x.of), plain.sibling.map(|x| x.of));
                if s.sibling.is_none() {
                    assert_eq!((s.material, s.physical.density_kg_m3), (plain.material, plain.physical.density_kg_m3));
                }
            }
            if full.sibling.is_none() {
                let (_, f, k) = look(full.material, &mut rng);
                assert_eq!((full.finish, full.relief.kind), (f, k), "object {i}: the material's finish and relief");
                let (_, sat, val) = to_hsv(full.colour_linear_rgb);
                match full.material {
                    Material::Iron | Material::Steel => assert!(sat <= 0.081, "object {i}: metals are grey"),
                    Material::Ceramic => assert!(sat <= 0.201 && val >= 0.719, "object {i}: ceramic is pale"),
                    _ => {}
                }
            }
        }
        let coupled = (0..400).filter(|&i| spec(0, i).sibling.is_none()).filter(|&i| spec_coupled(0, i, 50).id() != spec(0, i).id()).count();
        let independent = (0..400).filter(|&i| spec(0, i).sibling.is_none()).count();
        assert!((coupled as f32 / independent as f32 - 0.5).abs() < 0.1, "{coupled} of {independent} redrawn at 50%");
        let args = |coupling, siblings, graded| RuleArgs { coupling, siblings, graded, ..RuleArgs::default() };
        assert!(Catalogue::parse_with("procedural", Some(0), &args(1.5, 0.5, false)).is_err());
        assert!(Catalogue::parse_with("paper", None, &args(0.5, 0.5, false)).is_err());
        assert_eq!(
            Catalogue::parse_with("procedural", None, &args(0.8, 0.5, false)).unwrap(),
            Catalogue::Procedural { object_seed: 0, rules: Rules { coupling_pct: 80, ..Rules::default() } }
        );
    }

    #[test]
    fn graded_objects_follow_one_grade_in_every_sense_and_siblings_follow_their_share() {
        let rules = Rules { coupling_pct: 100, sibling_pct: 0, graded: true, graded_size: false };
        assert_eq!(rules.version(), GRADED_VERSION);
        assert_eq!(Rules { coupling_pct: 100, ..Rules::default() }.version(), COUPLED_VERSION);
        // only the look, the constants and the wall change: kind, material and size are catalogue 1.0.0's
        let mut by_material: std::collections::HashMap<Material, Vec<ObjectSpec>> = Default::default();
        for i in 0..300 {
            let (s, plain) = (spec_with(0, i, &rules), spec_with(0, i, &Rules { sibling_pct: 0, ..Rules::default() }));
            assert!(s.sibling.is_none(), "no siblings at share 0");
            assert_eq!((s.kind, s.material, s.dimensions.radius_m, s.dimensions.height_m), (plain.kind, plain.material, plain.dimensions.radius_m, plain.dimensions.height_m));
            by_material.entry(s.material).or_default().push(s);
        }
        for (material, specs) in &by_material {
            // inside a material, the relief depth orders the objects as the stiffness,
            // the damping and the rib angle do: one grade drives what is felt and heard
            let mut sorted = specs.clone();
            sorted.sort_by(|a, b| a.relief.amplitude_m.total_cmp(&b.relief.amplitude_m));
            for w in sorted.windows(2) {
                assert!(w[0].physical.youngs_modulus_pa <= w[1].physical.youngs_modulus_pa, "{material:?}");
                assert!(w[0].physical.rayleigh_alpha <= w[1].physical.rayleigh_alpha && w[0].relief.angle_rad <= w[1].relief.angle_rad);
                // and what is seen: brightness falls with the grade
                assert!(to_hsv(w[0].colour_linear_rgb).2 >= to_hsv(w[1].colour_linear_rgb).2 - 1e-5, "{material:?}");
            }
            for s in specs {
                let [r, _, w, _] = s.kind.ranges();
                let expected = w.0 + (w.1 - w.0) * ((s.dimensions.radius_m - r.0) / (r.1 - r.0));
                assert!((s.dimensions.wall_m - expected.min(0.2 * s.dimensions.radius_m.min(s.dimensions.height_m))).abs() < 1e-7, "the wall follows the size");
            }
        }
        let siblings = |pct| (0..400).filter(|&i| spec_with(0, i, &Rules { sibling_pct: pct, ..Rules::default() }).sibling.is_some()).count();
        assert_eq!(siblings(50), (0..400).filter(|&i| spec(0, i).sibling.is_some()).count(), "one half is catalogue 1.0.0");
        assert!((siblings(20) as f32 / 400.0 - 0.2).abs() < 0.05 && siblings(100) == 399);
        assert!(matches!(
            Catalogue::parse_with("procedural", None, &RuleArgs { coupling: 0.0, siblings: 0.5, graded: true, graded_size: false }),
            Err(crate::dataset::catalogue::CatalogueError::GradedWithoutCoupling)
        ));
        assert!(Catalogue::parse_with("procedural", None, &RuleArgs { coupling: 1.0, siblings: 1.2, graded: false, graded_size: false }).is_err());
    }

    #[test]
    fn graded_sizes_follow_the_grade_and_leave_every_other_draw_alone() {
        let looks = Rules { coupling_pct: 100, sibling_pct: 0, graded: true, graded_size: false };
        let rules = Rules { graded_size: true, ..looks };
        assert_eq!((rules.version(), looks.version()), (GRADED_SIZE_VERSION, GRADED_VERSION));
        let mut by_cell: std::collections::HashMap<(&str, Material), Vec<ObjectSpec>> = Default::default();
        for i in 0..400 {
            let (s, look) = (spec_with(0, i, &rules), spec_with(0, i, &looks));
            // kind, material, colour, relief and constants are the graded catalogue's
            assert_eq!((s.kind, s.material, s.colour_linear_rgb), (look.kind, look.material, look.colour_linear_rgb));
            assert_eq!(format!("{:?}{:?}", s.relief, s.physical), format!("{:?}{:?}", look.relief, look.physical));
            let [r, h, _, e] = s.kind.ranges();
            let d = &s.dimensions;
            for (v, (lo, hi)) in [(d.radius_m, r), (d.height_m, h), (d.extra, e)] {
                assert!(v >= lo - 1e-6 && v <= hi + 1e-6, "object {i}: {v} outside {lo}-{hi}");
            }
            by_cell.entry((s.kind.name(), s.material)).or_default().push(s);
        }
        let mut ordered = 0;
        for specs in by_cell.values_mut() {
            // inside a material and kind, the size orders the objects as the stiffness and the colour do
            specs.sort_by(|a, b| a.physical.youngs_modulus_pa.total_cmp(&b.physical.youngs_modulus_pa));
            for w in specs.windows(2) {
                let (a, b) = (&w[0].dimensions, &w[1].dimensions);
                assert!(a.radius_m <= b.radius_m && a.height_m <= b.height_m && a.wall_m <= b.wall_m + 1e-7, "{:?}", w[0].kind);
                ordered += 1;
            }
        }
        assert!(ordered > 100, "{ordered} ordered pairs: the catalogue has cells with several objects");
        assert!(matches!(
            Catalogue::parse_with("procedural", None, &RuleArgs { coupling: 1.0, siblings: 0.0, graded: false, graded_size: true }),
            Err(crate::dataset::catalogue::CatalogueError::GradedSizeWithoutGraded)
        ));
    }

    #[test]
    fn object_i_does_not_depend_on_the_catalogue_size_and_seeds_are_independent() {
        let a: Vec<String> = (0..10).map(|i| spec(0, i).id()).collect();
        let b: Vec<String> = (0..50).map(|i| spec(0, i).id()).collect();
        assert_eq!(a[..], b[..10]);
        let other: HashSet<String> = (0..50).map(|i| spec(1, i).id()).collect();
        assert!(b.iter().all(|id| !other.contains(id)));
        assert_eq!(b.iter().collect::<HashSet<_>>().len(), 50, "ids are unique");
        assert!(b.iter().all(|id| id.starts_with("s0_")));
    }

    #[test]
    fn siblings_differ_from_their_original_in_exactly_what_they_vary() {
        let mut seen = HashSet::new();
        for i in 0..300 {
            let s = spec(0, i);
            let Some(sib) = s.sibling else { continue };
            let o = spec(0, sib.of);
            assert!(o.sibling.is_none() && sib.of < i);
            seen.insert(sib.varies);
            assert_eq!(s.kind, o.kind);
            let same_look = s.colour_linear_rgb == o.colour_linear_rgb && s.finish == o.finish;
            let same_dims = s.dimensions.radius_m == o.dimensions.radius_m && s.dimensions.wall_m == o.dimensions.wall_m;
            match sib.varies {
                Varies::Material => {
                    assert!(same_look && same_dims && s.material != o.material);
                    assert_eq!(optical_class(s.material, s.finish), optical_class(o.material, o.finish));
                }
                Varies::Colour => assert!(!same_look && same_dims && s.material == o.material),
                Varies::Size => assert!(same_look && s.material == o.material && s.dimensions.radius_m != o.dimensions.radius_m),
                Varies::Wall => assert!(same_look && s.material == o.material && s.dimensions.wall_m != o.dimensions.wall_m),
            }
        }
        assert_eq!(seen.len(), 4, "every kind of sibling occurs in 300 objects");
        let shares = group_counts((0..300).map(|i| spec(0, i).sibling));
        assert!(shares[0].1 > 100 && shares[0].1 < 200, "{shares:?}");
    }

    #[test]
    fn drawn_parameters_stay_in_their_ranges() {
        for i in 0..200 {
            let s = spec(2, i);
            let [r, h, ..] = s.kind.ranges();
            assert!(s.dimensions.radius_m >= r.0 * 0.39 && s.dimensions.radius_m <= r.1 * 1.33);
            assert!(s.dimensions.height_m >= h.0 * 0.39 && s.dimensions.height_m <= h.1 * 1.33);
            assert!(s.dimensions.wall_m > 0.0 && s.dimensions.wall_m <= 0.2 * s.dimensions.radius_m.min(s.dimensions.height_m) + 1e-9);
            assert!(s.kind.materials().contains(&s.material));
            let t = s.material.physical();
            assert!((s.physical.density_kg_m3 / t.density_kg_m3 - 1.0).abs() <= 0.081);
            assert!(s.colour_linear_rgb.iter().all(|c| (0.0..=1.0).contains(c)));
            let shape = s.shape();
            assert!(shape.bound_radius > 0.0 && shape.bound_radius < 0.5, "{}", s.id());
        }
    }

    #[test]
    fn hsv_round_trips() {
        for &(h, s, v) in &[(0.1f32, 0.5f32, 0.7f32), (0.55, 0.2, 0.3), (0.9, 0.7, 0.85)] {
            let (h2, s2, v2) = to_hsv(hsv(h, s, v));
            assert!((h - h2).abs() < 1e-4 && (s - s2).abs() < 1e-4 && (v - v2).abs() < 1e-4, "{h} {s} {v} -> {h2} {s2} {v2}");
        }
    }
}
