//! Named worlds: the generation rules a model set was trained in, under one
//! name instead of six generator flags. A world is a procedural catalogue's
//! drawing rules and the sensing conditions of its samples; an object seed
//! then draws its objects. The default bundles record theirs in bundle.json
//! (`world`), so the default gallery and the demo draw objects from the world
//! the models know.

use super::catalogue::Catalogue;
use super::conditions::ConditionsError;
use super::procedural::Rules;
use super::RenderOptions;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct World {
    pub name: &'static str,
    pub rules: Rules,
    /// `--condition` assignments every sample of the world is rendered under.
    pub conditions: &'static [&'static str],
}

/// The default models' world: `--catalogue procedural --coupling 1 --siblings
/// 0 --graded --graded-size --condition touch.contact_elevation_deg=20
/// --condition camera.elevation_deg=20:40` (look, feel and sound follow the
/// material and one grade; a grasp on the side; the camera in a height band).
pub const GRADED: World = World {
    name: "graded",
    rules: Rules { coupling_pct: 100, sibling_pct: 0, graded: true, graded_size: true },
    conditions: &["touch.contact_elevation_deg=20", "camera.elevation_deg=20:40"],
};

/// Every named world.
pub const WORLDS: [World; 1] = [GRADED];

/// The object seed of the showcase objects (the default gallery of the
/// default models, the demo's objects): no protocol split uses it (training
/// 0, validation 1, test 2; seed 3 is the README's novel-object evaluation).
pub const SHOWCASE_OBJECT_SEED: u64 = 9;

impl World {
    pub fn by_name(name: &str) -> Option<World> {
        WORLDS.into_iter().find(|w| w.name == name)
    }

    /// The catalogue of `object_seed` in this world.
    pub fn catalogue(&self, object_seed: u64) -> Catalogue {
        Catalogue::Procedural { object_seed, rules: self.rules }
    }

    /// Render options with the world's sensing conditions.
    pub fn render_options(&self) -> Result<RenderOptions, ConditionsError> {
        let mut o = RenderOptions::default();
        for c in self.conditions {
            o.conditions.set(c)?;
        }
        Ok(o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_graded_world_is_the_default_models_six_flags() {
        let w = World::by_name("graded").unwrap();
        assert_eq!(w, GRADED);
        assert!(World::by_name("other").is_none());
        let o = w.render_options().unwrap();
        assert_ne!(o.conditions, RenderOptions::default().conditions);
        let objects = w.catalogue(SHOWCASE_OBJECT_SEED).objects(3).unwrap();
        assert_eq!(objects.len(), 3);
        assert!(objects.iter().all(|o| o.id.starts_with("s9_")), "{:?}", objects.iter().map(|o| o.id.to_string()).collect::<Vec<_>>());
    }
}
