//! Ground truth of a recording: which object was shown from when. From the
//! bag's truth topic (std_msgs/msg/String, the object id) or a CSV file of
//! `time_ns,object_id` lines (time in the bag's log time).

use std::path::Path;

/// The truth topic's type.
pub const TRUTH_TYPE: &str = "std_msgs/msg/String";

#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}:{line}: expected `time_ns,object_id`, got `{text}`")]
    Line { path: String, line: usize, text: String },
    #[error("truth topic: {0}")]
    Cdr(String),
}

/// (from log time ns, object id), sorted.
#[derive(Clone, Debug, Default)]
pub struct Truth(Vec<(u64, String)>);

impl Truth {
    pub fn push(&mut self, from_ns: u64, object_id: String) {
        self.0.push((from_ns, object_id));
        self.0.sort_by_key(|(t, _)| *t);
    }

    /// The object shown at `t_ns`.
    pub fn at(&self, t_ns: u64) -> Option<String> {
        let i = self.0.partition_point(|(t, _)| *t <= t_ns);
        i.checked_sub(1).map(|i| self.0[i].1.clone())
    }

    pub fn read_csv(path: &Path) -> Result<Truth, TruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Io { path: path.display().to_string(), source })?;
        let mut t = Truth::default();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with("time_ns") {
                continue;
            }
            let bad = || TruthError::Line { path: path.display().to_string(), line: n + 1, text: line.to_string() };
            let (ts, id) = line.split_once(',').ok_or_else(bad)?;
            let ts: u64 = ts.trim().parse().map_err(|_| bad())?;
            if id.trim().is_empty() {
                return Err(bad());
            }
            t.push(ts, id.trim().to_string());
        }
        Ok(t)
    }
}

/// Decodes a std_msgs/msg/String (CDR with its 4-byte encapsulation header).
pub fn decode_string(type_name: &str, cdr: &[u8]) -> Result<String, TruthError> {
    if crate::wire::sensor::normalize_type_name(type_name) != TRUTH_TYPE {
        return Err(TruthError::Cdr(format!("type {type_name}, expected {TRUTH_TYPE}")));
    }
    let body = cdr.get(4..).ok_or_else(|| TruthError::Cdr("shorter than its encapsulation header".into()))?;
    let little = cdr.get(1).is_some_and(|b| b & 1 == 1);
    let len_bytes: [u8; 4] = body.get(..4).and_then(|b| b.try_into().ok()).ok_or_else(|| TruthError::Cdr("no string length".into()))?;
    let len = if little { u32::from_le_bytes(len_bytes) } else { u32::from_be_bytes(len_bytes) } as usize;
    let s = body.get(4..4 + len).ok_or_else(|| TruthError::Cdr(format!("string length {len} past the end")))?;
    let s = s.strip_suffix(&[0]).unwrap_or(s);
    String::from_utf8(s.to_vec()).map_err(|_| TruthError::Cdr("not UTF-8".into()))
}

/// Encodes a std_msgs/msg/String as little-endian CDR.
pub fn encode_string(s: &str) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend_from_slice(&((s.len() + 1) as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
    out.push(0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_round_trips_and_truth_is_piecewise() {
        let b = encode_string("steel_pan");
        assert_eq!(decode_string("std_msgs/msg/String", &b).unwrap(), "steel_pan");
        assert_eq!(decode_string("std_msgs/String", &b).unwrap(), "steel_pan");
        assert!(decode_string("std_msgs/msg/String", &b[..9]).is_err());
        assert!(decode_string("sensor_msgs/msg/Image", &b).is_err());
        let mut t = Truth::default();
        t.push(10, "a".into());
        t.push(5, "b".into());
        assert_eq!((t.at(4), t.at(5).as_deref(), t.at(9).as_deref(), t.at(100).as_deref()), (None, Some("b"), Some("b"), Some("a")));
    }
}
