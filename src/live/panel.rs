//! The retrieval panel of `~/retrieval/image`: the query sample beside the
//! top-k retrieved samples, with the object ids, distances and the
//! known/unknown verdict as text. Vision and touch are thumbnails, audio a
//! waveform strip. A pure renderer (samples in, an RGB image out) with a
//! built-in 5x7 bitmap font; no DDS here.

use image::{imageops, Rgb, RgbImage};

use super::engine::SensorData;
use crate::modality::{Configuration, Modality, Side};

/// Side of a vision or touch thumbnail, in pixels.
pub const TILE: u32 = 128;
/// Height of an audio waveform strip.
pub const AUDIO_H: u32 = 48;
const PAD: u32 = 6;
/// A text line: a 7-pixel glyph and its spacing.
const LINE: u32 = 11;
const ADVANCE: u32 = 6;

const BACKGROUND: Rgb<u8> = Rgb([24, 24, 28]);
const EMPTY_TILE: Rgb<u8> = Rgb([60, 60, 66]);
const TEXT: Rgb<u8> = Rgb([235, 235, 235]);
const WAVE: Rgb<u8> = Rgb([120, 200, 255]);
const KNOWN: Rgb<u8> = Rgb([40, 130, 60]);
const UNKNOWN: Rgb<u8> = Rgb([160, 50, 40]);

/// One retrieved sample as the panel shows it.
pub struct PanelMatch<'a> {
    pub object_id: &'a str,
    pub distance: f32,
    /// Its samples of the configuration's retrieval side (absent ones are blank).
    pub samples: &'a SensorData,
}

fn tile_h(m: Modality) -> u32 {
    if m == Modality::Audio {
        AUDIO_H
    } else {
        TILE
    }
}

fn tiles_h(side: Side) -> u32 {
    side.modalities().iter().map(|m| tile_h(*m) + PAD).sum()
}

/// The panel's (width, height) for `k` matches of `config`.
pub fn panel_size(config: &Configuration, k: usize) -> (u32, u32) {
    let cols = 1 + k as u32;
    let w = PAD + cols * (TILE + PAD);
    let h = PAD + LINE + PAD + 2 * LINE + tiles_h(config.query).max(tiles_h(config.retrieval)) + PAD;
    (w, h)
}

/// Renders the panel: a banner with the configuration and the verdict
/// (`known`: the nearest match is a known object), then one column for the
/// query and one per match, nearest first.
pub fn render(config: &Configuration, query: &SensorData, matches: &[PanelMatch], known: bool) -> RgbImage {
    let (w, h) = panel_size(config, matches.len());
    let mut img = RgbImage::from_pixel(w, h, BACKGROUND);
    let verdict = if known { "KNOWN" } else { "UNKNOWN" };
    fill(&mut img, 0, 0, w, LINE + PAD, if known { KNOWN } else { UNKNOWN });
    draw_text(&mut img, PAD, PAD / 2 + 2, &format!("{}  {verdict}", config.name()), TEXT, w - PAD);
    let top = LINE + 2 * PAD;
    column(&mut img, PAD, top, ["QUERY", ""], config.query, query);
    for (i, m) in matches.iter().enumerate() {
        let x = PAD + (i as u32 + 1) * (TILE + PAD);
        let head = format!("#{} D={:.3}", i + 1, m.distance);
        column(&mut img, x, top, [&head, m.object_id], config.retrieval, m.samples);
    }
    img
}

/// Two text lines, then a tile per modality of `side`.
fn column(img: &mut RgbImage, x: u32, y: u32, text: [&str; 2], side: Side, s: &SensorData) {
    draw_text(img, x, y, text[0], TEXT, x + TILE);
    draw_text(img, x, y + LINE, text[1], TEXT, x + TILE);
    let mut y = y + 2 * LINE;
    for m in side.modalities() {
        match (m, s) {
            (Modality::Vision, SensorData { vision: Some(f), .. }) | (Modality::Touch, SensorData { touch: Some(f), .. }) => thumbnail(img, x, y, f),
            (Modality::Audio, SensorData { audio: Some(a), .. }) => waveform(img, x, y, &a.samples),
            _ => fill(img, x, y, TILE, tile_h(m), EMPTY_TILE),
        }
        y += tile_h(m) + PAD;
    }
}

fn fill(img: &mut RgbImage, x: u32, y: u32, w: u32, h: u32, c: Rgb<u8>) {
    for yy in y..(y + h).min(img.height()) {
        for xx in x..(x + w).min(img.width()) {
            img.put_pixel(xx, yy, c);
        }
    }
}

/// `f` scaled to fit a TILE x TILE square, centred in it.
fn thumbnail(img: &mut RgbImage, x: u32, y: u32, f: &RgbImage) {
    fill(img, x, y, TILE, TILE, EMPTY_TILE);
    let scale = TILE as f32 / f.width().max(f.height()).max(1) as f32;
    let (tw, th) = (((f.width() as f32 * scale) as u32).clamp(1, TILE), ((f.height() as f32 * scale) as u32).clamp(1, TILE));
    let t = imageops::resize(f, tw, th, imageops::FilterType::Triangle);
    imageops::overlay(img, &t, i64::from(x + (TILE - tw) / 2), i64::from(y + (TILE - th) / 2));
}

/// The min..max envelope of `samples` in TILE columns, scaled to the clip's
/// peak (a quiet tap is as readable as a loud one).
fn waveform(img: &mut RgbImage, x: u32, y: u32, samples: &[f32]) {
    fill(img, x, y, TILE, AUDIO_H, EMPTY_TILE);
    if samples.is_empty() {
        return;
    }
    let peak = samples.iter().filter(|v| v.is_finite()).fold(0.0f32, |p, v| p.max(v.abs()));
    let gain = if peak > 0.0 { 1.0 / peak } else { 1.0 };
    let per = samples.len().div_ceil(TILE as usize);
    let row = |v: f32| y + ((1.0 - (v * gain).clamp(-1.0, 1.0)) * 0.5 * (AUDIO_H - 1) as f32).round() as u32;
    for (i, chunk) in samples.chunks(per).enumerate() {
        let (lo, hi) = chunk.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
        if !(lo.is_finite() && hi.is_finite()) {
            continue;
        }
        for yy in row(hi)..=row(lo) {
            img.put_pixel(x + i as u32, yy, WAVE);
        }
    }
}

/// Draws `text` (upper-cased; unknown characters as `?`) from (x, y),
/// clipped at column `max_x`.
fn draw_text(img: &mut RgbImage, x: u32, y: u32, text: &str, c: Rgb<u8>, max_x: u32) {
    let mut cx = x;
    for ch in text.chars() {
        if cx + 5 > max_x.min(img.width()) {
            break;
        }
        for (dy, bits) in glyph(ch).iter().enumerate() {
            for dx in 0..5 {
                if bits & (0b10000 >> dx) != 0 && y + (dy as u32) < img.height() {
                    img.put_pixel(cx + dx, y + dy as u32, c);
                }
            }
        }
        cx += ADVANCE;
    }
}

/// The 5x7 glyph of `c`: seven rows, the left pixel in bit 4.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        ' ' => [0; 7],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '#' => [0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::audio::AudioSamples;

    fn sample(v: u8) -> SensorData {
        let audio = AudioSamples { sample_rate_hz: 16_000, samples: (0..16_000).map(|i| (i as f32 * 0.05).sin() * 0.5).collect() };
        SensorData { vision: Some(RgbImage::from_pixel(64, 48, Rgb([v, 0, 0]))), touch: Some(RgbImage::from_pixel(32, 32, Rgb([0, v, 0]))), audio: Some(audio), touch_more: Vec::new() }
    }

    fn config() -> Configuration {
        "touch->vision+audio".parse().unwrap()
    }

    #[test]
    fn the_panel_has_a_column_per_match_and_the_tallest_side() {
        let s = sample(200);
        for k in [0, 1, 5] {
            let ids: Vec<String> = (0..k).map(|i| format!("obj_{i}")).collect();
            let ms: Vec<PanelMatch> = ids.iter().map(|id| PanelMatch { object_id: id, distance: 0.5, samples: &s }).collect();
            let img = render(&config(), &s, &ms, true);
            assert_eq!(img.dimensions(), panel_size(&config(), k));
            assert_eq!(img.width(), PAD + (k as u32 + 1) * (TILE + PAD), "k = {k}");
        }
        // the retrieval side (vision + audio) is taller than the query side (touch)
        let (_, h) = panel_size(&config(), 3);
        assert_eq!(h, PAD + LINE + PAD + 2 * LINE + (TILE + PAD) + (AUDIO_H + PAD) + PAD);
    }

    #[test]
    fn text_and_the_verdict_change_pixels() {
        let s = sample(200);
        let one = |id: &str, d: f32, known: bool| render(&config(), &s, &[PanelMatch { object_id: id, distance: d, samples: &s }], known);
        let base = one("steel_pan", 0.25, true);
        assert_eq!(base, one("steel_pan", 0.25, true), "deterministic");
        assert_ne!(base, one("glass_bottle", 0.25, true), "object id");
        assert_ne!(base, one("steel_pan", 0.75, true), "distance");
        let unknown = one("steel_pan", 0.25, false);
        assert_ne!(base.get_pixel(1, 1), unknown.get_pixel(1, 1), "the banner's colour is the verdict");
        // the waveform strip and the thumbnails are drawn: not all background
        let x0 = PAD + TILE + PAD;
        let y_audio = LINE + 2 * PAD + 2 * LINE + TILE + PAD;
        assert!((0..TILE).any(|dx| (0..AUDIO_H).any(|dy| *base.get_pixel(x0 + dx, y_audio + dy) == WAVE)), "no waveform");
        let Rgb([r, g, _]) = *base.get_pixel(x0 + TILE / 2, LINE + 2 * PAD + 2 * LINE + TILE / 2);
        assert!(r > 190 && g < 10, "vision thumbnail: {r} {g}");
    }

    #[test]
    fn missing_samples_and_odd_audio_render_blank_tiles_without_panicking() {
        let empty = SensorData::default();
        let nan = SensorData { audio: Some(AudioSamples { sample_rate_hz: 1, samples: vec![f32::NAN, 5.0, -7.0] }), ..Default::default() };
        let img = render(&config(), &empty, &[PanelMatch { object_id: "", distance: f32::NAN, samples: &nan }], false);
        assert_eq!(img.dimensions(), panel_size(&config(), 1));
        let tall = SensorData { vision: Some(RgbImage::new(1, 1000)), ..Default::default() };
        render(&config(), &tall, &[PanelMatch { object_id: &"x".repeat(300), distance: 1e30, samples: &tall }], true);
    }
}
