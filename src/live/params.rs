//! The node's parameters, declared in ONE table (`node_params!`, which
//! generates `NodeParams`, `PARAMS`, their decoding and their values), and the ROS 2
//! command-line conventions that set them: `--params-file FILE`,
//! `--ros-args -r from:=to -r __ns:=/ns -r __node:=name -p name:=value`.
//!
//! Raw arguments are parsed without I/O into `RosArgs`; `NodeParams::resolve`
//! then reads the params file and applies the overrides in ROS 2 order
//! (declared default < params file < `-p`). Also the DDS domain as rcl reads
//! `ROS_DOMAIN_ID` (`domain_id`). Nothing here imports DDS.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A parameter value as ROS 2 knows it (the subset the node uses).
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Int(i64),
    Double(f64),
    Str(String),
    /// A string array (`string[]`): `[a, b]` in YAML and in `-p name:=[a, b]`.
    StrArray(Vec<String>),
}

impl ParamValue {
    /// Parses a `-p name:=value` value the way `rcl` does (a YAML scalar, or
    /// a flow sequence `[a, "b"]` of strings: a string array).
    pub fn parse_scalar(s: &str) -> ParamValue {
        let t = s.trim();
        if t.starts_with('[') {
            if let Some(v) = serde_yaml::from_str::<serde_yaml::Value>(t).ok().as_ref().and_then(ParamValue::from_yaml) {
                return v;
            }
        }
        match t {
            "true" | "True" | "TRUE" => return ParamValue::Bool(true),
            "false" | "False" | "FALSE" => return ParamValue::Bool(false),
            _ => {}
        }
        if let Ok(i) = t.parse::<i64>() {
            return ParamValue::Int(i);
        }
        if let Ok(f) = t.parse::<f64>() {
            return ParamValue::Double(f);
        }
        let unquoted = t.strip_prefix('"').and_then(|x| x.strip_suffix('"')).or_else(|| t.strip_prefix('\'').and_then(|x| x.strip_suffix('\'')));
        ParamValue::Str(unquoted.unwrap_or(t).to_string())
    }

    fn from_yaml(v: &serde_yaml::Value) -> Option<ParamValue> {
        match v {
            serde_yaml::Value::Bool(b) => Some(ParamValue::Bool(*b)),
            serde_yaml::Value::Number(n) => n.as_i64().map(ParamValue::Int).or_else(|| n.as_f64().map(ParamValue::Double)),
            serde_yaml::Value::String(s) => Some(ParamValue::Str(s.clone())),
            // rcl: a sequence of strings is a string array (other arrays are not used here)
            serde_yaml::Value::Sequence(items) => items.iter().map(|i| i.as_str().map(str::to_string)).collect::<Option<Vec<String>>>().map(ParamValue::StrArray),
            _ => None,
        }
    }

    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Int(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::Str(_) => "string",
            ParamValue::StrArray(_) => "string array",
        }
    }
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Bool(b) => write!(f, "{b}"),
            ParamValue::Int(i) => write!(f, "{i}"),
            ParamValue::Double(d) => write!(f, "{d}"),
            ParamValue::Str(s) => write!(f, "{s:?}"),
            ParamValue::StrArray(a) => write!(f, "{a:?}"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("unknown parameter `{0}` (see config/vat_cmr.yaml for the declared ones)")]
    Unknown(String),
    #[error("parameter `{name}` must be {expected}, got {got}")]
    Type { name: String, expected: &'static str, got: String },
    #[error("parameter `{name}`: {message}")]
    Invalid { name: String, message: String },
    #[error("bad ROS argument `{0}`: expected name:=value")]
    BadRosArg(String),
    #[error("`{0}` needs a value")]
    MissingValue(String),
    #[error("--log-level `{0}`: expected LEVEL or NAME:=LEVEL with LEVEL debug, info, warn, error or fatal")]
    BadLogLevel(String),
    #[error("cannot read params file {path}: {source}")]
    ReadFile { path: PathBuf, source: std::io::Error },
    #[error("params file {path} is not ROS 2 parameters YAML: {message}")]
    BadFile { path: PathBuf, message: String },
    #[error("bad name `{0}`: ROS names are [A-Za-z0-9_/~] and must not end with `/`")]
    BadName(String),
    #[error("{0} is read only at start-up; restart the node to change it")]
    StartupOnly(String),
    #[error("{var}=`{0}` is not a DDS domain id: expected an integer in 0..={max} (unset or empty = 0)", var = DOMAIN_ID_VAR, max = MAX_DOMAIN_ID)]
    DomainId(String),
}

/// The environment variable that names the DDS domain, as rcl reads it.
pub const DOMAIN_ID_VAR: &str = "ROS_DOMAIN_ID";

/// The largest domain id: with the RTPS default port mapping (port base 7400,
/// domain gain 250) higher ids give ports above 65535 (rmw's limit too).
pub const MAX_DOMAIN_ID: u16 = 232;

/// The DDS domain of a `ROS_DOMAIN_ID` value: unset or empty -> 0.
pub fn domain_id(value: Option<&str>) -> Result<u16, ParamsError> {
    let v = value.unwrap_or_default().trim();
    if v.is_empty() {
        return Ok(0);
    }
    v.parse::<u16>().ok().filter(|d| *d <= MAX_DOMAIN_ID).ok_or_else(|| ParamsError::DomainId(v.into()))
}

/// One declared parameter: name, default, its one-line description (also
/// the comment in config/vat_cmr.yaml), and whether it is only read at
/// start-up (`ros2 param set` is then refused; `describe` says read-only).
pub struct ParamDecl {
    pub name: &'static str,
    pub default: fn() -> ParamValue,
    pub description: &'static str,
    pub startup_only: bool,
}

/// A Rust type a parameter is held as, and its ROS 2 value.
trait Param: Sized {
    /// The typed value of `name`; integers are checked against `max`.
    fn decode(v: Option<&ParamValue>, name: &str, max: u64) -> Result<Self, ParamsError>;
    fn encode(&self) -> ParamValue;
}

fn type_error(name: &str, expected: &'static str, got: &ParamValue) -> ParamsError {
    ParamsError::Type { name: name.into(), expected, got: got.to_string() }
}

impl Param for String {
    fn decode(v: Option<&ParamValue>, name: &str, _max: u64) -> Result<Self, ParamsError> {
        match v {
            Some(ParamValue::Str(s)) => Ok(s.clone()),
            Some(o) => Err(type_error(name, "a string", o)),
            None => Err(ParamsError::Unknown(name.into())),
        }
    }
    fn encode(&self) -> ParamValue {
        ParamValue::Str(self.clone())
    }
}

impl Param for Vec<String> {
    fn decode(v: Option<&ParamValue>, name: &str, _max: u64) -> Result<Self, ParamsError> {
        match v {
            Some(ParamValue::StrArray(a)) => Ok(a.clone()),
            Some(o) => Err(type_error(name, "a string array", o)),
            None => Err(ParamsError::Unknown(name.into())),
        }
    }
    fn encode(&self) -> ParamValue {
        ParamValue::StrArray(self.clone())
    }
}

impl Param for f64 {
    fn decode(v: Option<&ParamValue>, name: &str, _max: u64) -> Result<Self, ParamsError> {
        match v {
            Some(ParamValue::Double(d)) if d.is_finite() && *d >= 0.0 => Ok(*d),
            Some(ParamValue::Int(i)) if *i >= 0 => Ok(*i as f64),
            Some(o) => Err(type_error(name, "a finite number >= 0", o)),
            None => Err(ParamsError::Unknown(name.into())),
        }
    }
    fn encode(&self) -> ParamValue {
        ParamValue::Double(*self)
    }
}

impl Param for bool {
    fn decode(v: Option<&ParamValue>, name: &str, _max: u64) -> Result<Self, ParamsError> {
        match v {
            Some(ParamValue::Bool(b)) => Ok(*b),
            Some(o) => Err(type_error(name, "a bool", o)),
            None => Err(ParamsError::Unknown(name.into())),
        }
    }
    fn encode(&self) -> ParamValue {
        ParamValue::Bool(*self)
    }
}

macro_rules! unsigned_param {
    ($($t:ty),*) => {$(
        impl Param for $t {
            fn decode(v: Option<&ParamValue>, name: &str, max: u64) -> Result<Self, ParamsError> {
                let max = max.min(<$t>::MAX as u64);
                match v {
                    Some(ParamValue::Int(i)) if *i >= 0 && (*i as u64) <= max => Ok(*i as $t),
                    Some(o) => Err(type_error(name, "a non-negative integer in range", o)),
                    None => Err(ParamsError::Unknown(name.into())),
                }
            }
            fn encode(&self) -> ParamValue {
                ParamValue::Int(*self as i64)
            }
        }
    )*};
}
unsigned_param!(u8, u32);

/// The parameter table: each row is a field of `NodeParams`, its type
/// (integers with their maximum), its default, `startup` (read once when the
/// node starts) or `live` (re-read while it runs), and its description. The
/// struct, `PARAMS`, the decoding and `values` are generated from it.
macro_rules! node_params {
    ($($name:ident : $ty:ty $([max $max:expr])? = $default:expr, $when:ident, $desc:literal;)*) => {
        /// The node's parameters as typed values.
        #[derive(Clone, Debug, PartialEq)]
        pub struct NodeParams {
            $(pub $name: $ty,)*
        }

        /// Every parameter of the node, with its default. The single declaration.
        pub const PARAMS: &[ParamDecl] = &[$(ParamDecl {
            name: stringify!($name),
            default: || {
                let d: $ty = ($default).into();
                d.encode()
            },
            description: $desc,
            startup_only: node_params!(@when $when),
        },)*];

        impl NodeParams {
            /// The typed values of a complete name -> value map (not yet validated).
            fn decode(v: &BTreeMap<String, ParamValue>) -> Result<Self, ParamsError> {
                Ok(NodeParams { $($name: <$ty as Param>::decode(v.get(stringify!($name)), stringify!($name), node_params!(@max $($max)?))?,)* })
            }

            /// All parameters as name -> value, in declaration order.
            pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
                vec![$((stringify!($name), self.$name.encode()),)*]
            }
        }
    };
    (@max $max:expr) => { $max };
    (@max) => { u64::MAX };
    (@when startup) => { true };
    (@when live) => { false };
}

node_params! {
    models: String = "onnx/models", startup, "Directory of model bundles (onnx/models/<name>/bundle.json): the open-world default, which finds enrolled objects it never saw; onnx/models/paper holds the bundles trained on the 20 catalogue objects, onnx/models/robust those trained on half-robot samples (onnx/models/robust/README.md).";
    gallery: String = "", startup, "Gallery searched and enrolled into: an SQLite file path, or a postgresql:// URL (a fleet's shared gallery, see docs/fleet.md; give its password in PGPASSWORD, since parameters are readable by peers); empty = the default gallery (the 20 catalogue objects, built on first start in ~/.cache/vat-cmr/galleries); a new path starts an empty gallery.";
    gallery_read_only: bool = false, live, "Refuse /enroll and /gallery/remove (a deployed robot's fixed gallery); /retrieve and /gallery/list still answer.";
    max_entries_per_object: u32 [max 1_000_000] = 100u32, live, "Cap on gallery entries per object: an /enroll that would pass it is refused (remove entries first); 0 = no cap.";
    top_k: u32 [max 10_000] = 5u32, live, "Default number of matches (a request's k = 0 uses this).";
    max_sample_age_s: f64 = 2.0, live, "Latest topic samples older than this are not used for queries.";
    rmw: String = "auto", startup, "Service mapping: auto (from RMW_IMPLEMENTATION), fastrtps (Enhanced) or cyclonedds.";
    audio_sample_rate_hz: u32 [max 384_000] = 16000u32, startup, "Sample rate of /audio (AudioData carries none); /audio_info overrides it.";
    audio_channels: u8 [max 16] = 1u8, startup, "Channels of /audio (interleaved); /audio_info overrides it.";
    audio_encoding: String = "S16LE", startup, "PCM format of /audio: S16LE or F32LE; /audio_info overrides it.";
    audio_buffer_s: f64 = 3.0, startup, "Seconds of recent audio kept (bounded ring buffer).";
    audio_window_s: f64 = 1.0, live, "Seconds of audio from the impact onset used as a query.";
    touch_configuration: String = "touch->vision+audio", startup, "Retrieved on tactile contact onset; empty disables.";
    audio_configuration: String = "audio->vision+touch", startup, "Retrieved on audio impact onset; empty disables.";
    vision_configuration: String = "vision->touch+audio", startup, "Retrieved from the camera at vision_rate_hz; empty disables.";
    vision_rate_hz: f64 = 1.0, live, "Cap on continuous vision retrievals per second (0 disables).";
    include_samples: bool = false, live, "Continuous results on ~/retrieval carry the matches' stored samples.";
    evidence: String = "all", live, "Which enrolled senses a query is compared with: all (every pair of a query sense and an enrolled sense, fused by the bundles' fitted weights) or cross_modal (the retrieval senses only: the paper's ranking).";
    reject_unknown: bool = true, live, "Answer known: false when the best match is farther than the rejection distance (false = every result is known).";
    unknown_threshold_scale: f64 = 1.0, live, "Multiplies each configuration's calibrated rejection distance (bundle.json unknown_rejection): above 1 accepts farther matches as known, below 1 rejects more.";
    sensing_profile: String = "nominal", live, "Which calibrated unknown-object thresholds apply: nominal (read on validation objects under nominal sensing: bundle.json's top-level thresholds) or a profile in bundle.json sensing_profiles, e.g. robot (read on the same objects under robot-like sensing: far fewer known objects called unknown there, more unknown ones called known). Encoders and weights do not change; unknown_threshold_scale still applies.";
    unknown_threshold: f64 = 0.0, live, "Rejection distance for every configuration instead of the calibrated ones (0 = calibrated); unknown_threshold_scale still applies.";
    retrieval_image: bool = false, live, "Always render ~/retrieval/image (the query beside its matches), even with no subscriber; otherwise only while something subscribes.";
    touch_onset_threshold: f64 = 0.012, live, "Contact onset: mean absolute grey difference from the resting background (0..1); generator contacts give 0.019-0.031.";
    touch_background_alpha: f64 = 0.05, live, "Adaptation rate of the tactile resting background while not in contact.";
    audio_onset_ratio: f64 = 6.0, live, "Impact onset: short-term energy over the background energy.";
    audio_onset_min_rms: f64 = 0.01, live, "Impact onset: minimum short-term RMS (full scale 1.0).";
    onset_refractory_s: f64 = 1.0, live, "Minimum time between two onsets of the same modality (of the same tactile topic).";
    tactile_topics: Vec<String> = vec!["tactile/image_raw".to_string()], startup, "Tactile topics (sensor_msgs/Image), one per finger or pad: a contact onset on any of them triggers touch_configuration.";
    query_window_s: f64 = 0.0, live, "One event, one query: a contact onset and an impact onset at most this far apart are queried once, with touch and sound together, when the sound is in (a contact is held this long for it); a contact or impact query without the other also takes the latest camera frame (at most max_sample_age_s old). The result's query names the senses used. 0 = each onset queries its configuration's senses alone.";
    touch_query_window_s: f64 = 0.2, live, "A touch query also uses the frames of the other tactile topics in contact whose latest frame is at most this old (their query embeddings are averaged); 0 = only the topic that fired.";
    use_sim_time: bool = false, startup, "Follow /clock (simulated time, e.g. bag play --clock) instead of the system clock: results, /diagnostics and header-less audio chunks are stamped in that time.";
}

impl Default for NodeParams {
    fn default() -> Self {
        let values: BTreeMap<String, ParamValue> = PARAMS.iter().map(|d| (d.name.to_string(), (d.default)())).collect();
        NodeParams::from_values(&values).expect("declared defaults are valid")
    }
}

impl NodeParams {
    /// Builds typed parameters from a complete name -> value map, validated as a whole.
    pub fn from_values(v: &BTreeMap<String, ParamValue>) -> Result<Self, ParamsError> {
        let p = NodeParams::decode(v)?;
        let invalid = |name: &str, message: &str| ParamsError::Invalid { name: name.into(), message: message.into() };
        if p.top_k == 0 {
            return Err(invalid("top_k", "must be at least 1"));
        }
        if p.audio_sample_rate_hz == 0 || p.audio_channels == 0 {
            return Err(invalid("audio_sample_rate_hz/audio_channels", "must be at least 1"));
        }
        if !matches!(p.audio_encoding.as_str(), "S16LE" | "F32LE") {
            return Err(invalid("audio_encoding", "must be S16LE or F32LE"));
        }
        if p.evidence.parse::<crate::evidence::Evidence>().is_err() {
            return Err(invalid("evidence", "must be all or cross_modal"));
        }
        if !matches!(p.rmw.as_str(), "auto" | "fastrtps" | "enhanced" | "cyclonedds" | "cyclone") {
            return Err(invalid("rmw", "must be auto, fastrtps or cyclonedds"));
        }
        if p.audio_window_s <= 0.0 || p.audio_buffer_s < p.audio_window_s {
            return Err(invalid("audio_buffer_s", "must be >= audio_window_s > 0"));
        }
        if p.touch_background_alpha > 1.0 {
            return Err(invalid("touch_background_alpha", "must be in 0..1"));
        }
        check_tactile_topics(&p.tactile_topics).map_err(|m| invalid("tactile_topics", &m))?;
        if p.sensing_profile != crate::bundle::manifest::NOMINAL_PROFILE {
            crate::bundle::manifest::check_profile_name(&p.sensing_profile).map_err(|m| invalid("sensing_profile", &m))?;
        }
        Ok(p)
    }

    /// Declared defaults, then the params files, then `-p` overrides; an
    /// undeclared name from a wildcard block is skipped with one warning.
    pub fn resolve(args: &RosArgs) -> Result<Self, ParamsError> {
        let (params, skipped) = NodeParams::resolve_skipping(args)?;
        for name in skipped {
            log::warn!("params file: `{name}` (from a wildcard node block) is not a parameter of this node; skipped");
        }
        Ok(params)
    }

    /// `resolve`, returning the undeclared names that wildcard blocks set
    /// (each once) instead of logging them. A block addressed to this node by
    /// name, or `-p`, setting an undeclared name is an error, as in rcl.
    pub fn resolve_skipping(args: &RosArgs) -> Result<(Self, Vec<String>), ParamsError> {
        let mut values: BTreeMap<String, ParamValue> = PARAMS.iter().map(|d| (d.name.to_string(), (d.default)())).collect();
        let mut skipped: Vec<String> = Vec::new();
        for file in &args.params_files {
            for e in read_params_file(file, &args.fully_qualified_node_name())? {
                if e.wildcard && !values.contains_key(&e.name) {
                    if !skipped.contains(&e.name) {
                        skipped.push(e.name);
                    }
                    continue;
                }
                set_checked(&mut values, &e.name, e.value)?;
            }
        }
        for (name, value) in &args.params {
            set_checked(&mut values, name, value.clone())?;
        }
        Ok((NodeParams::from_values(&values)?, skipped))
    }

    /// The service mapping the node uses: `rmw` unless `auto`, else from
    /// RMW_IMPLEMENTATION as rmw would pick it (Fast DDS when unset).
    pub fn use_cyclone_mapping(&self, rmw_env: Option<&str>) -> bool {
        match self.rmw.as_str() {
            "cyclonedds" | "cyclone" => true,
            "fastrtps" | "enhanced" => false,
            _ => rmw_env.is_some_and(|s| s.contains("cyclonedds")),
        }
    }

    /// Applies one runtime change (`ros2 param set`), validating it as a
    /// whole. A start-up-only parameter may only be "set" to its current value
    /// (ros2-client re-validates the declared values when the node starts).
    pub fn with(&self, name: &str, value: ParamValue) -> Result<NodeParams, ParamsError> {
        let before: BTreeMap<String, ParamValue> = self.values().into_iter().map(|(n, v)| (n.to_string(), v)).collect();
        let mut values = before.clone();
        set_checked(&mut values, name, value)?;
        if is_startup_only(name) && values.get(name) != before.get(name) {
            return Err(ParamsError::StartupOnly(name.into()));
        }
        NodeParams::from_values(&values)
    }
}

/// At least one topic, at most 255, each a valid ROS name, none twice.
fn check_tactile_topics(topics: &[String]) -> Result<(), String> {
    if topics.is_empty() || topics.len() > 255 {
        return Err(format!("must name 1 to 255 topics, got {}", topics.len()));
    }
    for (i, t) in topics.iter().enumerate() {
        check_name(t).map_err(|e| e.to_string())?;
        if topics[..i].contains(t) {
            return Err(format!("`{t}` is named twice"));
        }
    }
    Ok(())
}

/// Whether `name` is a declared parameter read only when the node starts.
pub fn is_startup_only(name: &str) -> bool {
    PARAMS.iter().any(|d| d.name == name && d.startup_only)
}

/// Sets a declared parameter; an integer given for a double is widened, as rcl does
/// for YAML written `2` instead of `2.0`.
fn set_checked(values: &mut BTreeMap<String, ParamValue>, name: &str, value: ParamValue) -> Result<(), ParamsError> {
    let Some(old) = values.get(name) else { return Err(ParamsError::Unknown(name.into())) };
    let value = match (old, value) {
        (ParamValue::Double(_), ParamValue::Int(i)) => ParamValue::Double(i as f64),
        (_, v) => v,
    };
    if std::mem::discriminant(old) != std::mem::discriminant(&value) {
        return Err(ParamsError::Type { name: name.into(), expected: old.type_name(), got: value.to_string() });
    }
    values.insert(name.into(), value);
    Ok(())
}

/// One parameter a params file sets for this node.
#[derive(Clone, Debug, PartialEq)]
pub struct FileParam {
    pub name: String,
    pub value: ParamValue,
    /// From a block whose node name has a wildcard (`/**`, `/*/vat_cmr`).
    pub wildcard: bool,
}

/// Whether a params-file node key applies to the node `fq_name`, as
/// rclcpp/rclpy match it: a missing leading `/` is added, then each `/*`
/// becomes the regex `(/\w+)`, so a `*` token is one name token and `**`
/// any number of namespace levels (`/**`, `/**/vat_cmr`, `/*/vat_cmr`);
/// anything else must equal the fully qualified name. So a plain `vat_cmr:`
/// is the node `/vat_cmr`, not `/robot/vat_cmr`.
pub fn node_key_matches(key: &str, fq_name: &str) -> bool {
    fn tokens_match(key: &[&str], name: &[&str]) -> bool {
        match key.split_first() {
            None => name.is_empty(),
            Some((&"**", rest)) => (0..=name.len()).any(|skip| tokens_match(rest, &name[skip..])),
            Some((&"*", rest)) => !name.is_empty() && tokens_match(rest, &name[1..]),
            Some((k, rest)) => name.first() == Some(k) && tokens_match(rest, &name[1..]),
        }
    }
    let key: Vec<&str> = key.trim_start_matches('/').split('/').collect();
    let name: Vec<&str> = fq_name.trim_start_matches('/').split('/').collect();
    tokens_match(&key, &name)
}

/// Reads the `node: ros__parameters: {...}` blocks that apply to the node
/// `fq_name` (see [`node_key_matches`]), in file order.
pub fn read_params_file(path: &Path, fq_name: &str) -> Result<Vec<FileParam>, ParamsError> {
    let text = std::fs::read_to_string(path).map_err(|source| ParamsError::ReadFile { path: path.into(), source })?;
    let bad = |message: String| ParamsError::BadFile { path: path.into(), message };
    let doc: serde_yaml::Value = serde_yaml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let top = doc.as_mapping().ok_or_else(|| bad("top level is not a mapping".into()))?;
    let mut out = Vec::new();
    for (key, body) in top {
        let key = key.as_str().unwrap_or_default();
        if !node_key_matches(key, fq_name) {
            continue;
        }
        let params = body
            .get("ros__parameters")
            .and_then(|p| p.as_mapping())
            .ok_or_else(|| bad(format!("`{key}` has no `ros__parameters` mapping")))?;
        let mut block = Vec::new();
        flatten("", params, &mut block).map_err(bad)?;
        let wildcard = key.contains('*');
        out.extend(block.into_iter().map(|(name, value)| FileParam { name, value, wildcard }));
    }
    Ok(out)
}

fn flatten(prefix: &str, m: &serde_yaml::Mapping, out: &mut Vec<(String, ParamValue)>) -> Result<(), String> {
    for (k, v) in m {
        let name = format!("{prefix}{}", k.as_str().ok_or("non-string parameter name")?);
        match v {
            serde_yaml::Value::Mapping(sub) => flatten(&format!("{name}."), sub, out)?,
            other => out.push((name.clone(), ParamValue::from_yaml(other).ok_or(format!("parameter `{name}` has an unsupported value"))?)),
        }
    }
    Ok(())
}

/// Raw ROS 2 command-line arguments, parsed without I/O.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    pub namespace: Option<String>,
    pub node: Option<String>,
    /// `from:=to` topic/service remaps, in order.
    pub remaps: Vec<(String, String)>,
    pub params: Vec<(String, ParamValue)>,
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL` or `--log-level NAME:=LEVEL`, in order.
    pub log_levels: Vec<(Option<String>, log::LevelFilter)>,
}

pub const DEFAULT_NODE_NAME: &str = "vat_cmr";

impl RosArgs {
    /// Parses `[--params-file F] [--ros-args (-r a:=b | --remap a:=b | -p n:=v |
    /// --param n:=v | --params-file F)... [--]]`. Unknown flags outside
    /// `--ros-args` are an error; inside they are rejected too, so a typo is seen.
    pub fn parse<S: AsRef<str>>(args: &[S]) -> Result<RosArgs, ParamsError> {
        let mut out = RosArgs::default();
        let mut in_ros = false;
        let mut it = args.iter().map(|s| s.as_ref());
        while let Some(a) = it.next() {
            match a {
                "--ros-args" => in_ros = true,
                "--" if in_ros => in_ros = false,
                "--params-file" => {
                    let f = it.next().ok_or_else(|| ParamsError::MissingValue(a.into()))?;
                    out.params_files.push(PathBuf::from(f));
                }
                "-r" | "--remap" if in_ros => {
                    let rule = it.next().ok_or_else(|| ParamsError::MissingValue(a.into()))?;
                    let (from, to) = split_assign(rule)?;
                    match from {
                        "__ns" => out.namespace = Some(check_namespace(to)?),
                        "__node" | "__name" => out.node = Some(check_base(to)?),
                        _ => {
                            check_name(from)?;
                            check_name(to)?;
                            out.remaps.push((from.into(), to.into()))
                        }
                    }
                }
                "-p" | "--param" if in_ros => {
                    let rule = it.next().ok_or_else(|| ParamsError::MissingValue(a.into()))?;
                    let (name, value) = split_assign(rule)?;
                    out.params.push((name.into(), ParamValue::parse_scalar(value)));
                }
                "--log-level" if in_ros => {
                    let rule = it.next().ok_or_else(|| ParamsError::MissingValue(a.into()))?;
                    out.log_levels.push(parse_log_level(rule)?);
                }
                other => return Err(ParamsError::BadRosArg(other.into())),
            }
        }
        Ok(out)
    }

    pub fn node_name(&self) -> String {
        self.node.clone().unwrap_or_else(|| DEFAULT_NODE_NAME.to_string())
    }

    /// The level `--log-level` sets for this node's records (the last one
    /// given without a name or with the node's name), and the names given
    /// that are other loggers' (rcl, rmw), which this node does not have.
    pub fn log_level(&self) -> (Option<log::LevelFilter>, Vec<String>) {
        let node = self.node_name();
        let mut level = None;
        let mut others = Vec::new();
        for (name, l) in &self.log_levels {
            match name {
                None => level = Some(*l),
                Some(n) if *n == node || n.trim_start_matches('/').replace('.', "/") == self.fully_qualified_node_name().trim_start_matches('/') => level = Some(*l),
                Some(n) => others.push(n.clone()),
            }
        }
        (level, others)
    }

    pub fn namespace(&self) -> String {
        self.namespace.clone().unwrap_or_else(|| "/".to_string())
    }

    pub fn fully_qualified_node_name(&self) -> String {
        let ns = self.namespace();
        if ns == "/" {
            format!("/{}", self.node_name())
        } else {
            format!("{ns}/{}", self.node_name())
        }
    }

    /// Expands a name as rcl does: `~/x` -> node's private name, `x` -> under the
    /// namespace, `/x` unchanged.
    pub fn expand(&self, name: &str) -> String {
        let ns = self.namespace();
        let join = |a: &str, b: &str| if a == "/" { format!("/{b}") } else { format!("{a}/{b}") };
        if let Some(rest) = name.strip_prefix("~/") {
            join(&self.fully_qualified_node_name(), rest)
        } else if name == "~" {
            self.fully_qualified_node_name()
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            join(&ns, name)
        }
    }

    /// The resolved name of a topic or service: expanded, then the first
    /// matching remap rule (matched on expanded names) applied.
    pub fn resolve(&self, name: &str) -> String {
        let full = self.expand(name);
        for (from, to) in &self.remaps {
            if self.expand(from) == full {
                return self.expand(to);
            }
        }
        full
    }
}

/// Splits a resolved absolute name into ros2-client's (namespace, base):
/// `/robot/camera/image_raw` -> (`/robot/camera`, `image_raw`).
pub fn split_name(full: &str) -> (String, String) {
    match full.rfind('/') {
        Some(0) => ("/".into(), full[1..].into()),
        Some(i) => (full[..i].into(), full[i + 1..].into()),
        None => ("/".into(), full.into()),
    }
}

/// `LEVEL` or `NAME:=LEVEL`, levels as rcl spells them (any case):
/// debug, info, warn, error, fatal (shown as error), unset (info).
fn parse_log_level(rule: &str) -> Result<(Option<String>, log::LevelFilter), ParamsError> {
    let (name, level) = match rule.split_once(":=") {
        Some((n, l)) => (Some(n.to_string()), l),
        None => (None, rule),
    };
    let l = match level.to_ascii_lowercase().as_str() {
        "debug" => log::LevelFilter::Debug,
        "info" | "unset" => log::LevelFilter::Info,
        "warn" | "warning" => log::LevelFilter::Warn,
        "error" | "fatal" => log::LevelFilter::Error,
        _ => return Err(ParamsError::BadLogLevel(rule.into())),
    };
    Ok((name, l))
}

fn split_assign(rule: &str) -> Result<(&str, &str), ParamsError> {
    rule.split_once(":=").filter(|(a, _)| !a.is_empty()).ok_or_else(|| ParamsError::BadRosArg(rule.into()))
}

fn valid_chars(s: &str) -> bool {
    s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/' || c == '~')
}

fn check_name(s: &str) -> Result<(), ParamsError> {
    if s.is_empty() || !valid_chars(s) || (s.len() > 1 && s.ends_with('/')) || s.contains("//") {
        return Err(ParamsError::BadName(s.into()));
    }
    Ok(())
}

fn check_namespace(s: &str) -> Result<String, ParamsError> {
    check_name(s)?;
    if s.contains('~') {
        return Err(ParamsError::BadName(s.into()));
    }
    Ok(if s.starts_with('/') { s.to_string() } else { format!("/{s}") })
}

fn check_base(s: &str) -> Result<String, ParamsError> {
    if s.is_empty() || s.contains('/') || !valid_chars(s) || s.contains('~') {
        return Err(ParamsError::BadName(s.into()));
    }
    Ok(s.to_string())
}

/// A parameter value as logged: a URL's password (a `postgresql://` gallery) replaced by `***`.
pub fn shown(value: &str) -> String {
    crate::gallery::location::redact(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_level_as_rcl_spells_it() {
        let a = RosArgs::parse(&["--ros-args", "--log-level", "WARN", "--log-level", "rcl:=debug"]).unwrap();
        assert_eq!(a.log_level(), (Some(log::LevelFilter::Warn), vec!["rcl".to_string()]));
        let a = RosArgs::parse(&["--ros-args", "-r", "__node:=arm", "--log-level", "arm:=debug"]).unwrap();
        assert_eq!(a.log_level().0, Some(log::LevelFilter::Debug));
        assert_eq!(RosArgs::parse(&["--ros-args"]).unwrap().log_level(), (None, vec![]));
        assert!(matches!(RosArgs::parse(&["--ros-args", "--log-level", "loud"]), Err(ParamsError::BadLogLevel(_))));
    }

    #[test]
    fn ros_args_remaps_namespace_and_params() {
        let a = RosArgs::parse(&["--ros-args", "-r", "__ns:=/robot", "-r", "/camera/image_raw:=/my/cam", "-p", "top_k:=3", "-p", "rmw:=cyclonedds"])
            .unwrap();
        assert_eq!(a.namespace.as_deref(), Some("/robot"));
        assert_eq!(a.resolve("/camera/image_raw"), "/my/cam");
        // Relative names land under the namespace; private names under the node.
        assert_eq!(a.resolve("audio"), "/robot/audio");
        assert_eq!(a.resolve("~/retrieval"), "/robot/vat_cmr/retrieval");
        assert_eq!(a.resolve(super::super::topics::RETRIEVAL_IMAGE), "/robot/vat_cmr/retrieval/image");
        assert_eq!(a.resolve(super::super::topics::DIAGNOSTICS), "/diagnostics", "absolute: not under the namespace");
        let p = NodeParams::resolve(&a).unwrap();
        assert_eq!(p.top_k, 3);
        assert!(p.use_cyclone_mapping(None));
        assert_eq!(split_name("/robot/camera/image_raw"), ("/robot/camera".into(), "image_raw".into()));
        assert_eq!(split_name("/retrieve"), ("/".into(), "retrieve".into()));
    }

    #[test]
    fn sensing_profile_is_nominal_by_default_and_a_bad_name_is_refused() {
        let p = NodeParams::default();
        assert_eq!(p.sensing_profile, "nominal");
        assert_eq!(p.with("sensing_profile", ParamValue::Str("robot".into())).unwrap().sensing_profile, "robot");
        for bad in ["", "robot arm", &"x".repeat(33)] {
            let e = p.with("sensing_profile", ParamValue::Str(bad.into())).unwrap_err();
            assert!(matches!(&e, ParamsError::Invalid { name, .. } if name == "sensing_profile"), "{bad:?}: {e:?}");
        }
    }

    #[test]
    fn remap_matches_relative_from_after_expansion() {
        let a = RosArgs::parse(&["--ros-args", "-r", "__ns:=robot", "-r", "camera/image_raw:=cam", "-r", "__node:=v2"]).unwrap();
        assert_eq!(a.resolve("camera/image_raw"), "/robot/cam");
        assert_eq!(a.fully_qualified_node_name(), "/robot/v2");
    }

    #[test]
    fn bad_arguments_are_typed_errors() {
        assert!(matches!(RosArgs::parse(&["--ros-args", "-p", "top_k"]), Err(ParamsError::BadRosArg(_))));
        assert!(matches!(RosArgs::parse(&["--ros-args", "-r"]), Err(ParamsError::MissingValue(_))));
        assert!(matches!(RosArgs::parse(&["--bogus"]), Err(ParamsError::BadRosArg(_))));
        assert!(matches!(RosArgs::parse(&["--ros-args", "-r", "a b:=c"]), Err(ParamsError::BadName(_))));
        let a = RosArgs::parse(&["--ros-args", "-p", "no_such:=1"]).unwrap();
        assert!(matches!(NodeParams::resolve(&a), Err(ParamsError::Unknown(_))));
        let a = RosArgs::parse(&["--ros-args", "-p", "top_k:=many"]).unwrap();
        assert!(matches!(NodeParams::resolve(&a), Err(ParamsError::Type { .. })));
        let a = RosArgs::parse(&["--ros-args", "-p", "audio_encoding:=MP3"]).unwrap();
        assert!(matches!(NodeParams::resolve(&a), Err(ParamsError::Invalid { .. })));
    }

    #[test]
    fn rmw_auto_follows_environment() {
        let p = NodeParams::default();
        assert!(!p.use_cyclone_mapping(None));
        assert!(!p.use_cyclone_mapping(Some("rmw_fastrtps_cpp")));
        assert!(p.use_cyclone_mapping(Some("rmw_cyclonedds_cpp")));
    }

    #[test]
    fn shipped_params_file_declares_every_parameter_with_its_default() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/vat_cmr.yaml");
        let entries = read_params_file(&path, "/vat_cmr").unwrap();
        let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
        let declared: Vec<&str> = PARAMS.iter().map(|d| d.name).collect();
        assert_eq!(names, declared, "config/vat_cmr.yaml must list every declared parameter in order");
        for (FileParam { value: v, .. }, d) in entries.iter().zip(PARAMS) {
            let dv = (d.default)();
            let same = match (v, &dv) {
                (ParamValue::Int(i), ParamValue::Double(x)) => *i as f64 == *x,
                _ => *v == dv,
            };
            assert!(same, "{} = {v} in the file, default {dv}", d.name);
        }
        // And each line has a comment (the description).
        let text = std::fs::read_to_string(&path).unwrap();
        for d in PARAMS {
            assert!(text.contains(d.description), "no comment for {}", d.name);
        }
    }

    #[test]
    fn params_file_then_command_line_override() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.yaml");
        std::fs::write(&f, "/**:\n  ros__parameters:\n    top_k: 7\n    max_sample_age_s: 4\nother_node:\n  ros__parameters:\n    top_k: 1\n").unwrap();
        let a = RosArgs::parse(&["--params-file".to_string(), f.display().to_string()]).unwrap();
        let p = NodeParams::resolve(&a).unwrap();
        assert_eq!((p.top_k, p.max_sample_age_s), (7, 4.0));
        let a = RosArgs::parse(&["--params-file".to_string(), f.display().to_string(), "--ros-args".into(), "-p".into(), "top_k:=2".into()]).unwrap();
        assert_eq!(NodeParams::resolve(&a).unwrap().top_k, 2);
        assert!(NodeParams::default().with("top_k", ParamValue::Int(0)).is_err());
        assert_eq!(NodeParams::default().with("vision_rate_hz", ParamValue::Int(3)).unwrap().vision_rate_hz, 3.0);
    }

    fn params_file(text: &str) -> (tempfile::TempDir, String) {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.yaml");
        std::fs::write(&f, text).unwrap();
        (dir, f.display().to_string())
    }

    fn resolve_file(file: &str, extra: &[&str]) -> Result<(NodeParams, Vec<String>), ParamsError> {
        let mut argv = vec!["--params-file", file];
        argv.extend_from_slice(extra);
        NodeParams::resolve_skipping(&RosArgs::parse(&argv).unwrap())
    }

    #[test]
    fn domain_id_is_ros_domain_id_in_0_to_232() {
        assert_eq!(domain_id(None).unwrap(), 0);
        assert_eq!(domain_id(Some("")).unwrap(), 0);
        assert_eq!(domain_id(Some("7")).unwrap(), 7);
        assert_eq!(domain_id(Some("232")).unwrap(), 232);
        for bad in ["233", "500", "-1", "seven", "7.0", "70000"] {
            let e = domain_id(Some(bad)).unwrap_err();
            assert!(matches!(&e, ParamsError::DomainId(v) if v == bad), "{bad}: {e:?}");
            let msg = e.to_string();
            assert!(msg.contains("ROS_DOMAIN_ID") && msg.contains("0..=232") && msg.contains(bad), "{msg}");
        }
    }

    #[test]
    fn node_keys_match_as_rclcpp_matches_them() {
        let cases = [
            ("/**", "/vat_cmr", true),
            ("/**", "/robot/arm/vat_cmr", true),
            ("/*", "/vat_cmr", true),
            ("/*", "/robot/vat_cmr", false),
            ("*", "/vat_cmr", true),
            ("/*/vat_cmr", "/robot/vat_cmr", true),
            ("/*/vat_cmr", "/vat_cmr", false),
            ("/*/vat_cmr", "/a/b/vat_cmr", false),
            ("/**/vat_cmr", "/vat_cmr", true),
            ("/**/vat_cmr", "/a/b/vat_cmr", true),
            ("/**/vat_cmr", "/a/b/other", false),
            ("/robot/*", "/robot/vat_cmr", true),
            ("/robot/**", "/robot/x/vat_cmr", true),
            ("/robot/**", "/other/vat_cmr", false),
            ("vat_cmr", "/vat_cmr", true),
            ("/vat_cmr", "/vat_cmr", true),
            ("vat_cmr", "/robot/vat_cmr", false),
            ("/robot/vat_cmr", "/robot/vat_cmr", true),
            ("other_node", "/vat_cmr", false),
            ("/vat_*", "/vat_cmr", false),
        ];
        for (key, fq, want) in cases {
            assert_eq!(node_key_matches(key, fq), want, "{key} vs {fq}");
        }
    }

    #[test]
    fn undeclared_keys_are_skipped_from_wildcard_blocks_only() {
        let (_d, f) = params_file(concat!(
            "/**:\n  ros__parameters:\n    use_sim_time: true\n    not_ours: 1\n",
            "/**/vat_cmr:\n  ros__parameters:\n    top_k: 4\n    not_ours: 2\n    also_not: x\n",
            "other_node:\n  ros__parameters:\n    whatever: 1\n",
        ));
        let (p, skipped) = resolve_file(&f, &[]).unwrap();
        assert!(p.use_sim_time);
        assert_eq!(p.top_k, 4);
        assert_eq!(skipped, ["not_ours", "also_not"], "each skipped name once");
        // The same through `resolve` (which warns), and -p still applies after the file.
        let a = RosArgs::parse(&["--params-file", &f, "--ros-args", "-p", "top_k:=2"]).unwrap();
        assert_eq!(NodeParams::resolve(&a).unwrap().top_k, 2);
        // A declared key of the wrong type from a wildcard block is still an error.
        let (_d, f) = params_file("/**:\n  ros__parameters:\n    top_k: many\n");
        assert!(matches!(resolve_file(&f, &[]), Err(ParamsError::Type { .. })));
    }

    #[test]
    fn undeclared_keys_addressed_by_name_or_p_are_errors() {
        for key in ["vat_cmr", "/vat_cmr"] {
            let (_d, f) = params_file(&format!("{key}:\n  ros__parameters:\n    top_k: 4\n    not_ours: 1\n"));
            assert!(matches!(resolve_file(&f, &[]), Err(ParamsError::Unknown(n)) if n == "not_ours"), "{key}");
        }
        let (_d, f) = params_file("/robot/v2:\n  ros__parameters:\n    not_ours: 1\n");
        let renamed = ["--ros-args", "-r", "__ns:=/robot", "-r", "__node:=v2"];
        assert!(matches!(resolve_file(&f, &renamed), Err(ParamsError::Unknown(_))));
        assert!(resolve_file(&f, &[]).is_ok(), "a block for another node is ignored");
        let (_d, f) = params_file("/**:\n  ros__parameters:\n    top_k: 4\n");
        assert!(matches!(resolve_file(&f, &["--ros-args", "-p", "not_ours:=1"]), Err(ParamsError::Unknown(_))));
    }

    #[test]
    fn startup_only_parameters_refuse_changes_and_live_ones_apply() {
        let startup: Vec<&str> = PARAMS.iter().filter(|d| d.startup_only).map(|d| d.name).collect();
        for n in ["models", "gallery", "rmw", "touch_configuration", "audio_configuration", "vision_configuration", "audio_buffer_s", "use_sim_time"] {
            assert!(startup.contains(&n), "{n} is read only at start-up");
        }
        assert!(!is_startup_only("top_k") && !is_startup_only("no_such"));
        let p = NodeParams::default();
        let e = p.with("models", ParamValue::Str("/no/such/models".into())).unwrap_err();
        assert_eq!(e.to_string(), "models is read only at start-up; restart the node to change it");
        assert!(matches!(p.with("use_sim_time", ParamValue::Bool(true)), Err(ParamsError::StartupOnly(_))));
        assert!(matches!(p.with("audio_buffer_s", ParamValue::Int(5)), Err(ParamsError::StartupOnly(_))));
        // Its current value (what ros2-client re-validates at start) is accepted,
        // also given as an integer for a double.
        assert_eq!(p.with("models", ParamValue::Str(p.models.clone())).unwrap(), p);
        assert_eq!(p.with("audio_buffer_s", ParamValue::Int(3)).unwrap(), p);
        assert_eq!(p.with("top_k", ParamValue::Int(9)).unwrap().top_k, 9);
        // But a start-up-only parameter is set from the files and -p.
        let (_d, f) = params_file("/**:\n  ros__parameters:\n    use_sim_time: true\n    audio_buffer_s: 5\n");
        let (q, _) = resolve_file(&f, &["--ros-args", "-p", "rmw:=cyclonedds"]).unwrap();
        assert!(q.use_sim_time && q.audio_buffer_s == 5.0 && q.rmw == "cyclonedds");
    }

    #[test]
    fn string_arrays_as_rcl_reads_them() {
        assert_eq!(ParamValue::parse_scalar("[a, b]"), ParamValue::StrArray(vec!["a".into(), "b".into()]));
        assert_eq!(ParamValue::parse_scalar(r#"["tactile/left", 'tactile/right']"#), ParamValue::StrArray(vec!["tactile/left".into(), "tactile/right".into()]));
        assert_eq!(ParamValue::parse_scalar("[1, 2]"), ParamValue::Str("[1, 2]".into()), "not a string array");
        let a = RosArgs::parse(&["--ros-args", "-p", "tactile_topics:=[finger/a, finger/b]"]).unwrap();
        let p = NodeParams::resolve(&a).unwrap();
        assert_eq!(p.tactile_topics, ["finger/a", "finger/b"]);
        let (_d, f) = params_file("/**:\n  ros__parameters:\n    tactile_topics:\n      - left/tactile\n      - right/tactile\n");
        assert_eq!(resolve_file(&f, &[]).unwrap().0.tactile_topics, ["left/tactile", "right/tactile"]);
        for bad in ["tactile_topics:=[a, a]", "tactile_topics:=[]", "tactile_topics:=[bad name]", "tactile_topics:=one"] {
            let a = RosArgs::parse(&["--ros-args", "-p", bad]).unwrap();
            assert!(NodeParams::resolve(&a).is_err(), "{bad}");
        }
        assert!(is_startup_only("tactile_topics") && !is_startup_only("touch_query_window_s"));
    }
}
