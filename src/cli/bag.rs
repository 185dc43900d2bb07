//! `vat-cmr bag eval|play|record-sim`: recorded rosbag2 bags offline
//! (`eval`), replayed into a running node over DDS (`play`), and simulated
//! recordings for people without hardware (`record-sim`).

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::Context;

use vat_cmr::bag::{Bag, BagWriter, WriteOptions};
use vat_cmr::live::truth::{self, Truth};
use vat_cmr::live::engine::parse_config_name;
use vat_cmr::live::topics;
use vat_cmr::live::triggers::TriggerMode;
use vat_cmr::replay::{self, ReplayOptions, ReplayRecord, ReplaySummary, ReplayTopics};
use vat_cmr::sim::{SimMessage, SimOptions, SimStream};
use vat_cmr::live::{Engine, NodeParams, RosArgs};
use vat_cmr::ros::{bag_play, peer::Peer};

#[derive(Debug, clap::Subcommand)]
pub enum BagCommand {
    /// Run the retrieval pipeline over a bag offline (deterministic, as fast as possible).
    Eval(EvalArgs),
    /// Publish a bag over DDS with its original timing, like `ros2 bag play`.
    Play(PlayArgs),
    /// Write a bag of simulated sensor streams (with the ground truth on /vat_cmr/truth).
    RecordSim(RecordSimArgs),
}

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Bag directory (metadata.yaml + .mcap/.db3) or a single .mcap file.
    pub bag: PathBuf,
    #[arg(long, default_value = "onnx/models")]
    pub models: String,
    /// Gallery file (default: the default gallery, as the node uses).
    #[arg(long, default_value = "")]
    pub gallery: String,
    /// Configurations (repeatable); default: the node's three continuous ones.
    #[arg(long = "config")]
    pub configs: Vec<String>,
    /// `every` message of the query modality is a query, or only `onset`s (as the node live).
    #[arg(long, default_value = "every")]
    pub trigger: TriggerMode,
    /// Topic of the ground truth (std_msgs/msg/String object ids).
    #[arg(long, default_value = vat_cmr::live::topics::TRUTH)]
    pub truth_topic: String,
    /// Ground truth from a CSV file of `time_ns,object_id` (log time) instead.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Matches per query (0: the node's top_k).
    #[arg(long, default_value_t = 0)]
    pub k: usize,
    /// One JSON line per retrieval.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write the results as a rosbag2 MCAP bag of vat_cmr_msgs/msg/RetrievalResult.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Node parameters (audio format of /audio, onset thresholds, windows): ROS 2 params file.
    #[arg(long)]
    pub params_file: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// Only read and decode the bag (no models): the decoding throughput.
    #[arg(long)]
    pub decode_only: bool,
}

#[derive(Debug, clap::Args)]
pub struct PlayArgs {
    pub bag: PathBuf,
    #[arg(long, default_value_t = 1.0)]
    pub rate: f64,
    #[arg(long = "loop")]
    pub looped: bool,
    /// FROM:=TO topic renames (repeatable).
    #[arg(long)]
    pub remap: Vec<String>,
    /// Only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Publish /clock from the bag's log time (at HZ, default 40), like
    /// `ros2 bag play --clock`: a node with use_sim_time then stamps in bag time.
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    pub clock: Option<f64>,
}

#[derive(Debug, clap::Args)]
pub struct RecordSimArgs {
    /// Output bag directory (must not exist).
    pub out: PathBuf,
    /// Objects shown in turn, one per period (default: steel_pan, or with
    /// --world the first --world-objects of --object-seed).
    #[arg(long, num_args = 1..)]
    pub objects: Vec<String>,
    /// Objects of a named world (`graded`: the default models') instead of the
    /// paper's, sensed under the world's conditions where no --condition names them.
    #[arg(long)]
    pub world: Option<String>,
    /// With --world: its object seed (9: the demo's and default gallery's).
    #[arg(long, default_value_t = vat_cmr::dataset::world::SHOWCASE_OBJECT_SEED)]
    pub object_seed: u64,
    /// With --world: how many of its first objects are shown (all of them
    /// unless --objects picks some by id).
    #[arg(long, default_value_t = 10)]
    pub world_objects: usize,
    #[arg(long, default_value_t = 20.0)]
    pub duration_s: f64,
    #[arg(long, default_value_t = 3.0)]
    pub period_s: f64,
    #[arg(long, default_value_t = 30.0)]
    pub camera_hz: f64,
    #[arg(long, default_value_t = 30.0)]
    pub tactile_hz: f64,
    /// Camera size WxH.
    #[arg(long, default_value = "640x480")]
    pub camera_size: String,
    #[arg(long, default_value_t = 44_100)]
    pub sample_rate_hz: u32,
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
    /// Generator split of the samples.
    #[arg(long, default_value = "test")]
    pub split: String,
    #[command(flatten)]
    pub sensing: super::SensingArgs,
}

pub fn run(cmd: BagCommand) -> anyhow::Result<()> {
    match cmd {
        BagCommand::Eval(a) => eval(a),
        BagCommand::Play(a) => play(a),
        BagCommand::RecordSim(a) => record_sim(a),
    }
}

/// Payload read ahead of the pipeline (a few seconds of raw camera).
const READ_AHEAD_BYTES: usize = 64 << 20;

fn decode_only(bag: &Bag, path: &std::path::Path) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let mut it = vat_cmr::bag::SensorMessages::new(bag.messages_read_ahead(READ_AHEAD_BYTES));
    let (mut n, mut bytes, mut first, mut last) = (0u64, 0u64, None, 0u64);
    for m in it.by_ref() {
        let m = m?;
        n += 1;
        first.get_or_insert(m.log_time_ns);
        last = last.max(m.log_time_ns);
        bytes += match &m.message {
            vat_cmr::wire::SensorMessage::Image(i) => i.data.len(),
            vat_cmr::wire::SensorMessage::CompressedImage(c) => c.data.len(),
            vat_cmr::wire::SensorMessage::AudioData(x) => x.data.len(),
            vat_cmr::wire::SensorMessage::AudioDataStamped(x) => x.audio.data.len(),
            vat_cmr::wire::SensorMessage::AudioClip(x) => x.data.len(),
            vat_cmr::wire::SensorMessage::AudioInfo(_) => 0,
        } as u64;
    }
    let wall = t0.elapsed().as_secs_f64().max(1e-9);
    let log_s = first.map_or(0.0, |f| (last - f) as f64 / 1e9);
    println!(
        "{}: decoded {n} messages ({:.0} MB of payload) over {log_s:.1} s of log time in {wall:.2} s: {:.0} messages/s, {:.0} MB/s, {:.1}x real time; skipped {}",
        path.display(),
        bytes as f64 / 1e6,
        n as f64 / wall,
        bytes as f64 / 1e6 / wall,
        log_s / wall,
        it.stats().skipped()
    );
    Ok(())
}

fn eval(a: EvalArgs) -> anyhow::Result<()> {
    if a.decode_only {
        let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
        return decode_only(&bag, &a.bag);
    }
    let opts = replay_options(&a)?;
    let truth = a.truth.as_ref().map(|f| Truth::read_csv(f)).transpose()?;
    let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
    let models = vat_cmr::bundle::resolve_models_dir(&a.models);
    let engine = Engine::open(&models, &a.gallery).context("loading the retrieval core")?;
    engine.bundles().check_sensing_profile(&opts.params.sensing_profile).map_err(|m| anyhow::anyhow!("sensing_profile (--params-file): {m}"))?;
    let mut sinks = Sinks::create(&a)?;
    let t0 = Instant::now();
    let summary = replay::run(&bag, &engine, &opts, truth, &mut |r| sinks.write(r))?;
    let wall = t0.elapsed().as_secs_f64();
    sinks.finish()?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({ "summary": summary, "wall_s": wall }))?);
    } else {
        print_summary(&a, &summary, wall);
    }
    Ok(())
}

/// The node's parameters (declared defaults, then `--params-file`) and the
/// configurations to evaluate (none given: the node's three continuous ones,
/// triggered as the node triggers them).
fn replay_options(a: &EvalArgs) -> anyhow::Result<ReplayOptions> {
    let params = NodeParams::resolve(&RosArgs { params_files: a.params_file.iter().cloned().collect(), ..Default::default() })?;
    let configs = a.configs.iter().map(|c| parse_config_name(c)).collect::<Result<Vec<_>, _>>()?;
    let topics = ReplayTopics { truth: a.truth_topic.clone(), ..ReplayTopics::of(&params) };
    Ok(ReplayOptions { configs, trigger: a.trigger, k: a.k, params, topics })
}

/// Where `bag eval` writes each result: JSON lines (`--out`) and a results bag (`--record`).
struct Sinks {
    out: Option<std::io::BufWriter<std::fs::File>>,
    record: Option<BagWriter>,
    /// The first write error; later results are not written.
    error: Option<anyhow::Error>,
}

impl Sinks {
    fn create(a: &EvalArgs) -> anyhow::Result<Sinks> {
        let out = match &a.out {
            Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?)),
            None => None,
        };
        let record = match &a.record {
            Some(p) => Some(BagWriter::create(p, WriteOptions::default()).with_context(|| format!("creating {}", p.display()))?),
            None => None,
        };
        Ok(Sinks { out, record, error: None })
    }

    fn write(&mut self, r: &ReplayRecord) {
        if self.error.is_some() {
            return;
        }
        if let Some(w) = self.out.as_mut() {
            if let Err(e) = serde_json::to_writer(&mut *w, r).map_err(anyhow::Error::from).and_then(|_| w.write_all(b"\n").map_err(Into::into)) {
                self.error = Some(e);
            }
        }
        if let Some(b) = self.record.as_mut() {
            if let Err(e) = b.write(&topics::absolute(topics::RETRIEVAL), r.log_time_ns, &r.result.to_msg()) {
                self.error = Some(e.into());
            }
        }
    }

    fn finish(self) -> anyhow::Result<()> {
        if let Some(e) = self.error {
            return Err(e.context("writing the results"));
        }
        if let Some(mut w) = self.out {
            w.flush()?;
        }
        if let Some(b) = self.record {
            b.finish()?;
        }
        Ok(())
    }
}

fn print_summary(a: &EvalArgs, summary: &ReplaySummary, wall: f64) {
    println!(
        "{}: {} messages over {:.1} s of log time in {:.2} s ({:.0} messages/s, {:.1}x real time); decoded {}, skipped {}",
        a.bag.display(),
        summary.messages,
        summary.bag_seconds,
        wall,
        summary.messages as f64 / wall.max(1e-9),
        summary.bag_seconds / wall.max(1e-9),
        summary.decode.decoded,
        summary.decode.unknown_types.values().sum::<u64>() + summary.decode.malformed.values().sum::<u64>(),
    );
    println!("{:<24} {:>8} {:>8} {:>9} {:>8}", "configuration", "queries", "truth", "accuracy", format!("MAP@{}", summary.k));
    for (c, s) in &summary.scores {
        println!("{:<24} {:>8} {:>8} {:>9.3} {:>8.3}", c, s.queries, s.with_truth, s.accuracy, s.map_at_k);
    }
    for (why, n) in &summary.skipped_queries {
        println!("skipped {n}: {why}");
    }
}

fn play(a: PlayArgs) -> anyhow::Result<()> {
    vat_cmr::ros::netns::enter_private_netns_if_asked()?;
    super::node::init_logging();
    let remaps = a
        .remap
        .iter()
        .map(|r| r.split_once(":=").map(|(f, t)| (f.to_string(), t.to_string())).ok_or_else(|| anyhow::anyhow!("--remap {r}: expected FROM:=TO")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let bag = Bag::open(&a.bag).with_context(|| format!("opening {}", a.bag.display()))?;
    let mut peer = Peer::new(&format!("vat_cmr_bag_play_{}", std::process::id()), RosArgs::default())?;
    let o = bag_play::PlayOptions { rate: a.rate, looped: a.looped, remaps, topics: a.topics.clone(), clock_hz: a.clock, ..Default::default() };
    let s = bag_play::play(&mut peer, &bag, &o, &AtomicBool::new(false))?;
    println!("published {} messages", s.published);
    for (t, n) in &s.skipped {
        println!("skipped {n} on {t}");
    }
    Ok(())
}

/// The objects a recording shows (ids, and the catalogue they come from:
/// empty for the paper's) and how they are sensed.
fn sim_objects(a: &RecordSimArgs) -> anyhow::Result<(Vec<String>, Vec<vat_cmr::dataset::Object>, vat_cmr::dataset::Conditions)> {
    use vat_cmr::dataset::world::{World, WORLDS};
    let Some(name) = &a.world else {
        let objects = if a.objects.is_empty() { vec!["steel_pan".to_string()] } else { a.objects.clone() };
        return Ok((objects, Vec::new(), a.sensing.conditions()?));
    };
    let known = || WORLDS.iter().map(|w| w.name).collect::<Vec<_>>().join(", ");
    let world = World::by_name(name).ok_or_else(|| anyhow::anyhow!("--world {name}: no such world (known: {})", known()))?;
    anyhow::ensure!(a.world_objects > 0, "--world-objects must be at least 1");
    let catalogue = world.catalogue(a.object_seed).objects(a.world_objects)?;
    let objects = if a.objects.is_empty() { catalogue.iter().map(|o| o.id.to_string()).collect() } else { a.objects.clone() };
    Ok((objects, catalogue, a.sensing.conditions_in(&world)?))
}

fn record_sim(a: RecordSimArgs) -> anyhow::Result<()> {
    let (w, h) = a
        .camera_size
        .split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .filter(|(w, h)| *w > 0 && *h > 0)
        .ok_or_else(|| anyhow::anyhow!("--camera-size {}: expected WxH", a.camera_size))?;
    anyhow::ensure!(a.duration_s > 0.0 && a.period_s > 0.0 && a.camera_hz > 0.0 && a.tactile_hz > 0.0, "durations and rates must be positive");
    let split = vat_cmr::dataset::Split::parse(&a.split).ok_or_else(|| anyhow::anyhow!("--split {}: expected train, val or test", a.split))?;
    let (objects, catalogue, conditions) = sim_objects(&a)?;
    let o = SimOptions {
        objects,
        catalogue,
        seed: a.seed,
        split,
        camera_hz: a.camera_hz,
        tactile_hz: a.tactile_hz,
        period_s: a.period_s,
        camera_size: (w, h),
        sample_rate_hz: a.sample_rate_hz,
        duration_s: Some(a.duration_s),
        conditions,
        ..Default::default()
    };
    // Log times start at a fixed epoch (2026-01-01), so the same arguments give the same bag.
    let start_ns: i64 = 1_767_225_600_000_000_000;
    let stream = SimStream::new(&o, start_ns)?;
    let mut b = BagWriter::create(&a.out, WriteOptions::default()).with_context(|| format!("creating {}", a.out.display()))?;
    let mut n = 0u64;
    for (t, msg) in stream {
        let at = (start_ns + (t * 1e9).round() as i64) as u64;
        match msg {
            SimMessage::Camera(i) => b.write(&topics::absolute(topics::CAMERA), at, &i)?,
            SimMessage::Tactile(i) => b.write(&topics::absolute(topics::TACTILE), at, &i)?,
            SimMessage::Audio(x) => b.write(&topics::absolute(topics::AUDIO), at, &x)?,
            SimMessage::AudioInfo(x) => b.write(&topics::absolute(topics::AUDIO_INFO), at, &x)?,
            SimMessage::Truth(id) => b.write_cdr(topics::TRUTH, truth::TRUTH_TYPE, at, &truth::encode_string(&id))?,
        }
        n += 1;
    }
    let info = b.finish()?;
    println!("{}: {n} messages, {} topics, {:.1} s", a.out.display(), info.topics_with_message_count.len(), a.duration_s);
    Ok(())
}
