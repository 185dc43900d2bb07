//! Evidence from every sense: how a gallery object is scored when the robot
//! enrolled it by seeing, touching and hearing it. Under `Evidence::All` a
//! query is compared with the enrolled samples on every pair of one of its
//! senses and one enrolled sense (same-sense pairs included) and on its
//! configuration's own `query->retrieval` pair; an entry's score is the
//! weighted mean of those distances, and an object's score aggregates its
//! entries' (the nearest, or the mean). `Evidence::CrossModal` is the paper's
//! ranking: the configuration's one pair, entry by entry. Pure arithmetic on
//! distances: no bundles, no gallery.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::modality::{Configuration, Modality, Side};

/// Which enrolled senses a query is compared with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Evidence {
    /// The paper's ranking: the query side against the retrieval side only.
    CrossModal,
    /// Every pair of a query sense and an enrolled sense, fused.
    #[default]
    All,
}

impl Evidence {
    pub fn name(self) -> &'static str {
        match self {
            Evidence::CrossModal => "cross_modal",
            Evidence::All => "all",
        }
    }
}

impl std::str::FromStr for Evidence {
    type Err = EvidenceError;

    fn from_str(s: &str) -> Result<Self, EvidenceError> {
        match s {
            "cross_modal" | "cross-modal" => Ok(Evidence::CrossModal),
            "all" => Ok(Evidence::All),
            other => Err(EvidenceError::Unknown(other.into())),
        }
    }
}

impl std::fmt::Display for Evidence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EvidenceError {
    #[error("evidence `{0}`: expected all or cross_modal")]
    Unknown(String),
    #[error("evidence pair `{0}`: expected QUERY->ENROLLED sides")]
    BadPair(String),
    #[error("evidence of {config}: weight of {pair} must be finite and >= 0, and one must be > 0")]
    BadWeight { config: String, pair: String },
}

/// How an object's entries make its score.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Aggregate {
    /// The nearest entry's score.
    #[default]
    Min,
    /// The mean of its entries' scores.
    Mean,
}

/// One compared pair: a query side and an enrolled side (in the bundle
/// serving the configuration).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Pair {
    pub query: Side,
    pub enrolled: Side,
}

impl Pair {
    pub fn name(&self) -> String {
        format!("{}->{}", self.query, self.enrolled)
    }

    pub fn parse(s: &str) -> Result<Pair, EvidenceError> {
        let bad = || EvidenceError::BadPair(s.into());
        let (q, e) = s.split_once("->").ok_or_else(bad)?;
        Ok(Pair { query: q.parse().map_err(|_| bad())?, enrolled: e.parse().map_err(|_| bad())? })
    }
}

/// The pairs `evidence: all` compares for `c`: each single sense of its
/// query with each single enrolled sense, then its own pair (when a side of
/// it is a pair), in that order.
pub fn candidate_pairs(c: Configuration) -> Vec<Pair> {
    let mut out: Vec<Pair> = Vec::new();
    for q in c.query.modalities() {
        for e in Modality::ALL {
            out.push(Pair { query: Side::Single(q), enrolled: Side::Single(e) });
        }
    }
    let own = Pair { query: c.query, enrolled: c.retrieval };
    if !out.contains(&own) {
        out.push(own);
    }
    out
}

/// The fused rule of one configuration: a weight per pair and the aggregation.
#[derive(Clone, Debug, PartialEq)]
pub struct FusionRule {
    pub weights: Vec<(Pair, f32)>,
    pub aggregate: Aggregate,
}

impl FusionRule {
    /// Equal weights over `candidate_pairs`, nearest entry per object (what a
    /// bundle without fitted weights gets).
    pub fn equal(c: Configuration) -> FusionRule {
        FusionRule { weights: candidate_pairs(c).into_iter().map(|p| (p, 1.0)).collect(), aggregate: Aggregate::Min }
    }

    /// The paper's ranking as a rule: the configuration's pair alone, entry by entry.
    pub fn cross_modal(c: Configuration) -> FusionRule {
        FusionRule { weights: vec![(Pair { query: c.query, enrolled: c.retrieval }, 1.0)], aggregate: Aggregate::Min }
    }

    /// The pairs with a weight above 0 (the ones worth computing).
    pub fn active(&self) -> impl Iterator<Item = &(Pair, f32)> {
        self.weights.iter().filter(|(_, w)| *w > 0.0)
    }

    /// The stored form (`bundle.json` `evidence`), and back.
    pub fn to_stored(&self) -> StoredFusion {
        StoredFusion { weights: self.weights.iter().map(|(p, w)| (p.name(), *w)).collect(), aggregate: self.aggregate, threshold: None }
    }

    pub fn from_stored(c: Configuration, s: &StoredFusion) -> Result<FusionRule, EvidenceError> {
        let mut weights = Vec::with_capacity(s.weights.len());
        for (name, &w) in &s.weights {
            if !(w.is_finite() && w >= 0.0) {
                return Err(EvidenceError::BadWeight { config: c.name(), pair: name.clone() });
            }
            weights.push((Pair::parse(name)?, w));
        }
        if !weights.iter().any(|(_, w)| *w > 0.0) {
            return Err(EvidenceError::BadWeight { config: c.name(), pair: "every pair".into() });
        }
        Ok(FusionRule { weights, aggregate: s.aggregate })
    }
}

/// A configuration's fitted rule in `bundle.json` (`evidence` keyed by
/// configuration name), with the unknown-object threshold on its fused score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredFusion {
    /// `query->enrolled` side names to weights.
    pub weights: BTreeMap<String, f32>,
    pub aggregate: Aggregate,
    /// The fused score above which the best object is unknown (calibrated).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f32>,
}

/// Each entry's fused score from per-pair distances (`dists[p][entry]`, one
/// row per weight, in the rule's order; a row may be empty when its weight
/// is 0), then each object's score over its entries (`objects[entry]`: a
/// dense object index). Returns (object score, entry score) per entry.
pub fn fuse(dists: &[&[f32]], weights: &[f32], objects: &[usize], aggregate: Aggregate) -> Vec<(f32, f32)> {
    let n = objects.len();
    let total: f32 = weights.iter().filter(|w| **w > 0.0).sum();
    let mut entry = vec![0.0f32; n];
    for (d, &w) in dists.iter().zip(weights) {
        if w > 0.0 {
            for (e, x) in entry.iter_mut().zip(d.iter()) {
                *e += w * x;
            }
        }
    }
    for e in &mut entry {
        *e /= total;
    }
    let n_obj = objects.iter().copied().max().map_or(0, |m| m + 1);
    let mut acc = vec![(f32::INFINITY, 0.0f32, 0u32); n_obj];
    for (&o, &e) in objects.iter().zip(&entry) {
        let a = &mut acc[o];
        a.0 = a.0.min(e);
        a.1 += e;
        a.2 += 1;
    }
    let object = |o: usize| match aggregate {
        Aggregate::Min => acc[o].0,
        Aggregate::Mean => acc[o].1 / acc[o].2 as f32,
    };
    objects.iter().zip(&entry).map(|(&o, &e)| (object(o), e)).collect()
}

/// Entry indices best first: by object score, then entry score, then index
/// (so an object's entries come together, its nearest first).
pub fn rank(scores: &[(f32, f32)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[a].0.total_cmp(&scores[b].0).then(scores[a].1.total_cmp(&scores[b].1)).then(a.cmp(&b)));
    order
}

/// Dense object indices of entries by their object ids (first seen, first index).
pub fn object_indices<'a>(ids: impl IntoIterator<Item = &'a str>) -> Vec<usize> {
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    ids.into_iter()
        .map(|id| {
            let n = seen.len();
            *seen.entry(id).or_insert(n)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(s: &str) -> Configuration {
        s.parse().unwrap()
    }

    #[test]
    fn candidate_pairs_cover_every_query_sense_and_enrolled_sense_and_the_own_pair() {
        let names: Vec<String> = candidate_pairs(c("touch->vision")).iter().map(Pair::name).collect();
        assert_eq!(names, ["touch->vision", "touch->touch", "touch->audio"]);
        let names: Vec<String> = candidate_pairs(c("vision+touch->audio")).iter().map(Pair::name).collect();
        assert_eq!(names.len(), 7);
        assert_eq!(names.last().unwrap(), "vision+touch->audio");
        let names: Vec<String> = candidate_pairs(c("audio->vision+touch")).iter().map(Pair::name).collect();
        assert_eq!(names, ["audio->vision", "audio->touch", "audio->audio", "audio->vision+touch"]);
        for p in candidate_pairs(c("vision+touch->audio")) {
            assert_eq!(Pair::parse(&p.name()).unwrap(), p);
        }
    }

    /// A naive re-implementation: each entry's weighted mean, each object's min or mean.
    fn naive(d: &[Vec<f32>], w: &[f32], objects: &[usize], agg: Aggregate) -> Vec<(f32, f32)> {
        let entry: Vec<f32> = (0..objects.len()).map(|i| d.iter().zip(w).map(|(r, w)| w * r[i]).sum::<f32>() / w.iter().sum::<f32>()).collect();
        objects
            .iter()
            .enumerate()
            .map(|(i, &o)| {
                let mine: Vec<f32> = objects.iter().zip(&entry).filter(|(x, _)| **x == o).map(|(_, e)| *e).collect();
                let obj = match agg {
                    Aggregate::Min => mine.iter().copied().fold(f32::INFINITY, f32::min),
                    Aggregate::Mean => mine.iter().sum::<f32>() / mine.len() as f32,
                };
                (obj, entry[i])
            })
            .collect()
    }

    #[test]
    fn fused_scores_match_a_naive_computation_and_rank_objects_together() {
        let d = vec![vec![1.0, 0.2, 0.9, 0.5], vec![0.1, 0.8, 0.4, 0.7]];
        let objects = object_indices(["a", "b", "a", "b"]);
        assert_eq!(objects, [0, 1, 0, 1]);
        for agg in [Aggregate::Min, Aggregate::Mean] {
            let w = [2.0, 1.0];
            let rows: Vec<&[f32]> = d.iter().map(|r| r.as_slice()).collect();
            let got = fuse(&rows, &w, &objects, agg);
            for (g, n) in got.iter().zip(naive(&d, &w, &objects, agg)) {
                assert!((g.0 - n.0).abs() < 1e-6 && (g.1 - n.1).abs() < 1e-6, "{agg:?}: {got:?}");
            }
        }
        // entries 0.7, 0.4, 0.733, 0.567: object b (min 0.4) before a (min 0.7), b's nearest first
        let rows: Vec<&[f32]> = d.iter().map(|r| r.as_slice()).collect();
        assert_eq!(rank(&fuse(&rows, &[2.0, 1.0], &objects, Aggregate::Min)), [1, 3, 0, 2]);
        // a zero weight drops its pair (its row may even be empty)
        let only_second = fuse(&[&[], &d[1]], &[0.0, 1.0], &objects, Aggregate::Min);
        assert_eq!(rank(&only_second), [0, 2, 3, 1]);
    }

    #[test]
    fn stored_rules_round_trip_and_bad_weights_are_refused() {
        let rule = FusionRule { weights: vec![(Pair::parse("touch->touch").unwrap(), 2.0), (Pair::parse("touch->vision").unwrap(), 0.5)], aggregate: Aggregate::Mean };
        let back = FusionRule::from_stored(c("touch->vision"), &rule.to_stored()).unwrap();
        assert_eq!(back.aggregate, Aggregate::Mean);
        assert_eq!(back.weights.len(), 2);
        let mut bad = rule.to_stored();
        bad.weights.insert("touch->audio".into(), f32::NAN);
        assert!(matches!(FusionRule::from_stored(c("touch->vision"), &bad), Err(EvidenceError::BadWeight { .. })));
        let zero = StoredFusion { weights: [("touch->touch".to_string(), 0.0)].into(), aggregate: Aggregate::Min, threshold: None };
        assert!(FusionRule::from_stored(c("touch->vision"), &zero).is_err());
        assert!(matches!(Pair::parse("touch"), Err(EvidenceError::BadPair(_))));
        assert_eq!("cross_modal".parse::<Evidence>().unwrap(), Evidence::CrossModal);
        assert!("some".parse::<Evidence>().is_err());
    }
}
