//! The vat-cmr ROS 2 node on ros2-client: it declares the parameters (visible
//! to `ros2 param`), adapts the sensor subscriptions to the live layer's
//! triggers, runs the continuous-retrieval worker that publishes on
//! ~/retrieval, the renderer of ~/retrieval/image, publishes /diagnostics at
//! 1 Hz, and serves /retrieve, /enroll, /gallery/list and /gallery/remove.
//! The logic is `crate::live`; this file is only DDS wiring.

use std::future::Future;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use futures::{FutureExt, StreamExt};
use ros2_client::{Context, Message, MessageTypeName, Node, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile, Server, ServiceMapping, Subscription};
use serde::de::DeserializeOwned;

use super::qos::{diagnostics_qos, image_qos, info_qos, reliable_qos, sensor_qos};
use super::topics::{self, resolved};
use crate::live::diagnostics::{self, ReportContext};
use crate::live::engine::{parse_config_name, Engine, RetrievalOutput, SensorData, UnknownRule};
use crate::live::panel::{self, PanelMatch};
use crate::live::params::{NodeParams, ParamValue, RosArgs};
use crate::live::sample::image_to_msg;
use crate::live::services;
use crate::live::stats::{DropReason, NodeStats};
use crate::live::slots::{Slots, VisionMsg};
use crate::live::triggers::{DropReport, Dropped, Due, Job, TriggerMode, Triggers};
use crate::modality::{Configuration, Modality};
use crate::wire::{
    AudioClip, AudioData, AudioDataStamped, AudioInfo, CompressedImage, DiagnosticArray, EnrollRequest, EnrollResponse, GalleryListRequest, GalleryListResponse,
    GalleryRemoveRequest, GalleryRemoveResponse, Header, Image, RetrievalResult, RetrieveRequest, RetrieveResponse,
};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("DDS: {0}")]
    Dds(String),
    #[error(transparent)]
    Name(#[from] topics::NameError),
    #[error("configuration parameter {name}: {message}")]
    Config { name: &'static str, message: String },
    #[error(transparent)]
    Sim(#[from] crate::live::sim::SimError),
}

fn dds<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e:?}"))
}

fn to_ros(v: &ParamValue) -> ParameterValue {
    match v {
        ParamValue::Bool(b) => ParameterValue::Boolean(*b),
        ParamValue::Int(i) => ParameterValue::Integer(*i),
        ParamValue::Double(d) => ParameterValue::Double(*d),
        ParamValue::Str(s) => ParameterValue::String(s.clone()),
    }
}

fn from_ros(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::Boolean(b) => ParamValue::Bool(*b),
        ParameterValue::Integer(i) => ParamValue::Int(*i),
        ParameterValue::Double(d) => ParamValue::Double(*d),
        ParameterValue::String(s) => ParamValue::Str(s.clone()),
        _ => return None,
    })
}

/// What the DDS callbacks share: parameters, the live layer's slots and
/// triggers, the engine, the worker's queue and the statistics.
struct Shared {
    params: RwLock<NodeParams>,
    slots: Mutex<Slots>,
    triggers: Mutex<Triggers>,
    engine: Arc<Engine>,
    jobs: smol::channel::Sender<Job>,
    stats: Mutex<NodeStats>,
    /// Whether ~/retrieval/image has a subscriber (polled on the executor).
    image_subscribed: AtomicBool,
    /// Due retrievals dropped while the worker was busy (warned about every 10 s).
    busy: Mutex<DropReport>,
    /// The live layer's clock starts here.
    started: Instant,
}

impl Shared {
    fn params(&self) -> NodeParams {
        self.params.read().map(|p| p.clone()).unwrap_or_default()
    }

    fn stats(&self, f: impl FnOnce(&mut NodeStats)) {
        if let Ok(mut s) = self.stats.lock() {
            f(&mut s);
        }
    }

    /// Feeds one message of `topic` to the triggers and queues what is due
    /// (the worker takes one job at a time: one due while it is busy is
    /// dropped, counted and warned about at most once every 10 s); every
    /// drop is counted with its reason.
    fn feed(&self, topic: &'static str, f: impl FnOnce(&mut Triggers, &mut Slots, Duration, &NodeParams) -> Result<Due, Dropped>) {
        let p = self.params();
        let now = self.started.elapsed();
        let (due, events) = {
            let (Ok(mut t), Ok(mut s)) = (self.triggers.lock(), self.slots.lock()) else { return };
            let due = f(&mut t, &mut s, now, &p);
            (due, t.take_events())
        };
        self.stats(|st| st.received(topic, &events, now));
        let due = match due {
            Ok(d) => d,
            Err(e) => {
                log::warn!("{} dropped: {}", e.what, e.source);
                return self.stats(|st| st.dropped(topic, DropReason::Undecodable, &e.to_string()));
            }
        };
        for job in due {
            match job {
                Ok(job) => {
                    if let Err(smol::channel::TrySendError::Full(j)) = self.jobs.try_send(job) {
                        self.report_busy(&j);
                        self.stats(|st| st.dropped(topic, DropReason::WorkerBusy, &format!("a {} trigger", j.config.name())));
                    }
                }
                Err(e) => {
                    log::debug!("{e}");
                    self.stats(|st| st.dropped(topic, DropReason::Incomplete, &e.to_string()));
                }
            }
        }
    }

    fn report_busy(&self, j: &Job) {
        log::debug!("retrieval worker busy: dropped a {} trigger", j.config.name());
        let n = self.busy.lock().ok().and_then(|mut b| b.dropped(self.started.elapsed()));
        if let Some(n) = n {
            log::warn!(
                "retrieval worker busy: dropped {n} due retrieval(s) since the last warning (latest {}); the worker answers one at a time, so lower vision_rate_hz or the frame size",
                j.config.name()
            );
        }
    }

    fn on_audio_info(&self, info: AudioInfo) {
        let known = self.triggers.lock().map(|mut t| t.on_audio_info(&info).is_some()).unwrap_or(true);
        self.stats(|st| st.received(topics::AUDIO_INFO, &Default::default(), self.started.elapsed()));
        if !known {
            let what = format!("{} channels at {} Hz, format `{}`, coding `{}`", info.channels, info.sample_rate, info.sample_format, info.coding_format);
            log::warn!("audio_info ignored: {what}");
            self.stats(|st| st.dropped(topics::AUDIO_INFO, DropReason::Undecodable, &what));
        }
    }
}

/// The continuous-retrieval configurations of the `*_configuration`
/// parameters that the engine serves, with the modality that triggers each.
fn continuous_configs(params: &NodeParams, engine: &Engine) -> Result<Vec<(Modality, Configuration)>, NodeError> {
    let mut configs = Vec::new();
    for (m, name, value) in [
        (Modality::Touch, "touch_configuration", &params.touch_configuration),
        (Modality::Audio, "audio_configuration", &params.audio_configuration),
        (Modality::Vision, "vision_configuration", &params.vision_configuration),
    ] {
        if value.is_empty() {
            continue;
        }
        let c = parse_config_name(value).map_err(|e| NodeError::Config { name, message: e.to_string() })?;
        if !c.query.contains(m) {
            return Err(NodeError::Config { name, message: format!("{} does not query {}", c.name(), m.name()) });
        }
        if !engine.configurations().contains(&c) {
            log::warn!("{name} = {}: not served by the loaded models; continuous {} retrieval is off", c.name(), m.name());
            continue;
        }
        configs.push((m, c));
    }
    Ok(configs)
}

/// Says at start-up which rejection distance each configuration uses, and
/// warns about configurations whose results can never be "unknown".
fn log_unknown_rule(engine: &Engine, params: &NodeParams) {
    let rule = UnknownRule::from_params(params);
    if !rule.enabled {
        return log::warn!("reject_unknown is false: every result is known: true, however far its best match");
    }
    let (mut listed, mut names) = (Vec::new(), Vec::new());
    for c in engine.configurations() {
        match engine.threshold(c, &rule) {
            Some(t) => listed.push(format!("{} {t:.3}", c.name())),
            None => names.push(c.name()),
        }
    }
    log::info!("unknown objects: best match farther than {}", listed.join(", "));
    if !names.is_empty() {
        log::warn!(
            "no calibrated unknown-object threshold for {} (bundle.json unknown_rejection): their results are always known: true; set unknown_threshold or calibrate with `vat-cmr eval --calibrate`",
            names.join(", ")
        );
    }
}

/// Node options with every parameter declared and described, validated and
/// applied on change (start-up-only ones refused).
fn declare_parameters(params: &NodeParams, shared: &Arc<Shared>) -> NodeOptions {
    let mut options = NodeOptions::new().enable_rosout(true).start_parameter_services(true);
    for (name, value) in params.values() {
        options = options.declare_parameter(name, to_ros(&value));
    }
    // `ros2 param describe`: the table's description; start-up-only ones read-only
    // (the validator below refuses changing them: `NodeParams::with`).
    for d in crate::live::params::PARAMS {
        options = options.describe_parameter(d.name, d.description, d.startup_only);
    }
    let (validate, apply) = (shared.clone(), shared.clone());
    options
        .parameter_validator(Box::new(move |name, value| {
            let v = from_ros(value).ok_or_else(|| format!("{name}: unsupported parameter type"))?;
            validate.params().with(name, v).map(|_| ()).map_err(|e| e.to_string())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            let v = from_ros(value).ok_or_else(|| format!("{name}: unsupported parameter type"))?;
            let next = apply.params().with(name, v).map_err(|e| e.to_string())?;
            if let Ok(mut p) = apply.params.write() {
                *p = next;
            }
            log::info!("parameter {name} = {value:?}");
            Ok(())
        }))
}

/// A subscription to a relative endpoint name (after namespace and remaps).
fn subscribe<M: Message + 'static>(node: &mut Node, args: &RosArgs, rel: &str, ty: MessageTypeName, qos: QosProfile) -> Result<Subscription<M>, NodeError> {
    let topic = node.create_topic(&resolved(args, rel)?, ty, &qos).map_err(dds(rel))?;
    node.create_subscription(&topic, Some(qos)).map_err(dds(rel))
}

/// A publisher on a relative endpoint name (after namespace and remaps).
fn advertise<M: Message>(node: &mut Node, args: &RosArgs, rel: &str, ty: MessageTypeName, qos: QosProfile) -> Result<Publisher<M>, NodeError> {
    let topic = node.create_topic(&resolved(args, rel)?, ty, &qos).map_err(dds(rel))?;
    node.create_publisher(&topic, Some(qos)).map_err(dds(rel))
}

/// Calls `f` on each message received on `sub`; one that cannot be
/// deserialised is logged and counted as dropped.
fn listen<'a, M: DeserializeOwned + 'static>(sub: &'a Subscription<M>, topic: &'static str, s: &'a Shared, f: impl Fn(M) + 'a) -> impl Future<Output = ()> + 'a {
    sub.async_stream().for_each(move |r| {
        match r {
            Ok((m, _info)) => f(m),
            Err(e) => {
                log::warn!("{topic}: receive error {e:?}");
                s.stats(|st| st.dropped(topic, DropReason::Undecodable, &format!("receive error {e:?}")));
            }
        }
        futures::future::ready(())
    })
}

/// The sensor subscriptions, each feeding the triggers.
struct Sensors {
    camera: Subscription<Image>,
    camera_compressed: Subscription<CompressedImage>,
    tactile: Subscription<Image>,
    audio: Subscription<AudioData>,
    audio_stamped: Subscription<AudioDataStamped>,
    audio_info: Subscription<AudioInfo>,
    audio_clip: Subscription<AudioClip>,
}

impl Sensors {
    fn new(node: &mut Node, args: &RosArgs) -> Result<Sensors, NodeError> {
        Ok(Sensors {
            camera: subscribe(node, args, topics::CAMERA, topics::image_type(), sensor_qos())?,
            camera_compressed: subscribe(node, args, topics::CAMERA_COMPRESSED, topics::compressed_type(), sensor_qos())?,
            tactile: subscribe(node, args, topics::TACTILE, topics::image_type(), sensor_qos())?,
            audio: subscribe(node, args, topics::AUDIO, topics::audio_type(), sensor_qos())?,
            audio_stamped: subscribe(node, args, topics::AUDIO_STAMPED, topics::audio_stamped_type(), sensor_qos())?,
            audio_info: subscribe(node, args, topics::AUDIO_INFO, topics::audio_info_type(), info_qos())?,
            audio_clip: subscribe(node, args, topics::AUDIO_CLIP, topics::audio_clip_type(), sensor_qos())?,
        })
    }

    /// Runs until the subscriptions end.
    async fn listen(&self, s: &Shared) {
        // /audio carries no header: its chunks are stamped on arrival.
        let arrival = || Header { stamp: services::now_stamp(), frame_id: String::new() };
        use topics::{AUDIO, AUDIO_CLIP, AUDIO_INFO, AUDIO_STAMPED, CAMERA, CAMERA_COMPRESSED, TACTILE};
        futures::future::join5(
            listen(&self.camera, CAMERA, s, |m| s.feed(CAMERA, |t, sl, now, p| t.on_vision(sl, VisionMsg::Raw(m), now, p))),
            listen(&self.camera_compressed, CAMERA_COMPRESSED, s, |m| s.feed(CAMERA_COMPRESSED, |t, sl, now, p| t.on_vision(sl, VisionMsg::Compressed(m), now, p))),
            listen(&self.tactile, TACTILE, s, |m| s.feed(TACTILE, |t, sl, now, p| t.on_touch(sl, m, now, p))),
            futures::future::join(
                listen(&self.audio, AUDIO, s, |m: AudioData| s.feed(AUDIO, |t, sl, now, p| t.on_pcm(sl, &m.data, arrival(), now, p))),
                listen(&self.audio_stamped, AUDIO_STAMPED, s, |m: AudioDataStamped| s.feed(AUDIO_STAMPED, |t, sl, now, p| t.on_pcm(sl, &m.audio.data, m.header, now, p))),
            ),
            futures::future::join(
                listen(&self.audio_info, AUDIO_INFO, s, |m| s.on_audio_info(m)),
                listen(&self.audio_clip, AUDIO_CLIP, s, |m| s.feed(AUDIO_CLIP, |t, sl, now, p| t.on_clip(sl, m, now, p))),
            ),
        )
        .await;
    }
}

/// A retrieval's query inputs and answer, for the renderer of ~/retrieval/image.
struct PanelJob {
    inputs: SensorData,
    out: RetrievalOutput,
    header: Header,
}

/// The worker: one job at a time, publishing each result on ~/retrieval,
/// then offering it to the renderer.
fn spawn_worker(
    shared: Arc<Shared>,
    jobs: smol::channel::Receiver<Job>,
    results: Publisher<RetrievalResult>,
    panels: SyncSender<PanelJob>,
    stop: Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<()>, NodeError> {
    let work = move || {
        while !stop.load(Ordering::Relaxed) {
            let next = smol::block_on(smol::future::or(async { jobs.recv().await.ok() }, async {
                smol::Timer::after(Duration::from_millis(200)).await;
                None
            }));
            if let Some(job) = next {
                answer(&shared, job, &results, &panels);
            }
        }
    };
    std::thread::Builder::new().name("vat-cmr-retrieval".into()).spawn(work).map_err(|e| NodeError::Dds(format!("worker thread: {e}")))
}

/// Runs one job and publishes its result first; the panel comes after, off
/// this thread, and is skipped (and counted) while the renderer is busy.
fn answer(shared: &Shared, job: Job, results: &Publisher<RetrievalResult>, panels: &SyncSender<PanelJob>) {
    let p = shared.params();
    let k = (p.top_k as usize).min(shared.engine.gallery_len());
    let out = match shared.engine.retrieve(&job.inputs, &job.config, k, p.include_samples, &UnknownRule::from_params(&p)) {
        Ok(out) => out,
        Err(e) => {
            log::warn!("{}: {e}", job.config.name());
            return shared.stats(|st| st.retrieval_failed(&format!("{}: {e}", job.config.name())));
        }
    };
    shared.stats(|st| st.retrieved(shared.started.elapsed(), &out.stage_ms, out.known));
    let msg = services::result_msg(&out, job.header.clone());
    if let Some(m) = msg.matches.first() {
        let verdict = if msg.known { "" } else { ", unknown object" };
        log::info!("{}: {} ({:.3}{verdict}) in {:.1} ms", job.config.name(), m.object_id, m.distance, msg.inference_ms);
    }
    if let Err(e) = results.publish(msg) {
        log::warn!("publishing ~/retrieval failed: {e:?}");
    }
    if !(p.retrieval_image || shared.image_subscribed.load(Ordering::Relaxed)) {
        return;
    }
    if let Err(TrySendError::Full(_)) = panels.try_send(PanelJob { inputs: job.inputs, out, header: job.header }) {
        log::debug!("~/retrieval/image renderer busy: panel skipped");
        shared.stats(|st| st.panel_skipped());
    }
}

/// The renderer of ~/retrieval/image: fetches the matches' stored samples
/// from the gallery, renders the panel and publishes it.
fn spawn_renderer(shared: Arc<Shared>, panels: mpsc::Receiver<PanelJob>, images: Arc<Publisher<Image>>, stop: Arc<AtomicBool>) -> Result<std::thread::JoinHandle<()>, NodeError> {
    let work = move || {
        while !stop.load(Ordering::Relaxed) {
            match panels.recv_timeout(Duration::from_millis(200)) {
                Ok(job) => render_panel(&shared, job, &images),
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
    };
    std::thread::Builder::new().name("vat-cmr-render".into()).spawn(work).map_err(|e| NodeError::Dds(format!("renderer thread: {e}")))
}

fn render_panel(shared: &Shared, job: PanelJob, images: &Publisher<Image>) {
    let config = job.out.config;
    let fetch = |m: &crate::live::engine::RetrievedMatch| {
        if config.retrieval.modalities().iter().all(|x| m.samples.has(*x)) {
            return m.samples.clone();
        }
        shared.engine.match_samples(m.gallery_id, &config).unwrap_or_else(|e| {
            log::warn!("~/retrieval/image: gallery entry {}: {e}", m.gallery_id);
            SensorData::default()
        })
    };
    let samples: Vec<SensorData> = job.out.matches.iter().map(fetch).collect();
    let matches: Vec<PanelMatch> = job.out.matches.iter().zip(&samples).map(|(m, s)| PanelMatch { object_id: &m.object_id, distance: m.distance, samples: s }).collect();
    let img = panel::render(&config, &job.inputs, &matches, job.out.known);
    match images.publish(image_to_msg(&img, job.header)) {
        Ok(()) => shared.stats(|st| st.panel_rendered()),
        Err(e) => log::warn!("publishing ~/retrieval/image failed: {e:?}"),
    }
}

/// Every second: /diagnostics from the statistics. Runs on the executor.
async fn report(args: &RosArgs, shared: &Shared, diag: &Publisher<DiagnosticArray>) {
    let node_name = args.node_name();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or_default();
    loop {
        // off the executor: an enrolment may hold the gallery for a while
        let engine = shared.engine.clone();
        let (fingerprints, gallery_len) = smol::unblock(move || (engine.fingerprints(), engine.gallery_len())).await;
        let ctx = ReportContext { node: &node_name, hardware_id: &host, gallery_len, fingerprints: &fingerprints };
        let mut status = Vec::new();
        shared.stats(|st| status = diagnostics::statuses(st, &ctx, shared.started.elapsed()));
        let header = Header { stamp: services::now_stamp(), frame_id: String::new() };
        if let Err(e) = diag.publish(DiagnosticArray { header, status }) {
            log::warn!("publishing /diagnostics failed: {e:?}");
        }
        smol::Timer::after(Duration::from_secs(1)).await;
    }
}

/// Keeps `shared.image_subscribed` up to date (every 250 ms) once
/// ~/retrieval/image has had a subscriber: the node knows a publisher's
/// readers only from its first match on. Runs on the executor (it needs `node`).
async fn watch_image_subscribers(node: &Node, shared: &Shared, images: &Publisher<Image>) {
    images.wait_for_subscription(node).await;
    loop {
        shared.image_subscribed.store(images.get_subscription_count(node) > 0, Ordering::Relaxed);
        smol::Timer::after(Duration::from_millis(250)).await;
    }
}

/// Answers each request of `srv` off the executor with `handle`.
async fn serve<Req, Resp>(
    srv: &Server<Req, Resp>,
    what: &'static str,
    shared: &Arc<Shared>,
    handle: fn(&Req, &Engine, &Mutex<Slots>, &NodeParams, Duration) -> Resp,
    report: fn(&Resp),
) where
    Req: Message + Send + 'static,
    Resp: Message + Send + 'static,
{
    srv.receive_request_stream()
        .for_each(|r| async {
            match r {
                Ok((id, req)) => {
                    let sh = shared.clone();
                    let resp = smol::unblock(move || handle(&req, &sh.engine, &sh.slots, &sh.params(), sh.started.elapsed())).await;
                    report(&resp);
                    if let Err(e) = srv.async_send_response(id, resp).await {
                        log::warn!("{what}: sending the response failed: {e:?}");
                    }
                }
                Err(e) => log::warn!("{what}: bad request: {e:?}"),
            }
        })
        .await
}

/// The node's endpoints besides the sensor subscriptions.
struct Endpoints {
    results: Publisher<RetrievalResult>,
    images: Publisher<Image>,
    diagnostics: Publisher<DiagnosticArray>,
    retrieve: Server<RetrieveRequest, RetrieveResponse>,
    enroll: Server<EnrollRequest, EnrollResponse>,
    gallery_list: Server<GalleryListRequest, GalleryListResponse>,
    gallery_remove: Server<GalleryRemoveRequest, GalleryRemoveResponse>,
}

impl Endpoints {
    fn new(node: &mut Node, args: &RosArgs, mapping: ServiceMapping) -> Result<Endpoints, NodeError> {
        let results = advertise(node, args, topics::RETRIEVAL, topics::result_type(), reliable_qos())?;
        let images = advertise(node, args, topics::RETRIEVAL_IMAGE, topics::image_type(), image_qos())?;
        let diagnostics = advertise(node, args, topics::DIAGNOSTICS, topics::diagnostics_type(), diagnostics_qos())?;
        let retrieve = node
            .create_server(mapping, &resolved(args, topics::RETRIEVE)?, &topics::retrieve_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/retrieve server"))?;
        let enroll = node
            .create_server(mapping, &resolved(args, topics::ENROLL)?, &topics::enroll_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/enroll server"))?;
        let gallery_list = node
            .create_server(mapping, &resolved(args, topics::GALLERY_LIST)?, &topics::gallery_list_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/gallery/list server"))?;
        let gallery_remove = node
            .create_server(mapping, &resolved(args, topics::GALLERY_REMOVE)?, &topics::gallery_remove_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/gallery/remove server"))?;
        Ok(Endpoints { results, images, diagnostics, retrieve, enroll, gallery_list, gallery_remove })
    }
}

/// The UDP receive buffer the node asks for (RustDDS's default is 8 MiB). The
/// kernel caps it at `net.core.rmem_max` (and doubles that for bookkeeping):
/// a fragmented sample whose burst of datagrams overflows it loses fragments.
/// 64 MiB holds two 3840x2160 rgb8 frames, once rmem_max allows it.
const SOCKET_RECEIVE_BUFFER_BYTES: usize = 64 << 20;

/// How often at most the node says that samples were lost in reassembly.
const LOSS_REPORT_INTERVAL: Duration = Duration::from_secs(10);

/// Samples RustDDS gave up incomplete (a best-effort sample with one lost
/// fragment is lost whole, and silently, otherwise): warned about at once,
/// then at most every `LOSS_REPORT_INTERVAL`, naming the limit and the ways
/// around it.
#[derive(Default)]
struct LossReport {
    lost: u64,
    largest_bytes: u64,
    last_warning: Option<Instant>,
}

impl LossReport {
    fn poll(&mut self, compressed_topic: &str) {
        let (lost, largest) = ros2_client::dds::rustdds::take_incomplete_samples();
        self.lost += lost;
        self.largest_bytes = self.largest_bytes.max(largest);
        if self.lost == 0 || self.last_warning.is_some_and(|t| t.elapsed() < LOSS_REPORT_INTERVAL) {
            return;
        }
        self.last_warning = Some(Instant::now());
        let rmem_max = std::fs::read_to_string("/proc/sys/net/core/rmem_max").ok().and_then(|s| s.trim().parse::<usize>().ok());
        let effective = rmem_max.map_or(SOCKET_RECEIVE_BUFFER_BYTES, |m| m.min(SOCKET_RECEIVE_BUFFER_BYTES) * 2);
        log::warn!(
            "DDS: {} fragmented sample(s) of up to {:.1} MB lost before reassembly: their UDP fragments overflowed the socket receive buffer \
             ({:.1} MB; the kernel caps it at 2 x net.core.rmem_max = {}). Raw camera frames this large cannot be delivered here: publish \
             sensor_msgs/CompressedImage on {compressed_topic} instead, or raise net.core.rmem_max (sysctl -w net.core.rmem_max={}) and restart the node",
            std::mem::take(&mut self.lost),
            std::mem::take(&mut self.largest_bytes) as f64 / 1e6,
            effective as f64 / 1e6,
            rmem_max.map_or("unknown".to_string(), |m| m.to_string()),
            SOCKET_RECEIVE_BUFFER_BYTES
        );
    }
}

/// Runs the node until `stop` is set; calls `ready` once it subscribes and
/// serves. Blocks.
pub fn run(args: &RosArgs, params: NodeParams, engine: Arc<Engine>, stop: Arc<AtomicBool>, ready: impl FnOnce()) -> Result<(), NodeError> {
    let configs = continuous_configs(&params, &engine)?;
    log_unknown_rule(&engine, &params);
    let cyclone = params.use_cyclone_mapping(std::env::var("RMW_IMPLEMENTATION").ok().as_deref());
    let mapping = if cyclone { ServiceMapping::Cyclone } else { ServiceMapping::Enhanced };
    let (jobs_tx, jobs_rx) = smol::channel::bounded::<Job>(1);
    let mut slots = Slots::new(params.audio_sample_rate_hz, params.audio_buffer_s);
    slots.vision_input = engine.vision_input();
    let shared = Arc::new(Shared {
        slots: Mutex::new(slots),
        triggers: Mutex::new(Triggers::new(TriggerMode::Onset, configs, &params)),
        params: RwLock::new(params.clone()),
        engine,
        jobs: jobs_tx,
        stats: Mutex::new(NodeStats::default()),
        image_subscribed: AtomicBool::new(false),
        busy: Mutex::new(DropReport::new(Duration::from_secs(10))),
        started: Instant::now(),
    });
    let (participant, domain) = super::domain::participant(Some(SOCKET_RECEIVE_BUFFER_BYTES))?;
    let context = Context::from_domain_participant(participant).map_err(dds("context"))?;
    let node_name = NodeName::new(&args.namespace(), &args.node_name()).map_err(dds("node name"))?;
    let mut node = context.new_node(node_name, declare_parameters(&params, &shared)).map_err(dds("node"))?;
    let sensors = Sensors::new(&mut node, args)?;
    let Endpoints { results, images, diagnostics, retrieve, enroll, gallery_list, gallery_remove } = Endpoints::new(&mut node, args, mapping)?;
    let (panels_tx, panels_rx) = mpsc::sync_channel::<PanelJob>(1);
    let images = Arc::new(images);
    let worker = spawn_worker(shared.clone(), jobs_rx, results, panels_tx, stop.clone())?;
    let renderer = spawn_renderer(shared.clone(), panels_rx, images.clone(), stop.clone())?;
    let spinner = node.spinner().map_err(dds("spinner"))?;
    let ex = smol::LocalExecutor::new();
    ex.spawn(async move {
        if let Err(e) = spinner.spin().await {
            log::error!("spinner stopped: {e:?}");
        }
    })
    .detach();
    let services = smol::future::or(
        smol::future::or(
            serve(&retrieve, "/retrieve", &shared, services::retrieve, |r| if !r.success { log::warn!("/retrieve: {}", r.message) }),
            serve(&enroll, "/enroll", &shared, services::enroll, |r| log::info!("/enroll: {}", r.message)),
        ),
        smol::future::or(
            serve(&gallery_list, "/gallery/list", &shared, services::gallery_list, |r| if !r.success { log::warn!("/gallery/list: {}", r.message) }),
            serve(&gallery_remove, "/gallery/remove", &shared, services::gallery_remove, |r| log::info!("/gallery/remove: {}", r.message)),
        ),
    );
    let stopper = async {
        let compressed = resolved(args, topics::CAMERA_COMPRESSED).map(|n| n.to_string()).unwrap_or_default();
        let mut losses = LossReport::default();
        while !stop.load(Ordering::Relaxed) {
            smol::Timer::after(Duration::from_millis(100)).await;
            losses.poll(&compressed);
        }
    };
    let service = if cyclone { "Cyclone" } else { "Enhanced" };
    log::info!("node {} up: {} gallery entries, service mapping {service}, domain {domain}", args.fully_qualified_node_name(), shared.engine.gallery_len());
    ready();
    let report = smol::future::or(report(args, &shared, &diagnostics), watch_image_subscribers(&node, &shared, &images));
    smol::block_on(ex.run(smol::future::or(smol::future::or(sensors.listen(&shared).map(|_| ()), services), smol::future::or(stopper, report))));
    drop(shared);
    let _ = worker.join();
    let _ = renderer.join();
    Ok(())
}
