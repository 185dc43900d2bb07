//! `vat-cmr demo`: node + simulated sensors + a results listener in one
//! process, inside its own private network namespace. By default it shows
//! the robot's real use: it starts the node on an empty gallery, enrols
//! objects the models never saw (from their own world, from an object seed no
//! protocol split uses) through /enroll, then shows them in turn with a few
//! objects it never enrolled, printing the retrieved object, the verdict and
//! a rolling accuracy. `--catalogue paper` runs the paper's closed set of 20
//! objects on the default gallery.

use std::collections::{BTreeSet, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context;
use vat_cmr::dataset::world::{World, SHOWCASE_OBJECT_SEED};
use vat_cmr::dataset::{Object, RenderOptions, Split};
use vat_cmr::live::truth::Truth;
use vat_cmr::live::{NodeParams, RosArgs};
use vat_cmr::ros::{self, netns, peer, simulate};
use vat_cmr::sim::{enroll_request, generator_sample, SimOptions};

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// `world`: enrol objects of the models' own world that they never saw,
    /// then show them and some never enrolled; `paper`: the paper's 20
    /// objects on the default gallery (with the paper's models unless --models).
    #[arg(long, default_value = "world", value_parser = ["world", "paper"])]
    pub catalogue: String,
    /// Seconds to run (default: two rounds of the objects shown).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Objects to cycle through with --catalogue paper (default: all 20).
    #[arg(long, num_args = 1..)]
    pub objects: Vec<String>,
    /// Objects enrolled, and objects shown but never enrolled (--catalogue world).
    #[arg(long, default_value_t = 8)]
    pub enrol: usize,
    #[arg(long, default_value_t = 2)]
    pub unknown: usize,
    /// The world's object seed the objects come from (--catalogue world; the
    /// default is one no protocol split uses).
    #[arg(long, default_value_t = SHOWCASE_OBJECT_SEED)]
    pub object_seed: u64,
    /// The index of the first object shown (--catalogue world): objects
    /// FIRST.. of the seed, so that demos of one seed can show disjoint groups.
    #[arg(long, default_value_t = 0)]
    pub first: usize,
    /// Observations per enrolled object (one /enroll call carries them all).
    #[arg(long, default_value_t = 5)]
    pub observations: u64,
    #[arg(long, default_value_t = 10.0)]
    pub camera_hz: f64,
    #[arg(long, default_value_t = 3.0)]
    pub period_s: f64,
    /// The node's `query_window_s`: a contact and an impact this close are one
    /// query from touch and sound (the simulator strikes 0.2 x period after the
    /// press begins, 0.6 s at the default period: 1 joins them); 0, the
    /// node's default, queries each onset alone.
    #[arg(long, default_value_t = 0.0)]
    pub query_window_s: f64,
    /// Model bundles (default: the open-world `onnx/models`, or
    /// `onnx/models/paper` with --catalogue paper).
    #[arg(long)]
    pub models: Option<String>,
    /// The node's `sensing_profile`: which calibrated unknown-object
    /// thresholds apply (`robot` suits --conditions robot, where the models
    /// hold one).
    #[arg(long, default_value = "nominal")]
    pub sensing_profile: String,
    #[command(flatten)]
    pub sensing: super::SensingArgs,
}

/// What the demo shows: the objects in turn, which of them are enrolled, how they are sensed.
struct Show {
    options: SimOptions,
    enrolled: BTreeSet<String>,
    duration_s: f64,
}

pub fn run(a: DemoArgs) -> anyhow::Result<()> {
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
    params.query_window_s = a.query_window_s;
    anyhow::ensure!(params.query_window_s.is_finite() && params.query_window_s >= 0.0, "--query-window-s must be a number >= 0");
    let paper = a.catalogue == "paper";
    params.models = a.models.clone().unwrap_or_else(|| if paper { "onnx/models/paper".into() } else { params.models.clone() });
    let cache = vat_cmr::gallery::default::cache_dir().join("demo");
    let gallery = cache.join(format!("enrolled-{}.db", std::process::id()));
    if !paper {
        std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;
        params.gallery = gallery.display().to_string();
    }
    params.sensing_profile = a.sensing_profile.clone();
    let engine = super::node::engine(&params)?;
    let world = if paper { None } else { Some(world_objects(&a, engine.bundles().world())?) };
    let stop = Arc::new(AtomicBool::new(false));
    let node = {
        let (args, params, stop, engine) = (args.clone(), params.clone(), stop.clone(), engine.clone());
        std::thread::spawn(move || ros::run(&args, params, engine, stop, || {}))
    };
    let mut p = peer::Peer::new("vat_cmr_demo", args.clone())?;
    let outcome = (|| {
        let show = match world { Some(w) => world_show(&a, &mut p, w)?, None => paper_show(&a)? };
        present(&a, &mut p, &args, show, &stop)
    })();
    stop.store(true, Ordering::Relaxed);
    let _ = node.join();
    for suffix in ["", "-wal", "-shm", "-journal"] {
        let mut f = gallery.clone().into_os_string();
        f.push(suffix);
        let _ = std::fs::remove_file(f);
    }
    outcome
}

/// The paper's closed set: every catalogue object (or `--objects`) in turn, all in the default gallery.
fn paper_show(a: &DemoArgs) -> anyhow::Result<Show> {
    let objects: Vec<String> = if a.objects.is_empty() { vat_cmr::dataset::catalogue().iter().map(|o| o.id.to_string()).collect() } else { a.objects.clone() };
    let conditions = a.sensing.conditions()?;
    let duration_s = a.duration_s.unwrap_or(60.0);
    let options = SimOptions { objects: objects.clone(), camera_hz: a.camera_hz, period_s: a.period_s, duration_s: Some(duration_s), conditions, ..Default::default() };
    Ok(Show { options, enrolled: objects.into_iter().collect(), duration_s })
}

/// The objects the demo shows (`a.enrol` to enrol, then `a.unknown` never
/// enrolled) and how they are sensed, checked before the node starts.
fn world_objects(a: &DemoArgs, world: Option<&str>) -> anyhow::Result<(World, Vec<Object>, RenderOptions)> {
    let world = world.and_then(World::by_name).context("the models name no world they were trained in (bundle.json `world`): use --catalogue paper")?;
    anyhow::ensure!(a.enrol > 0 && a.observations > 0, "--enrol and --observations must be positive");
    let last = a.enrol.checked_add(a.unknown).and_then(|n| n.checked_add(a.first)).context("--first, --enrol and --unknown add up to more objects than there are")?;
    let objects = world.catalogue(a.object_seed).objects(last).with_context(|| format!("--first {} and {} objects after it", a.first, last - a.first))?.split_off(a.first);
    let mut render = world.render_options()?;
    render.conditions = a.sensing.conditions_in(&world)?;
    Ok((world, objects, render))
}

/// Enrols the first `a.enrol` of `objects` through /enroll, and shows them
/// with the rest, which it never enrols.
fn world_show(a: &DemoArgs, p: &mut peer::Peer, (world, objects, render): (World, Vec<Object>, RenderOptions)) -> anyhow::Result<Show> {
    let last = a.first + objects.len();
    let enroll = p.enroll_client(peer::mapping(false))?;
    anyhow::ensure!(p.wait_for_service(&enroll, Duration::from_secs(30)), "the node's /enroll did not come up");
    let from = if a.first > 0 { format!(", objects {}-{}", a.first, last - 1) } else { String::new() };
    println!("enrolling {} objects of world `{}` (object seed {}{from}), {} observations each, through /enroll:", a.enrol, world.name, a.object_seed, a.observations);
    for o in &objects[..a.enrol] {
        let samples: Vec<_> = (0..a.observations).map(|i| generator_sample(o, 0, Split::Train, i, &render)).collect();
        let r = peer::call(&enroll, enroll_request(&o.id, &samples), Duration::from_secs(60)).context("/enroll did not answer")?;
        anyhow::ensure!(r.success, "/enroll {}: {}", o.id, r.message);
        println!("  {:<28} {}", o.id, r.message);
    }
    let never: Vec<&str> = objects[a.enrol..].iter().map(|o| &*o.id).collect();
    println!("never enrolled: {}", if never.is_empty() { "-".to_string() } else { never.join(", ") });
    let duration_s = a.duration_s.unwrap_or(2.0 * objects.len() as f64 * a.period_s);
    let options = SimOptions {
        objects: objects.iter().map(|o| o.id.to_string()).collect(),
        catalogue: objects.clone(),
        camera_hz: a.camera_hz,
        period_s: a.period_s,
        duration_s: Some(duration_s),
        conditions: render.conditions,
        ..Default::default()
    };
    Ok(Show { options, enrolled: objects[..a.enrol].iter().map(|o| o.id.to_string()).collect(), duration_s })
}

/// The tally: right answers (an enrolled object found and called known, one
/// never enrolled called unknown), over all and for the unknown objects.
#[derive(Default)]
struct Tally {
    total: usize,
    right: usize,
    unknown_shown: usize,
    unknown_called: usize,
    window: VecDeque<bool>,
}

impl Tally {
    fn add(&mut self, ok: bool, enrolled: bool, known: bool) -> f64 {
        self.total += 1;
        self.right += ok as usize;
        if !enrolled {
            self.unknown_shown += 1;
            self.unknown_called += !known as usize;
        }
        self.window.push_back(ok);
        if self.window.len() > 20 {
            self.window.pop_front();
        }
        self.window.iter().filter(|x| **x).count() as f64 / self.window.len() as f64
    }
}

/// Shows the objects, prints one line per result and the summary.
fn present(a: &DemoArgs, p: &mut peer::Peer, args: &RosArgs, show: Show, stop: &Arc<AtomicBool>) -> anyhow::Result<()> {
    let truth: Arc<Mutex<Truth>> = Default::default();
    let results = p.results(&args.fully_qualified_node_name())?;
    let pubs = simulate::SimPublishers::new(p)?;
    pubs.wait_for_node(p, Duration::from_secs(15));
    let sim = {
        let (truth, stop, o) = (truth.clone(), stop.clone(), show.options.clone());
        std::thread::spawn(move || simulate::run(&pubs, &o, &stop, Some(&truth)))
    };
    println!("{:>7}  {:<22} {:<28} {:<28} {:>8}  {:>4}  {:>7}", "t (s)", "configuration", "true", "retrieved", "verdict", "ok", "rolling");
    let start = Instant::now();
    let mut tally = Tally::default();
    while start.elapsed().as_secs_f64() < show.duration_s + 1.0 && !sim.is_finished() {
        let Some(r) = peer::next(&results, Duration::from_millis(500)) else { continue };
        let Some(top) = r.matches.first() else { continue };
        let truth_id = truth.lock().ok().and_then(|t| t.at(r.header.stamp.as_nanos() as u64)).unwrap_or_default();
        let enrolled = show.enrolled.contains(&truth_id);
        let ok = if enrolled { top.object_id == truth_id && r.known } else { !r.known };
        let rolling = tally.add(ok, enrolled, r.known);
        let shown = if enrolled { truth_id.clone() } else { format!("{truth_id} (new)") };
        let verdict = if r.known { "known" } else { "unknown" };
        let t = start.elapsed().as_secs_f64();
        println!("{t:>7.1}  {:<22} {shown:<28} {:<28} {verdict:>8}  {:>4}  {:>6.0}%", format!("{}->{}", r.query, r.retrieval), top.object_id, if ok { "yes" } else { "no" }, 100.0 * rolling);
    }
    let _ = sim.join();
    if a.catalogue == "world" && tally.unknown_shown > 0 {
        println!("never-enrolled objects called unknown: {}/{}", tally.unknown_called, tally.unknown_shown);
    }
    let pct = if tally.total > 0 { 100.0 * tally.right as f64 / tally.total as f64 } else { 0.0 };
    println!("accuracy: {}/{} ({pct:.0}%)", tally.right, tally.total);
    Ok(())
}
