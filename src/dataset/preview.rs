//! `dataset preview`: a contact sheet with one row per object: its label, its
//! vision image, its tactile image and the spectrogram of its impact sound.

use super::audio::spectrum;
use super::font::draw_text;
use super::Split;
use image::{imageops, Rgb, RgbImage};
use std::path::{Path, PathBuf};

use crate::codec::{self, CodecError};

#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error("cannot read {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{} is not a vat-cmr dataset manifest: {message}", path.display())]
    Manifest { path: PathBuf, message: String },
    #[error("cannot decode {}: {message}", path.display())]
    Decode { path: PathBuf, message: String },
    #[error("the dataset has no samples of object {0}")]
    NoSample(String),
    #[error("the dataset has {objects} objects: cannot show {count} from position {from}")]
    Range { from: usize, count: usize, objects: usize },
    #[error("no object `{0}` in the dataset's manifest")]
    UnknownObject(String),
    #[error(transparent)]
    Write(#[from] CodecError),
}

const CELL: u32 = 128;
const LABEL_W: u32 = 230;
const PAD: u32 = 6;

/// Which objects a sheet shows: `count` of them from position `from` of the
/// manifest (`Default`: the first 20).
#[derive(Clone, Debug)]
pub struct SheetOptions {
    pub from: usize,
    pub count: usize,
    /// Sample index shown for each object.
    pub index: u64,
}

impl Default for SheetOptions {
    fn default() -> Self {
        Self { from: 0, count: 20, index: 0 }
    }
}

impl SheetOptions {
    pub fn from(mut self, from: usize) -> Self {
        self.from = from;
        self
    }

    pub fn count(mut self, count: usize) -> Self {
        self.count = count;
        self
    }
}

/// Builds the sheet for the dataset in `data` (sample `options.index` of each
/// object shown, from the first split that has one).
pub fn render_sheet(data: &Path, options: &SheetOptions) -> Result<RgbImage, PreviewError> {
    let index = options.index;
    let manifest_path = data.join("manifest.json");
    let text = std::fs::read_to_string(&manifest_path).map_err(|source| PreviewError::Io { path: manifest_path.clone(), source })?;
    let manifest: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| PreviewError::Manifest { path: manifest_path.clone(), message: e.to_string() })?;
    let all = manifest["objects"]
        .as_array()
        .ok_or_else(|| PreviewError::Manifest { path: manifest_path.clone(), message: "no objects array".into() })?;
    if options.count == 0 || options.from >= all.len() {
        return Err(PreviewError::Range { from: options.from, count: options.count, objects: all.len() });
    }
    let objects = &all[options.from..(options.from + options.count).min(all.len())];
    let header = 24;
    let width = LABEL_W + 4 * CELL + 4 * PAD;
    let height = header + objects.len() as u32 * (CELL + PAD) + PAD;
    let mut sheet = RgbImage::from_pixel(width, height, Rgb([250, 250, 250]));
    for (title, x) in [("VISION", LABEL_W), ("TOUCH", LABEL_W + CELL + PAD), ("AUDIO SPECTROGRAM 0-8 KHZ", LABEL_W + 2 * (CELL + PAD))] {
        draw_text(&mut sheet, x, 8, title, 2, [20, 20, 20]);
    }
    for (row, obj) in objects.iter().enumerate() {
        let id = obj["id"].as_str().unwrap_or("?");
        let y = header + row as u32 * (CELL + PAD);
        let split = Split::ALL
            .into_iter()
            .find(|s| data.join("vision").join(s.name()).join(id).join(format!("{index}.png")).exists())
            .ok_or_else(|| PreviewError::NoSample(id.to_string()))?;
        let file = |m: &str, ext: &str| data.join(m).join(split.name()).join(id).join(format!("{index}.{ext}"));
        // Long (procedural) ids in the small font; they carry material and shape.
        let id_scale = if id.len() * 12 > LABEL_W as usize - 8 { 1 } else { 2 };
        draw_text(&mut sheet, 6, y + 40, id, id_scale, [20, 20, 20]);
        let sub = format!("{} / {}", obj["material"].as_str().unwrap_or("?"), obj["shape"].as_str().unwrap_or("?"));
        draw_text(&mut sheet, 6, y + 64, &sub, 1, [90, 90, 90]);
        let spec = &obj["procedural"];
        if spec.is_object() {
            draw_text(&mut sheet, 6, y + 78, &format!("finish {}", spec["finish"].as_str().unwrap_or("?")), 1, [90, 90, 90]);
            if let Some(sib) = spec["sibling"].as_object() {
                let line = format!("copies {} ({})", sib["of"], sib["varies"].as_str().unwrap_or("?"));
                draw_text(&mut sheet, 6, y + 92, &line, 1, [150, 60, 40]);
            }
        }
        let vision = load_png(&file("vision", "png"))?;
        let touch = load_png(&file("touch", "png"))?;
        let spec = spectrogram(&file("audio", "wav"), 2 * CELL + PAD, CELL)?;
        imageops::overlay(&mut sheet, &imageops::resize(&vision, CELL, CELL, imageops::FilterType::Triangle), LABEL_W as i64, y as i64);
        imageops::overlay(&mut sheet, &imageops::resize(&touch, CELL, CELL, imageops::FilterType::Triangle), (LABEL_W + CELL + PAD) as i64, y as i64);
        imageops::overlay(&mut sheet, &spec, (LABEL_W + 2 * (CELL + PAD)) as i64, y as i64);
    }
    Ok(sheet)
}

fn load_png(path: &Path) -> Result<RgbImage, PreviewError> {
    let decode = |message: String| PreviewError::Decode { path: path.to_path_buf(), message };
    let bytes = std::fs::read(path).map_err(|e| decode(e.to_string()))?;
    codec::decode_png(&bytes).map_err(|e| decode(e.to_string()))
}

/// Log-magnitude spectrogram (0 to 8 kHz, newest frames to the right).
fn spectrogram(path: &Path, width: u32, height: u32) -> Result<RgbImage, PreviewError> {
    let decode = |message: String| PreviewError::Decode { path: path.to_path_buf(), message };
    let bytes = std::fs::read(path).map_err(|e| decode(e.to_string()))?;
    let (samples, rate) = codec::decode_wav(&bytes).map_err(|e| decode(e.to_string()))?;
    let frame = 1024usize;
    let hop = (samples.len().saturating_sub(frame) / width as usize).max(1);
    let max_bin = ((8000.0 / rate as f32) * frame as f32).min(frame as f32 / 2.0) as usize;
    let mut columns = Vec::with_capacity(width as usize);
    for x in 0..width as usize {
        let start = x * hop;
        let end = (start + frame).min(samples.len());
        let mag = if start < end { spectrum::magnitude(&samples[start..end]) } else { vec![0.0; frame / 2] };
        columns.push(mag);
    }
    let db = |m: f32| 20.0 * (m + 1e-6).log10();
    let peak = columns.iter().flatten().fold(f32::MIN, |a, &b| a.max(db(b)));
    let mut img = RgbImage::new(width, height);
    for (x, mag) in columns.iter().enumerate() {
        for y in 0..height {
            let bin = ((height - 1 - y) as f32 / height as f32 * max_bin as f32) as usize;
            let v = ((db(*mag.get(bin).unwrap_or(&0.0)) - peak + 80.0) / 80.0).clamp(0.0, 1.0);
            img.put_pixel(x as u32, y, Rgb(inferno(v)));
        }
    }
    Ok(img)
}

/// A compact black-purple-orange-yellow colour map.
fn inferno(v: f32) -> [u8; 3] {
    let stops = [[0.0, 0.0, 4.0], [87.0, 16.0, 110.0], [188.0, 55.0, 84.0], [249.0, 142.0, 9.0], [252.0, 255.0, 164.0]];
    let t = v * (stops.len() - 1) as f32;
    let i = (t as usize).min(stops.len() - 2);
    let f = t - i as f32;
    let mut out = [0u8; 3];
    for c in 0..3 {
        out[c] = (stops[i][c] + (stops[i + 1][c] - stops[i][c]) * f) as u8;
    }
    out
}

/// The manifest position of object `id` (for `--objects-from ID`).
pub fn object_position(data: &Path, id: &str) -> Result<usize, PreviewError> {
    let path = data.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|source| PreviewError::Io { path: path.clone(), source })?;
    let manifest: serde_json::Value = serde_json::from_str(&text).map_err(|e| PreviewError::Manifest { path: path.clone(), message: e.to_string() })?;
    manifest["objects"]
        .as_array()
        .and_then(|objects| objects.iter().position(|o| o["id"].as_str() == Some(id)))
        .ok_or_else(|| PreviewError::UnknownObject(id.to_string()))
}

/// Renders the sheet and writes it as PNG.
pub fn write_sheet(data: &Path, out: &Path, options: &SheetOptions) -> Result<(), PreviewError> {
    let sheet = render_sheet(data, options)?;
    let bytes = codec::encode_png(&sheet, out)?;
    std::fs::write(out, bytes).map_err(|source| PreviewError::Io { path: out.to_path_buf(), source })
}
