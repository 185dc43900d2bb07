//! Which objects a dataset holds: the paper catalogue of twenty hand-written
//! objects (the default, whose output is byte-identical to generator 1.1.0),
//! or a procedural catalogue of as many objects as asked, drawn from an
//! object seed (`procedural`).
//!
//! An `Object` carries everything the renderers need: geometry, the material
//! and its own physical constants, how it looks (finish, colour) and what it
//! feels like (relief, micro-texture). The renderers read only these fields.

use super::material::{Appearance, Material, Physical};
use super::procedural::{self, ObjectSpec};
use super::rng::{hash_str, Rng};
use super::shape::{build, Shape, Vec3};
use super::surface::{Relief, SurfaceSeeds};

/// Largest procedural catalogue `--objects` accepts: ids carry a four-digit index.
pub const MAX_PROCEDURAL_OBJECTS: usize = 10_000;

#[derive(Clone, Debug)]
pub struct Object {
    pub id: String,
    /// Position in the catalogue: the class label used for training.
    pub label: usize,
    pub material: Material,
    /// This object's elastic and damping constants: the material's table values
    /// for the paper catalogue, varied inside physical ranges for procedural objects.
    pub physical: Physical,
    /// How the surface looks under the camera and what micro-texture the gel feels.
    pub look: Appearance,
    pub shape: Shape,
    /// Base albedo (linear RGB).
    pub colour: [f32; 3],
    /// Human-readable name of the shape.
    pub shape_name: &'static str,
    /// Fingertip-scale surface relief (ribs, knurling, dimples).
    pub relief: Relief,
    /// Seeds of the object-fixed noise fields and modal detuning.
    pub seeds: SurfaceSeeds,
    /// Every drawn parameter of a procedural object (`None` for the paper catalogue).
    pub spec: Option<ObjectSpec>,
}

impl Object {
    /// Largest extent of the object (m).
    pub fn size_m(&self) -> f32 {
        self.shape.bound_radius * 2.0
    }

    /// An object of the paper catalogue's kind: the material's own constants and
    /// look, and a relief, texture and detuning keyed by the id (as generator 1.1.0).
    pub fn keyed(id: &str, label: usize, shape_name: &'static str, material: Material, shape: Shape, colour: [f32; 3]) -> Object {
        let key = hash_str(id);
        let mut rng = Rng::keyed(&[key, 0x7e11ef]);
        let relief = Relief::ribs(rng.range(20e-6, 70e-6), rng.range(0.6e-3, 2.4e-3), rng.range(0.0, std::f32::consts::PI), shape.radius);
        Object {
            id: id.to_string(),
            label,
            material,
            physical: material.physical(),
            look: material.appearance(),
            shape,
            colour,
            shape_name,
            relief,
            seeds: SurfaceSeeds { texture: key, modes: Some(key) },
            spec: None,
        }
    }
}

/// Which catalogue a dataset draws its objects from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Catalogue {
    /// The twenty hand-written objects below.
    Paper,
    /// Objects drawn from physical parameters by `procedural`, one independent
    /// catalogue per object seed, under drawing `rules` (material coupling,
    /// sibling share, graded looks; `Rules::default()` is the 1.0.0 catalogue).
    Procedural { object_seed: u64, rules: procedural::Rules },
}

#[derive(Debug, thiserror::Error)]
pub enum CatalogueError {
    #[error("unknown catalogue `{0}`: expected `paper` or `procedural`")]
    Unknown(String),
    #[error("--objects must be between 1 and {max} for the {catalogue} catalogue, got {got}")]
    Objects { catalogue: &'static str, got: usize, max: usize },
    #[error("--object-seed only applies to --catalogue procedural")]
    SeedWithoutProcedural,
    #[error("--coupling, --siblings, --graded and --graded-size only apply to --catalogue procedural")]
    RulesWithoutProcedural,
    #[error("--{0} must be between 0 and 1 (steps of 0.01), got {1}")]
    Share(&'static str, f32),
    #[error("--graded grades the coupled looks: it needs --coupling above 0")]
    GradedWithoutCoupling,
    #[error("--graded-size grades the dimensions along the graded looks: it needs --graded")]
    GradedSizeWithoutGraded,
}

/// The procedural drawing rules as the command line gives them (shares 0-1).
#[derive(Clone, Copy, Debug)]
pub struct RuleArgs {
    pub coupling: f32,
    pub siblings: f32,
    pub graded: bool,
    pub graded_size: bool,
}

impl Default for RuleArgs {
    fn default() -> Self {
        RuleArgs { coupling: 0.0, siblings: 0.5, graded: false, graded_size: false }
    }
}

impl RuleArgs {
    fn rules(&self) -> Result<procedural::Rules, CatalogueError> {
        let pct = |name: &'static str, share: f32| {
            if !(0.0..=1.0).contains(&share) || (share * 100.0 - (share * 100.0).round()).abs() > 1e-3 {
                return Err(CatalogueError::Share(name, share));
            }
            Ok((share * 100.0).round() as u8)
        };
        let rules = procedural::Rules { coupling_pct: pct("coupling", self.coupling)?, sibling_pct: pct("siblings", self.siblings)?, graded: self.graded, graded_size: self.graded_size };
        if rules.graded && rules.coupling_pct == 0 {
            return Err(CatalogueError::GradedWithoutCoupling);
        }
        if rules.graded_size && !rules.graded {
            return Err(CatalogueError::GradedSizeWithoutGraded);
        }
        Ok(rules)
    }
}

impl Catalogue {
    /// `paper` or `procedural` (with its object seed).
    pub fn parse(name: &str, object_seed: Option<u64>) -> Result<Catalogue, CatalogueError> {
        Self::parse_with(name, object_seed, &RuleArgs::default())
    }

    /// As `parse`, with the procedural catalogue's drawing rules.
    pub fn parse_with(name: &str, object_seed: Option<u64>, args: &RuleArgs) -> Result<Catalogue, CatalogueError> {
        let rules = args.rules()?;
        match (name, object_seed) {
            ("paper", None) if rules == procedural::Rules::default() => Ok(Catalogue::Paper),
            ("paper", None) => Err(CatalogueError::RulesWithoutProcedural),
            ("paper", Some(_)) => Err(CatalogueError::SeedWithoutProcedural),
            ("procedural", seed) => Ok(Catalogue::Procedural { object_seed: seed.unwrap_or(0), rules }),
            (other, _) => Err(CatalogueError::Unknown(other.to_string())),
        }
    }

    /// The procedural catalogue 1.0.0 of `object_seed`.
    pub fn procedural(object_seed: u64) -> Catalogue {
        Catalogue::Procedural { object_seed, rules: procedural::Rules::default() }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Catalogue::Paper => "paper",
            Catalogue::Procedural { .. } => "procedural",
        }
    }

    pub fn max_objects(&self) -> usize {
        match self {
            Catalogue::Paper => 20,
            Catalogue::Procedural { .. } => MAX_PROCEDURAL_OBJECTS,
        }
    }

    /// Checks `n` without building anything.
    pub fn check(&self, n: usize) -> Result<(), CatalogueError> {
        let max = self.max_objects();
        if n == 0 || n > max {
            return Err(CatalogueError::Objects { catalogue: self.name(), got: n, max });
        }
        Ok(())
    }

    /// The first `n` objects. Object `i` is the same whatever `n` is.
    pub fn objects(&self, n: usize) -> Result<Vec<Object>, CatalogueError> {
        self.check(n)?;
        Ok(match self {
            Catalogue::Paper => catalogue().into_iter().take(n).collect(),
            Catalogue::Procedural { object_seed, rules } => (0..n).map(|i| procedural::object_with(*object_seed, i, rules)).collect(),
        })
    }
}

/// All twenty objects of the paper catalogue, in label order.
pub fn catalogue() -> Vec<Object> {
    use Material::*;
    let white = [0.80, 0.80, 0.78];
    let entries: Vec<(&'static str, &'static str, Material, Shape, [f32; 3])> = vec![
        ("ceramic_mug", "mug", Ceramic, build::vessel(0.041, 0.043, 0.095, 0.005, true), white),
        ("ceramic_bowl", "bowl", Ceramic, build::bowl(0.075, 0.06, 0.005), [0.55, 0.66, 0.75]),
        ("ceramic_plate", "plate", Ceramic, build::plate(0.12, 0.025, 0.005), white),
        ("ceramic_vase", "vase", Ceramic, build::vase(0.06, 0.2, 0.006), [0.45, 0.22, 0.16]),
        ("glass_cup", "cup", Glass, build::vessel(0.032, 0.038, 0.11, 0.003, false), [0.70, 0.82, 0.80]),
        ("glass_bottle", "bottle", Glass, build::bottle(0.037, 0.013, 0.26, 0.004, 0.55), [0.30, 0.55, 0.32]),
        ("glass_bowl", "bowl", Glass, build::bowl(0.07, 0.065, 0.004), [0.72, 0.80, 0.84]),
        ("wood_bowl", "bowl", Wood, build::bowl(0.08, 0.055, 0.008), [0.50, 0.32, 0.17]),
        ("wood_box", "box", Wood, build::boxed(Vec3::new(0.09, 0.05, 0.065), 0.004, 0.010), [0.62, 0.45, 0.27]),
        ("wood_plate", "plate", Wood, build::plate(0.115, 0.022, 0.008), [0.58, 0.40, 0.22]),
        ("plastic_bottle", "bottle", Plastic, build::bottle(0.034, 0.014, 0.22, 0.002, 0.6), [0.22, 0.40, 0.75]),
        ("plastic_box", "box", Plastic, build::boxed(Vec3::new(0.08, 0.045, 0.06), 0.008, 0.003), [0.75, 0.18, 0.15]),
        ("plastic_cup", "cup", Plastic, build::vessel(0.028, 0.04, 0.1, 0.002, false), white),
        ("iron_pan", "pan", Iron, build::pan(0.11, 0.04, 0.005, 0.14), [0.16, 0.16, 0.17]),
        ("iron_pot", "pot", Iron, build::vessel(0.085, 0.09, 0.11, 0.006, false), [0.20, 0.19, 0.19]),
        ("steel_pan", "pan", Steel, build::pan(0.1, 0.045, 0.003, 0.13), [0.60, 0.61, 0.63]),
        ("steel_can", "can", Steel, build::can(0.033, 0.12, 0.0015), [0.62, 0.62, 0.64]),
        ("steel_mug", "mug", Steel, build::vessel(0.04, 0.042, 0.092, 0.003, true), [0.58, 0.59, 0.60]),
        ("polycarbonate_bottle", "bottle", Polycarbonate, build::bottle(0.036, 0.015, 0.24, 0.003, 0.5), [0.55, 0.70, 0.85]),
        ("polycarbonate_box", "box", Polycarbonate, build::boxed(Vec3::new(0.085, 0.04, 0.06), 0.006, 0.004), [0.70, 0.78, 0.86]),
    ];
    entries
        .into_iter()
        .enumerate()
        .map(|(label, (id, shape_name, material, shape, colour))| Object::keyed(id, label, shape_name, material, shape, colour))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::{HashMap, HashSet};

    #[test]
    fn twenty_distinct_objects_sharing_materials_and_shapes() {
        let objects = catalogue();
        assert_eq!(objects.len(), 20);
        let ids: HashSet<_> = objects.iter().map(|o| o.id.clone()).collect();
        assert_eq!(ids.len(), 20);
        let mut by_material: HashMap<Material, usize> = HashMap::new();
        let mut by_shape: HashMap<&str, usize> = HashMap::new();
        for o in &objects {
            *by_material.entry(o.material).or_default() += 1;
            *by_shape.entry(o.shape_name).or_default() += 1;
            assert!(o.id.starts_with(o.material.name()), "{} is named for its material", o.id);
        }
        assert_eq!(by_material.len(), 7, "all seven ObjectFolder materials are used");
        assert!(by_material.values().all(|&n| n >= 2), "every material is shared");
        assert!(by_shape.values().filter(|&&n| n >= 2).count() >= 5, "several shapes are shared");
    }

    #[test]
    fn catalogue_names_and_sizes_are_checked() {
        assert!(matches!(Catalogue::parse("paper", None), Ok(Catalogue::Paper)));
        assert!(matches!(Catalogue::parse("procedural", Some(3)), Ok(Catalogue::Procedural { object_seed: 3, rules: procedural::Rules { coupling_pct: 0, sibling_pct: 50, graded: false, graded_size: false } })));
        assert!(matches!(Catalogue::parse("paper", Some(3)), Err(CatalogueError::SeedWithoutProcedural)));
        let err = Catalogue::parse("ycb", None).unwrap_err().to_string();
        assert!(err.contains("unknown catalogue `ycb`"), "{err}");
        assert!(Catalogue::Paper.objects(21).is_err());
        let p = Catalogue::procedural(0);
        assert!(p.objects(0).unwrap_err().to_string().contains("between 1 and 10000"));
        assert!(p.check(MAX_PROCEDURAL_OBJECTS + 1).is_err());
        assert_eq!(p.objects(3).unwrap().len(), 3);
    }
}
