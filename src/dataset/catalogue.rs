//! The built-in catalogue of twenty objects: stable ids, shapes, materials and
//! colours. Materials and shapes are deliberately shared between objects (four
//! ceramics, three bowls, three bottles, three boxes, two mugs, two pans, ...)
//! so that no single modality separates them trivially.

use super::material::Material;
use super::shape::{build, Shape, Vec3};

#[derive(Clone, Debug)]
pub struct Object {
    pub id: &'static str,
    /// Position in the catalogue: the class label used for training.
    pub label: usize,
    pub material: Material,
    pub shape: Shape,
    /// Base albedo (linear RGB).
    pub colour: [f32; 3],
    /// Human-readable name of the shape.
    pub shape_name: &'static str,
}

impl Object {
    /// Largest extent of the object (m).
    pub fn size_m(&self) -> f32 {
        self.shape.bound_radius * 2.0
    }
}

/// All twenty objects, in label order.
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
        .map(|(label, (id, shape_name, material, shape, colour))| Object { id, label, material, shape, colour, shape_name })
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
        let ids: HashSet<_> = objects.iter().map(|o| o.id).collect();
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
}
