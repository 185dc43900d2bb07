//! One split of a generated dataset directory (layout in docs/dataset.md):
//! `DIR/{vision,touch,audio}/<split>/<object_id>/<index>.{png,wav}` with the
//! labels from `DIR/manifest.json`. Samples are listed in (object, index)
//! order and read as the bytes on disk.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::codec::SampleBytes;
use crate::hash::sha256_hex;

#[derive(Debug, thiserror::Error)]
pub enum SplitError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: not a dataset manifest: {source}", path.display())]
    Manifest { path: PathBuf, source: serde_json::Error },
    #[error("{}: object {object:?} is not in the manifest", path.display())]
    UnknownObject { path: PathBuf, object: String },
    #[error("{}: sample {index} of {object} lacks its {modality} file", dir.display())]
    Incomplete { dir: PathBuf, object: String, index: u32, modality: &'static str },
    #[error("{}: split {split:?} has no samples", dir.display())]
    Empty { dir: PathBuf, split: String },
}

#[derive(Debug, Deserialize)]
struct DatasetManifest {
    objects: Vec<ObjectEntry>,
}

#[derive(Debug, Deserialize)]
struct ObjectEntry {
    id: String,
    label: u32,
}

/// Where one paired sample lives.
#[derive(Debug, Clone)]
pub struct SampleRef {
    pub object_id: String,
    pub label: u32,
    pub index: u32,
    pub vision: PathBuf,
    pub touch: PathBuf,
    pub audio: PathBuf,
}

#[derive(Debug)]
pub struct DatasetSplit {
    pub dir: PathBuf,
    pub split: String,
    /// sha256 of `manifest.json`'s bytes.
    pub manifest_sha256: String,
    pub samples: Vec<SampleRef>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SplitError + '_ {
    move |source| SplitError::Io { path: path.to_path_buf(), source }
}

impl DatasetSplit {
    pub fn open(dir: &Path, split: &str) -> Result<DatasetSplit, SplitError> {
        let mpath = dir.join("manifest.json");
        let bytes = std::fs::read(&mpath).map_err(io(&mpath))?;
        let manifest: DatasetManifest =
            serde_json::from_slice(&bytes).map_err(|source| SplitError::Manifest { path: mpath.clone(), source })?;
        let labels: BTreeMap<String, u32> = manifest.objects.into_iter().map(|o| (o.id, o.label)).collect();
        let vdir = dir.join("vision").join(split);
        let mut samples = Vec::new();
        let mut objects: Vec<PathBuf> = std::fs::read_dir(&vdir)
            .map_err(io(&vdir))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        objects.sort();
        for odir in objects {
            let object = odir.file_name().unwrap_or_default().to_string_lossy().into_owned();
            let label = *labels
                .get(&object)
                .ok_or_else(|| SplitError::UnknownObject { path: mpath.clone(), object: object.clone() })?;
            let mut indices: Vec<u32> = std::fs::read_dir(&odir)
                .map_err(io(&odir))?
                .filter_map(|e| e.ok())
                .filter_map(|e| {
                    let p = e.path();
                    (p.extension()? == "png").then(|| p.file_stem()?.to_str()?.parse().ok())?
                })
                .collect();
            indices.sort_unstable();
            for index in indices {
                let s = SampleRef {
                    object_id: object.clone(),
                    label,
                    index,
                    vision: odir.join(format!("{index}.png")),
                    touch: dir.join("touch").join(split).join(&object).join(format!("{index}.png")),
                    audio: dir.join("audio").join(split).join(&object).join(format!("{index}.wav")),
                };
                for (p, modality) in [(&s.touch, "touch"), (&s.audio, "audio")] {
                    if !p.is_file() {
                        return Err(SplitError::Incomplete { dir: dir.to_path_buf(), object, index, modality });
                    }
                }
                samples.push(s);
            }
        }
        if samples.is_empty() {
            return Err(SplitError::Empty { dir: dir.to_path_buf(), split: split.to_string() });
        }
        Ok(DatasetSplit { dir: dir.to_path_buf(), split: split.to_string(), manifest_sha256: sha256_hex(&bytes), samples })
    }
}

impl SampleRef {
    pub fn read(&self) -> Result<SampleBytes, SplitError> {
        let rd = |p: &PathBuf| std::fs::read(p).map_err(io(p));
        Ok(SampleBytes {
            object_id: self.object_id.clone(),
            label: self.label,
            index: Some(self.index),
            vision_png: rd(&self.vision)?,
            touch_png: rd(&self.touch)?,
            audio_wav: rd(&self.audio)?,
        })
    }
}
