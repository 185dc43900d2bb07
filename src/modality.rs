//! Modality and configuration names: parsing (with aliases, any pair order)
//! and the canonical spelling `query->retrieval` with pair modalities joined
//! by `+` in the order vision, touch, audio.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};


/// A modality, side or configuration name that does not parse.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModalityError {
    #[error("unknown modality {0:?} (vision, touch, audio; aliases visual, tactile)")]
    UnknownModality(String),
    #[error("modality {0} appears twice in one side")]
    RepeatedModality(String),
    #[error("a side has one or two modalities, not {0}")]
    SideSize(usize),
    #[error("configuration {0:?} has no `->` between query and retrieval")]
    NoArrow(String),
    #[error("modality {0} is on both the query and the retrieval side")]
    Overlap(String),
}

/// One sensing modality. The derive order is the canonical order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Modality {
    Vision,
    Touch,
    Audio,
}

impl Modality {
    pub const ALL: [Modality; 3] = [Modality::Vision, Modality::Touch, Modality::Audio];

    pub fn name(self) -> &'static str {
        match self {
            Modality::Vision => "vision",
            Modality::Touch => "touch",
            Modality::Audio => "audio",
        }
    }
}

impl fmt::Display for Modality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Modality {
    type Err = ModalityError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "vision" | "visual" => Ok(Modality::Vision),
            "touch" | "tactile" => Ok(Modality::Touch),
            "audio" => Ok(Modality::Audio),
            _ => Err(ModalityError::UnknownModality(s.to_string())),
        }
    }
}

impl Serialize for Modality {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Modality {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// One side of a configuration: a single modality or a fused pair, always
/// held in canonical order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Side {
    Single(Modality),
    /// Invariant: `.0 < .1` in canonical order.
    Pair(Modality, Modality),
}

impl Side {
    /// A side from one or two modalities in any order.
    pub fn new(modalities: &[Modality]) -> Result<Side, ModalityError> {
        match *modalities {
            [m] => Ok(Side::Single(m)),
            [a, b] if a == b => Err(ModalityError::RepeatedModality(a.to_string())),
            [a, b] => Ok(Side::Pair(a.min(b), a.max(b))),
            _ => Err(ModalityError::SideSize(modalities.len())),
        }
    }

    pub fn modalities(self) -> Vec<Modality> {
        match self {
            Side::Single(m) => vec![m],
            Side::Pair(a, b) => vec![a, b],
        }
    }

    pub fn contains(self, m: Modality) -> bool {
        self.modalities().contains(&m)
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Side::Single(m) => write!(f, "{m}"),
            Side::Pair(a, b) => write!(f, "{a}+{b}"),
        }
    }
}

impl FromStr for Side {
    type Err = ModalityError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let ms = s.split('+').map(str::parse).collect::<Result<Vec<Modality>, _>>()?;
        Side::new(&ms)
    }
}

/// A retrieval configuration: query side and retrieval side, disjoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Configuration {
    pub query: Side,
    pub retrieval: Side,
}

impl Configuration {
    pub fn new(query: Side, retrieval: Side) -> Result<Self, ModalityError> {
        if let Some(m) = query.modalities().into_iter().find(|&m| retrieval.contains(m)) {
            return Err(ModalityError::Overlap(m.to_string()));
        }
        Ok(Configuration { query, retrieval })
    }

    /// The twelve configurations over three modalities, in a fixed order:
    /// single to single, single to pair, pair to single.
    pub fn all() -> Vec<Configuration> {
        let singles: Vec<Side> = Modality::ALL.iter().map(|&m| Side::Single(m)).collect();
        let pairs: Vec<Side> = [
            Side::Pair(Modality::Vision, Modality::Touch),
            Side::Pair(Modality::Vision, Modality::Audio),
            Side::Pair(Modality::Touch, Modality::Audio),
        ]
        .into();
        let mut out = Vec::with_capacity(12);
        for (qs, rs) in [(&singles, &singles), (&singles, &pairs), (&pairs, &singles)] {
            for &q in qs.iter() {
                for &r in rs.iter() {
                    if let Ok(c) = Configuration::new(q, r) {
                        out.push(c);
                    }
                }
            }
        }
        out
    }

    /// The canonical name, e.g. `audio->vision+touch`.
    pub fn name(&self) -> String {
        self.to_string()
    }
}

impl fmt::Display for Configuration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}->{}", self.query, self.retrieval)
    }
}

impl FromStr for Configuration {
    type Err = ModalityError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (q, r) = s
            .split_once("->")
            .ok_or_else(|| ModalityError::NoArrow(s.to_string()))?;
        Configuration::new(q.parse()?, r.parse()?)
    }
}

impl Serialize for Configuration {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.name())
    }
}

impl<'de> Deserialize<'de> for Configuration {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twelve_distinct_canonical_configurations() {
        let all = Configuration::all();
        assert_eq!(all.len(), 12);
        let names: std::collections::BTreeSet<String> = all.iter().map(|c| c.name()).collect();
        assert_eq!(names.len(), 12);
        for c in &all {
            assert_eq!(c.name().parse::<Configuration>().unwrap(), *c);
        }
        assert!(names.contains("audio->vision+touch"));
        assert!(names.contains("vision+touch->audio"));
        assert!(names.contains("touch->vision+audio"));
    }

    #[test]
    fn aliases_and_any_pair_order_give_canonical_names() {
        let c: Configuration = "Audio->tactile+visual".parse().unwrap();
        assert_eq!(c.name(), "audio->vision+touch");
        let c: Configuration = " audio + touch -> visual".parse().unwrap();
        assert_eq!(c.name(), "touch+audio->vision");
    }

    #[test]
    fn bad_names_are_typed_errors() {
        assert!(matches!("smell->vision".parse::<Configuration>(), Err(ModalityError::UnknownModality(_))));
        assert!(matches!("vision".parse::<Configuration>(), Err(ModalityError::NoArrow(_))));
        assert!(matches!("vision->vision".parse::<Configuration>(), Err(ModalityError::Overlap(_))));
        assert!(matches!("vision+vision->audio".parse::<Configuration>(), Err(ModalityError::RepeatedModality(_))));
        assert!(matches!("vision+touch+audio->audio".parse::<Configuration>(), Err(ModalityError::SideSize(3))));
        assert!(matches!("->audio".parse::<Configuration>(), Err(ModalityError::UnknownModality(_))));
    }
}
