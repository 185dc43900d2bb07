//! Model bundles (`onnx/models/<name>/bundle.json` + ONNX files) loaded
//! through tract: one plan per encoder, the fusion and the projector, each
//! built once and reused. A bundle embeds one side of a configuration as
//! `projector(encoder(x))` or `projector(fusion(enc_a(xa), enc_b(xb)))`.

mod locate;
pub mod manifest;
pub mod plan;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use crate::preprocess::InputSpec;

pub use locate::resolve_models_dir;
pub use manifest::Manifest;
pub use plan::Plan;

use crate::modality::{Configuration, Modality, Side};

#[derive(Debug, thiserror::Error)]
pub enum BundleError {
    #[error("{}: missing", file.display())]
    Missing { file: PathBuf },
    #[error("{}: {source}", file.display())]
    Io { file: PathBuf, source: std::io::Error },
    #[error("{}: not a valid bundle manifest: {source}", file.display())]
    Manifest { file: PathBuf, source: serde_json::Error },
    #[error("{}: format_version {found} is not supported (this build reads {supported})", file.display())]
    FormatVersion { file: PathBuf, found: u32, supported: u32 },
    #[error("{}: {reason}", file.display())]
    Invalid { file: PathBuf, reason: String },
    #[error("{}: sha256 is {actual}, the manifest says {expected}", file.display())]
    HashMismatch { file: PathBuf, expected: String, actual: String },
    #[error("{}: cannot load the model (corrupt or unsupported): {reason}", file.display())]
    Model { file: PathBuf, reason: String },
    #[error("{}: inputs do not match the manifest: {reason}", file.display())]
    Inputs { file: PathBuf, reason: String },
    #[error("{}: output is {got}, the manifest implies {expected:?} f32", file.display())]
    OutputShape { file: PathBuf, expected: Vec<usize>, got: String },
    #[error("{}: inference failed: {reason}", file.display())]
    Run { file: PathBuf, reason: String },
    #[error("{}: no bundle.json here or in a directory directly below", dir.display())]
    NoBundles { dir: PathBuf },
    #[error("bundle {bundle} cannot embed {side}")]
    CannotEmbed { bundle: String, side: Side },
    #[error("no loaded bundle serves configuration {0}")]
    Unserved(Configuration),
    #[error("feature for {modality} has {got} values, expected {expected}")]
    FeatureSize { modality: Modality, expected: usize, got: usize },
}

impl BundleError {
    pub(crate) fn io(file: &Path, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::NotFound {
            BundleError::Missing { file: file.to_path_buf() }
        } else {
            BundleError::Io { file: file.to_path_buf(), source }
        }
    }
}

pub use crate::hash::sha256_hex;

/// A stored unknown-object threshold, and where it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StoredThreshold {
    /// The nominal one, at the top of `bundle.json`.
    Nominal(f32),
    /// The asked sensing profile's.
    Profiled(f32),
}

impl StoredThreshold {
    pub fn value(self) -> f32 {
        match self {
            StoredThreshold::Nominal(t) | StoredThreshold::Profiled(t) => t,
        }
    }
}

/// One loaded bundle.
#[derive(Debug)]
pub struct Bundle {
    pub dir: PathBuf,
    pub manifest: Manifest,
    encoders: BTreeMap<Modality, (InputSpec, Plan)>,
    fusion: Option<(Side, Plan)>,
    projector: Plan,
}

impl Bundle {
    /// Reads `dir/bundle.json`, checks every file's sha256 against it, and
    /// builds the plans.
    pub fn load(dir: &Path) -> Result<Bundle, BundleError> {
        let mpath = manifest::manifest_path(dir);
        let manifest = Manifest::read(&mpath)?;
        for file in manifest.files() {
            let path = dir.join(&file);
            let bytes = std::fs::read(&path).map_err(|e| BundleError::io(&path, e))?;
            let actual = sha256_hex(&bytes);
            let expected = &manifest.files_sha256[&file];
            if !actual.eq_ignore_ascii_case(expected) {
                return Err(BundleError::HashMismatch { file: path, expected: expected.clone(), actual });
            }
        }
        let fdim = manifest.feature_dim;
        let mut encoders = BTreeMap::new();
        for (&m, entry) in &manifest.encoders {
            let spec = manifest.input_spec(m, &mpath)?;
            let plan = Plan::load(&dir.join(&entry.file), &[("x", entry.input_shape.clone())], fdim)?;
            encoders.insert(m, (spec, plan));
        }
        let fusion = match (&manifest.fusion, manifest.fusion_side()) {
            (Some(f), Some(side)) => {
                let plan = Plan::load(&dir.join(&f.file), &[("a", vec![1, fdim]), ("b", vec![1, fdim])], fdim)?;
                Some((side, plan))
            }
            _ => None,
        };
        let projector = Plan::load(&dir.join(&manifest.projector.file), &[("x", vec![1, fdim])], manifest.embedding_dim)?;
        Ok(Bundle { dir: dir.to_path_buf(), manifest, encoders, fusion, projector })
    }

    pub fn name(&self) -> &str {
        &self.manifest.name
    }

    pub fn serves(&self, c: Configuration) -> bool {
        self.manifest.configurations.contains(&c)
    }

    pub fn input_spec(&self, m: Modality) -> Option<&InputSpec> {
        self.encoders.get(&m).map(|(s, _)| s)
    }

    pub fn embedding_dim(&self) -> usize {
        self.manifest.embedding_dim
    }

    /// Encoder feature of one modality from its preprocessed input tensor.
    pub fn encode(&self, m: Modality, input: &[f32]) -> Result<Vec<f32>, BundleError> {
        let (_, plan) = self
            .encoders
            .get(&m)
            .ok_or_else(|| BundleError::CannotEmbed { bundle: self.name().into(), side: Side::Single(m) })?;
        plan.run(&[input])
    }

    /// Fusion of the pair's features (`a` = first in canonical order).
    pub fn fuse(&self, a: &[f32], b: &[f32]) -> Result<Vec<f32>, BundleError> {
        let (_, plan) = self.fusion.as_ref().ok_or_else(|| BundleError::Invalid {
            file: self.dir.join("bundle.json"),
            reason: "bundle has no fusion".into(),
        })?;
        plan.run(&[a, b])
    }

    pub fn project(&self, feature: &[f32]) -> Result<Vec<f32>, BundleError> {
        self.projector.run(&[feature])
    }

    /// Embeds a side from encoder features of (at least) its modalities.
    pub fn embed_from_features(&self, side: Side, features: &BTreeMap<Modality, Vec<f32>>) -> Result<Vec<f32>, BundleError> {
        if !self.manifest.can_embed(side) {
            return Err(BundleError::CannotEmbed { bundle: self.name().into(), side });
        }
        let get = |m: Modality| -> Result<&Vec<f32>, BundleError> {
            let f = features
                .get(&m)
                .ok_or(BundleError::CannotEmbed { bundle: self.name().into(), side })?;
            if f.len() != self.manifest.feature_dim {
                return Err(BundleError::FeatureSize { modality: m, expected: self.manifest.feature_dim, got: f.len() });
            }
            Ok(f)
        };
        match side {
            Side::Single(m) => self.project(get(m)?),
            Side::Pair(a, b) => self.project(&self.fuse(get(a)?, get(b)?)?),
        }
    }

    /// Embeds a side from preprocessed input tensors; a pair's two encoders
    /// run concurrently.
    pub fn embed(&self, side: Side, inputs: &BTreeMap<Modality, Vec<f32>>) -> Result<Vec<f32>, BundleError> {
        self.embed_from_features(side, &self.encode_side(side, inputs)?)
    }

    /// The encoder features of a side's modalities from their preprocessed
    /// input tensors; a pair's two encoders run concurrently.
    pub fn encode_side(&self, side: Side, inputs: &BTreeMap<Modality, Vec<f32>>) -> Result<BTreeMap<Modality, Vec<f32>>, BundleError> {
        let ms = side.modalities();
        let missing = || BundleError::CannotEmbed { bundle: self.name().into(), side };
        let feats: Vec<Result<(Modality, Vec<f32>), BundleError>> = ms
            .par_iter()
            .map(|&m| {
                let x = inputs.get(&m).ok_or_else(missing)?;
                Ok((m, self.encode(m, x)?))
            })
            .collect();
        feats.into_iter().collect()
    }

    /// The sha256 of every file the bundle is made of (as verified at load).
    pub fn files_sha256(&self) -> &BTreeMap<String, String> {
        &self.manifest.files_sha256
    }
}

/// All bundles of a models directory, in name order.
#[derive(Debug)]
pub struct BundleSet {
    pub bundles: Vec<Bundle>,
}

impl BundleSet {
    /// `dir` is one bundle (has bundle.json) or holds bundles in subdirectories.
    pub fn load(dir: &Path) -> Result<BundleSet, BundleError> {
        let dirs = if manifest::manifest_path(dir).is_file() {
            vec![dir.to_path_buf()]
        } else {
            let rd = std::fs::read_dir(dir).map_err(|e| BundleError::io(dir, e))?;
            let mut v: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| manifest::manifest_path(p).is_file())
                .collect();
            v.sort();
            v
        };
        if dirs.is_empty() {
            return Err(BundleError::NoBundles { dir: dir.to_path_buf() });
        }
        let bundles = dirs.par_iter().map(|d| Bundle::load(d)).collect::<Result<Vec<_>, _>>()?;
        let mut names: Vec<&str> = bundles.iter().map(|b| b.name()).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(BundleError::Invalid { file: dir.to_path_buf(), reason: format!("two bundles named {}", w[0]) });
        }
        let mut set = BundleSet { bundles };
        set.bundles.sort_by(|a, b| a.name().cmp(b.name()));
        Ok(set)
    }

    /// The bundle that serves a configuration: the first, in name order,
    /// whose manifest lists it.
    pub fn for_configuration(&self, c: Configuration) -> Result<&Bundle, BundleError> {
        self.bundles.iter().find(|b| b.serves(c)).ok_or(BundleError::Unserved(c))
    }

    pub fn get(&self, name: &str) -> Option<&Bundle> {
        self.bundles.iter().find(|b| b.name() == name)
    }

    /// The calibrated unknown-object rule of a configuration, from the
    /// bundle that serves it (None: not calibrated, or not served).
    pub fn unknown_rejection(&self, c: Configuration) -> Option<&manifest::UnknownRejection> {
        self.for_configuration(c).ok()?.manifest.unknown_rejection.get(&c.name())
    }

    /// The rule `evidence: all` ranks `c` by: the fitted one in its bundle's
    /// `bundle.json` with its unknown-object threshold, or (None) none fitted.
    pub fn fusion_rule(&self, c: Configuration) -> Option<(crate::evidence::FusionRule, Option<f32>)> {
        let stored = self.for_configuration(c).ok()?.manifest.evidence.get(&c.name())?;
        // checked at load
        let rule = crate::evidence::FusionRule::from_stored(c, stored).ok()?;
        Some((rule, stored.threshold))
    }

    /// The unknown-object threshold stored for `c` under `evidence`'s ranking
    /// and a sensing profile: the profile's where it has one for `c`
    /// (`Profiled`), else the nominal one at the top of `bundle.json`; None
    /// where neither is calibrated. `profile` None or `nominal`: the nominal one.
    pub fn stored_threshold(&self, c: Configuration, evidence: crate::evidence::Evidence, profile: Option<&str>) -> Option<StoredThreshold> {
        let m = &self.for_configuration(c).ok()?.manifest;
        let name = c.name();
        let profiled = profile.filter(|p| *p != manifest::NOMINAL_PROFILE).and_then(|p| m.sensing_profiles.get(p)).and_then(|p| match evidence {
            crate::evidence::Evidence::CrossModal => p.unknown_rejection.get(&name).map(|r| r.threshold),
            crate::evidence::Evidence::All => p.evidence_threshold.get(&name).copied(),
        });
        if let Some(t) = profiled {
            return Some(StoredThreshold::Profiled(t));
        }
        let nominal = match evidence {
            crate::evidence::Evidence::CrossModal => m.unknown_rejection.get(&name).map(|r| r.threshold),
            crate::evidence::Evidence::All => m.evidence.get(&name)?.threshold,
        };
        nominal.map(StoredThreshold::Nominal)
    }

    /// The served configurations without a fitted `evidence: all` rule (they rank with equal weights), by name.
    pub fn unfitted(&self) -> Vec<String> {
        self.configurations().into_iter().filter(|c| self.fusion_rule(*c).is_none()).map(|c| c.name()).collect()
    }

    /// The served configurations that sensing profile `profile` lacks under
    /// `evidence`'s ranking while a nominal threshold stands in, by name.
    pub fn lacking_profile(&self, profile: &str, evidence: crate::evidence::Evidence) -> Vec<String> {
        let nominal = |c| matches!(self.stored_threshold(c, evidence, Some(profile)), Some(StoredThreshold::Nominal(_)));
        self.configurations().into_iter().filter(|c| nominal(*c)).map(|c| c.name()).collect()
    }

    /// Every sensing profile some bundle calibrates, in name order.
    pub fn sensing_profiles(&self) -> Vec<String> {
        let names: std::collections::BTreeSet<&String> = self.bundles.iter().flat_map(|b| b.manifest.sensing_profiles.keys()).collect();
        names.into_iter().cloned().collect()
    }

    /// Refuses a sensing profile that no bundle calibrates (`nominal` always exists).
    pub fn check_sensing_profile(&self, profile: &str) -> Result<(), String> {
        let have = self.sensing_profiles();
        if profile == manifest::NOMINAL_PROFILE || have.iter().any(|p| p == profile) {
            return Ok(());
        }
        let listed = std::iter::once(manifest::NOMINAL_PROFILE.to_string()).chain(have).collect::<Vec<_>>().join(", ");
        Err(format!("no bundle calibrates sensing profile {:?} (these do: {listed}; add one with `vat-cmr eval --calibrate --profile NAME` on validation objects sensed that way)", profile.chars().take(40).collect::<String>()))
    }

    /// The world the bundles were trained in (the first that names one; None:
    /// the paper's catalogue).
    pub fn world(&self) -> Option<&str> {
        self.bundles.iter().find_map(|b| b.manifest.world.as_deref())
    }

    /// Served configurations, in `Configuration::all()` order.
    pub fn configurations(&self) -> Vec<Configuration> {
        Configuration::all().into_iter().filter(|c| self.bundles.iter().any(|b| b.serves(*c))).collect()
    }
}
