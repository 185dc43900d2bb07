//! /retrieve, /enroll, /gallery/list and /gallery/remove request handling,
//! and building RetrievalResult messages: request samples (or the latest
//! topic samples) -> engine -> response. Every failure is a `success: false`
//! with its message. No DDS here.

use std::sync::Mutex;
use std::time::Duration;

use super::engine::{Engine, EngineError, Modality, QueryOptions, RequestError, SensorData, StoreError};
use super::params::NodeParams;
use super::sample;
use super::slots::{crop_at_onset, Slots};
use crate::wire::{
    AudioClip, EnrollRequest, EnrollResponse, GalleryListRequest, GalleryListResponse, GalleryRemoveRequest, GalleryRemoveResponse, Header, Image,
    RetrievalResult, RetrieveRequest, RetrieveResponse, Time,
};

/// What a /retrieve or /enroll call reads besides its request: the latest
/// topic samples, the parameters, the session's clock (for the samples' max
/// age) and the node's clock (the result's stamp).
#[derive(Clone)]
pub struct CallContext<'a> {
    pub slots: &'a Mutex<Slots>,
    pub params: &'a NodeParams,
    pub now: Duration,
    pub stamp: Time,
}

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
    let input = |what: &'static str, source: sample::SampleError| RequestError::Sample { what, source };
    let mut out = SensorData::default();
    let slots = slots.lock().map_err(|_| StoreError::Poisoned)?;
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

fn retrieve_inner(req: &RetrieveRequest, engine: &Engine, ctx: &CallContext) -> Result<RetrievalResult, EngineError> {
    let params = ctx.params;
    let config = super::engine::parse_config(&req.query, &req.retrieval)?;
    if !engine.configurations().contains(&config) {
        return Err(RequestError::Unsupported(config.name()).into());
    }
    let k = if req.k == 0 { params.top_k as usize } else { req.k as usize };
    let gallery = engine.gallery_len();
    if k > gallery {
        return Err(RequestError::KTooLarge { k, gallery }.into());
    }
    let inputs = gather(&config.query.modalities(), &req.vision, &req.touch, &req.audio, ctx.slots, params, ctx.now)?;
    let mut out = engine.retrieve(&inputs, &config, &QueryOptions::from_params(params, k, req.include_samples))?;
    out.header = Header { stamp: ctx.stamp.clone(), frame_id: String::new() };
    Ok(out.to_msg())
}

/// Answers a /retrieve request; never panics, every failure is `success: false`.
pub fn retrieve(req: &RetrieveRequest, engine: &Engine, ctx: &CallContext) -> RetrieveResponse {
    match retrieve_inner(req, engine, ctx) {
        Ok(result) => RetrieveResponse { success: true, message: format!("{} matches", result.matches.len()), result },
        Err(e) => RetrieveResponse {
            success: false,
            message: e.to_string(),
            result: RetrievalResult { query: req.query.clone(), retrieval: req.retrieval.clone(), ..Default::default() },
        },
    }
}

/// The samples of an /enroll request: the first (from the request, or the
/// latest topic samples), then each `more_*` triple, which must be complete.
fn enroll_samples(req: &EnrollRequest, slots: &Mutex<Slots>, params: &NodeParams, now: Duration) -> Result<Vec<SensorData>, EngineError> {
    let n = req.more_vision.len();
    if req.more_touch.len() != n || req.more_audio.len() != n {
        return Err(RequestError::MoreSamples(format!(
            "more_vision, more_touch and more_audio have {}, {} and {} samples; they must have the same number",
            n,
            req.more_touch.len(),
            req.more_audio.len()
        ))
        .into());
    }
    let mut out = vec![gather(&Modality::ALL, &req.vision, &req.touch, &req.audio, slots, params, now)?];
    for (i, ((v, t), a)) in req.more_vision.iter().zip(&req.more_touch).zip(&req.more_audio).enumerate() {
        if v.is_empty() || t.is_empty() || a.is_empty() {
            return Err(RequestError::MoreSamples(format!("sample {i} of more_vision/more_touch/more_audio is empty; every further sample must be given")).into());
        }
        out.push(gather(&Modality::ALL, v, t, a, slots, params, now)?);
    }
    Ok(out)
}

/// Answers an /enroll request; the engine persists before this returns success.
pub fn enroll(req: &EnrollRequest, engine: &Engine, ctx: &CallContext) -> EnrollResponse {
    let (slots, params, now) = (ctx.slots, ctx.params, ctx.now);
    let run = || -> Result<Vec<u32>, EngineError> {
        if params.gallery_read_only {
            return Err(RequestError::ReadOnly("/enroll").into());
        }
        super::engine::check_object_id(&req.object_id)?;
        let samples = enroll_samples(req, slots, params, now)?;
        engine.enroll(&req.object_id, &samples, params.max_entries_per_object)
    };
    match run() {
        Ok(ids) => {
            let message = match ids.as_slice() {
                [id] => format!("enrolled {} as gallery entry {id}", req.object_id),
                _ => format!("enrolled {} as gallery entries {}..{} ({} entries)", req.object_id, ids[0], ids[ids.len() - 1], ids.len()),
            };
            EnrollResponse { success: true, message, gallery_id: ids[0], gallery_ids: ids }
        }
        Err(e) => EnrollResponse { success: false, message: e.to_string(), gallery_id: 0, gallery_ids: vec![] },
    }
}

/// Answers a /gallery/list request (allowed on a read-only gallery).
pub fn gallery_list(req: &GalleryListRequest, engine: &Engine) -> GalleryListResponse {
    match engine.list(&req.object_id) {
        Ok(objects) => {
            let mut resp = GalleryListResponse { success: true, ..Default::default() };
            for o in objects {
                resp.object_ids.push(o.object_id);
                resp.entry_counts.push(o.gallery_ids.len() as u32);
                resp.gallery_ids.extend(o.gallery_ids);
            }
            resp.message = format!("{} objects, {} entries", resp.object_ids.len(), resp.gallery_ids.len());
            resp
        }
        Err(e) => GalleryListResponse { success: false, message: e.to_string(), ..Default::default() },
    }
}

/// Answers a /gallery/remove request; the removal is committed before success.
/// `read_only`: the `gallery_read_only` parameter.
pub fn gallery_remove(req: &GalleryRemoveRequest, engine: &Engine, read_only: bool) -> GalleryRemoveResponse {
    let run = || {
        if read_only {
            return Err(EngineError::from(RequestError::ReadOnly("/gallery/remove")));
        }
        engine.remove(&req.object_id, &req.gallery_ids)
    };
    match run() {
        Ok(n) => GalleryRemoveResponse { success: true, message: format!("removed {n} entries; {} left", engine.gallery_len()), removed: n as u32 },
        Err(e) => GalleryRemoveResponse { success: false, message: e.to_string(), removed: 0 },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{catalogue, RenderOptions, Split};
    use crate::enrol::build::{synthetic, SyntheticSpec};
    use crate::live::engine::Engine;
    use crate::live::params::ParamValue;
    use crate::live::sample::{image_to_msg, pcm_s16le};
    use crate::sim::generator_sample;

    fn ctx<'a>(slots: &'a Mutex<Slots>, params: &'a NodeParams) -> CallContext<'a> {
        CallContext { slots, params, now: Duration::ZERO, stamp: Time::default() }
    }

    /// The paper-catalogue bundles, trained on the catalogue objects these tests retrieve.
    fn paper_models() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("onnx/models/paper")
    }

    /// The paper-catalogue models over a one-sample-per-object synthetic gallery (built once).
    fn engine() -> &'static Engine {
        static ENGINE: std::sync::OnceLock<(tempfile::TempDir, Engine)> = std::sync::OnceLock::new();
        &ENGINE
            .get_or_init(|| {
                let models = paper_models();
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
            let resp = retrieve(&r, e, &ctx(&s, &p));
            assert!(!resp.success && resp.message.contains(why), "{r:?}: {}", resp.message);
        }
        let mut bad = req("vision", "touch", 1);
        bad.vision = Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![0; 7], ..Default::default() };
        let resp = retrieve(&bad, e, &ctx(&s, &p));
        assert!(!resp.success && resp.message.contains("expected step"), "{}", resp.message);
        let mut nan = req("audio", "vision", 1);
        nan.audio = AudioClip { sample_rate: 16000, channels: 1, encoding: "F32LE".into(), data: f32::NAN.to_le_bytes().repeat(100), ..Default::default() };
        let resp = retrieve(&nan, e, &ctx(&s, &p));
        assert!(!resp.success && resp.message.contains("NaN"), "{}", resp.message);
        let resp = enroll(&EnrollRequest { object_id: "x".into(), ..Default::default() }, e, &ctx(&s, &p));
        assert!(!resp.success && resp.message.contains("no vision sample"), "{}", resp.message);
    }

    /// An engine of its own over a copy of the shared engine's gallery (for
    /// tests that change the gallery), and the copy's directory.
    fn own_engine() -> (tempfile::TempDir, Engine) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("own.db");
        std::fs::copy(engine().gallery_path(), &path).unwrap();
        let models = paper_models();
        let e = Engine::open(&models, path.to_str().unwrap()).unwrap();
        (dir, e)
    }

    fn list(e: &Engine, id: &str) -> GalleryListResponse {
        gallery_list(&GalleryListRequest { object_id: id.into() }, e)
    }

    fn remove(e: &Engine, p: &NodeParams, id: &str, ids: &[u32]) -> GalleryRemoveResponse {
        gallery_remove(&GalleryRemoveRequest { object_id: id.into(), gallery_ids: ids.to_vec() }, e, p.gallery_read_only)
    }

    fn enroll_req(id: &str, samples: &[SensorData]) -> EnrollRequest {
        crate::sim::enroll_request(id, samples)
    }

    fn train_samples(object: usize, n: u64) -> Vec<SensorData> {
        (0..n).map(|i| generator_sample(&catalogue()[object], 11, Split::Train, i, &RenderOptions::default())).collect()
    }

    #[test]
    fn list_and_remove_commit_before_the_reply_and_refuse_what_is_not_there() {
        let (dir, e) = own_engine();
        let p = NodeParams::default();
        let all = list(&e, "");
        assert!(all.success, "{}", all.message);
        assert_eq!((all.object_ids.len(), all.gallery_ids.len()), (20, 20));
        assert_eq!(all.entry_counts.iter().sum::<u32>() as usize, all.gallery_ids.len());
        let pan = list(&e, "steel_pan");
        assert!(pan.success && pan.object_ids == ["steel_pan"] && pan.entry_counts == [1], "{pan:?}");
        let r = remove(&e, &p, "steel_pan", &[]);
        assert!(r.success && r.removed == 1, "{}", r.message);
        // committed: a fresh open of the file no longer has it
        let g = crate::gallery::Gallery::open(&dir.path().join("own.db")).unwrap();
        assert!(g.entries().iter().all(|x| x.object_id != "steel_pan") && g.len() == 19);
        let cases = [
            (remove(&e, &p, "steel_pan", &[]), "no object `steel_pan`"),
            (remove(&e, &p, "", &[pan.gallery_ids[0]]), "no gallery entries"),
            (remove(&e, &p, "", &[99_999, 4_000_000_000]), "no gallery entries 99999, 4000000000 (nothing removed)"),
            (remove(&e, &p, "steel_pan", &[all.gallery_ids[1]]), "is of object"),
            (remove(&e, &p, "", &[]), "nothing to remove"),
        ];
        for (r, why) in cases {
            assert!(!r.success && r.removed == 0 && r.message.contains(why), "{why}: {}", r.message);
        }
        let l = list(&e, "steel_pan");
        assert!(!l.success && l.message.contains("no object `steel_pan`"), "{}", l.message);
        assert_eq!(e.gallery_len(), 19, "failed removals removed nothing");
        // ids given with their object: exactly those
        let bowl = list(&e, &all.object_ids[1]);
        let r = remove(&e, &p, &all.object_ids[1], &bowl.gallery_ids);
        assert!(r.success && r.removed == 1 && e.gallery_len() == 18, "{}", r.message);
    }

    #[test]
    fn bad_ids_get_short_clear_answers() {
        let (_dir, e) = own_engine();
        let (s, p) = (Mutex::new(Slots::new(16000, 3.0)), NodeParams::default());
        let huge = "a".repeat(100_000);
        let control = "mug\u{7}\n\u{1b}[31m";
        for (id, why) in [("", "bad object id \"\" (0 bytes)"), (huge.as_str(), "(100000 bytes)"), (control, "\\u{7}\\n\\u{1b}")] {
            let en = enroll(&EnrollRequest { object_id: id.into(), ..Default::default() }, &e, &ctx(&s, &p));
            let mut messages = vec![en.message];
            if !id.is_empty() {
                // (an empty object_id with gallery_ids is a removal by id alone)
                messages.push(remove(&e, &p, id, &[1]).message);
            }
            for m in &messages {
                assert!(m.contains("bad object id") && m.contains(why), "{why}: {m}");
                assert!(m.len() < 300 && !m.chars().any(|c| c.is_control()), "{} bytes: {m:?}", m.len());
            }
            if !id.is_empty() {
                let l = list(&e, id);
                assert!(!l.success && l.message.contains(why) && l.message.len() < 300, "{}", l.message);
            }
        }
        // 10,000 unknown ids: one short answer
        let many: Vec<u32> = (1_000_000..1_010_000).collect();
        let r = remove(&e, &p, "", &many);
        assert!(!r.success && r.message.contains("and 9990 more") && r.message.len() < 300, "{}", r.message);
        assert_eq!(e.gallery_len(), 20);
    }

    #[test]
    fn a_list_of_ten_thousand_entries_and_their_removal() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.db");
        std::fs::copy(engine().gallery_path(), &path).unwrap();
        {
            let mut g = crate::gallery::Gallery::open(&path).unwrap();
            let bundles = crate::bundle::BundleSet::load(&paper_models()).unwrap();
            let embs = crate::pipeline::embed_sides(&bundles, &g.side_keys(), &train_samples(0, 1)[0], crate::preprocess::audio::WindowStart::Beginning).unwrap();
            // stored samples are not read unless asked for: empty bytes keep the file small
            let items: Vec<_> = (0..9_980)
                .map(|i| {
                    let s = crate::codec::SampleBytes { object_id: format!("obj_{i:05}"), label: 100 + i, index: None, vision_png: vec![], touch_png: vec![], audio_wav: vec![] };
                    (s, embs.clone())
                })
                .collect();
            g.insert(&items).unwrap();
        }
        let models = paper_models();
        let e = Engine::open(&models, path.to_str().unwrap()).unwrap();
        let all = list(&e, "");
        assert!(all.success && all.message == "10000 objects, 10000 entries", "{}", all.message);
        assert_eq!((all.object_ids.len(), all.entry_counts.len(), all.gallery_ids.len()), (10_000, 10_000, 10_000));
        let ids: Vec<u32> = all.gallery_ids[20..].to_vec();
        let r = remove(&e, &NodeParams::default(), "", &ids);
        assert!(r.success && r.removed == 9_980, "{}", r.message);
        assert_eq!(list(&e, "").object_ids.len(), 20);
    }

    #[test]
    fn read_only_refuses_enroll_and_remove_not_list_or_retrieve() {
        let (_dir, e) = own_engine();
        let s = Mutex::new(Slots::new(16000, 3.0));
        let p = NodeParams::default().with("gallery_read_only", crate::live::params::ParamValue::Bool(true)).unwrap();
        let en = enroll(&enroll_req("my_mug", &train_samples(2, 1)), &e, &ctx(&s, &p));
        assert!(!en.success && en.message.contains("read-only (parameter gallery_read_only): /enroll refused"), "{}", en.message);
        let rm = remove(&e, &p, "steel_pan", &[]);
        assert!(!rm.success && rm.message.contains("read-only (parameter gallery_read_only): /gallery/remove refused"), "{}", rm.message);
        assert_eq!(e.gallery_len(), 20);
        let l = gallery_list(&GalleryListRequest::default(), &e);
        assert!(l.success && l.object_ids.len() == 20, "{}", l.message);
        let mut r = req("audio", "vision", 1);
        r.audio = enroll_req("x", &train_samples(3, 1)).audio;
        assert!(retrieve(&r, &e, &ctx(&s, &p)).success);
    }

    #[test]
    fn many_samples_enrol_at_once_up_to_the_cap() {
        let (_dir, e) = own_engine();
        let s = Mutex::new(Slots::new(16000, 3.0));
        let p = NodeParams::default();
        let r = enroll(&enroll_req("my_mug", &train_samples(2, 3)), &e, &ctx(&s, &p));
        assert!(r.success, "{}", r.message);
        assert_eq!(r.gallery_ids.len(), 3);
        assert_eq!(r.gallery_id, r.gallery_ids[0]);
        assert!(r.gallery_ids.windows(2).all(|w| w[1] == w[0] + 1), "{:?}", r.gallery_ids);
        assert_eq!(list(&e, "my_mug").entry_counts, [3]);
        // the cap: 3 + 2 > 4 is refused as a whole
        let capped = NodeParams::default().with("max_entries_per_object", crate::live::params::ParamValue::Int(4)).unwrap();
        let r = enroll(&enroll_req("my_mug", &train_samples(2, 2)), &e, &ctx(&s, &capped));
        assert!(!r.success && r.message.contains("has 3 entries; 2 more would pass the cap of 4") && r.message.contains("max_entries_per_object"), "{}", r.message);
        assert_eq!(list(&e, "my_mug").entry_counts, [3]);
        // lists of different lengths, an empty further sample
        let mut bad = enroll_req("my_mug", &train_samples(2, 2));
        bad.more_touch.clear();
        let r = enroll(&bad, &e, &ctx(&s, &p));
        assert!(!r.success && r.message.contains("must have the same number"), "{}", r.message);
        let mut bad = enroll_req("my_mug", &train_samples(2, 2));
        bad.more_audio[0] = AudioClip::default();
        let r = enroll(&bad, &e, &ctx(&s, &p));
        assert!(!r.success && r.message.contains("sample 0 of more_vision/more_touch/more_audio is empty"), "{}", r.message);
        assert_eq!(list(&e, "my_mug").entry_counts, [3]);
    }

    /// Guards the removal's atomicity: a search running while an object is
    /// removed ranks either all of its entries or none of them.
    #[test]
    fn a_search_during_a_removal_sees_all_of_the_object_or_none() {
        let (_dir, e) = own_engine();
        let s = Mutex::new(Slots::new(16000, 3.0));
        let p = NodeParams::default();
        let samples = train_samples(6, 4);
        let r = enroll(&enroll_req("my_pan", &samples[..3]), &e, &ctx(&s, &p));
        assert!(r.success, "{}", r.message);
        let mut q = req("audio", "vision+touch", 20);
        q.audio = enroll_req("x", &samples[3..]).audio;
        let count = |resp: &RetrieveResponse| resp.result.matches.iter().filter(|m| m.object_id == "my_pan").count();
        // k = 20 of 23 entries ranks all three before the removal, and 20 of 20 after it
        assert_eq!(count(&retrieve(&q, &e, &ctx(&s, &p))), 3);
        use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
        let (stop, done) = (AtomicBool::new(false), AtomicUsize::new(0));
        let seen = std::thread::scope(|scope| {
            let searcher = scope.spawn(|| {
                let mut seen = Vec::new();
                let mut after = 0;
                while after < 3 {
                    if stop.load(Ordering::SeqCst) {
                        after += 1;
                    }
                    let resp = retrieve(&q, &e, &ctx(&s, &p));
                    assert!(resp.success, "{}", resp.message);
                    seen.push(count(&resp));
                    done.fetch_add(1, Ordering::SeqCst);
                }
                seen
            });
            while done.load(Ordering::SeqCst) < 3 {
                std::thread::sleep(Duration::from_millis(1));
            }
            let rm = remove(&e, &p, "my_pan", &[]);
            assert!(rm.success && rm.removed == 3, "{}", rm.message);
            stop.store(true, Ordering::SeqCst);
            searcher.join().unwrap()
        });
        assert!(seen.iter().all(|&n| n == 3 || n == 0), "{seen:?}");
        assert!(seen[..3].iter().all(|&n| n == 3) && seen.last() == Some(&0), "{seen:?}");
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
        let resp = retrieve(&r, e, &ctx(&s, &p));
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

    #[test]
    fn the_result_says_which_evidence_ranked_it() {
        let (e, s, p) = setup();
        let q = generator_sample(&catalogue()[4], 3, Split::Test, 5, &RenderOptions::default());
        let mut r = req("touch", "vision", 3);
        r.touch = image_to_msg(q.touch.as_ref().unwrap(), Header::default());
        let all = retrieve(&r, e, &ctx(&s, &p));
        assert!(all.success, "{}", all.message);
        // the paper bundles have no fitted weights: equal weights, and no fused threshold to judge by
        assert_eq!((all.result.evidence.as_str(), all.result.unknown_threshold, all.result.known), ("all", 0.0, true));
        assert!(all.result.matches.windows(2).all(|w| w[0].distance <= w[1].distance));
        let cross = p.with("evidence", ParamValue::Str("cross_modal".into())).unwrap();
        let paper = retrieve(&r, e, &ctx(&s, &cross));
        assert_eq!(paper.result.evidence, "cross_modal");
        assert!(paper.result.unknown_threshold > 0.0, "the cross-modal threshold is calibrated");
        assert!(p.with("evidence", ParamValue::Str("some".into())).is_err());
    }

    #[test]
    fn the_unknown_rule_follows_the_calibrated_threshold_and_the_parameters() {
        let (e, s, p) = setup();
        // the cross-modal rule (bundle.json unknown_rejection), the paper's ranking
        let p = p.with("evidence", ParamValue::Str("cross_modal".into())).unwrap();
        let c = crate::live::engine::parse_config("touch+audio", "vision").unwrap();
        let calibrated = crate::bundle::BundleSet::load(&paper_models())
            .unwrap()
            .unknown_rejection(c)
            .expect("the paper-catalogue bundles are calibrated")
            .threshold;
        let q = generator_sample(&catalogue()[4], 3, Split::Test, 5, &RenderOptions::default());
        let mut r = req("touch+audio", "vision", 2);
        r.touch = image_to_msg(q.touch.as_ref().unwrap(), Header::default());
        r.audio = AudioClip { sample_rate: 44100, channels: 1, encoding: "S16LE".into(), data: pcm_s16le(&q.audio.as_ref().unwrap().samples), ..Default::default() };
        let answer = |p: &NodeParams| {
            let resp = retrieve(&r, e, &ctx(&s, p));
            assert!(resp.success, "{}", resp.message);
            resp.result
        };
        let base = answer(&p);
        let d = base.matches[0].distance;
        assert_eq!(base.unknown_threshold, calibrated);
        assert_eq!(base.known, d <= calibrated, "distance {d}, threshold {calibrated}");
        // An override just below and just above the best distance flips the verdict;
        // the scale multiplies it; the matches stay the nearest entries either way.
        let set = |p: &NodeParams, n: &str, v: ParamValue| p.with(n, v).unwrap();
        let below = answer(&set(&p, "unknown_threshold", ParamValue::Double(d as f64 * 0.99)));
        assert!(!below.known && below.matches[0].gallery_id == base.matches[0].gallery_id);
        assert!(answer(&set(&p, "unknown_threshold", ParamValue::Double(d as f64 * 1.01))).known);
        let scaled = set(&set(&p, "unknown_threshold", ParamValue::Double(d as f64 * 1.01)), "unknown_threshold_scale", ParamValue::Double(0.5));
        let half = answer(&scaled);
        assert!(!half.known && (half.unknown_threshold - d * 1.01 * 0.5).abs() < 1e-5, "{}", half.unknown_threshold);
        let off = answer(&set(&scaled, "reject_unknown", ParamValue::Bool(false)));
        assert!(off.known && off.unknown_threshold == 0.0);
    }
}
