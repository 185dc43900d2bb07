//! The node's engine on the retrieval core: tract bundles and the SQLite
//! gallery. Enrolment is one committed transaction before it returns, so a
//! restarted node serves what it enrolled. No DDS here.
//!
//! The gallery parameter: empty means the default gallery (the generator's
//! catalogue encoded with these models, built on first start and cached, see
//! `gallery::default`); a path that does not exist yet becomes a new, empty
//! gallery for enrolment.

use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use image::RgbImage;

use super::engine::{Engine, EngineError, QueryConfig, QueryInputs, RetrievalOutput, RetrievedMatch};
use super::sample::{AudioSamples, RgbFrame};
use crate::bundle::BundleSet;
use crate::gallery::{default, Gallery};
use crate::preprocess::audio::WindowStart;
use crate::retrieval::config::Configuration;
use crate::retrieval::pipeline::{embed_query, SensorData};
use crate::split::SampleBytes;

pub struct CoreEngine {
    bundles: BundleSet,
    gallery: Mutex<Gallery>,
}

impl CoreEngine {
    /// Loads the bundles and opens the gallery (`""` = the default gallery),
    /// refusing one built with other models.
    pub fn open(models: &Path, gallery: &str) -> Result<CoreEngine, EngineError> {
        let bundles = BundleSet::load(models).map_err(|e| EngineError::Internal(format!("models {}: {e}", models.display())))?;
        let gallery = if gallery.is_empty() {
            let path = default::default_path(&bundles);
            if !path.exists() {
                log::info!("building the default gallery {} (once per model set)", path.display());
            }
            let t0 = Instant::now();
            let g = default::open_default(&bundles, &|done, total| log::info!("default gallery: encoded {done}/{total} samples"))
                .map_err(|e| EngineError::Internal(format!("default gallery: {e}")))?;
            log::info!("default gallery {}: {} entries ({:.1} s)", path.display(), g.len(), t0.elapsed().as_secs_f64());
            g
        } else {
            let (g, created) = default::open_or_create(Path::new(gallery), &bundles).map_err(|e| EngineError::Internal(format!("gallery {gallery}: {e}")))?;
            if created {
                log::info!("created an empty gallery {gallery}: enrol objects with /enroll");
            }
            g
        };
        Ok(CoreEngine { bundles, gallery: Mutex::new(gallery) })
    }

    /// The gallery file in use.
    pub fn gallery_path(&self) -> std::path::PathBuf {
        self.gallery.lock().map(|g| g.path().to_path_buf()).unwrap_or_default()
    }

    fn core_config(c: &QueryConfig) -> Result<Configuration, EngineError> {
        c.name().parse::<Configuration>().map_err(|e| EngineError::BadConfiguration(e.to_string()))
    }
}

fn to_rgb(f: &RgbFrame) -> Result<RgbImage, EngineError> {
    RgbImage::from_raw(f.width, f.height, f.rgb.clone()).ok_or_else(|| EngineError::Input("frame size does not match its data".into()))
}

fn sensor_data(inputs: &QueryInputs) -> Result<SensorData, EngineError> {
    Ok(SensorData {
        vision: inputs.vision.as_ref().map(to_rgb).transpose()?,
        touch: inputs.touch.as_ref().map(to_rgb).transpose()?,
        audio: inputs.audio.as_ref().map(|a| (a.samples.clone(), a.sample_rate_hz)),
    })
}

fn png(f: &RgbFrame) -> Result<Vec<u8>, EngineError> {
    let mut out = Vec::new();
    to_rgb(f)?
        .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .map_err(|e| EngineError::Internal(format!("PNG encoding: {e}")))?;
    Ok(out)
}

fn stored_samples(s: &SampleBytes) -> Result<QueryInputs, EngineError> {
    let img = |b: &[u8]| -> Result<RgbFrame, EngineError> {
        let i = crate::preprocess::image::decode_compressed(b).map_err(|e| EngineError::Internal(format!("stored image: {e}")))?;
        Ok(RgbFrame { width: i.width(), height: i.height(), rgb: i.into_raw() })
    };
    let (samples, rate) = crate::preprocess::wav::decode_wav(&s.audio_wav).map_err(|e| EngineError::Internal(format!("stored audio: {e}")))?;
    Ok(QueryInputs { vision: Some(img(&s.vision_png)?), touch: Some(img(&s.touch_png)?), audio: Some(AudioSamples { sample_rate_hz: rate, samples }) })
}

impl Engine for CoreEngine {
    fn gallery_len(&self) -> usize {
        self.gallery.lock().map(|g| g.len()).unwrap_or(0)
    }

    fn object_counts(&self) -> std::collections::BTreeMap<String, usize> {
        let mut out = std::collections::BTreeMap::new();
        if let Ok(g) = self.gallery.lock() {
            for e in g.entries() {
                *out.entry(e.object_id.clone()).or_insert(0) += 1;
            }
        }
        out
    }

    fn configurations(&self) -> Vec<QueryConfig> {
        self.bundles.configurations()
    }

    fn retrieve(&self, inputs: &QueryInputs, config: &QueryConfig, k: usize, include_samples: bool) -> Result<RetrievalOutput, EngineError> {
        let c = Self::core_config(config)?;
        let t0 = Instant::now();
        let data = sensor_data(inputs)?;
        for m in config.query.modalities() {
            if !inputs.has(m) {
                return Err(EngineError::MissingInput(m.name()));
            }
        }
        let q = embed_query(&self.bundles, c, &data, WindowStart::Beginning).map_err(|e| match e {
            crate::retrieval::pipeline::PipelineError::Bundle(b) => EngineError::Unsupported(format!("{}: {b}", config.name())),
            other => EngineError::Input(other.to_string()),
        })?;
        let g = self.gallery.lock().map_err(|_| EngineError::Internal("gallery lock poisoned".into()))?;
        if g.is_empty() {
            return Err(EngineError::EmptyGallery);
        }
        if k > g.len() {
            return Err(EngineError::KTooLarge { k, gallery: g.len() });
        }
        let hits = g.search(c, &q, k).map_err(|e| EngineError::Unsupported(format!("{}: {e}", config.name())))?;
        let inference_ms = t0.elapsed().as_secs_f32() * 1e3;
        let mut matches = Vec::with_capacity(hits.len());
        for h in hits {
            let samples = if include_samples {
                let all = stored_samples(&g.sample(h.entry.id).map_err(|e| EngineError::Internal(e.to_string()))?)?;
                let keep = |m| config.retrieval.contains(m);
                QueryInputs {
                    vision: all.vision.filter(|_| keep(super::engine::Modality::Vision)),
                    touch: all.touch.filter(|_| keep(super::engine::Modality::Touch)),
                    audio: all.audio.filter(|_| keep(super::engine::Modality::Audio)),
                }
            } else {
                QueryInputs::default()
            };
            matches.push(RetrievedMatch { object_id: h.entry.object_id, gallery_id: h.entry.id as u32, distance: h.distance, samples });
        }
        Ok(RetrievalOutput { config: config.clone(), matches, inference_ms })
    }

    fn enroll(&self, object_id: &str, inputs: &QueryInputs) -> Result<u32, EngineError> {
        super::engine::check_object_id(object_id)?;
        let (Some(v), Some(t), Some(a)) = (&inputs.vision, &inputs.touch, &inputs.audio) else {
            let missing = super::engine::Modality::ALL.into_iter().find(|m| !inputs.has(*m)).map(|m| m.name()).unwrap_or("audio");
            return Err(EngineError::MissingInput(missing));
        };
        let mut g = self.gallery.lock().map_err(|_| EngineError::Internal("gallery lock poisoned".into()))?;
        let label = g
            .entries()
            .iter()
            .find(|e| e.object_id == object_id)
            .map(|e| e.label)
            .unwrap_or_else(|| g.entries().iter().map(|e| e.label + 1).max().unwrap_or(0));
        let sample = SampleBytes {
            object_id: object_id.to_string(),
            label,
            index: None,
            vision_png: png(v)?,
            touch_png: png(t)?,
            audio_wav: crate::preprocess::wav::encode_wav_s16(&a.samples, a.sample_rate_hz),
        };
        let id = g.enrol(&self.bundles, sample, WindowStart::Beginning).map_err(|e| EngineError::Input(format!("enrolment: {e}")))?;
        Ok(id as u32)
    }
}
