//! The retrieval engine the node and replay call: tract bundles and the
//! SQLite gallery, configurations as users spell them, and the engine's
//! errors. Enrolment and removal are each one committed transaction before
//! they return, so a restarted node serves what it was left with; the
//! in-memory gallery changes under the same lock searches take, so a search
//! sees all of an enrolment or removal or none of it. No DDS here.
//!
//! The gallery parameter: empty means the default gallery (the generator's
//! catalogue encoded with these models, built on first start and cached, see
//! `enrol::default`); a path that does not exist yet becomes a new, empty
//! gallery for enrolment; a `postgresql://` URL is a fleet's shared gallery
//! (see `gallery::sync`), which every access first brings up to date.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

use image::RgbImage;
use sha2::Digest;

use super::sample::{audio_to_clip, image_to_msg, AudioSamples, SampleError};
use crate::wire::{Header, Match, RetrievalResult};
use crate::bundle::{BundleError, BundleSet};
use crate::codec::{encode_png, encode_wav, CodecError, SampleBytes};
use crate::enrol::{self, EnrolError};
use crate::evidence::{self, Evidence, FusionRule, Pair};
use crate::gallery::{default, EntryMeta, Gallery, GalleryError};
pub use crate::gallery::ObjectEntries;
use crate::preprocess::audio::WindowStart;
use crate::preprocess::PreprocessError;
pub use crate::pipeline::SensorData;
use crate::pipeline::{embed_query_timed, embed_sides, ms_since, PipelineError, SideKey};
pub use crate::pipeline::StageMs;
use crate::modality::ModalityError;

pub use crate::modality::{Configuration, Modality, Side};

/// A configuration from its query and retrieval sides as users spell them
/// (`tactile`, `audio+visual`, any pair order).
pub fn parse_config(query: &str, retrieval: &str) -> Result<Configuration, RequestError> {
    Ok(Configuration::new(query.parse()?, retrieval.parse()?)?)
}

/// A configuration from its `query->retrieval` name.
pub fn parse_config_name(name: &str) -> Result<Configuration, RequestError> {
    Ok(name.parse::<Configuration>()?)
}

/// One retrieved gallery entry, with its stored samples when they were asked for.
#[derive(Clone, Debug)]
pub struct RetrievedMatch {
    pub object_id: String,
    pub gallery_id: u32,
    pub distance: f32,
    pub samples: SensorData,
}

/// The ranked entries of one retrieval with their scores, and the best
/// object's score (what the unknown-object rule compares).
struct Ranked {
    hits: Vec<(EntryMeta, f32)>,
    best: Option<f32>,
    /// The evidence that actually ranked them (what the verdict's threshold must match).
    evidence: Evidence,
}

/// The one result of a retrieval, wherever it runs (the node's worker,
/// /retrieve, `bag eval`); `to_msg` is its one wire form.
#[derive(Clone, Debug)]
pub struct RetrievalOutput {
    /// The query's stamp: the triggering sample's header, or the node's
    /// clock for a /retrieve call (empty until the caller sets it).
    pub header: Header,
    pub config: Configuration,
    /// Which enrolled senses the query was compared with.
    pub evidence: Evidence,
    /// How long each stage took (the node's /diagnostics percentiles).
    pub stage_ms: StageMs,
    /// Nearest first.
    pub matches: Vec<RetrievedMatch>,
    pub inference_ms: f32,
    /// False when the best match is farther than `threshold`: an object the
    /// gallery does not hold. True when no threshold applies.
    pub known: bool,
    /// The rejection distance applied (None: rejection off or not calibrated).
    pub threshold: Option<f32>,
    /// The tactile topics whose frames the touch query used (set by the
    /// caller from its `Job`; empty when none did).
    pub touch_topics: Vec<String>,
}

impl RetrievalOutput {
    /// The `vat_cmr_msgs/msg/RetrievalResult` of this result; the matches'
    /// samples carry its header.
    pub fn to_msg(&self) -> RetrievalResult {
        let h = &self.header;
        let matches = self
            .matches
            .iter()
            .map(|m| Match {
                object_id: m.object_id.clone(),
                gallery_id: m.gallery_id,
                distance: m.distance,
                vision: m.samples.vision.as_ref().map(|f| image_to_msg(f, h.clone())).unwrap_or_default(),
                touch: m.samples.touch.as_ref().map(|f| image_to_msg(f, h.clone())).unwrap_or_default(),
                audio: m.samples.audio.as_ref().map(|a| audio_to_clip(a, h.clone())).unwrap_or_default(),
            })
            .collect();
        RetrievalResult {
            header: h.clone(),
            query: self.config.query.to_string(),
            retrieval: self.config.retrieval.to_string(),
            matches,
            inference_ms: self.inference_ms,
            known: self.known,
            unknown_threshold: self.threshold.unwrap_or(0.0),
            evidence: self.evidence.name().to_string(),
            touch_topics: self.touch_topics.clone(),
        }
    }
}

/// The unknown-object rule a retrieval applies: the calibrated distance of
/// the configuration (bundle.json `unknown_rejection`, or the sensing
/// profile's) times `scale`, or `distance` for every configuration; nothing
/// when `enabled` is false.
#[derive(Clone, Debug, PartialEq)]
pub struct UnknownRule {
    pub enabled: bool,
    pub scale: f64,
    /// Overrides the calibrated thresholds (the same distance for every configuration).
    pub distance: Option<f64>,
    /// The sensing profile whose calibrated thresholds apply (None: `nominal`,
    /// the top-level ones); a configuration it lacks keeps the nominal one.
    pub profile: Option<String>,
}

impl UnknownRule {
    /// The bundles' calibrated nominal thresholds as they are.
    pub const CALIBRATED: UnknownRule = UnknownRule { enabled: true, scale: 1.0, distance: None, profile: None };

    /// The rule of the node's parameters `reject_unknown`,
    /// `unknown_threshold_scale`, `unknown_threshold` (0 = calibrated) and
    /// `sensing_profile`.
    pub fn from_params(p: &super::params::NodeParams) -> UnknownRule {
        let profile = (p.sensing_profile != crate::bundle::manifest::NOMINAL_PROFILE).then(|| p.sensing_profile.clone());
        UnknownRule { enabled: p.reject_unknown, scale: p.unknown_threshold_scale, distance: (p.unknown_threshold > 0.0).then_some(p.unknown_threshold), profile }
    }
}

/// How a retrieval ranks and answers: how many matches, whether with their
/// stored samples, the unknown-object rule, and which evidence.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryOptions {
    pub k: usize,
    pub include_samples: bool,
    pub rule: UnknownRule,
    pub evidence: Evidence,
}

impl QueryOptions {
    /// The node's parameters' options (`reject_unknown`, ..., `evidence`)
    /// for `k` matches; a bad `evidence` value is refused when parameters
    /// are set, so it cannot reach here (the default applies).
    pub fn from_params(p: &super::params::NodeParams, k: usize, include_samples: bool) -> QueryOptions {
        QueryOptions { k, include_samples, rule: UnknownRule::from_params(p), evidence: p.evidence.parse().unwrap_or_default() }
    }
}

/// Short digests (12 hex digits of SHA-256) that tell model sets and gallery
/// contents apart, as /diagnostics reports them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Fingerprints {
    /// Every bundle's name and file hashes (the default gallery's file name uses it).
    pub models: String,
    /// (bundle name, digest of its manifest's `files_sha256`), in name order.
    pub bundles: Vec<(String, String)>,
    /// The gallery's entries (ids and object ids): changes with every enrolment and removal.
    pub gallery_entries: String,
    /// The dataset manifest the gallery was built from (empty when none, e.g. enrolled).
    pub gallery_dataset: String,
}

/// A digest of a bundle's `files_sha256` (file names and their hashes).
fn files_digest(files: &BTreeMap<String, String>) -> String {
    let mut h = sha2::Sha256::new();
    for (f, sha) in files {
        h.update(f.as_bytes());
        h.update([0]);
        h.update(sha.as_bytes());
    }
    crate::hash::hex(&h.finalize()[..6])
}

/// A request the engine refuses as asked: names, inputs, sizes and policy.
/// The caller can fix it; nothing failed.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    #[error("unknown modality `{0}` (expected vision, touch or audio; aliases visual, tactile)")]
    UnknownModality(String),
    #[error("bad configuration: {0}")]
    BadConfiguration(#[source] ModalityError),
    #[error("configuration {0} is not served by the loaded models")]
    Unsupported(String),
    #[error("configuration {config} is not served by the loaded models: {source}")]
    Unserved { config: String, source: BundleError },
    #[error("no {0} sample: none in the request and no recent one on its topic")]
    MissingInput(&'static str),
    #[error("k = {k} is larger than the gallery ({gallery} entries)")]
    KTooLarge { k: usize, gallery: usize },
    #[error("the gallery is empty")]
    EmptyGallery,
    #[error("bad object id {preview} ({bytes} bytes): use 1..64 characters [A-Za-z0-9_-]")]
    BadObjectId { preview: String, bytes: usize },
    #[error("object `{object_id}` has {have} entries; {adding} more would pass the cap of {cap} per object (parameter max_entries_per_object); remove some with /gallery/remove first")]
    TooManyEntries { object_id: String, have: usize, adding: usize, cap: u32 },
    #[error("enrolment request: {0}")]
    MoreSamples(String),
    #[error("the gallery is read-only (parameter gallery_read_only): {0} refused")]
    ReadOnly(&'static str),
    #[error("{what}: {source}")]
    Sample { what: &'static str, source: SampleError },
}

/// Loading the engine: the model bundles and the gallery file.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("models {}: {source}", path.display())]
    Models { path: PathBuf, source: BundleError },
    #[error(transparent)]
    Gallery(#[from] GalleryError),
    #[error(transparent)]
    DefaultGallery(#[from] EnrolError),
}

/// The gallery and its stored samples while serving: reading, writing,
/// encoding an enrolment, and the shared lock.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("stored sample: {0}")]
    Stored(#[from] PreprocessError),
    #[error(transparent)]
    Gallery(#[from] GalleryError),
    #[error("enrolment: {0}")]
    Enrol(#[source] GalleryError),
    #[error("PNG encoding: {0}")]
    Png(#[source] CodecError),
    #[error("engine failure: the gallery lock is poisoned")]
    Poisoned,
}

/// Any engine failure, by layer: a refused request, loading, the stored
/// gallery, or running the query through the models.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Pipeline(PipelineError),
}

impl From<ModalityError> for RequestError {
    fn from(e: ModalityError) -> Self {
        match e {
            ModalityError::UnknownModality(m) => RequestError::UnknownModality(m),
            other => RequestError::BadConfiguration(other),
        }
    }
}

impl From<GalleryError> for EngineError {
    fn from(e: GalleryError) -> Self {
        EngineError::Store(StoreError::Gallery(e))
    }
}

impl From<PreprocessError> for EngineError {
    fn from(e: PreprocessError) -> Self {
        EngineError::Store(StoreError::Stored(e))
    }
}

/// Validates an object id (kept printable and file-safe). The error quotes at
/// most 64 characters of a bad id, escaped, so a 100 kB id or control
/// characters never come back verbatim in a reply or a log line.
pub fn check_object_id(id: &str) -> Result<(), RequestError> {
    let ok = !id.is_empty() && id.len() <= 64 && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        return Ok(());
    }
    let head: String = id.chars().take(64).collect();
    let more = if head.len() < id.len() { "..." } else { "" };
    Err(RequestError::BadObjectId { preview: format!("\"{}\"{more}", head.escape_default()), bytes: id.len() })
}

/// The retrieval engine, shared by the service handlers and the
/// continuous-retrieval worker.
pub struct Engine {
    bundles: BundleSet,
    gallery: Mutex<Gallery>,
}

impl Engine {
    /// Loads the bundles and opens the gallery (`""` = the default gallery),
    /// refusing one built with other models.
    pub fn open(models: &Path, gallery: &str) -> Result<Engine, EngineError> {
        let bundles = BundleSet::load(models).map_err(|source| LoadError::Models { path: models.into(), source })?;
        let gallery = if gallery.is_empty() { open_default(&bundles)? } else { open_path(gallery, &bundles)? };
        Ok(Engine { bundles, gallery: Mutex::new(gallery) })
    }

    fn gallery(&self) -> Result<MutexGuard<'_, Gallery>, EngineError> {
        let mut g = self.gallery.lock().map_err(|_| EngineError::from(StoreError::Poisoned))?;
        // a shared gallery first takes in the other nodes' changes read so far
        g.sync();
        Ok(g)
    }

    /// How a shared (PostgreSQL) gallery keeps up with the other nodes; None for a file.
    pub fn sync_status(&self) -> Option<crate::gallery::sync::SyncStatus> {
        self.gallery().ok().and_then(|g| g.sync_status())
    }

    /// The gallery file in use.
    pub fn gallery_path(&self) -> PathBuf {
        self.gallery().map(|g| g.path().to_path_buf()).unwrap_or_default()
    }

    /// Number of gallery entries.
    pub fn gallery_len(&self) -> usize {
        self.gallery().map(|g| g.len()).unwrap_or(0)
    }

    /// Gallery entries per object id (the relevant-item counts for MAP).
    pub fn object_counts(&self) -> BTreeMap<String, usize> {
        let mut out = BTreeMap::new();
        if let Ok(g) = self.gallery() {
            for e in g.entries() {
                *out.entry(e.object_id.clone()).or_insert(0) += 1;
            }
        }
        out
    }

    /// What identifies the models and the gallery in use (see [`Fingerprints`]).
    pub fn fingerprints(&self) -> Fingerprints {
        let bundles = self.bundles.bundles.iter().map(|b| (b.name().to_string(), files_digest(b.files_sha256()))).collect();
        let (entries, dataset) = match self.gallery() {
            Ok(g) => {
                let mut h = sha2::Sha256::new();
                for e in g.entries() {
                    h.update(e.id.to_le_bytes());
                    h.update(e.object_id.as_bytes());
                    h.update([0]);
                }
                (crate::hash::hex(&h.finalize()[..6]), g.meta().get("dataset_manifest_sha256").cloned().unwrap_or_default())
            }
            Err(_) => (String::new(), String::new()),
        };
        Fingerprints { models: default::models_fingerprint(&self.bundles), bundles, gallery_entries: entries, gallery_dataset: dataset }
    }

    /// The stored samples of gallery entry `gallery_id` on the retrieval side
    /// of `config` (what a renderer shows of a match).
    pub fn match_samples(&self, gallery_id: u32, config: &Configuration) -> Result<SensorData, EngineError> {
        let s = self.gallery()?.sample(i64::from(gallery_id))?;
        stored_samples(&s, config)
    }

    /// The loaded bundles.
    pub fn bundles(&self) -> &BundleSet {
        &self.bundles
    }

    /// Configurations the engine serves.
    pub fn configurations(&self) -> Vec<Configuration> {
        self.bundles.configurations()
    }

    /// The input size (width, height) of every vision encoder of the served
    /// configurations, when they all agree (None otherwise, or with no vision).
    pub fn vision_input(&self) -> Option<(u32, u32)> {
        let mut sizes = self.bundles.bundles.iter().filter_map(|b| match b.input_spec(Modality::Vision) {
            Some(crate::preprocess::InputSpec::Image(s)) => Some((s.width as u32, s.height as u32)),
            _ => None,
        });
        let first = sizes.next()?;
        sizes.all(|s| s == first).then_some(first)
    }

    /// The rejection distance `rule` gives `config` (None: rejection off, or
    /// no calibrated threshold and no override).
    pub fn threshold(&self, config: Configuration, rule: &UnknownRule, evidence: Evidence) -> Option<f32> {
        if !rule.enabled {
            return None;
        }
        let calibrated = self.bundles.stored_threshold(config, evidence, rule.profile.as_deref()).map(|t| f64::from(t.value()));
        let base = rule.distance.or(calibrated)?;
        Some((base * rule.scale) as f32)
    }

    /// The rule `evidence: all` ranks `config` by, and whether it was fitted
    /// (false: equal weights, the bundle has none).
    pub fn fusion_rule(&self, config: Configuration) -> (FusionRule, bool) {
        match self.bundles.fusion_rule(config) {
            Some((rule, _)) => (rule, true),
            None => (FusionRule::equal(config), false),
        }
    }

    /// Ranks the gallery for `config` from the query modalities of `inputs`
    /// (by `o.evidence`), and judges the best match known or unknown by `o.rule`.
    pub fn retrieve(&self, inputs: &SensorData, config: &Configuration, o: &QueryOptions) -> Result<RetrievalOutput, EngineError> {
        if let Some(m) = config.query.modalities().into_iter().find(|m| !inputs.has(*m)) {
            return Err(RequestError::MissingInput(m.name()).into());
        }
        let g = self.gallery()?;
        if g.is_empty() {
            return Err(RequestError::EmptyGallery.into());
        }
        if o.k > g.len() {
            return Err(RequestError::KTooLarge { k: o.k, gallery: g.len() }.into());
        }
        let (ranked, stage_ms) = match o.evidence {
            Evidence::CrossModal => self.rank_cross_modal(&g, inputs, *config, o.k)?,
            Evidence::All => self.rank_all(&g, inputs, *config, o.k)?,
        };
        let inference_ms = stage_ms.preprocess + stage_ms.encode + stage_ms.fuse + stage_ms.search;
        let mut matches = Vec::with_capacity(ranked.hits.len());
        for (entry, distance) in &ranked.hits {
            let samples = if o.include_samples { stored_samples(&g.sample(entry.id)?, config)? } else { SensorData::default() };
            matches.push(RetrievedMatch { object_id: entry.object_id.clone(), gallery_id: entry.id as u32, distance: *distance, samples });
        }
        // a gallery without the rule's enrolled sides is ranked cross-modally: judged and reported so
        let threshold = self.threshold(*config, &o.rule, ranked.evidence);
        let known = match (threshold, ranked.best) {
            (Some(t), Some(best)) => best <= t,
            _ => true,
        };
        Ok(RetrievalOutput { header: Header::default(), config: *config, evidence: ranked.evidence, stage_ms, matches, inference_ms, known, threshold, touch_topics: Vec::new() })
    }

    fn embed_err(config: Configuration) -> impl FnOnce(PipelineError) -> EngineError {
        move |e| match e {
            PipelineError::Bundle(source) => RequestError::Unserved { config: config.name(), source }.into(),
            other => EngineError::Pipeline(other),
        }
    }

    /// The paper's ranking: the query side against the retrieval side, entry by entry.
    fn rank_cross_modal(&self, g: &Gallery, inputs: &SensorData, config: Configuration, k: usize) -> Result<(Ranked, StageMs), EngineError> {
        let (q, mut stage_ms) = embed_query_timed(&self.bundles, config, inputs, WindowStart::Beginning).map_err(Self::embed_err(config))?;
        let t_search = Instant::now();
        let hits: Vec<(EntryMeta, f32)> = g.search(config, &q, k)?.into_iter().map(|h| (h.entry, h.distance)).collect();
        stage_ms.search = ms_since(t_search);
        let best = hits.first().map(|h| h.1);
        Ok((Ranked { hits, best, evidence: Evidence::CrossModal }, stage_ms))
    }

    /// Every pair of a query sense and an enrolled sense the gallery holds,
    /// fused by the configuration's rule; the best object's fused score
    /// decides known or unknown.
    fn rank_all(&self, g: &Gallery, inputs: &SensorData, config: Configuration, k: usize) -> Result<(Ranked, StageMs), EngineError> {
        let (rule, _) = self.fusion_rule(config);
        let b = self.bundles.for_configuration(config).map_err(|source| RequestError::Unserved { config: config.name(), source })?;
        let key = |side| SideKey { bundle: b.name().to_string(), side };
        let pairs: Vec<(Pair, f32, &crate::search::EmbeddingMatrix)> = rule.active().filter_map(|(p, w)| g.side_matrix(&key(p.enrolled)).map(|m| (*p, *w, m))).collect();
        if pairs.is_empty() {
            return self.rank_cross_modal(g, inputs, config, k);
        }
        let mut q_keys: Vec<SideKey> = Vec::new();
        for (p, _, _) in &pairs {
            if !q_keys.contains(&key(p.query)) {
                q_keys.push(key(p.query));
            }
        }
        let t0 = Instant::now();
        let embs = embed_sides(&self.bundles, &q_keys, inputs, WindowStart::Beginning).map_err(Self::embed_err(config))?;
        let encode = ms_since(t0);
        let t_search = Instant::now();
        let mut rows = Vec::with_capacity(pairs.len());
        for (p, _, m) in &pairs {
            let qi = q_keys.iter().position(|k| *k == key(p.query)).expect("listed above");
            rows.push(m.distances_batch(&embs[qi]).map_err(GalleryError::from)?);
        }
        let weights: Vec<f32> = pairs.iter().map(|(_, w, _)| *w).collect();
        let row_refs: Vec<&[f32]> = rows.iter().map(|r| r.as_slice()).collect();
        let entries = g.entries();
        let scores = evidence::fuse(&row_refs, &weights, &evidence::object_indices(entries.iter().map(|e| e.object_id.as_str())), rule.aggregate);
        let order = evidence::rank(&scores);
        // a match's distance is its object's fused score, what the ranking and the verdict use
        let hits = order.iter().take(k).map(|&i| (entries[i].clone(), scores[i].0)).collect();
        let best = order.first().map(|&i| scores[i].0);
        Ok((Ranked { hits, best, evidence: Evidence::All }, StageMs { preprocess: 0.0, encode, fuse: 0.0, search: ms_since(t_search) }))
    }

    /// Adds one gallery entry per sample of `samples` (each with all three
    /// modalities) for `object_id`, all in one transaction, and returns their
    /// ids once committed. Refused when the object would hold more than
    /// `max_per_object` entries (0 = no cap). The samples are encoded
    /// without holding the gallery, so searches go on meanwhile.
    pub fn enroll(&self, object_id: &str, samples: &[SensorData], max_per_object: u32) -> Result<Vec<u32>, EngineError> {
        check_object_id(object_id)?;
        if samples.is_empty() {
            return Err(RequestError::MoreSamples("no samples to enrol".into()).into());
        }
        let keys = {
            let g = self.gallery()?;
            let have = g.entries().iter().filter(|e| e.object_id == object_id).count();
            check_cap(object_id, have, samples.len(), max_per_object)?;
            g.check_models(&self.bundles).map_err(enrol_err)?;
            g.side_keys()
        };
        let mut items = Vec::with_capacity(samples.len());
        for inputs in samples {
            let (Some(v), Some(t), Some(a)) = (&inputs.vision, &inputs.touch, &inputs.audio) else {
                let missing = Modality::ALL.into_iter().find(|m| !inputs.has(*m)).map(|m| m.name()).unwrap_or("audio");
                return Err(RequestError::MissingInput(missing).into());
            };
            let sample = SampleBytes {
                object_id: object_id.to_string(),
                label: 0,
                index: None,
                vision_png: png(v, "enrolled vision")?,
                touch_png: png(t, "enrolled touch")?,
                audio_wav: encode_wav(&a.samples, a.sample_rate_hz),
            };
            // the stored bytes are what is embedded, as for every gallery entry
            let data = SensorData::from_bytes(&sample).map_err(enrol_err)?;
            let embs = embed_sides(&self.bundles, &keys, &data, WindowStart::Beginning).map_err(enrol_err)?;
            items.push((sample, embs));
        }
        let mut g = self.gallery()?;
        // checked again: another enrolment may have landed while encoding
        let have = g.entries().iter().filter(|e| e.object_id == object_id).count();
        check_cap(object_id, have, items.len(), max_per_object)?;
        let label = g
            .entries()
            .iter()
            .find(|e| e.object_id == object_id)
            .map(|e| e.label)
            .unwrap_or_else(|| g.entries().iter().map(|e| e.label + 1).max().unwrap_or(0));
        for (s, _) in &mut items {
            s.label = label;
        }
        // the store checks the cap again where the fleet's count is (PostgreSQL: inside the transaction)
        let ids = g.insert_capped(&items, max_per_object).map_err(|e| match e {
            GalleryError::OverCap { object_id, have, adding, cap } => RequestError::TooManyEntries { object_id, have, adding, cap }.into(),
            e => enrol_err(e),
        })?;
        Ok(ids.into_iter().map(|id| id as u32).collect())
    }

    /// The entries of `object_id` (`""` = every object), objects in id order.
    pub fn list(&self, object_id: &str) -> Result<Vec<ObjectEntries>, EngineError> {
        if !object_id.is_empty() {
            check_object_id(object_id)?;
        }
        Ok(self.gallery()?.objects(object_id)?)
    }

    /// Removes `gallery_ids`, or every entry of `object_id`, or (both given)
    /// those ids after checking they are entries of that object; all or
    /// nothing, committed before it returns the number removed. It holds the
    /// gallery lock throughout, as searches do.
    pub fn remove(&self, object_id: &str, gallery_ids: &[u32]) -> Result<usize, EngineError> {
        if !object_id.is_empty() {
            check_object_id(object_id)?;
        }
        Ok(self.gallery()?.remove_selected(object_id, gallery_ids)?)
    }
}

fn check_cap(object_id: &str, have: usize, adding: usize, cap: u32) -> Result<(), RequestError> {
    if cap > 0 && have + adding > cap as usize {
        return Err(RequestError::TooManyEntries { object_id: object_id.to_string(), have, adding, cap });
    }
    Ok(())
}

fn open_default(bundles: &BundleSet) -> Result<Gallery, LoadError> {
    let path = enrol::default::default_path(bundles);
    if !path.exists() {
        log::info!("building the default gallery {} (once per model set)", path.display());
    }
    let t0 = Instant::now();
    let g = enrol::default::open_default(bundles, &|done, total| log::info!("default gallery: encoded {done}/{total} samples"))?;
    log::info!("default gallery {}: {} entries ({:.1} s)", path.display(), g.len(), t0.elapsed().as_secs_f64());
    Ok(g)
}

fn open_path(location: &str, bundles: &BundleSet) -> Result<Gallery, LoadError> {
    let (g, created) = default::open_or_create_at(location, bundles)?;
    if created {
        log::info!("created an empty gallery {}: enrol objects with /enroll", g.path().display());
    }
    Ok(g)
}

/// PNG bytes of an enrolled image (the codec's PNG encoder, as for every stored sample).
fn png(f: &RgbImage, what: &str) -> Result<Vec<u8>, StoreError> {
    encode_png(f, Path::new(what)).map_err(StoreError::Png)
}

fn enrol_err(e: impl Into<GalleryError>) -> EngineError {
    EngineError::Store(StoreError::Enrol(e.into()))
}

/// A gallery entry's stored samples of the config's retrieval side.
fn stored_samples(s: &SampleBytes, config: &Configuration) -> Result<SensorData, EngineError> {
    let keep = |m| config.retrieval.contains(m);
    let img = |b: &[u8]| crate::preprocess::image::decode_compressed(b);
    let (samples, rate) = crate::preprocess::wav::decode_wav(&s.audio_wav)?;
    Ok(SensorData {
        vision: if keep(Modality::Vision) { Some(img(&s.vision_png)?) } else { None },
        touch: if keep(Modality::Touch) { Some(img(&s.touch_png)?) } else { None },
        audio: keep(Modality::Audio).then_some(AudioSamples { sample_rate_hz: rate, samples }),
        touch_more: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configurations_are_canonical_with_aliases_in_any_order() {
        let c = parse_config("tactile", "audio+visual").unwrap();
        assert_eq!(c.name(), "touch->vision+audio");
        assert_eq!(parse_config_name("audio->touch+vision").unwrap().name(), "audio->vision+touch");
        assert!(matches!(parse_config("smell", "vision"), Err(RequestError::UnknownModality(_))));
        assert!(matches!(parse_config("vision", "vision+touch"), Err(RequestError::BadConfiguration(_))));
        assert!(matches!(parse_config("vision+vision", "touch"), Err(RequestError::BadConfiguration(_))));
        assert!(matches!(parse_config("", "touch"), Err(RequestError::UnknownModality(_))));
        assert!(parse_config_name("vision touch").is_err());
    }
}
