//! `vat-cmr sim`: simulated camera, tactile sensor and microphone of objects
//! from the generator, published on the standard topics.

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use vat_cmr::dataset::Split;
use vat_cmr::live::RosArgs;
use vat_cmr::ros::{peer::Peer, simulate};

#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Object id(s) from the catalogue, shown one per period in turn.
    #[arg(long, num_args = 1.., default_value = "steel_pan")]
    pub object: Vec<String>,
    #[arg(long, default_value_t = 30.0)]
    pub camera_hz: f64,
    #[arg(long, default_value_t = 30.0)]
    pub tactile_hz: f64,
    /// Seconds per contact + impact cycle.
    #[arg(long, default_value_t = 4.0)]
    pub period_s: f64,
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Generator split the samples come from.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Microphone sample rate (S16LE mono; announced on /audio_info).
    #[arg(long, default_value_t = 44_100)]
    pub sample_rate_hz: u32,
    /// Stop after this many seconds.
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Namespace to publish in.
    #[arg(long, default_value = "/")]
    pub namespace: String,
    #[command(flatten)]
    pub sensing: super::SensingArgs,
}

pub fn options(a: &SimArgs) -> anyhow::Result<vat_cmr::sim::SimOptions> {
    let split = Split::parse(&a.split).ok_or_else(|| anyhow::anyhow!("--split {}: expected train, val or test", a.split))?;
    Ok(vat_cmr::sim::SimOptions {
        objects: a.object.clone(),
        seed: a.seed,
        split,
        sample_rate_hz: a.sample_rate_hz,
        camera_hz: a.camera_hz,
        tactile_hz: a.tactile_hz,
        period_s: a.period_s,
        duration_s: a.duration_s,
        conditions: a.sensing.conditions()?,
        ..Default::default()
    })
}

pub fn run(a: SimArgs) -> anyhow::Result<()> {
    vat_cmr::ros::netns::enter_private_netns_if_asked()?;
    let o = options(&a)?;
    let args = RosArgs::parse(&["--ros-args", "-r", format!("__ns:={}", a.namespace).as_str()])?;
    let mut peer = Peer::new("vat_cmr_sim", args)?;
    let pubs = simulate::SimPublishers::new(&mut peer)?;
    if !pubs.wait_for_node(&peer, Duration::from_secs(10)) {
        eprintln!("vat-cmr sim: no subscriber yet; publishing anyway");
    }
    simulate::run(&pubs, &o, &AtomicBool::new(false), None)?;
    Ok(())
}
