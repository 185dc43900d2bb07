//! `vat-cmr demo`: node + simulated sensors + a results listener in one
//! process, inside its own private network namespace, printing retrieved vs
//! true object with a rolling accuracy.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use vat_cmr::live::truth::Truth;
use vat_cmr::live::{NodeParams, RosArgs};
use vat_cmr::ros::{self, netns, peer, simulate};

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seconds to run.
    #[arg(long, default_value_t = 60.0)]
    pub duration_s: f64,
    /// Objects to cycle through (default: the whole catalogue).
    #[arg(long, num_args = 1..)]
    pub objects: Vec<String>,
    #[arg(long, default_value_t = 10.0)]
    pub camera_hz: f64,
    #[arg(long, default_value_t = 3.0)]
    pub period_s: f64,
    /// Model bundles (default: the node's `models` parameter, the open-world
    /// `onnx/models`; `onnx/models/paper` holds those trained on the 20 catalogue objects).
    #[arg(long)]
    pub models: Option<String>,
    #[command(flatten)]
    pub sensing: super::SensingArgs,
}

pub fn run(a: DemoArgs) -> anyhow::Result<()> {
    let conditions = a.sensing.conditions()?;
    netns::enter_private_netns()?;
    if std::env::var_os("RUST_LOG").is_none() {
        std::env::set_var("RUST_LOG", "warn");
    }
    // ros2-client logs an error when the demo's node stops its spinner at exit.
    if std::env::var_os("VAT_CMR_DDS_LOG").is_none() {
        std::env::set_var("VAT_CMR_DDS_LOG", "off");
    }
    super::node::init_logging();
    let args = RosArgs::default();
    let mut params = NodeParams::resolve(&args)?;
    params.vision_rate_hz = 0.5;
    if let Some(m) = &a.models {
        params.models = m.clone();
    }
    let engine = super::node::engine(&params)?;
    let stop = Arc::new(AtomicBool::new(false));
    let node = {
        let (args, params, stop) = (args.clone(), params.clone(), stop.clone());
        std::thread::spawn(move || ros::run(&args, params, engine, stop, || {}))
    };
    let objects = if a.objects.is_empty() { vat_cmr::dataset::catalogue().iter().map(|o| o.id.to_string()).collect() } else { a.objects.clone() };
    let o = vat_cmr::sim::SimOptions {
        objects,
        camera_hz: a.camera_hz,
        period_s: a.period_s,
        duration_s: Some(a.duration_s),
        conditions,
        ..Default::default()
    };
    let truth: Arc<Mutex<Truth>> = Default::default();
    let mut p = peer::Peer::new("vat_cmr_demo", args.clone())?;
    let results = p.results(&args.fully_qualified_node_name())?;
    let pubs = simulate::SimPublishers::new(&mut p)?;
    pubs.wait_for_node(&p, Duration::from_secs(15));
    let sim = {
        let (truth, stop) = (truth.clone(), stop.clone());
        std::thread::spawn(move || simulate::run(&pubs, &o, &stop, Some(&truth)))
    };
    println!("{:>7}  {:<22} {:<18} {:<18} {:>5}  {:>8}  {:>7}", "t (s)", "configuration", "true", "retrieved", "ok", "rolling", "verdict");
    let start = Instant::now();
    let mut window: VecDeque<bool> = VecDeque::new();
    let (mut total, mut right) = (0usize, 0usize);
    while start.elapsed().as_secs_f64() < a.duration_s {
        let Some(r) = peer::next(&results, Duration::from_millis(500)) else { continue };
        let Some(top) = r.matches.first() else { continue };
        let truth_id = truth.lock().ok().and_then(|t| t.at(r.header.stamp.as_nanos() as u64)).unwrap_or_default();
        let ok = top.object_id == truth_id;
        window.push_back(ok);
        if window.len() > 20 {
            window.pop_front();
        }
        total += 1;
        right += ok as usize;
        let rolling = window.iter().filter(|x| **x).count() as f64 / window.len() as f64;
        println!(
            "{:>7.1}  {:<22} {:<18} {:<18} {:>5}  {:>7.0}%  {:>7}",
            start.elapsed().as_secs_f64(),
            format!("{}->{}", r.query, r.retrieval),
            truth_id,
            top.object_id,
            if ok { "yes" } else { "no" },
            100.0 * rolling,
            if r.known { "known" } else { "unknown" }
        );
    }
    stop.store(true, Ordering::Relaxed);
    let _ = sim.join();
    let _ = node.join();
    println!("accuracy: {right}/{total} ({:.0}%)", if total > 0 { 100.0 * right as f64 / total as f64 } else { 0.0 });
    Ok(())
}
