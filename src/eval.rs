//! The paper's evaluation protocol: every test sample queries the train
//! split as the gallery, ranked by Euclidean distance of tract embeddings;
//! an item is relevant when it has the query's object label.
//!
//! Definitions (shared with the Python evaluation in onnx/):
//! - `P(i)` is the precision of the top `i`, `rel(i)` is 1 if rank `i` is relevant.
//! - AP@k = sum_{i<=k} P(i) rel(i) / min(k, R), with R all relevant items in the
//!   gallery (0 when R = 0), as the VAT-CMR reference evaluation computes it: a
//!   top 5 whose only relevant items sit at ranks 1 and 2 scores 2/5, not 1.
//!   MAP@k is its mean over queries. (DSCMR's `fx_calc_map_label` divides by the
//!   hits inside the top k instead, which scores that list 1; we follow the
//!   reference implementation and onnx/vatcmr/metrics.py.)
//! - AP@k (reference normaliser) = sum_{i<=k} P(i) rel(i) / min(k, |G|), with
//!   |G| the gallery's size: it differs from the paper's when an object has
//!   fewer than k gallery items (an enrolment of K < k samples), where a perfect
//!   ranking scores K/k instead of 1.
//! - Recall@1: the share of queries whose nearest gallery item is relevant.
//! - AP (full ranking) = sum_{i<=n} P(i) rel(i) / R, with R all relevant items in
//!   the gallery (0 when R = 0); mAP is its mean over queries.
//! Ties in distance are broken by gallery order (stable sort).
//!
//! Open set (`unknown_objects` > 0): the last U objects of the dataset (sorted
//! by id) are left out of the gallery and their queries are unknowns. A
//! query's rejection score is its nearest gallery distance (higher: more
//! likely unknown), and, as an alternative, the margin to the nearest item of
//! another object (lower: more likely unknown). For each, AUROC of telling
//! known from unknown queries and the share of unknown queries accepted at
//! the threshold that accepts 95% of the known ones (FPR at 95% TPR).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::bundle::BundleSet;
use crate::evidence::{self, Aggregate, Evidence, FusionRule, Pair};
use crate::gallery::GalleryError;
use crate::preprocess::audio::WindowStart;
use crate::modality::Configuration;
use crate::pipeline::{embed_sides, SensorData, SideKey};
use crate::search::EmbeddingMatrix;
use crate::dataset::split::DatasetSplit;

/// AP@k of one ranking (`relevant[i]` for rank i+1) with `total_relevant`
/// relevant items in the whole gallery.
pub fn ap_at_k(relevant: &[bool], k: usize, total_relevant: usize) -> f64 {
    if total_relevant == 0 || k == 0 {
        return 0.0;
    }
    precision_sum(relevant, k) / k.min(total_relevant) as f64
}

/// Sum of P(i) over the relevant ranks i <= k.
fn precision_sum(relevant: &[bool], k: usize) -> f64 {
    let mut hits = 0usize;
    let mut sum = 0.0;
    for (i, &r) in relevant.iter().take(k).enumerate() {
        if r {
            hits += 1;
            sum += hits as f64 / (i + 1) as f64;
        }
    }
    sum
}

/// AP@k with the reference implementation's normaliser min(k, |G|).
pub fn ap_at_k_ref(relevant: &[bool], k: usize, gallery_len: usize) -> f64 {
    if k == 0 || gallery_len == 0 {
        return 0.0;
    }
    precision_sum(relevant, k) / k.min(gallery_len) as f64
}

/// AP over the full ranking, normalised by all `total_relevant` items.
pub fn average_precision(relevant: &[bool], total_relevant: usize) -> f64 {
    if total_relevant == 0 {
        return 0.0;
    }
    let mut hits = 0usize;
    let mut sum = 0.0;
    for (i, &r) in relevant.iter().enumerate() {
        if r {
            hits += 1;
            sum += hits as f64 / (i + 1) as f64;
        }
    }
    sum / total_relevant as f64
}

/// The retrieval scores of one configuration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scores {
    pub map_at_k: f64,
    /// MAP@k with the min(k, |G|) normaliser.
    pub map_at_k_ref: f64,
    pub recall_at_1: f64,
    pub map: f64,
}

/// How well a rejection score tells unknown queries from known ones.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rejection {
    pub auroc: f64,
    pub fpr_at_95_tpr: f64,
}

/// Open-set results of one configuration, for both rejection scores.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OpenSet {
    pub known_queries: usize,
    pub unknown_queries: usize,
    pub nearest_distance: Rejection,
    pub margin: Rejection,
    /// The nearest distance that accepts 95% of the known queries (at most
    /// it: known), the node's rejection threshold when calibrated on these data.
    pub distance_at_95_tpr: f32,
}

/// What one query's ranking tells: its AP values, whether rank 1 is right,
/// its nearest distance and the margin to the nearest other object.
#[derive(Debug, Clone, Copy)]
struct QueryResult {
    ap_k: f64,
    ap_k_ref: f64,
    hit_1: bool,
    ap: f64,
    nearest: f32,
    margin: f32,
}

/// Ranks every query against the gallery.
fn rank_all(queries: &[f32], query_labels: &[u32], gallery: &EmbeddingMatrix, gallery_labels: &[u32], k: usize) -> Vec<QueryResult> {
    let d = gallery.dim();
    let n = gallery.len();
    let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
    for &l in gallery_labels {
        *counts.entry(l).or_default() += 1;
    }
    // 64 queries at a time keeps the distance block small
    queries
        .par_chunks(64 * d)
        .zip(query_labels.par_chunks(64))
        .flat_map_iter(|(qb, labels)| {
            let dist = gallery.distances_batch(qb).expect("queries of gallery dimension");
            let counts = &counts;
            labels
                .iter()
                .enumerate()
                .map(move |(qi, &label)| {
                    let row = &dist[qi * n..(qi + 1) * n];
                    let mut order: Vec<usize> = (0..n).collect();
                    order.sort_by(|&a, &b| row[a].total_cmp(&row[b]));
                    query_result(&order, |i| row[i], label, gallery_labels, counts.get(&label).copied().unwrap_or(0), k)
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// One query's result from its ranking of the gallery (`order`, best first)
/// and the score of each entry (lower: nearer; the rejection score is the
/// first entry's, the margin is to the first entry of another object).
fn query_result(order: &[usize], score: impl Fn(usize) -> f32, label: u32, gallery_labels: &[u32], total: usize, k: usize) -> QueryResult {
    let rel: Vec<bool> = order.iter().map(|&i| gallery_labels[i] == label).collect();
    let first = order.first().copied();
    let nearest = first.map_or(f32::INFINITY, &score);
    let other = first.and_then(|f| order.iter().find(|&&i| gallery_labels[i] != gallery_labels[f]));
    QueryResult {
        ap_k: ap_at_k(&rel, k, total),
        ap_k_ref: ap_at_k_ref(&rel, k, gallery_labels.len()),
        hit_1: rel.first() == Some(&true),
        ap: average_precision(&rel, total),
        nearest,
        margin: other.map_or(f32::INFINITY, |&i| score(i) - nearest),
    }
}

fn mean_scores(results: &[QueryResult]) -> Scores {
    let m = results.len().max(1) as f64;
    let mean = |f: &dyn Fn(&QueryResult) -> f64| results.iter().map(f).sum::<f64>() / m;
    Scores {
        map_at_k: mean(&|r| r.ap_k),
        map_at_k_ref: mean(&|r| r.ap_k_ref),
        recall_at_1: mean(&|r| if r.hit_1 { 1.0 } else { 0.0 }),
        map: mean(&|r| r.ap),
    }
}

/// Scores from query and gallery embeddings and labels.
pub fn score(queries: &[f32], query_labels: &[u32], gallery: &EmbeddingMatrix, gallery_labels: &[u32], k: usize) -> Scores {
    mean_scores(&rank_all(queries, query_labels, gallery, gallery_labels, k))
}

/// AUROC of `known` scoring above `unknown` (ties count half), by ranks:
/// the Mann-Whitney U statistic over the product of the class sizes.
pub fn auroc(known: &[f32], unknown: &[f32]) -> f64 {
    if known.is_empty() || unknown.is_empty() {
        return f64::NAN;
    }
    let mut all: Vec<(f32, bool)> = known.iter().map(|&s| (s, true)).chain(unknown.iter().map(|&s| (s, false))).collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Mid-ranks (1-based) over runs of equal scores.
    let mut rank_sum_known = 0.0f64;
    let mut i = 0;
    while i < all.len() {
        let j = (i..all.len()).find(|&j| all[j].0 != all[i].0).unwrap_or(all.len());
        let mid = (i + 1 + j) as f64 / 2.0;
        rank_sum_known += mid * all[i..j].iter().filter(|x| x.1).count() as f64;
        i = j;
    }
    let (nk, nu) = (known.len() as f64, unknown.len() as f64);
    (rank_sum_known - nk * (nk + 1.0) / 2.0) / (nk * nu)
}

/// The share of `unknown` accepted (score >= threshold) at the highest
/// threshold that accepts at least 95% of `known` (scores: higher = more known).
pub fn fpr_at_95_tpr(known: &[f32], unknown: &[f32]) -> f64 {
    if known.is_empty() || unknown.is_empty() {
        return f64::NAN;
    }
    let threshold = threshold_at_tpr(known, 0.95);
    unknown.iter().filter(|&&u| u >= threshold).count() as f64 / unknown.len() as f64
}

/// The highest threshold that accepts (score >= threshold) at least `tpr` of
/// `known` (scores: higher = more known); NaN when `known` is empty.
pub fn threshold_at_tpr(known: &[f32], tpr: f64) -> f32 {
    if known.is_empty() {
        return f32::NAN;
    }
    let mut k = known.to_vec();
    k.sort_by(|a, b| b.total_cmp(a));
    let needed = ((tpr * k.len() as f64).ceil() as usize).clamp(1, k.len());
    k[needed - 1]
}

fn rejection(known: &[f32], unknown: &[f32]) -> Rejection {
    Rejection { auroc: auroc(known, unknown), fpr_at_95_tpr: fpr_at_95_tpr(known, unknown) }
}

/// Open-set results from the rankings of known and unknown queries.
fn open_set(known: &[QueryResult], unknown: &[QueryResult]) -> OpenSet {
    // Higher = more likely known: minus the distance; the margin as it is.
    let (kd, ud): (Vec<f32>, Vec<f32>) = (known.iter().map(|r| -r.nearest).collect(), unknown.iter().map(|r| -r.nearest).collect());
    let (km, um): (Vec<f32>, Vec<f32>) = (known.iter().map(|r| r.margin).collect(), unknown.iter().map(|r| r.margin).collect());
    OpenSet {
        known_queries: known.len(),
        unknown_queries: unknown.len(),
        nearest_distance: rejection(&kd, &ud),
        margin: rejection(&km, &um),
        distance_at_95_tpr: -threshold_at_tpr(&kd, 0.95),
    }
}

/// The shares of one view's queries a threshold decides right.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Verdicts {
    /// Known queries accepted (nearest <= threshold).
    pub known_accepted: f64,
    /// Unknown queries rejected (nearest > threshold); NaN without unknowns.
    pub unknown_rejected: f64,
}

/// What one view's queries get from the pooled threshold and from the first
/// view's own.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewVerdicts {
    pub pooled: Verdicts,
    pub first_view: Verdicts,
}

/// The every-sense threshold of a fit on several views (amendment 15 to
/// protocol v2): the score that accepts 95% of the known queries of every
/// view together, and its verdicts in each (the first view, then the others
/// in order).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PooledThreshold {
    pub distance_at_95_tpr: f32,
    pub known_queries: usize,
    pub views: Vec<ViewVerdicts>,
}

fn verdicts(known: &[QueryResult], unknown: &[QueryResult], threshold: f32) -> Verdicts {
    let share = |rs: &[QueryResult], accept: bool| rs.iter().filter(|r| (r.nearest <= threshold) == accept).count() as f64 / rs.len() as f64;
    Verdicts { known_accepted: share(known, true), unknown_rejected: share(unknown, false) }
}

/// The threshold on the pooled known queries of `views` ((known, unknown)
/// results each), with each view's verdicts under it and under `first_view`.
fn pooled_threshold(views: &[(Vec<QueryResult>, Vec<QueryResult>)], first_view: f32) -> PooledThreshold {
    let known: Vec<f32> = views.iter().flat_map(|(k, _)| k.iter().map(|r| -r.nearest)).collect();
    let t = -threshold_at_tpr(&known, 0.95);
    let views = views.iter().map(|(k, u)| ViewVerdicts { pooled: verdicts(k, u, t), first_view: verdicts(k, u, first_view) }).collect();
    PooledThreshold { distance_at_95_tpr: t, known_queries: known.len(), views }
}

/// Embeds every sample of a split on `keys`; rows in sample order.
pub fn embed_split(
    bundles: &BundleSet,
    split: &DatasetSplit,
    keys: &[SideKey],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Vec<Vec<f32>>>, EvalError> {
    let total = split.samples.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    split
        .samples
        .par_iter()
        .map(|s| {
            let bytes = s.read()?;
            let data = SensorData::from_bytes(&bytes).map_err(GalleryError::from)?;
            let e = embed_sides(bundles, keys, &data, WindowStart::Beginning).map_err(GalleryError::from)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if n % 64 == 0 || n == total {
                progress(n, total);
            }
            Ok(e)
        })
        .collect()
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("--unknown-objects {unknown} leaves no object in the gallery: the dataset has {objects}")]
    TooManyUnknown { unknown: usize, objects: usize },
    #[error(transparent)]
    Split(#[from] crate::dataset::split::SplitError),
    #[error(transparent)]
    Gallery(#[from] GalleryError),
}

/// Every configuration's scores, and open-set results when objects were held out.
#[derive(Debug, Clone)]
pub struct EvalReport {
    /// Which enrolled senses the queries were compared with.
    pub evidence: Evidence,
    pub scores: BTreeMap<Configuration, Scores>,
    pub open_set: BTreeMap<Configuration, OpenSet>,
    /// The objects left out of the gallery (the last `unknown_objects` by id).
    pub unknown_objects: Vec<String>,
    /// Under `Evidence::All`: each configuration's rule (the bundles', equal
    /// weights where they have none, or the one fitted on these data).
    pub rules: BTreeMap<Configuration, FusionRule>,
    /// Under a fit on further catalogues (`Ranking::fit_also`) with unknown
    /// objects: the threshold read on every view's known queries, pooled.
    pub pooled: BTreeMap<Configuration, PooledThreshold>,
    /// Without a fit, with unknown objects: the bundles' stored threshold of
    /// each configuration (this evidence's) and what it decides on these data.
    pub at_bundle_threshold: BTreeMap<Configuration, (f32, Verdicts)>,
}

/// How `evaluate` ranks: which evidence, and under `Evidence::All` whether
/// to fit each configuration's rule on these data (validation objects only),
/// and on which further catalogues' known queries besides (`fit_also`: the
/// rule maximises the mean objective over all of them, and a threshold is
/// also read on all their known queries pooled, `EvalReport::pooled`; the
/// reported scores and `open_set` stay the first catalogue's).
#[derive(Debug, Clone, Copy)]
pub struct Ranking<'a> {
    pub evidence: Evidence,
    pub fit: bool,
    pub fit_also: &'a [PathBuf],
    /// The sensing profile whose stored thresholds `at_bundle_threshold`
    /// judges by (None: the nominal ones).
    pub profile: Option<&'a str>,
}

impl Default for Ranking<'_> {
    /// The paper's ranking (what its tables use).
    fn default() -> Self {
        Ranking { evidence: Evidence::CrossModal, fit: false, fit_also: &[], profile: None }
    }
}

/// Distances of every query to every gallery entry on each compared pair
/// (`rows[p]`: queries x entries, row-major).
struct PairDistances {
    pairs: Vec<Pair>,
    rows: Vec<Vec<f32>>,
    entries: usize,
}

/// What the fused rankings need besides the distances.
struct Labels {
    query: Vec<u32>,
    gallery: Vec<u32>,
    /// Dense object index of each gallery entry.
    objects: Vec<usize>,
    counts: BTreeMap<u32, usize>,
    k: usize,
}

/// Every query's result under the fused rule `weights` (one per pair of `pd`).
fn fused_results(pd: &PairDistances, weights: &[f32], aggregate: Aggregate, l: &Labels, queries: &[usize]) -> Vec<QueryResult> {
    let n = pd.entries;
    queries
        .par_iter()
        .map(|&qi| {
            let rows: Vec<&[f32]> = pd.rows.iter().zip(weights).map(|(r, w)| if *w > 0.0 { &r[qi * n..(qi + 1) * n] } else { &[][..] }).collect();
            let scores = evidence::fuse(&rows, weights, &l.objects, aggregate);
            let order = evidence::rank(&scores);
            let label = l.query[qi];
            query_result(&order, |i| scores[i].0, label, &l.gallery, l.counts.get(&label).copied().unwrap_or(0), l.k)
        })
        .collect()
}

/// The weights tried for each pair when fitting.
const WEIGHT_GRID: [f32; 6] = [0.0, 0.25, 0.5, 1.0, 2.0, 4.0];

/// The rule with the best MAP@k (Recall@1 breaking ties), averaged over the
/// known queries of every view (each with its distances on the same pairs):
/// coordinate ascent over `WEIGHT_GRID` from equal weights, two sweeps, for
/// each aggregation. Only for validation objects.
fn fit_rule(views: &[(&PairDistances, &View)]) -> FusionRule {
    let objective = |w: &[f32], agg| {
        let per_view = views.iter().map(|(pd, v)| {
            let s = mean_scores(&fused_results(pd, w, agg, &v.labels, &v.known));
            s.map_at_k + 1e-3 * s.recall_at_1
        });
        per_view.sum::<f64>() / views.len().max(1) as f64
    };
    let pairs = &views[0].0.pairs;
    let mut best: Option<(f64, Vec<f32>, Aggregate)> = None;
    for agg in [Aggregate::Min, Aggregate::Mean] {
        let mut w = vec![1.0f32; pairs.len()];
        let mut score = objective(&w, agg);
        for _sweep in 0..2 {
            for p in 0..w.len() {
                for v in WEIGHT_GRID {
                    let mut t = w.clone();
                    t[p] = v;
                    if t.iter().all(|x| *x == 0.0) {
                        continue;
                    }
                    let s = objective(&t, agg);
                    if s > score + 1e-9 {
                        (score, w) = (s, t);
                    }
                }
            }
        }
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, w, agg));
        }
    }
    let (_, w, aggregate) = best.expect("two aggregations tried");
    FusionRule { weights: pairs.iter().copied().zip(w).collect(), aggregate }
}

/// The pairs `c` is ranked on: its own (cross-modal), or under `Evidence::All`
/// the candidates its bundle can embed (when fitting) or its rule's.
fn pairs_of(bundles: &BundleSet, c: Configuration, r: Ranking) -> Result<(String, Vec<Pair>, Option<FusionRule>), EvalError> {
    let b = bundles.for_configuration(c).map_err(|e| GalleryError::from(crate::pipeline::PipelineError::from(e)))?;
    let own = Pair { query: c.query, enrolled: c.retrieval };
    let rule = match (r.evidence, r.fit) {
        (Evidence::CrossModal, _) => return Ok((b.name().to_string(), vec![own], None)),
        (Evidence::All, true) => None,
        (Evidence::All, false) => Some(bundles.fusion_rule(c).map_or_else(|| FusionRule::equal(c), |(rule, _)| rule)),
    };
    let pairs: Vec<Pair> = match &rule {
        Some(rule) => rule.weights.iter().map(|(p, _)| *p).collect(),
        None => evidence::candidate_pairs(c),
    };
    let pairs = pairs.into_iter().filter(|p| b.manifest.can_embed(p.query) && b.manifest.can_embed(p.enrolled)).collect();
    Ok((b.name().to_string(), pairs, rule))
}

/// Adds `key` to `list` once; its index.
fn key_index(list: &mut Vec<SideKey>, key: SideKey) -> usize {
    list.iter().position(|k| *k == key).unwrap_or_else(|| {
        list.push(key);
        list.len() - 1
    })
}

/// One catalogue embedded on every planned side: query and gallery
/// embeddings (`[key][sample]`), labels, and which queries are known.
struct View {
    q_emb: Vec<Vec<Vec<f32>>>,
    g_emb: Vec<Vec<Vec<f32>>>,
    labels: Labels,
    known: Vec<usize>,
    unknown_q: Vec<usize>,
    unknown_objects: Vec<String>,
}

impl View {
    /// Embeds `data_dir`'s splits on the planned sides, the last
    /// `unknown_objects` objects (by id) left out of the gallery.
    fn load(
        bundles: &BundleSet,
        data_dir: &Path,
        (gallery_split, query_split): (&str, &str),
        (k, unknown_objects): (usize, usize),
        (q_keys, g_keys): (&[SideKey], &[SideKey]),
        progress: &(dyn Fn(&str, usize, usize) + Sync),
    ) -> Result<View, EvalError> {
        let mut gs = DatasetSplit::open(data_dir, gallery_split)?;
        let qs = DatasetSplit::open(data_dir, query_split)?;
        let unknown = held_out(&gs, &qs, unknown_objects)?;
        gs.samples.retain(|s| !unknown.contains(&s.object_id));
        let g_emb = embed_split(bundles, &gs, g_keys, &|d, t| progress(gallery_split, d, t))?;
        let q_emb = embed_split(bundles, &qs, q_keys, &|d, t| progress(query_split, d, t))?;
        let gallery: Vec<u32> = gs.samples.iter().map(|s| s.label).collect();
        let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
        for &l in &gallery {
            *counts.entry(l).or_default() += 1;
        }
        let objects = evidence::object_indices(gs.samples.iter().map(|s| s.object_id.as_str()));
        let labels = Labels { query: qs.samples.iter().map(|s| s.label).collect(), gallery, objects, counts, k };
        let (known, unknown_q) = (0..qs.samples.len()).partition(|&i| !unknown.contains(&qs.samples[i].object_id));
        Ok(View { q_emb, g_emb, labels, known, unknown_q, unknown_objects: unknown.into_iter().collect() })
    }

    /// The queries' embeddings on query side `qi`, row-major.
    fn queries(&self, qi: usize) -> Vec<f32> {
        self.q_emb.iter().flat_map(|e| e[qi].iter().copied()).collect()
    }

    /// The gallery on enrolled side `gi`.
    fn gallery(&self, gi: usize) -> Result<EmbeddingMatrix, EvalError> {
        let rows = self.g_emb.iter().flat_map(|e| e[gi].iter().copied()).collect();
        Ok(EmbeddingMatrix::from_rows(self.g_emb.first().map_or(0, |e| e[gi].len()), rows).map_err(GalleryError::from)?)
    }

    /// Every query's distances to every entry on each pair (`ix`: its sides).
    fn pair_distances(&self, pairs: &[Pair], ix: &[(usize, usize)]) -> Result<PairDistances, EvalError> {
        let mut rows = Vec::with_capacity(ix.len());
        for &(qi, gi) in ix {
            rows.push(self.gallery(gi)?.distances_batch(&self.queries(qi)).map_err(GalleryError::from)?);
        }
        Ok(PairDistances { pairs: pairs.to_vec(), rows, entries: self.labels.gallery.len() })
    }
}

/// Runs the protocol for every configuration the bundles serve, with the last
/// `unknown_objects` objects (by id) left out of the gallery as unknowns,
/// ranked as `ranking` says.
pub fn evaluate(
    bundles: &BundleSet,
    data_dir: &Path,
    splits: (&str, &str),
    k: usize,
    unknown_objects: usize,
    ranking: Ranking,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<EvalReport, EvalError> {
    let mut q_keys: Vec<SideKey> = Vec::new();
    let mut g_keys: Vec<SideKey> = Vec::new();
    let mut plans = Vec::new();
    for c in bundles.configurations() {
        let (bundle, pairs, rule) = pairs_of(bundles, c, ranking)?;
        let key = |side| SideKey { bundle: bundle.clone(), side };
        let ix: Vec<(usize, usize)> = pairs.iter().map(|p| (key_index(&mut q_keys, key(p.query)), key_index(&mut g_keys, key(p.enrolled)))).collect();
        plans.push((c, pairs, ix, rule));
    }
    let keys = (&q_keys[..], &g_keys[..]);
    let view = View::load(bundles, data_dir, splits, (k, unknown_objects), keys, progress)?;
    // the further catalogues a fitted rule also reads (never under the paper's ranking)
    let fit_also = if ranking.fit && ranking.evidence == Evidence::All { ranking.fit_also } else { &[] };
    let also: Vec<View> = fit_also.iter().map(|d| View::load(bundles, d, splits, (k, unknown_objects), keys, progress)).collect::<Result<_, _>>()?;
    let mut report = EvalReport { evidence: ranking.evidence, scores: BTreeMap::new(), open_set: BTreeMap::new(), unknown_objects: view.unknown_objects.clone(), rules: BTreeMap::new(), pooled: BTreeMap::new(), at_bundle_threshold: BTreeMap::new() };
    let (known, unknown_q) = (&view.known, &view.unknown_q);
    let stored = |c| bundles.stored_threshold(c, ranking.evidence, ranking.profile).map(|t| t.value());
    for (c, pairs, ix, rule) in plans {
        if ranking.evidence == Evidence::CrossModal {
            // The paper's ranking, entry by entry.
            let (qi, gi) = ix[0];
            let results = rank_all(&view.queries(qi), &view.labels.query, &view.gallery(gi)?, &view.labels.gallery, k);
            let pick = |ids: &[usize]| ids.iter().map(|&i| results[i]).collect::<Vec<QueryResult>>();
            let (known_r, unknown_r) = (pick(known), pick(unknown_q));
            report.scores.insert(c, mean_scores(&known_r));
            if !unknown_q.is_empty() {
                report.open_set.insert(c, open_set(&known_r, &unknown_r));
                if let Some(t) = stored(c) {
                    report.at_bundle_threshold.insert(c, (t, verdicts(&known_r, &unknown_r, t)));
                }
            }
            continue;
        }
        let stored = if ranking.fit { None } else { stored(c) };
        rank_fused(&mut report, c, (&pairs, &ix), (rule, stored), &view, &also)?;
    }
    Ok(report)
}

/// One configuration under `Evidence::All`: its rule (`None`: fitted on
/// `view` and `also`), scores and open set on `view`, where `also` joined
/// the fit the threshold on every view's known queries pooled, and where the
/// bundles store a threshold (`stored`) its verdicts on `view`.
fn rank_fused(
    report: &mut EvalReport,
    c: Configuration,
    (pairs, ix): (&[Pair], &[(usize, usize)]),
    (rule, stored): (Option<FusionRule>, Option<f32>),
    view: &View,
    also: &[View],
) -> Result<(), EvalError> {
    let pd = view.pair_distances(pairs, ix)?;
    let others = match rule {
        Some(_) => Vec::new(),
        None => also.iter().map(|v| v.pair_distances(pairs, ix)).collect::<Result<Vec<_>, _>>()?,
    };
    let rule = rule.unwrap_or_else(|| fit_rule(&std::iter::once((&pd, view)).chain(others.iter().zip(also)).collect::<Vec<_>>()));
    let results_of = |pd: &PairDistances, v: &View, queries: &[usize]| {
        let w: Vec<f32> = pd.pairs.iter().map(|p| rule.weights.iter().find(|(q, _)| q == p).map_or(0.0, |(_, w)| *w)).collect();
        fused_results(pd, &w, rule.aggregate, &v.labels, queries)
    };
    let known_r = results_of(&pd, view, &view.known);
    report.scores.insert(c, mean_scores(&known_r));
    if !view.unknown_q.is_empty() {
        let mut per_view = vec![(known_r, results_of(&pd, view, &view.unknown_q))];
        let own = open_set(&per_view[0].0, &per_view[0].1);
        if let Some(t) = stored {
            report.at_bundle_threshold.insert(c, (t, verdicts(&per_view[0].0, &per_view[0].1, t)));
        }
        if !others.is_empty() {
            per_view.extend(others.iter().zip(also).map(|(p, v)| (results_of(p, v, &v.known), results_of(p, v, &v.unknown_q))));
            report.pooled.insert(c, pooled_threshold(&per_view, own.distance_at_95_tpr));
        }
        report.open_set.insert(c, own);
    }
    report.rules.insert(c, rule);
    Ok(())
}

/// The last `count` object ids (sorted) of the two splits together.
fn held_out(gallery: &DatasetSplit, queries: &DatasetSplit, count: usize) -> Result<std::collections::BTreeSet<String>, EvalError> {
    let ids: std::collections::BTreeSet<&String> = gallery.samples.iter().chain(&queries.samples).map(|s| &s.object_id).collect();
    if count >= ids.len() && count > 0 {
        return Err(EvalError::TooManyUnknown { unknown: count, objects: ids.len() });
    }
    Ok(ids.into_iter().rev().take(count).cloned().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A view of two objects with one gallery entry each and one query each,
    /// ranked on two pairs whose distances are `d[pair][query][entry]`.
    fn two_object_view(d: [[[f32; 2]; 2]; 2]) -> (PairDistances, View) {
        use crate::modality::{Modality, Side};
        let pairs = vec![
            Pair { query: Side::Single(Modality::Vision), enrolled: Side::Single(Modality::Vision) },
            Pair { query: Side::Single(Modality::Vision), enrolled: Side::Single(Modality::Touch) },
        ];
        let rows = d.iter().map(|p| p.iter().flatten().copied().collect()).collect();
        let labels = Labels { query: vec![0, 1], gallery: vec![0, 1], objects: vec![0, 1], counts: BTreeMap::from([(0, 1), (1, 1)]), k: 5 };
        let view = View { q_emb: vec![], g_emb: vec![], labels, known: vec![0, 1], unknown_q: vec![], unknown_objects: vec![] };
        (PairDistances { pairs, rows, entries: 2 }, view)
    }

    #[test]
    fn a_rule_fitted_on_two_views_serves_both_where_one_view_alone_would_not() {
        // view a: pair 0 tells the objects apart, pair 1 points the wrong way (right iff w0 > w1);
        // view b (the same objects sensed worse): pair 0 points the wrong way, weakly; pair 1 tells them apart
        // (right iff 1.2 w0 < 2 w1)
        let (pa, a) = two_object_view([[[0.0, 2.0], [2.0, 0.0]], [[2.0, 0.0], [0.0, 2.0]]]);
        let (pb, b) = two_object_view([[[1.2, 0.0], [0.0, 1.2]], [[0.0, 2.0], [2.0, 0.0]]]);
        let weights = |r: &FusionRule| r.weights.iter().map(|(_, w)| *w).collect::<Vec<f32>>();
        let map = |r: &FusionRule, (pd, v): (&PairDistances, &View)| mean_scores(&fused_results(pd, &weights(r), r.aggregate, &v.labels, &v.known)).map_at_k;
        let alone = fit_rule(&[(&pa, &a)]);
        let both = fit_rule(&[(&pa, &a), (&pb, &b)]);
        // alone: pair 0 up to 2 ranks view a right and view b wrong
        assert_eq!(weights(&alone), [2.0, 1.0]);
        assert_eq!((map(&alone, (&pa, &a)), map(&alone, (&pb, &b))), (1.0, 0.5));
        // both: the mean over the views is higher than the one-view rule's
        assert_eq!(weights(&both), [1.0, 1.0]);
        let mean = |r: &FusionRule| (map(r, (&pa, &a)) + map(r, (&pb, &b))) / 2.0;
        assert!(mean(&both) > mean(&alone), "{} vs {}", mean(&both), mean(&alone));
        // the same view twice is the one view
        assert_eq!(weights(&fit_rule(&[(&pa, &a), (&pa, &a)])), weights(&alone));
    }

    #[test]
    fn the_pooled_threshold_accepts_95_percent_of_every_view_together() {
        let at = |d: f32| QueryResult { ap_k: 1.0, ap_k_ref: 1.0, hit_1: true, ap: 1.0, nearest: d, margin: 0.0 };
        let results = |ds: &[f32]| ds.iter().map(|&d| at(d)).collect::<Vec<_>>();
        // view a: known at distances 1..=20 (its own 95% threshold: 19); view b, sensed worse: 11..=30
        let a: Vec<f32> = (1..=20).map(|d| d as f32).collect();
        let b: Vec<f32> = (11..=30).map(|d| d as f32).collect();
        let views = [(results(&a), results(&[25.0, 35.0])), (results(&b), results(&[18.0, 40.0]))];
        let p = pooled_threshold(&views, 19.0);
        // 38 of the 40 pooled known distances lie at or below 28 (1..=10, 11..=20 twice, 21..=28), 37 below it
        assert_eq!((p.distance_at_95_tpr, p.known_queries), (28.0, 40));
        let v = |known_accepted, unknown_rejected| Verdicts { known_accepted, unknown_rejected };
        assert_eq!(p.views[0], ViewVerdicts { pooled: v(1.0, 0.5), first_view: v(0.95, 1.0) });
        assert_eq!(p.views[1], ViewVerdicts { pooled: v(0.9, 0.5), first_view: v(0.45, 0.5) });
        // one view alone: the threshold is that view's own
        assert_eq!(pooled_threshold(&views[..1], 19.0).distance_at_95_tpr, 19.0);
    }

    #[test]
    fn ap_definitions_on_hand_worked_rankings() {
        // relevant at ranks 1, 3: P(1)=1, P(3)=2/3
        let r = [true, false, true, false, false, false];
        assert!((ap_at_k(&r, 5, 4) - (1.0 + 2.0 / 3.0) / 4.0).abs() < 1e-12);
        assert!((ap_at_k(&r, 5, 40) - (1.0 + 2.0 / 3.0) / 5.0).abs() < 1e-12);
        assert!((ap_at_k(&r, 5, 2) - (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
        assert!((average_precision(&r, 4) - (1.0 + 2.0 / 3.0) / 4.0).abs() < 1e-12);
        assert_eq!(ap_at_k(&[false; 5], 5, 9), 0.0);
        assert_eq!(ap_at_k(&[true; 10], 5, 10), 1.0);
        assert_eq!(average_precision(&[false; 3], 0), 0.0);
        // only the top k count
        assert_eq!(ap_at_k(&[false, false, false, false, false, true], 5, 1), 0.0);
        // One enrolled sample at rank 1: the paper's normaliser gives 1, the reference's 1/5.
        let one = [true, false, false, false, false, false];
        assert_eq!(ap_at_k(&one, 5, 1), 1.0);
        assert!((ap_at_k_ref(&one, 5, 100) - 0.2).abs() < 1e-12);
        assert!((ap_at_k_ref(&one, 5, 2) - 0.5).abs() < 1e-12, "a gallery smaller than k normalises by its size");
        assert_eq!(ap_at_k_ref(&one, 5, 0), 0.0);
    }

    /// Naive AUROC: every (known, unknown) pair, ties half.
    fn auroc_pairs(known: &[f32], unknown: &[f32]) -> f64 {
        let mut s = 0.0;
        for &k in known {
            for &u in unknown {
                s += if k > u { 1.0 } else if k == u { 0.5 } else { 0.0 };
            }
        }
        s / (known.len() * unknown.len()) as f64
    }

    #[test]
    fn auroc_by_ranks_matches_the_pairwise_count() {
        let mut rng = crate::dataset::rng::Rng::new(11);
        for trial in 0..20 {
            // Coarse values so that ties occur.
            let known: Vec<f32> = (0..30 + trial).map(|_| (rng.range(0.0, 10.0) + 2.0).round()).collect();
            let unknown: Vec<f32> = (0..17).map(|_| rng.range(0.0, 10.0).round()).collect();
            assert!((auroc(&known, &unknown) - auroc_pairs(&known, &unknown)).abs() < 1e-12, "trial {trial}");
        }
        assert_eq!(auroc(&[2.0, 3.0], &[0.0, 1.0]), 1.0);
        assert_eq!(auroc(&[0.0], &[1.0]), 0.0);
        assert!(auroc(&[], &[1.0]).is_nan());
    }

    #[test]
    fn fpr_at_95_tpr_on_a_hand_worked_case() {
        // 20 known scores 1..=20: accepting 95% (19) puts the threshold at 2.
        let known: Vec<f32> = (1..=20).map(|x| x as f32).collect();
        assert_eq!(fpr_at_95_tpr(&known, &[0.0, 1.0, 1.5, 2.0, 3.0]), 2.0 / 5.0);
        assert_eq!(fpr_at_95_tpr(&known, &[-1.0]), 0.0);
        // Naive check: the threshold accepts >= 95% of known, one step higher would not.
        let t = 2.0f32;
        assert!(known.iter().filter(|&&k| k >= t).count() as f64 >= 0.95 * 20.0);
        assert!((known.iter().filter(|&&k| k > t).count() as f64) < 0.95 * 20.0);
        assert_eq!(threshold_at_tpr(&known, 0.95), t);
        assert_eq!(threshold_at_tpr(&known, 1.0), 1.0);
        assert_eq!(threshold_at_tpr(&known, 0.5), 11.0);
        assert!(threshold_at_tpr(&[], 0.95).is_nan());
    }

    #[test]
    fn rankings_give_recall_at_1_and_the_margin_to_another_object() {
        let gallery = EmbeddingMatrix::from_rows(1, vec![0.0, 1.0, 5.0]).unwrap();
        let labels = [0, 0, 1];
        let r = rank_all(&[0.2, 4.0], &[0, 0], &gallery, &labels, 5);
        assert!(r[0].hit_1 && !r[1].hit_1);
        // Euclidean distances: 0.2 to the nearest, 4.8 to the other object's item.
        assert!((r[0].nearest - 0.2).abs() < 1e-5 && (r[0].margin - 4.6).abs() < 1e-4, "{:?}", r[0]);
        // Both relevant items lead a 3-item gallery: 2/min(5, 3) under the reference normaliser.
        assert!((r[0].ap_k - 1.0).abs() < 1e-12 && (r[0].ap_k_ref - 2.0 / 3.0).abs() < 1e-12);
        let s = mean_scores(&r);
        assert_eq!(s.recall_at_1, 0.5);
    }
}
