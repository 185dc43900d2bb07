//! `dataset preview`: a contact sheet with one row per object: its label, its
//! vision image, its tactile image and the spectrogram of its impact sound.

use super::audio::spectrum;
use super::font::draw_text;
use super::writer::DatasetError;
use super::Split;
use image::{imageops, Rgb, RgbImage};
use std::path::{Path, PathBuf};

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
    #[error(transparent)]
    Write(#[from] DatasetError),
}

const CELL: u32 = 128;
const LABEL_W: u32 = 230;
const PAD: u32 = 6;

/// Builds the sheet for the dataset in `data` (sample `index` of each object,
/// from the first split that has one).
pub fn render_sheet(data: &Path, index: u64) -> Result<RgbImage, PreviewError> {
    let manifest_path = data.join("manifest.json");
    let text = std::fs::read_to_string(&manifest_path).map_err(|source| PreviewError::Io { path: manifest_path.clone(), source })?;
    let manifest: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| PreviewError::Manifest { path: manifest_path.clone(), message: e.to_string() })?;
    let objects = manifest["objects"]
        .as_array()
        .ok_or_else(|| PreviewError::Manifest { path: manifest_path.clone(), message: "no objects array".into() })?;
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
        draw_text(&mut sheet, 6, y + 40, id, 2, [20, 20, 20]);
        let sub = format!("{} / {}", obj["material"].as_str().unwrap_or("?"), obj["shape"].as_str().unwrap_or("?"));
        draw_text(&mut sheet, 6, y + 64, &sub, 1, [90, 90, 90]);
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
    Ok(image::open(path).map_err(|e| PreviewError::Decode { path: path.to_path_buf(), message: e.to_string() })?.to_rgb8())
}

/// Log-magnitude spectrogram (0 to 8 kHz, newest frames to the right).
fn spectrogram(path: &Path, width: u32, height: u32) -> Result<RgbImage, PreviewError> {
    let decode = |e: hound::Error| PreviewError::Decode { path: path.to_path_buf(), message: e.to_string() };
    let mut reader = hound::WavReader::open(path).map_err(decode)?;
    let rate = reader.spec().sample_rate;
    let samples: Vec<f32> = reader.samples::<i16>().map(|s| s.map(|v| v as f32 / 32768.0)).collect::<Result<_, _>>().map_err(decode)?;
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

/// Renders the sheet and writes it as PNG.
pub fn write_sheet(data: &Path, out: &Path) -> Result<(), PreviewError> {
    let sheet = render_sheet(data, 0)?;
    let bytes = super::writer::encode_png(&sheet, out)?;
    std::fs::write(out, bytes).map_err(|source| PreviewError::Io { path: out.to_path_buf(), source })
}
