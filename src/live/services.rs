//! /retrieve and /enroll request handling, and building RetrievalResult
//! messages: request samples (or the latest topic samples) -> engine ->
//! response. Every failure is a `success: false` with its message. No DDS here.

use std::sync::Mutex;
use std::time::Duration;

use super::engine::{Engine, EngineError, Modality, SensorData, RetrievalOutput};
use super::params::NodeParams;
use super::sample::{self, audio_to_clip, image_to_msg};
use super::slots::{crop_at_onset, Slots};
use crate::wire::{AudioClip, EnrollRequest, EnrollResponse, Header, Image, Match, RetrievalResult, RetrieveRequest, RetrieveResponse};

/// Samples of `modalities`: from the request where given, else the latest from the topics.
pub fn gather(
    modalities: &[Modality],
    vision: &Image,
    touch: &Image,
    audio: &AudioClip,
    slots: &Mutex<Slots>,
    params: &NodeParams,
    now: Duration,
) -> Result<SensorData, EngineError> {
    let max_age = Duration::from_secs_f64(params.max_sample_age_s);
    let input = |what: &'static str, source: sample::SampleError| EngineError::Sample { what, source };
    let mut out = SensorData::default();
    let slots = slots.lock().map_err(|_| EngineError::Poisoned)?;
    for m in modalities {
        match m {
            Modality::Vision => {
                out.vision = Some(if vision.is_empty() { slots.latest_vision(now, max_age)? } else { sample::image_from_msg(vision).map_err(|e| input("request vision", e))? })
            }
            Modality::Touch => {
                out.touch = Some(if touch.is_empty() { slots.latest_touch(now, max_age)? } else { sample::image_from_msg(touch).map_err(|e| input("request touch", e))? })
            }
            Modality::Audio => {
                out.audio = Some(if audio.is_empty() {
                    slots.latest_audio(now, max_age, params.audio_window_s)?
                } else {
                    let a = sample::audio_from_clip(audio).map_err(|e| input("request audio", e))?;
                    let window = (params.audio_window_s * a.sample_rate_hz as f64) as usize;
                    crop_at_onset(&a, window)
                });
            }
        }
    }
    Ok(out)
}

/// The wire message of an engine result; `header.stamp` is the query sample's stamp.
pub fn result_msg(out: &RetrievalOutput, header: Header) -> RetrievalResult {
    let matches = out
        .matches
        .iter()
        .map(|m| Match {
            object_id: m.object_id.clone(),
            gallery_id: m.gallery_id,
            distance: m.distance,
            vision: m.samples.vision.as_ref().map(|f| image_to_msg(f, header.clone())).unwrap_or_default(),
            touch: m.samples.touch.as_ref().map(|f| image_to_msg(f, header.clone())).unwrap_or_default(),
            audio: m.samples.audio.as_ref().map(|a| audio_to_clip(a, header.clone())).unwrap_or_default(),
        })
        .collect();
    RetrievalResult { header, query: out.config.query.to_string(), retrieval: out.config.retrieval.to_string(), matches, inference_ms: out.inference_ms }
}

fn retrieve_inner(req: &RetrieveRequest, engine: &Engine, slots: &Mutex<Slots>, params: &NodeParams, now: Duration) -> Result<RetrievalResult, EngineError> {
    let config = super::engine::parse_config(&req.query, &req.retrieval)?;
    if !engine.configurations().contains(&config) {
        return Err(EngineError::Unsupported(config.name()));
    }
    let k = if req.k == 0 { params.top_k as usize } else { req.k as usize };
    let gallery = engine.gallery_len();
    if k > gallery {
        return Err(EngineError::KTooLarge { k, gallery });
    }
    let inputs = gather(&config.query.modalities(), &req.vision, &req.touch, &req.audio, slots, params, now)?;
    let out = engine.retrieve(&inputs, &config, k, req.include_samples)?;
    Ok(result_msg(&out, Header { stamp: now_stamp(), frame_id: String::new() }))
}

/// Answers a /retrieve request; never panics, every failure is `success: false`.
pub fn retrieve(req: &RetrieveRequest, engine: &Engine, slots: &Mutex<Slots>, params: &NodeParams, now: Duration) -> RetrieveResponse {
    match retrieve_inner(req, engine, slots, params, now) {
        Ok(result) => RetrieveResponse { success: true, message: format!("{} matches", result.matches.len()), result },
        Err(e) => RetrieveResponse {
            success: false,
            message: e.to_string(),
            result: RetrievalResult { query: req.query.clone(), retrieval: req.retrieval.clone(), ..Default::default() },
        },
    }
}

/// Answers an /enroll request; the engine persists before this returns success.
pub fn enroll(req: &EnrollRequest, engine: &Engine, slots: &Mutex<Slots>, params: &NodeParams, now: Duration) -> EnrollResponse {
    let run = || -> Result<u32, EngineError> {
        super::engine::check_object_id(&req.object_id)?;
        let inputs = gather(&Modality::ALL, &req.vision, &req.touch, &req.audio, slots, params, now)?;
        engine.enroll(&req.object_id, &inputs)
    };
    match run() {
        Ok(id) => EnrollResponse { success: true, message: format!("enrolled {} as gallery entry {id}", req.object_id), gallery_id: id },
        Err(e) => EnrollResponse { success: false, message: e.to_string(), gallery_id: 0 },
    }
}

/// Wall-clock time as a ROS stamp.
pub fn now_stamp() -> crate::wire::Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    crate::wire::Time::from_nanos(d.as_nanos() as i64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{catalogue, RenderOptions, Split};
    use crate::gallery::build::{synthetic, SyntheticSpec};
    use crate::live::engine::Engine;
    use crate::live::sample::pcm_s16le;
    use crate::live::sim::generator_sample;

    /// The shipped models over a one-sample-per-object synthetic gallery (built once).
    fn engine() -> &'static Engine {
        static ENGINE: std::sync::OnceLock<(tempfile::TempDir, Engine)> = std::sync::OnceLock::new();
        &ENGINE
            .get_or_init(|| {
                let models = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("onnx/models");
                let bundles = crate::bundle::BundleSet::load(&models).unwrap();
                let dir = tempfile::tempdir().unwrap();
                let path = dir.path().join("g.db");
                synthetic(&SyntheticSpec { seed: 3, per_object: 1, ..Default::default() }, &bundles, &path, &|_, _| {}).unwrap();
                let e = Engine::open(&models, path.to_str().unwrap()).unwrap();
                (dir, e)
            })
            .1
    }

    fn setup() -> (&'static Engine, Mutex<Slots>, NodeParams) {
        (engine(), Mutex::new(Slots::new(16000, 3.0)), NodeParams::default())
    }

    fn req(q: &str, r: &str, k: u32) -> RetrieveRequest {
        RetrieveRequest { query: q.into(), retrieval: r.into(), k, ..Default::default() }
    }

    #[test]
    fn bad_requests_answer_success_false_with_a_reason() {
        let (e, s, p) = setup();
        let cases = [
            (req("smell", "vision", 1), "unknown modality"),
            (req("vision", "vision", 1), "on both the query and the retrieval side"),
            (req("audio", "vision+touch", 999), "larger than the gallery"),
            (req("audio", "vision+touch", 0), "no audio sample"),
            (req("vision", "touch", 1), "no vision sample"),
        ];
        for (r, why) in cases {
            let resp = retrieve(&r, e, &s, &p, Duration::ZERO);
            assert!(!resp.success && resp.message.contains(why), "{r:?}: {}", resp.message);
        }
        let mut bad = req("vision", "touch", 1);
        bad.vision = Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![0; 7], ..Default::default() };
        let resp = retrieve(&bad, e, &s, &p, Duration::ZERO);
        assert!(!resp.success && resp.message.contains("expected step"), "{}", resp.message);
        let mut nan = req("audio", "vision", 1);
        nan.audio = AudioClip { sample_rate: 16000, channels: 1, encoding: "F32LE".into(), data: f32::NAN.to_le_bytes().repeat(100), ..Default::default() };
        let resp = retrieve(&nan, e, &s, &p, Duration::ZERO);
        assert!(!resp.success && resp.message.contains("NaN"), "{}", resp.message);
        let resp = enroll(&EnrollRequest { object_id: "x".into(), ..Default::default() }, e, &s, &p, Duration::ZERO);
        assert!(!resp.success && resp.message.contains("no vision sample"), "{}", resp.message);
    }

    #[test]
    fn request_samples_are_used_and_echo_canonical_names() {
        let (e, s, p) = setup();
        let opts = RenderOptions::default();
        let obj = &catalogue()[4];
        let q = generator_sample(obj, 3, Split::Train, 0, &opts);
        let mut r = req("tactile+audio", "visual", 3);
        r.touch = image_to_msg(q.touch.as_ref().unwrap(), Header::default());
        r.audio = AudioClip { sample_rate: 44100, channels: 1, encoding: "S16LE".into(), data: pcm_s16le(&q.audio.as_ref().unwrap().samples), ..Default::default() };
        r.include_samples = true;
        let resp = retrieve(&r, e, &s, &p, Duration::ZERO);
        assert!(resp.success, "{}", resp.message);
        assert_eq!((resp.result.query.as_str(), resp.result.retrieval.as_str()), ("touch+audio", "vision"));
        assert_eq!(resp.result.matches.len(), 3);
        // The gallery holds this very sample: it is the nearest entry.
        let ids: Vec<(&str, f32)> = resp.result.matches.iter().map(|m| (m.object_id.as_str(), m.distance)).collect();
        assert_eq!(resp.result.matches[0].object_id, obj.id, "{ids:?}");
        assert!(resp.result.matches.windows(2).all(|w| w[0].distance <= w[1].distance));
        assert_eq!(resp.result.matches[0].vision.width, 128);
        assert!(resp.result.matches[0].audio.data.is_empty());
    }
}
