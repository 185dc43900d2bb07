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

use futures::StreamExt;
use ros2_client::{Context, Message, MessageTypeName, Node, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile, Server, ServiceMapping, Subscription};
use serde::de::DeserializeOwned;

use super::qos::{clock_qos, diagnostics_qos, image_qos, info_qos, latched_qos, reliable_qos, sensor_qos};
use super::topics::{self, resolved};
use crate::live::diagnostics::{self, ReportContext};
use crate::live::engine::{Engine, QueryOptions, RetrievalOutput, SensorData, UnknownRule};
use crate::live::panel::{self, PanelMatch};
use crate::live::params::{NodeParams, ParamValue, RosArgs};
use crate::live::sample::image_to_msg;
use crate::live::clock::NodeClock;
use crate::live::services::{self, CallContext};
use crate::live::stats::{DropReason, NodeStats};
use crate::live::session::{self, Arrival, FeedError, Session, Stream};
use crate::live::triggers::{DropReport, Due, Job, TriggerMode};
use crate::wire::{
    AudioClip, AudioData, AudioDataStamped, AudioInfo, Clock, CompressedImage, DiagnosticArray, EnrollRequest, EnrollResponse, GalleryListRequest, GalleryListResponse,
    GalleryRemoveRequest, GalleryRemoveResponse, Header, Image, RetrievalResult, RetrieveRequest, RetrieveResponse, SensorMessage,
};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("DDS: {0}")]
    Dds(String),
    #[error(transparent)]
    Name(#[from] topics::NameError),
    #[error(transparent)]
    Config(#[from] session::ConfigError),
    #[error("{name}: {message}")]
    Invalid { name: &'static str, message: String },
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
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
        ParamValue::StrArray(a) => ParameterValue::StringArray(a.clone()),
    }
}

fn from_ros(v: &ParameterValue) -> Option<ParamValue> {
    Some(match v {
        ParameterValue::Boolean(b) => ParamValue::Bool(*b),
        ParameterValue::Integer(i) => ParamValue::Int(*i),
        ParameterValue::Double(d) => ParamValue::Double(*d),
        ParameterValue::String(s) => ParamValue::Str(s.clone()),
        ParameterValue::StringArray(a) => ParamValue::StrArray(a.clone()),
        _ => return None,
    })
}

/// What the DDS callbacks share: parameters, the live session (slots and
/// triggers), the engine, the worker's queue and the statistics.
struct Shared {
    params: RwLock<NodeParams>,
    session: Session,
    engine: Arc<Engine>,
    jobs: smol::channel::Sender<Job>,
    stats: Mutex<NodeStats>,
    /// Whether ~/retrieval/image has a subscriber (polled on the executor).
    image_subscribed: AtomicBool,
    /// Due retrievals dropped while the worker was busy (warned about every 10 s).
    busy: Mutex<DropReport>,
    /// The live session's clock starts here.
    started: Instant,
    /// The node's ROS time (stamps).
    clock: NodeClock,
}

impl Shared {
    fn params(&self) -> NodeParams {
        self.params.read().map(|p| p.clone()).unwrap_or_default()
    }

    /// The node's time now (`/clock` with `use_sim_time`).
    fn stamp(&self, p: &NodeParams) -> crate::wire::Time {
        self.clock.now(p.use_sim_time)
    }

    /// Runs a service handler with what a call reads of the node.
    fn call<R>(&self, f: impl FnOnce(&CallContext) -> R) -> R {
        let p = self.params();
        f(&CallContext { slots: self.session.slots(), params: &p, now: self.started.elapsed(), stamp: self.stamp(&p) })
    }

    fn stats(&self, f: impl FnOnce(&mut NodeStats)) {
        if let Ok(mut s) = self.stats.lock() {
            f(&mut s);
        }
    }

    /// Feeds one message of `stream` to the session and queues what is due
    /// (the worker takes one job at a time: one due while it is busy is
    /// dropped, counted and warned about at most once every 10 s); every
    /// drop is counted with its reason.
    fn feed(&self, stream: Stream, msg: SensorMessage) {
        let p = self.params();
        let now = self.started.elapsed();
        let topic = stream.topic(&p);
        let fed = match self.session.feed(stream, msg, Arrival { now, stamp: self.stamp(&p) }, &p) {
            Ok(fed) => fed,
            Err(e) => {
                match &e {
                    FeedError::Dropped(d) => log::warn!("{} dropped: {}", d.what, d.source),
                    other => log::warn!("{topic}: {other}"),
                }
                self.stats(|st| st.received(topic, &Default::default(), now));
                return self.stats(|st| st.dropped(topic, DropReason::Undecodable, &e.to_string()));
            }
        };
        self.stats(|st| st.received(topic, &fed.events, now));
        self.dispatch(topic, fed.due);
    }

    /// A held contact whose `query_window_s` has passed with no message since (run on a timer).
    fn tick(&self) {
        // 50 times a second: read the one field before cloning the parameters
        if self.params.read().map_or(false, |p| p.query_window_s > 0.0) {
            let p = self.params();
            let due = self.session.tick(Some(self.started.elapsed()), &p);
            self.dispatch(Stream::Tactile(0).topic(&p), due);
        }
    }

    /// Hands the due jobs to the worker; counts what cannot run (`topic`: whose message made them due).
    fn dispatch(&self, topic: &'static str, due: Due) {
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
}

/// The parameters the unknown-object rule (and its log) reads.
const UNKNOWN_RULE_PARAMS: [&str; 5] = ["evidence", "reject_unknown", "unknown_threshold_scale", "unknown_threshold", "sensing_profile"];

/// Says at start-up (and when a parameter of the rule changes) which
/// rejection distance each configuration uses, and warns about
/// configurations whose results can never be "unknown".
fn log_unknown_rule(engine: &Engine, params: &NodeParams) {
    let evidence: crate::evidence::Evidence = params.evidence.parse().unwrap_or_default();
    let unfitted = engine.bundles().unfitted();
    match (evidence, unfitted.is_empty()) {
        (crate::evidence::Evidence::All, false) => log::warn!(
            "evidence all: no fitted pair weights for {} in bundle.json: equal weights (fit them with `vat-cmr eval --calibrate --evidence all` on validation objects)",
            unfitted.join(", ")
        ),
        _ => log::info!("evidence {evidence}"),
    }
    let rule = UnknownRule::from_params(params);
    if !rule.enabled {
        return log::warn!("reject_unknown is false: every result is known: true, however far its best match");
    }
    let (mut listed, mut names) = (Vec::new(), Vec::new());
    for c in engine.configurations() {
        match engine.threshold(c, &rule, evidence) {
            Some(t) => listed.push(format!("{} {t:.3}", c.name())),
            None => names.push(c.name()),
        }
    }
    // an unknown_threshold override stands for every configuration, profile or not
    let nominal = match (&rule.profile, rule.distance) {
        (Some(p), None) => engine.bundles().lacking_profile(p, evidence),
        _ => Vec::new(),
    };
    log::info!("unknown objects ({evidence}, sensing profile {}): best match farther than {}", params.sensing_profile, listed.join(", "));
    if !nominal.is_empty() {
        log::warn!("sensing profile {}: no {evidence} threshold for {}: their nominal ones apply", params.sensing_profile, nominal.join(", "));
    }
    if !names.is_empty() {
        log::warn!(
            "no calibrated unknown-object threshold for {} (evidence {evidence}, bundle.json {}): their results are always known: true; set unknown_threshold or calibrate with `vat-cmr eval --calibrate --evidence {evidence}`",
            names.join(", "),
            if evidence == crate::evidence::Evidence::All { "evidence" } else { "unknown_rejection" }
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
            let next = validate.params().with(name, v).map_err(|e| e.to_string())?;
            validate.engine.bundles().check_sensing_profile(&next.sensing_profile).map_err(|e| format!("sensing_profile: {e}"))
        }))
        .parameter_set_action(Box::new(move |name, value| {
            let v = from_ros(value).ok_or_else(|| format!("{name}: unsupported parameter type"))?;
            let next = apply.params().with(name, v).map_err(|e| e.to_string())?;
            if let Ok(mut p) = apply.params.write() {
                *p = next.clone();
            }
            // a gallery URL's password never reaches the log
            log::info!("parameter {name} = {}", crate::live::params::shown(&format!("{value:?}")));
            if UNKNOWN_RULE_PARAMS.contains(&name) {
                log_unknown_rule(&apply.engine, &next);
            }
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
    /// One per entry of `tactile_topics`, in order.
    tactile: Vec<Subscription<Image>>,
    audio: Subscription<AudioData>,
    audio_stamped: Subscription<AudioDataStamped>,
    audio_info: Subscription<AudioInfo>,
    /// /audio_info once more, transient-local: the latched format sent before the node started.
    audio_info_latched: Subscription<AudioInfo>,
    audio_clip: Subscription<AudioClip>,
}

impl Sensors {
    fn new(node: &mut Node, args: &RosArgs, params: &NodeParams) -> Result<Sensors, NodeError> {
        let tactile = params.tactile_topics.iter().map(|t| subscribe(node, args, t, topics::image_type(), sensor_qos())).collect::<Result<Vec<_>, _>>()?;
        Ok(Sensors {
            tactile,
            camera: subscribe(node, args, topics::CAMERA, topics::image_type(), sensor_qos())?,
            camera_compressed: subscribe(node, args, topics::CAMERA_COMPRESSED, topics::compressed_type(), sensor_qos())?,
            audio: subscribe(node, args, topics::AUDIO, topics::audio_type(), sensor_qos())?,
            audio_stamped: subscribe(node, args, topics::AUDIO_STAMPED, topics::audio_stamped_type(), sensor_qos())?,
            audio_info: subscribe(node, args, topics::AUDIO_INFO, topics::audio_info_type(), info_qos())?,
            audio_info_latched: subscribe(node, args, topics::AUDIO_INFO, topics::audio_info_type(), latched_qos())?,
            audio_clip: subscribe(node, args, topics::AUDIO_CLIP, topics::audio_clip_type(), sensor_qos())?,
        })
    }

    /// Runs until the subscriptions end.
    async fn listen(&self, s: &Shared) {
        use topics::{AUDIO, AUDIO_CLIP, AUDIO_INFO, AUDIO_STAMPED, CAMERA, CAMERA_COMPRESSED};
        let p = s.params();
        let tactile = self.tactile.iter().enumerate().map(|(i, sub)| {
            let stream = Stream::Tactile(i as u8);
            listen(sub, stream.topic(&p), s, move |m| s.feed(stream, SensorMessage::Image(m)))
        });
        futures::future::join5(
            listen(&self.camera, CAMERA, s, |m| s.feed(Stream::Camera, SensorMessage::Image(m))),
            listen(&self.camera_compressed, CAMERA_COMPRESSED, s, |m| s.feed(Stream::CameraCompressed, SensorMessage::CompressedImage(m))),
            futures::future::join_all(tactile),
            futures::future::join(
                listen(&self.audio, AUDIO, s, |m| s.feed(Stream::Audio, SensorMessage::AudioData(m))),
                listen(&self.audio_stamped, AUDIO_STAMPED, s, |m| s.feed(Stream::AudioStamped, SensorMessage::AudioDataStamped(m))),
            ),
            futures::future::join3(
                listen(&self.audio_info, AUDIO_INFO, s, |m| s.feed(Stream::AudioInfo, SensorMessage::AudioInfo(m))),
                listen(&self.audio_info_latched, AUDIO_INFO, s, |m| s.feed(Stream::AudioInfo, SensorMessage::AudioInfo(m))),
                listen(&self.audio_clip, AUDIO_CLIP, s, |m| s.feed(Stream::AudioClip, SensorMessage::AudioClip(m))),
            ),
        )
        .await;
    }
}

/// A retrieval's query inputs and answer, for the renderer of ~/retrieval/image.
struct PanelJob {
    inputs: SensorData,
    out: RetrievalOutput,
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
    let mut out = match shared.engine.retrieve(&job.inputs, &job.config, &QueryOptions::from_params(&p, k, p.include_samples)) {
        Ok(out) => out,
        Err(e) => {
            log::warn!("{}: {e}", job.config.name());
            return shared.stats(|st| st.retrieval_failed(&format!("{}: {e}", job.config.name())));
        }
    };
    shared.stats(|st| st.retrieved(shared.started.elapsed(), &out.stage_ms, out.known));
    out.header = job.header;
    out.touch_topics = job.touch_topics;
    let msg = out.to_msg();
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
    if let Err(TrySendError::Full(_)) = panels.try_send(PanelJob { inputs: job.inputs, out }) {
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
    match images.publish(image_to_msg(&img, job.out.header)) {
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
        let (fingerprints, gallery_len, sync) = smol::unblock(move || (engine.fingerprints(), engine.gallery_len(), engine.sync_status())).await;
        let p = shared.params();
        let ctx = ReportContext { node: &node_name, hardware_id: &host, gallery_len, fingerprints: &fingerprints, sync: sync.as_ref(), evidence: &p.evidence, sensing_profile: &p.sensing_profile };
        let mut status = Vec::new();
        shared.stats(|st| status = diagnostics::statuses(st, &ctx, shared.started.elapsed()));
        let header = Header { stamp: shared.stamp(&p), frame_id: String::new() };
        if let Err(e) = diag.publish(DiagnosticArray { header, status }) {
            log::warn!("publishing /diagnostics failed: {e:?}");
        }
        smol::Timer::after(Duration::from_secs(1)).await;
    }
}

/// Every 20 ms: a contact held for `query_window_s` goes out once its window has passed. Runs on the executor.
async fn tick(shared: &Shared) {
    loop {
        smol::Timer::after(Duration::from_millis(20)).await;
        shared.tick();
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
async fn serve<Req, Resp>(srv: &Server<Req, Resp>, what: &'static str, shared: &Arc<Shared>, handle: fn(&Req, &Shared) -> Resp, report: fn(&Resp))
where
    Req: Message + Send + 'static,
    Resp: Message + Send + 'static,
{
    srv.receive_request_stream()
        .for_each(|r| async {
            match r {
                Ok((id, req)) => {
                    let sh = shared.clone();
                    let resp = smol::unblock(move || handle(&req, &sh)).await;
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
    let configs = session::continuous_configs(&params, &engine.configurations())?;
    engine.bundles().check_sensing_profile(&params.sensing_profile).map_err(|message| NodeError::Invalid { name: "sensing_profile", message })?;
    log_unknown_rule(&engine, &params);
    let cyclone = params.use_cyclone_mapping(std::env::var("RMW_IMPLEMENTATION").ok().as_deref());
    let mapping = if cyclone { ServiceMapping::Cyclone } else { ServiceMapping::Enhanced };
    let (jobs_tx, jobs_rx) = smol::channel::bounded::<Job>(1);
    let shared = Arc::new(Shared {
        session: Session::new(TriggerMode::Onset, configs, engine.configurations(), &params, engine.vision_input()),
        params: RwLock::new(params.clone()),
        engine,
        jobs: jobs_tx,
        stats: Mutex::new(NodeStats::default()),
        image_subscribed: AtomicBool::new(false),
        busy: Mutex::new(DropReport::new(Duration::from_secs(10))),
        started: Instant::now(),
        clock: NodeClock::default(),
    });
    let (participant, domain) = super::domain::participant(Some(SOCKET_RECEIVE_BUFFER_BYTES))?;
    let context = Context::from_domain_participant(participant).map_err(dds("context"))?;
    let node_name = NodeName::new(&args.namespace(), &args.node_name()).map_err(dds("node name"))?;
    let mut node = context.new_node(node_name, declare_parameters(&params, &shared)).map_err(dds("node"))?;
    super::rosout::attach(&node, &args.fully_qualified_node_name());
    let sensors = Sensors::new(&mut node, args, &params)?;
    let clock: Subscription<Clock> = subscribe(&mut node, args, topics::CLOCK, topics::clock_type(), clock_qos())?;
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
            serve(&retrieve, "/retrieve", &shared, |r, sh| sh.call(|ctx| services::retrieve(r, &sh.engine, ctx)), |r| if !r.success { log::warn!("/retrieve: {}", r.message) }),
            serve(&enroll, "/enroll", &shared, |r, sh| sh.call(|ctx| services::enroll(r, &sh.engine, ctx)), |r| log::info!("/enroll: {}", r.message)),
        ),
        smol::future::or(
            serve(&gallery_list, "/gallery/list", &shared, |r, sh| services::gallery_list(r, &sh.engine), |r| if !r.success { log::warn!("/gallery/list: {}", r.message) }),
            serve(&gallery_remove, "/gallery/remove", &shared, |r, sh| services::gallery_remove(r, &sh.engine, sh.params().gallery_read_only), |r| {
                log::info!("/gallery/remove: {}", r.message)
            }),
        ),
    );
    let sim_clock = listen(&clock, topics::CLOCK, &shared, |m: Clock| shared.clock.on_clock(m.clock));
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
    let inputs = smol::future::or(smol::future::or(sensors.listen(&shared), sim_clock), tick(&shared));
    smol::block_on(ex.run(smol::future::or(smol::future::or(inputs, services), smol::future::or(stopper, report))));
    super::rosout::detach();
    drop(shared);
    let _ = worker.join();
    let _ = renderer.join();
    Ok(())
}
