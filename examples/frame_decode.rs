//! Times the camera-frame decode of the node's vision path per frame size:
//! the old full decode + resize to 64x64 against the direct decode at 64x64
//! (raw rgb8 and JPEG quality 90), medians of 30 runs.
//!
//!   cargo run --release --example frame_decode

use std::time::Instant;

use vat_cmr::live::sample;
use vat_cmr::wire::{CompressedImage, Image};

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..30)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(|a, b| a.total_cmp(b));
    t[t.len() / 2]
}

fn main() {
    for (w, h) in [(640u32, 480u32), (1280, 720), (1920, 1080), (3840, 2160)] {
        let mut x = 1u32;
        let img = image::RgbImage::from_fn(w, h, |i, j| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            image::Rgb([(i * 255 / w) as u8, (j * 255 / h) as u8, (x >> 26) as u8 + 100])
        });
        let raw = sample::image_to_msg(&img, Default::default());
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90).encode_image(&img).unwrap();
        let c = CompressedImage { format: "jpeg".into(), data: jpeg, ..Default::default() };
        let full = |m: &Image| sample::resize(&sample::image_from_msg(m).unwrap(), 64, 64);
        let old_raw = median_ms(|| drop(full(&raw)));
        let new_raw = median_ms(|| drop(sample::image_from_msg_at(&raw, 64, 64).unwrap()));
        let old_jpeg = median_ms(|| drop(sample::resize(&sample::image_from_compressed(&c).unwrap(), 64, 64)));
        let new_jpeg = median_ms(|| drop(sample::image_from_compressed_at(&c, 64, 64).unwrap()));
        println!(
            "{w}x{h}: rgb8 full decode + resize {old_raw:.2} ms, direct {new_raw:.2} ms | jpeg ({} KB) full {old_jpeg:.2} ms, scaled {new_jpeg:.2} ms",
            c.data.len() / 1000
        );
    }
}
