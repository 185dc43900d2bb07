//! `vat-cmr node`: the ROS 2 node. Arguments follow ROS 2 conventions
//! (`--params-file F`, `--ros-args -r a:=b -p n:=v`), parsed by `live::params`.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use anyhow::Context;
use vat_cmr::live::{Engine, NodeParams, RosArgs};
use vat_cmr::ros::{self, netns};

#[derive(Debug, clap::Args)]
pub struct NodeArgs {
    /// ROS 2 arguments: [--params-file F] [--ros-args -r from:=to -r __ns:=/ns -p name:=value ...]
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub ros: Vec<String>,
}

/// The retrieval core on the `models` and `gallery` parameters.
pub fn engine(p: &NodeParams) -> anyhow::Result<Arc<Engine>> {
    let models = vat_cmr::bundle::resolve_models_dir(&p.models);
    let e = Engine::open(&models, &p.gallery).with_context(|| format!("loading the retrieval core (models {})", models.display()))?;
    e.bundles().check_sensing_profile(&p.sensing_profile).map_err(|m| anyhow::anyhow!("sensing_profile: {m}"))?;
    log::info!("models {}, gallery {} ({} entries)", models.display(), e.gallery_path().display(), e.gallery_len());
    Ok(Arc::new(e))
}

pub fn run(a: NodeArgs) -> anyhow::Result<()> {
    let args = RosArgs::parse(&a.ros)?;
    let (level, others) = args.log_level();
    init_logging_at(level);
    if !others.is_empty() {
        log::warn!("--log-level for {}: not this node's logger, ignored", others.join(", "));
    }
    let params = NodeParams::resolve(&args)?;
    ros::domain::domain_id()?; // a bad ROS_DOMAIN_ID fails before the models load
    if !netns::inside() && std::env::var_os("VAT_CMR_ALLOW_NETWORK").is_none() {
        eprintln!("vat-cmr node: not in a private network namespace (set VAT_CMR_ALLOW_NETWORK=1 on a robot)");
    }
    let engine = engine(&params)?;
    let stop = Arc::new(AtomicBool::new(false));
    ros::run(&args, params, engine, stop, ready)?;
    Ok(())
}

/// The ready signal: once the node subscribes and serves, the file named by
/// VAT_CMR_READY_FILE (if set) is created, holding the node's pid. Tests and
/// benches wait for it instead of reading the log.
fn ready() {
    if let Some(path) = std::env::var_os(READY_FILE_VAR) {
        if let Err(e) = std::fs::write(&path, std::process::id().to_string()) {
            log::warn!("{READY_FILE_VAR}={}: {e}", std::path::Path::new(&path).display());
        }
    }
}

/// The environment variable naming the ready file.
pub const READY_FILE_VAR: &str = "VAT_CMR_READY_FILE";

/// A minimal stderr logger: `vat_cmr` messages at RUST_LOG's level (default
/// info), everything else (RustDDS, ros2-client) at VAT_CMR_DDS_LOG's
/// (default error: RustDDS warns about every datagram over 1500 bytes).
struct StderrLog(log::LevelFilter, log::LevelFilter);

impl log::Log for StderrLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        if m.target().starts_with("vat_cmr") {
            m.level() <= self.0
        } else {
            m.level() <= self.1
        }
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) {
            eprintln!("[{} {}] {}", r.level(), r.target(), r.args());
            vat_cmr::ros::rosout::forward(r);
        }
    }
    fn flush(&self) {}
}

pub fn init_logging() {
    init_logging_at(None)
}

/// The logger, with this crate's level from `level` (`--log-level`) or RUST_LOG.
pub fn init_logging_at(level: Option<log::LevelFilter>) {
    let parse = |var: &str, default| match std::env::var(var).unwrap_or_default().as_str() {
        "trace" => log::LevelFilter::Trace,
        "debug" => log::LevelFilter::Debug,
        "info" => log::LevelFilter::Info,
        "warn" => log::LevelFilter::Warn,
        "error" => log::LevelFilter::Error,
        "off" => log::LevelFilter::Off,
        _ => default,
    };
    let level = level.unwrap_or_else(|| parse("RUST_LOG", log::LevelFilter::Info));
    let dds = parse("VAT_CMR_DDS_LOG", log::LevelFilter::Error);
    if log::set_boxed_logger(Box::new(StderrLog(level, dds))).is_ok() {
        log::set_max_level(log::LevelFilter::Trace);
    }
}
