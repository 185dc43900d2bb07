//! The vat-cmr ROS 2 node on ros2-client: sensor subscriptions into the
//! latest-sample slots, onset triggers, the continuous-retrieval worker that
//! publishes on ~/retrieval, the /retrieve and /enroll servers, and the node's
//! parameters (visible to `ros2 param`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use futures::{FutureExt, StreamExt};
use ros2_client::{Context, Node, NodeName, NodeOptions, ParameterValue, Publisher, ServiceMapping, Subscription};
use serde::de::DeserializeOwned;

use super::engine::{Engine, Modality, QueryConfig, QueryInputs};
use super::onset::{AudioOnset, TouchOnset};
use super::params::{NodeParams, ParamValue, RosArgs, PARAMS};
use super::qos::{info_qos, reliable_qos, sensor_qos};
use super::sample::{self, AudioSamples};
use super::services;
use super::slots::{Slots, Stamped, VisionMsg};
use super::topics::{self, resolved};
use crate::wire::{AudioClip, AudioData, AudioDataStamped, AudioInfo, CompressedImage, EnrollRequest, EnrollResponse, Header, Image, RetrievalResult, RetrieveRequest, RetrieveResponse};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error("DDS: {0}")]
    Dds(String),
    #[error(transparent)]
    Name(#[from] topics::NameError),
    #[error("configuration parameter {name}: {message}")]
    Config { name: &'static str, message: String },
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

/// One continuous-retrieval job for the worker.
struct Job {
    config: QueryConfig,
    inputs: QueryInputs,
    header: Header,
}

/// Per-modality trigger state, behind the slots lock's neighbour.
struct Triggers {
    touch: TouchOnset,
    audio: AudioOnset,
    pending_audio_onset: Option<(u64, Header)>,
    last_vision_job: Option<Instant>,
    started: Instant,
    /// Audio format of /audio: (channels, rate, encoding); /audio_info replaces it.
    audio_format: (u8, u32, String),
}

struct Shared {
    params: RwLock<NodeParams>,
    slots: Mutex<Slots>,
    triggers: Mutex<Triggers>,
    engine: Arc<dyn Engine>,
    jobs: smol::channel::Sender<Job>,
    configs: Vec<(Modality, QueryConfig)>,
}

impl Shared {
    fn params(&self) -> NodeParams {
        self.params.read().map(|p| p.clone()).unwrap_or_default()
    }

    fn submit(&self, job: Job) {
        if let Err(smol::channel::TrySendError::Full(j)) = self.jobs.try_send(job) {
            log::debug!("retrieval worker busy: dropped a {} trigger", j.config.name());
        }
    }

    fn config_for(&self, m: Modality) -> Option<&QueryConfig> {
        self.configs.iter().find(|(t, _)| *t == m).map(|(_, c)| c)
    }

    /// Latest samples of the query side's other modality (a pair query).
    fn complete(&self, config: &QueryConfig, inputs: QueryInputs) -> Option<QueryInputs> {
        let p = self.params();
        let slots = self.slots.lock().ok()?;
        let age = Duration::from_secs_f64(p.max_sample_age_s);
        slots
            .complete(config.query, inputs, Instant::now(), age, p.audio_window_s)
            .map_err(|e| log::debug!("{}: {e}", config.name()))
            .ok()
    }

    fn on_vision(&self, msg: VisionMsg) {
        let now = Instant::now();
        let header = msg.header().clone();
        let decoded_check = match &msg {
            VisionMsg::Raw(i) => sample::check_image(i),
            VisionMsg::Compressed(_) => Ok(()),
        };
        if let Err(e) = decoded_check {
            log::warn!("camera frame dropped: {e}");
            return;
        }
        let rate = self.params().vision_rate_hz;
        let due = {
            let Ok(mut t) = self.triggers.lock() else { return };
            let due = rate > 0.0 && t.last_vision_job.is_none_or(|l| now.duration_since(l).as_secs_f64() >= 1.0 / rate);
            if due {
                t.last_vision_job = Some(now);
            }
            due
        };
        let frame = if due { msg.decode() } else { Err(sample::SampleError::EmptyAudio) };
        if let Ok(mut s) = self.slots.lock() {
            s.vision = Some(Stamped { at: now, value: msg });
        }
        if let (true, Some(c)) = (due, self.config_for(Modality::Vision)) {
            match frame {
                Ok(f) => {
                    let inputs = QueryInputs { vision: Some(f), ..Default::default() };
                    if let Some(inputs) = self.complete(c, inputs) {
                        self.submit(Job { config: c.clone(), inputs, header });
                    }
                }
                Err(e) => log::warn!("camera frame dropped: {e}"),
            }
        }
    }

    fn on_touch(&self, img: Image) {
        let now = Instant::now();
        let frame = match sample::image_from_msg(&img) {
            Ok(f) => f,
            Err(e) => {
                log::warn!("tactile frame dropped: {e}");
                return;
            }
        };
        let header = img.header.clone();
        if let Ok(mut s) = self.slots.lock() {
            s.touch = Some(Stamped { at: now, value: img });
        }
        let onset = {
            let Ok(mut t) = self.triggers.lock() else { return };
            let p = self.params();
            t.touch.threshold = p.touch_onset_threshold as f32;
            t.touch.alpha = p.touch_background_alpha as f32;
            t.touch.refractory_s = p.onset_refractory_s;
            let secs = now.duration_since(t.started).as_secs_f64();
            t.touch.update(&frame, secs)
        };
        if let (true, Some(c)) = (onset, self.config_for(Modality::Touch)) {
            log::info!("contact onset");
            if let Some(inputs) = self.complete(c, QueryInputs { touch: Some(frame), ..Default::default() }) {
                self.submit(Job { config: c.clone(), inputs, header });
            }
        }
    }

    fn on_audio_pcm(&self, data: &[u8], header: Header, format: Option<(u8, u32, String)>) {
        let now = Instant::now();
        let (channels, rate, encoding) = match format {
            Some(f) => f,
            None => match self.triggers.lock() {
                Ok(t) => t.audio_format.clone(),
                Err(_) => return,
            },
        };
        let a = match sample::audio_from_pcm(data, &encoding, channels, rate) {
            Ok(a) => a,
            Err(e) => {
                log::warn!("audio chunk dropped: {e}");
                return;
            }
        };
        self.on_audio(a, header, now);
    }

    fn on_audio(&self, a: AudioSamples, header: Header, now: Instant) {
        let p = self.params();
        let window = (p.audio_window_s * a.sample_rate_hz as f64) as usize;
        let Ok(mut t) = self.triggers.lock() else { return };
        if t.audio.sample_rate_hz() != a.sample_rate_hz {
            t.audio = AudioOnset::new(a.sample_rate_hz, p.audio_onset_ratio as f32, p.audio_onset_min_rms as f32, p.onset_refractory_s);
        }
        t.audio.ratio = p.audio_onset_ratio as f32;
        t.audio.min_rms = p.audio_onset_min_rms as f32;
        t.audio.refractory_s = p.onset_refractory_s;
        let onsets = t.audio.update(&a.samples);
        let Ok(mut s) = self.slots.lock() else { return };
        if s.audio.sample_rate_hz != a.sample_rate_hz {
            // The onset detector's positions restart with the ring.
            t.pending_audio_onset = None;
            s.last_audio_onset = None;
        }
        s.audio.push(&a, now, header.clone());
        if let Some(&o) = onsets.last() {
            log::info!("impact onset");
            s.last_audio_onset = Some(o);
            t.pending_audio_onset = Some((o, header));
        }
        let ready = match &t.pending_audio_onset {
            Some((o, _)) => s.audio.end() >= o + window as u64,
            None => false,
        };
        if !ready {
            return;
        }
        let (o, h) = t.pending_audio_onset.take().expect("checked above");
        let clip = s.audio.window(o, window);
        drop(s);
        drop(t);
        if let (Some(clip), Some(c)) = (clip, self.config_for(Modality::Audio)) {
            if let Some(inputs) = self.complete(c, QueryInputs { audio: Some(clip), ..Default::default() }) {
                self.submit(Job { config: c.clone(), inputs, header: h });
            }
        }
    }

    fn on_audio_clip(&self, clip: AudioClip) {
        let now = Instant::now();
        match sample::audio_from_clip(&clip) {
            Ok(a) => {
                if let Ok(mut s) = self.slots.lock() {
                    s.clip = Some(Stamped { at: now, value: a.clone() });
                }
                if let Some(c) = self.config_for(Modality::Audio) {
                    let window = (self.params().audio_window_s * a.sample_rate_hz as f64) as usize;
                    let inputs = QueryInputs { audio: Some(super::slots::crop_at_onset(&a, window)), ..Default::default() };
                    if let Some(inputs) = self.complete(c, inputs) {
                        self.submit(Job { config: c.clone(), inputs, header: clip.header });
                    }
                }
            }
            Err(e) => log::warn!("audio clip dropped: {e}"),
        }
    }

    fn on_audio_info(&self, info: AudioInfo) {
        match sample::audio_format_from_info(&info) {
            Some(f) => {
                if let Ok(mut t) = self.triggers.lock() {
                    t.audio_format = f;
                }
            }
            None => log::warn!(
                "audio_info ignored: {} channels at {} Hz, format `{}`, coding `{}`",
                info.channels,
                info.sample_rate,
                info.sample_format,
                info.coding_format
            ),
        }
    }
}

/// Runs the node until `stop` is set. Blocks.
pub fn run(args: &RosArgs, params: NodeParams, engine: Arc<dyn Engine>, stop: Arc<AtomicBool>) -> Result<(), NodeError> {
    let mut configs = Vec::new();
    for (m, name, value) in [
        (Modality::Touch, "touch_configuration", &params.touch_configuration),
        (Modality::Audio, "audio_configuration", &params.audio_configuration),
        (Modality::Vision, "vision_configuration", &params.vision_configuration),
    ] {
        if value.is_empty() {
            continue;
        }
        let c = super::engine::parse_config_name(value).map_err(|e| NodeError::Config { name, message: e.to_string() })?;
        if !c.query.contains(m) {
            return Err(NodeError::Config { name, message: format!("{} does not query {}", c.name(), m.name()) });
        }
        if !engine.configurations().contains(&c) {
            log::warn!("{name} = {}: not served by the loaded models; continuous {} retrieval is off", c.name(), m.name());
            continue;
        }
        configs.push((m, c));
    }
    let cyclone = params.use_cyclone_mapping(std::env::var("RMW_IMPLEMENTATION").ok().as_deref());
    let mapping = if cyclone { ServiceMapping::Cyclone } else { ServiceMapping::Enhanced };
    let (jobs_tx, jobs_rx) = smol::channel::bounded::<Job>(1);
    let shared = Arc::new(Shared {
        slots: Mutex::new(Slots::new(params.audio_sample_rate_hz, params.audio_buffer_s)),
        triggers: Mutex::new(Triggers {
            touch: TouchOnset::new(params.touch_onset_threshold as f32, params.touch_background_alpha as f32, params.onset_refractory_s),
            audio: AudioOnset::new(params.audio_sample_rate_hz, params.audio_onset_ratio as f32, params.audio_onset_min_rms as f32, params.onset_refractory_s),
            pending_audio_onset: None,
            last_vision_job: None,
            started: Instant::now(),
            audio_format: (params.audio_channels, params.audio_sample_rate_hz, params.audio_encoding.clone()),
        }),
        params: RwLock::new(params.clone()),
        engine,
        jobs: jobs_tx,
        configs,
    });

    let context = Context::new().map_err(dds("context"))?;
    let mut options = NodeOptions::new().enable_rosout(true).start_parameter_services(true);
    for (name, value) in params.values() {
        options = options.declare_parameter(name, to_ros(&value));
    }
    let validate = shared.clone();
    let apply = shared.clone();
    options = options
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
        }));
    let node_name = NodeName::new(&args.namespace(), &args.node_name()).map_err(dds("node name"))?;
    let mut node = context.new_node(node_name, options).map_err(dds("node"))?;
    debug_assert!(PARAMS.len() == params.values().len());

    let sub = |node: &mut Node, rel: &str, ty: ros2_client::MessageTypeName, qos: ros2_client::QosProfile| -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
        node.create_topic(&resolved(args, rel)?, ty, &qos).map_err(dds(rel))
    };
    let camera: Subscription<Image> = {
        let t = sub(&mut node, topics::CAMERA, topics::image_type(), sensor_qos())?;
        node.create_subscription(&t, Some(sensor_qos())).map_err(dds("camera subscription"))?
    };
    let camera_c: Subscription<CompressedImage> = {
        let t = sub(&mut node, topics::CAMERA_COMPRESSED, topics::compressed_type(), sensor_qos())?;
        node.create_subscription(&t, Some(sensor_qos())).map_err(dds("compressed camera subscription"))?
    };
    let tactile: Subscription<Image> = {
        let t = sub(&mut node, topics::TACTILE, topics::image_type(), sensor_qos())?;
        node.create_subscription(&t, Some(sensor_qos())).map_err(dds("tactile subscription"))?
    };
    let audio: Subscription<AudioData> = {
        let t = sub(&mut node, topics::AUDIO, topics::audio_type(), sensor_qos())?;
        node.create_subscription(&t, Some(sensor_qos())).map_err(dds("audio subscription"))?
    };
    let audio_st: Subscription<AudioDataStamped> = {
        let t = sub(&mut node, topics::AUDIO_STAMPED, topics::audio_stamped_type(), sensor_qos())?;
        node.create_subscription(&t, Some(sensor_qos())).map_err(dds("audio_stamped subscription"))?
    };
    let audio_info: Subscription<AudioInfo> = {
        let t = sub(&mut node, topics::AUDIO_INFO, topics::audio_info_type(), info_qos())?;
        node.create_subscription(&t, Some(info_qos())).map_err(dds("audio_info subscription"))?
    };
    let audio_clip: Subscription<AudioClip> = {
        let t = sub(&mut node, topics::AUDIO_CLIP, topics::audio_clip_type(), sensor_qos())?;
        node.create_subscription(&t, Some(sensor_qos())).map_err(dds("audio_clip subscription"))?
    };
    let results: Publisher<RetrievalResult> = {
        let t = sub(&mut node, topics::RETRIEVAL, topics::result_type(), reliable_qos())?;
        node.create_publisher(&t, Some(reliable_qos())).map_err(dds("retrieval publisher"))?
    };
    let retrieve_srv = node
        .create_server::<RetrieveRequest, RetrieveResponse>(mapping, &resolved(args, topics::RETRIEVE)?, &topics::retrieve_type(), reliable_qos(), reliable_qos())
        .map_err(dds("/retrieve server"))?;
    let enroll_srv = node
        .create_server::<EnrollRequest, EnrollResponse>(mapping, &resolved(args, topics::ENROLL)?, &topics::enroll_type(), reliable_qos(), reliable_qos())
        .map_err(dds("/enroll server"))?;

    // The worker: one job at a time, publishing each result.
    let worker_shared = shared.clone();
    let worker_stop = stop.clone();
    let worker = std::thread::Builder::new()
        .name("vat-cmr-retrieval".into())
        .spawn(move || {
            while !worker_stop.load(Ordering::Relaxed) {
                let next = smol::block_on(smol::future::or(async { jobs_rx.recv().await.ok() }, async {
                    smol::Timer::after(Duration::from_millis(200)).await;
                    None
                }));
                let Some(job) = next else { continue };
                let p = worker_shared.params();
                let k = (p.top_k as usize).min(worker_shared.engine.gallery_len());
                match worker_shared.engine.retrieve(&job.inputs, &job.config, k, p.include_samples) {
                    Ok(out) => {
                        let msg = services::result_msg(&out, job.header);
                        if let Some(m) = msg.matches.first() {
                            log::info!("{}: {} ({:.3}) in {:.1} ms", msg.query.clone() + "->" + &msg.retrieval, m.object_id, m.distance, msg.inference_ms);
                        }
                        if let Err(e) = results.publish(msg) {
                            log::warn!("publishing ~/retrieval failed: {e:?}");
                        }
                    }
                    Err(e) => log::warn!("{}: {e}", job.config.name()),
                }
            }
        })
        .map_err(|e| NodeError::Dds(format!("worker thread: {e}")))?;

    let spinner = node.spinner().map_err(dds("spinner"))?;
    let ex = smol::LocalExecutor::new();
    ex.spawn(async move {
        if let Err(e) = spinner.spin().await {
            log::error!("spinner stopped: {e:?}");
        }
    })
    .detach();
    fn listen<'a, M: DeserializeOwned + 'static>(sub: &'a Subscription<M>, what: &'static str, f: impl Fn(M) + 'a) -> impl std::future::Future<Output = ()> + 'a {
        sub.async_stream().for_each(move |r| {
            match r {
                Ok((m, _info)) => f(m),
                Err(e) => log::warn!("{what}: receive error {e:?}"),
            }
            futures::future::ready(())
        })
    }
    let s = &shared;
    let subscriptions = futures::future::join5(
        listen(&camera, "camera", |m| s.on_vision(VisionMsg::Raw(m))),
        listen(&camera_c, "compressed camera", |m| s.on_vision(VisionMsg::Compressed(m))),
        listen(&tactile, "tactile", |m| s.on_touch(m)),
        futures::future::join(
            listen(&audio, "audio", |m: AudioData| s.on_audio_pcm(&m.data, Header { stamp: services::now_stamp(), frame_id: String::new() }, None)),
            listen(&audio_st, "audio_stamped", |m: AudioDataStamped| s.on_audio_pcm(&m.audio.data, m.header, None)),
        ),
        futures::future::join(listen(&audio_info, "audio_info", |m| s.on_audio_info(m)), listen(&audio_clip, "audio_clip", |m| s.on_audio_clip(m))),
    );
    let retrieve_loop = retrieve_srv.receive_request_stream().for_each(|r| async {
        match r {
            Ok((id, req)) => {
                let sh = shared.clone();
                let resp = smol::unblock(move || {
                    let p = sh.params();
                    services::retrieve(&req, sh.engine.as_ref(), &sh.slots, &p)
                })
                .await;
                if !resp.success {
                    log::warn!("/retrieve: {}", resp.message);
                }
                if let Err(e) = retrieve_srv.async_send_response(id, resp).await {
                    log::warn!("/retrieve: sending the response failed: {e:?}");
                }
            }
            Err(e) => log::warn!("/retrieve: bad request: {e:?}"),
        }
    });
    let enroll_loop = enroll_srv.receive_request_stream().for_each(|r| async {
        match r {
            Ok((id, req)) => {
                let sh = shared.clone();
                let resp = smol::unblock(move || {
                    let p = sh.params();
                    services::enroll(&req, sh.engine.as_ref(), &sh.slots, &p)
                })
                .await;
                log::info!("/enroll: {}", resp.message);
                if let Err(e) = enroll_srv.async_send_response(id, resp).await {
                    log::warn!("/enroll: sending the response failed: {e:?}");
                }
            }
            Err(e) => log::warn!("/enroll: bad request: {e:?}"),
        }
    });
    let stopper = async {
        while !stop.load(Ordering::Relaxed) {
            smol::Timer::after(Duration::from_millis(100)).await;
        }
    };
    log::info!(
        "node {} up: {} gallery entries, service mapping {}",
        args.fully_qualified_node_name(),
        shared.engine.gallery_len(),
        if cyclone { "Cyclone" } else { "Enhanced" }
    );
    eprintln!("vat-cmr node ready");
    let services = smol::future::or(retrieve_loop, enroll_loop);
    smol::block_on(ex.run(smol::future::or(smol::future::or(subscriptions.map(|_| ()), services), stopper)));
    drop(shared);
    let _ = worker.join();
    Ok(())
}
