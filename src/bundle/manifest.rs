//! `bundle.json`: the serde mirror of the bundle contract, and its checks
//! (format version, shapes, which configurations the files can serve).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::BundleError;
use crate::modality::{Configuration, Modality, Side};
pub use crate::preprocess::{AudioSpec, ImageSpec, InputSpec};

pub const FORMAT_VERSION: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manifest {
    pub format_version: u32,
    pub name: String,
    #[serde(default)]
    pub preset: Option<String>,
    pub feature_dim: usize,
    pub embedding_dim: usize,
    pub encoders: BTreeMap<Modality, EncoderEntry>,
    pub fusion: Option<FusionEntry>,
    pub projector: FileEntry,
    #[serde(default)]
    pub dominant_modality: Option<Modality>,
    pub configurations: Vec<Configuration>,
    #[serde(default)]
    pub dataset_manifest_sha256: Option<String>,
    #[serde(default)]
    pub map: BTreeMap<String, MapScores>,
    pub files_sha256: BTreeMap<String, String>,
    /// Per configuration name: how its unknown objects are rejected (written
    /// by `vat-cmr eval --calibrate`; absent = every result counts as known).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub unknown_rejection: BTreeMap<String, UnknownRejection>,
    /// Per configuration name: the fitted weights of `evidence: all` and the
    /// unknown-object threshold on its fused score (written by `vat-cmr eval
    /// --calibrate --evidence all`; absent = equal weights, no threshold).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub evidence: BTreeMap<String, crate::evidence::StoredFusion>,
    /// The named world (`dataset::world`) the models were trained in; absent
    /// = the paper's catalogue.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<String>,
    /// Per sensing profile (e.g. `robot`): unknown-object thresholds read on
    /// validation objects sensed that way, under the same encoders and
    /// every-sense weights (written by `vat-cmr eval --calibrate --profile
    /// NAME`); the node's parameter `sensing_profile` picks one. The
    /// thresholds above are the `nominal` profile.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub sensing_profiles: BTreeMap<String, SensingProfile>,
}

/// The thresholds of one sensing profile, per configuration name; a
/// configuration it lacks keeps the nominal threshold.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct SensingProfile {
    /// The cross-modal ranking's rule (as `unknown_rejection`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub unknown_rejection: BTreeMap<String, UnknownRejection>,
    /// The every-sense ranking's threshold on its fused score (the weights
    /// stay those of `evidence`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub evidence_threshold: BTreeMap<String, f32>,
}

/// The profile of the thresholds at the top of `bundle.json`.
pub const NOMINAL_PROFILE: &str = "nominal";

/// Whether `name` can name a sensing profile: 1..32 of [A-Za-z0-9_-], not `nominal`.
pub fn check_profile_name(name: &str) -> Result<(), String> {
    let ok = (1..=32).contains(&name.len()) && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if !ok {
        return Err(format!("bad sensing profile name {:?}: use 1..32 characters [A-Za-z0-9_-]", name.chars().take(40).collect::<String>()));
    }
    if name == NOMINAL_PROFILE {
        return Err(format!("`{NOMINAL_PROFILE}` is the thresholds at the top of bundle.json, not a profile of its own"));
    }
    Ok(())
}

/// The score a rejection rule compares with its threshold.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RejectionScore {
    /// The best match's distance: above the threshold, the query is an unknown object.
    NearestDistance,
}

/// A configuration's calibrated unknown-object rule, and how it did on the
/// calibration data (validation objects, never test objects).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct UnknownRejection {
    pub score: RejectionScore,
    pub threshold: f32,
    /// Share of known objects' queries accepted on the calibration data.
    pub tpr: f64,
    /// Share of unknown objects' queries accepted there, and the score's AUROC.
    #[serde(default)]
    pub fpr: Option<f64>,
    #[serde(default)]
    pub auroc: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EncoderEntry {
    pub file: String,
    pub input_shape: Vec<usize>,
    #[serde(default)]
    pub mean: Option<[f32; 3]>,
    #[serde(default)]
    pub std: Option<[f32; 3]>,
    #[serde(default)]
    pub sample_rate_hz: Option<u32>,
    #[serde(default)]
    pub window_samples: Option<usize>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FusionEntry {
    pub file: String,
    pub pair: [Modality; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FileEntry {
    pub file: String,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct MapScores {
    pub map_at_5: f64,
    pub map: f64,
}

impl Manifest {
    pub fn read(path: &Path) -> Result<Manifest, BundleError> {
        let bytes = std::fs::read(path).map_err(|e| BundleError::io(path, e))?;
        let manifest: Manifest = serde_json::from_slice(&bytes)
            .map_err(|source| BundleError::Manifest { file: path.to_path_buf(), source })?;
        manifest.check(path)?;
        Ok(manifest)
    }

    fn invalid(path: &Path, reason: impl Into<String>) -> BundleError {
        BundleError::Invalid { file: path.to_path_buf(), reason: reason.into() }
    }

    /// Semantic checks that serde cannot express.
    fn check(&self, path: &Path) -> Result<(), BundleError> {
        if self.format_version != FORMAT_VERSION {
            return Err(BundleError::FormatVersion {
                file: path.to_path_buf(),
                found: self.format_version,
                supported: FORMAT_VERSION,
            });
        }
        if self.feature_dim == 0 || self.embedding_dim == 0 {
            return Err(Self::invalid(path, "feature_dim and embedding_dim must be positive"));
        }
        for &m in self.encoders.keys() {
            self.input_spec(m, path)?;
        }
        if let Some(f) = &self.fusion {
            if f.pair[0] == f.pair[1] {
                return Err(Self::invalid(path, "fusion pair names one modality twice"));
            }
        }
        for c in &self.configurations {
            for side in [c.query, c.retrieval] {
                if !self.can_embed(side) {
                    return Err(Self::invalid(
                        path,
                        format!("configuration {c} needs {side}, which this bundle's files cannot embed"),
                    ));
                }
            }
        }
        for (name, r) in &self.unknown_rejection {
            let served = name.parse::<Configuration>().is_ok_and(|c| self.configurations.contains(&c));
            if !served {
                return Err(Self::invalid(path, format!("unknown_rejection names {name}, which this bundle does not serve")));
            }
            if !(r.threshold.is_finite() && r.threshold >= 0.0) {
                return Err(Self::invalid(path, format!("unknown_rejection {name}: threshold must be finite and >= 0")));
            }
        }
        self.validate_profiles(path)?;
        for (name, f) in &self.evidence {
            let c = name.parse::<Configuration>().ok().filter(|c| self.configurations.contains(c));
            let c = c.ok_or_else(|| Self::invalid(path, format!("evidence names {name}, which this bundle does not serve")))?;
            crate::evidence::FusionRule::from_stored(c, f).map_err(|e| Self::invalid(path, e.to_string()))?;
        }
        for file in self.files() {
            if !self.files_sha256.contains_key(&file) {
                return Err(Self::invalid(path, format!("files_sha256 has no entry for {file}")));
            }
        }
        Ok(())
    }

    /// Every sensing profile: a valid name, served configurations, finite thresholds >= 0.
    fn validate_profiles(&self, path: &Path) -> Result<(), BundleError> {
        for (profile, p) in &self.sensing_profiles {
            check_profile_name(profile).map_err(|e| Self::invalid(path, format!("sensing_profiles: {e}")))?;
            let cross = p.unknown_rejection.iter().map(|(c, r)| (c, r.threshold));
            for (name, t) in cross.chain(p.evidence_threshold.iter().map(|(c, t)| (c, *t))) {
                let served = name.parse::<Configuration>().is_ok_and(|c| self.configurations.contains(&c));
                if !served {
                    return Err(Self::invalid(path, format!("sensing_profiles {profile} names {name}, which this bundle does not serve")));
                }
                if !(t.is_finite() && t >= 0.0) {
                    return Err(Self::invalid(path, format!("sensing_profiles {profile} {name}: threshold must be finite and >= 0")));
                }
            }
        }
        Ok(())
    }

    /// Whether the encoders (and fusion, for a pair) can embed this side.
    pub fn can_embed(&self, side: Side) -> bool {
        match side {
            Side::Single(m) => self.encoders.contains_key(&m),
            Side::Pair(a, b) => {
                self.encoders.contains_key(&a)
                    && self.encoders.contains_key(&b)
                    && self.fusion_side() == Some(side)
            }
        }
    }

    /// The fused pair in canonical order.
    pub fn fusion_side(&self) -> Option<Side> {
        self.fusion.as_ref().and_then(|f| Side::new(&f.pair).ok())
    }

    /// Every ONNX file the manifest names.
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = self.encoders.values().map(|e| e.file.clone()).collect();
        v.extend(self.fusion.iter().map(|f| f.file.clone()));
        v.push(self.projector.file.clone());
        v
    }

    /// The typed input description of one encoder.
    pub fn input_spec(&self, m: Modality, path: &Path) -> Result<InputSpec, BundleError> {
        let e = self
            .encoders
            .get(&m)
            .ok_or_else(|| Self::invalid(path, format!("no {m} encoder")))?;
        let bad = |what: &str| Self::invalid(path, format!("encoder {m} ({}): {what}", e.file));
        match m {
            Modality::Vision | Modality::Touch => {
                let [1, 3, h, w] = e.input_shape[..] else {
                    return Err(bad("input_shape must be [1,3,H,W]"));
                };
                if h == 0 || w == 0 {
                    return Err(bad("zero image size"));
                }
                let (Some(mean), Some(std)) = (e.mean, e.std) else {
                    return Err(bad("mean and std are required"));
                };
                if std.iter().any(|s| !(s.is_finite() && *s > 0.0)) || mean.iter().any(|x| !x.is_finite()) {
                    return Err(bad("std must be positive and mean finite"));
                }
                Ok(InputSpec::Image(ImageSpec { height: h, width: w, mean, std }))
            }
            Modality::Audio => {
                let [1, 1, n] = e.input_shape[..] else {
                    return Err(bad("input_shape must be [1,1,N]"));
                };
                let (Some(sr), Some(win)) = (e.sample_rate_hz, e.window_samples) else {
                    return Err(bad("sample_rate_hz and window_samples are required"));
                };
                if sr == 0 || n == 0 || win != n {
                    return Err(bad("sample_rate_hz must be positive and window_samples equal N"));
                }
                Ok(InputSpec::Audio(AudioSpec { sample_rate_hz: sr, window_samples: n }))
            }
        }
    }
}

/// `dir/bundle.json`.
pub fn manifest_path(dir: &Path) -> PathBuf {
    dir.join("bundle.json")
}
