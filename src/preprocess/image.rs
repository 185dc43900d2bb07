//! Images: ROS raw encodings with a row stride, or JPEG/PNG bytes, to RGB8;
//! then resized (bilinear, whole image) and normalised to an NCHW tensor.

use std::str::FromStr;

use image::{imageops::FilterType, RgbImage};

use super::PreprocessError;
use crate::bundle::ImageSpec;

/// Raw pixel layouts a ROS `sensor_msgs/Image` carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelEncoding {
    Rgb8,
    Bgr8,
    Rgba8,
    Bgra8,
    Mono8,
}

impl PixelEncoding {
    pub fn channels(self) -> usize {
        match self {
            PixelEncoding::Rgb8 | PixelEncoding::Bgr8 => 3,
            PixelEncoding::Rgba8 | PixelEncoding::Bgra8 => 4,
            PixelEncoding::Mono8 => 1,
        }
    }
}

impl FromStr for PixelEncoding {
    type Err = PreprocessError;
    /// `passthrough` is taken as bgr8, which is what GelSight drivers send.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "rgb8" => Ok(PixelEncoding::Rgb8),
            "bgr8" | "passthrough" => Ok(PixelEncoding::Bgr8),
            "rgba8" => Ok(PixelEncoding::Rgba8),
            "bgra8" => Ok(PixelEncoding::Bgra8),
            "mono8" => Ok(PixelEncoding::Mono8),
            _ => Err(PreprocessError::UnknownEncoding(s.to_string())),
        }
    }
}

/// A raw image as `sensor_msgs/Image` carries it.
#[derive(Debug, Clone, Copy)]
pub struct RawImage<'a> {
    pub width: u32,
    pub height: u32,
    /// Bytes per row (>= width x channels).
    pub step: usize,
    pub encoding: PixelEncoding,
    pub data: &'a [u8],
}

/// Converts a raw image to RGB8, honouring the row stride.
pub fn decode_raw(raw: &RawImage) -> Result<RgbImage, PreprocessError> {
    let (w, h) = (raw.width, raw.height);
    if w == 0 || h == 0 {
        return Err(PreprocessError::ZeroSize { width: w, height: h });
    }
    let ch = raw.encoding.channels();
    let min = (w as usize).checked_mul(ch).ok_or(PreprocessError::ZeroSize { width: w, height: h })?;
    if raw.step < min {
        return Err(PreprocessError::StepTooSmall { step: raw.step, min });
    }
    let expected = raw.step.checked_mul(h as usize).unwrap_or(usize::MAX);
    if raw.data.len() != expected {
        return Err(PreprocessError::DataLength { expected, got: raw.data.len(), step: raw.step, height: h });
    }
    let mut out = Vec::with_capacity(w as usize * h as usize * 3);
    for row in raw.data.chunks_exact(raw.step) {
        let px = &row[..min];
        match raw.encoding {
            PixelEncoding::Rgb8 => out.extend_from_slice(px),
            PixelEncoding::Bgr8 => px.chunks_exact(3).for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
            PixelEncoding::Rgba8 => px.chunks_exact(4).for_each(|p| out.extend_from_slice(&p[..3])),
            PixelEncoding::Bgra8 => px.chunks_exact(4).for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
            PixelEncoding::Mono8 => px.iter().for_each(|&g| out.extend_from_slice(&[g, g, g])),
        }
    }
    Ok(RgbImage::from_raw(w, h, out).expect("buffer length is w*h*3 by construction"))
}

/// Decodes JPEG or PNG bytes (format taken from the bytes, so a ROS
/// `CompressedImage.format` such as "bgr8; jpeg compressed bgr8" needs no
/// parsing) to RGB8.
pub fn decode_compressed(data: &[u8]) -> Result<RgbImage, PreprocessError> {
    if data.is_empty() {
        return Err(PreprocessError::Decode("no bytes".into()));
    }
    let format = image::guess_format(data).map_err(|e| PreprocessError::Decode(e.to_string()))?;
    if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
        return Err(PreprocessError::Decode(format!("{format:?} is not JPEG or PNG")));
    }
    let img = image::load_from_memory_with_format(data, format).map_err(|e| PreprocessError::Decode(e.to_string()))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(PreprocessError::ZeroSize { width: img.width(), height: img.height() });
    }
    Ok(img.to_rgb8())
}

/// Resizes (bilinear over the whole image, no crop) and normalises to a
/// flat NCHW f32 tensor `[1, 3, H, W]`: `(pixel / 255 - mean[c]) / std[c]`.
pub fn to_tensor(img: &RgbImage, spec: &ImageSpec) -> Vec<f32> {
    let (w, h) = (spec.width as u32, spec.height as u32);
    let resized;
    let img = if img.dimensions() == (w, h) {
        img
    } else {
        resized = image::imageops::resize(img, w, h, FilterType::Triangle);
        &resized
    };
    let plane = spec.width * spec.height;
    let mut out = vec![0f32; 3 * plane];
    for (i, p) in img.pixels().enumerate() {
        for c in 0..3 {
            out[c * plane + i] = (p.0[c] as f32 / 255.0 - spec.mean[c]) / spec.std[c];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(h: usize, w: usize) -> ImageSpec {
        ImageSpec { height: h, width: w, mean: [0.5, 0.25, 0.0], std: [0.5, 0.25, 1.0] }
    }

    #[test]
    fn every_encoding_gives_the_same_rgb_with_padded_rows() {
        let (w, h) = (3u32, 2u32);
        let rgb: Vec<[u8; 3]> = (0..6).map(|i| [10 * i as u8, 100 + i as u8, 200 + i as u8]).collect();
        let pad = 5;
        let build = |enc: PixelEncoding, f: &dyn Fn([u8; 3]) -> Vec<u8>| {
            let step = w as usize * enc.channels() + pad;
            let mut data = Vec::new();
            for y in 0..h as usize {
                for x in 0..w as usize {
                    data.extend(f(rgb[y * w as usize + x]));
                }
                data.extend(std::iter::repeat(0xEE).take(pad));
            }
            (step, data)
        };
        let want: Vec<u8> = rgb.iter().flatten().copied().collect();
        let cases: Vec<(PixelEncoding, Box<dyn Fn([u8; 3]) -> Vec<u8>>)> = vec![
            (PixelEncoding::Rgb8, Box::new(|p: [u8; 3]| p.to_vec())),
            (PixelEncoding::Bgr8, Box::new(|p: [u8; 3]| vec![p[2], p[1], p[0]])),
            (PixelEncoding::Rgba8, Box::new(|p: [u8; 3]| vec![p[0], p[1], p[2], 9])),
            (PixelEncoding::Bgra8, Box::new(|p: [u8; 3]| vec![p[2], p[1], p[0], 9])),
        ];
        for (enc, f) in cases {
            let (step, data) = build(enc, &*f);
            let img = decode_raw(&RawImage { width: w, height: h, step, encoding: enc, data: &data }).unwrap();
            assert_eq!(img.as_raw(), &want, "{enc:?}");
        }
        let mono = [1u8, 2, 3, 0, 4, 5, 6, 0];
        let img = decode_raw(&RawImage { width: 3, height: 2, step: 4, encoding: PixelEncoding::Mono8, data: &mono }).unwrap();
        assert_eq!(img.get_pixel(2, 1).0, [6, 6, 6]);
        assert_eq!("passthrough".parse::<PixelEncoding>().unwrap(), PixelEncoding::Bgr8);
    }

    #[test]
    fn bad_raw_images_are_typed_errors() {
        let data = [0u8; 12];
        let raw = |w, h, step, data: &'static [u8]| RawImage { width: w, height: h, step, encoding: PixelEncoding::Rgb8, data };
        let d: &'static [u8] = Box::leak(Box::new(data));
        assert!(matches!(decode_raw(&raw(0, 2, 6, d)), Err(PreprocessError::ZeroSize { .. })));
        assert!(matches!(decode_raw(&raw(2, 0, 6, d)), Err(PreprocessError::ZeroSize { .. })));
        assert!(matches!(decode_raw(&raw(2, 2, 5, d)), Err(PreprocessError::StepTooSmall { step: 5, min: 6 })));
        assert!(matches!(decode_raw(&raw(2, 3, 6, d)), Err(PreprocessError::DataLength { expected: 18, got: 12, .. })));
        assert!(matches!(decode_raw(&raw(u32::MAX, u32::MAX, usize::MAX, d)), Err(_)));
        assert!(matches!("yuv422".parse::<PixelEncoding>(), Err(PreprocessError::UnknownEncoding(_))));
        assert!(matches!(decode_compressed(b"not an image"), Err(PreprocessError::Decode(_))));
        assert!(matches!(decode_compressed(&[]), Err(PreprocessError::Decode(_))));
        // a PNG signature followed by garbage
        let mut bad_png = b"\x89PNG\r\n\x1a\n".to_vec();
        bad_png.extend_from_slice(&[0u8; 20]);
        assert!(matches!(decode_compressed(&bad_png), Err(PreprocessError::Decode(_))));
    }

    #[test]
    fn png_and_jpeg_decode_to_the_pixels() {
        let img = RgbImage::from_fn(16, 8, |x, y| image::Rgb([(x * 16) as u8, (y * 32) as u8, 128]));
        for fmt in [image::ImageFormat::Png, image::ImageFormat::Jpeg] {
            let mut bytes = std::io::Cursor::new(Vec::new());
            img.write_to(&mut bytes, fmt).unwrap();
            let back = decode_compressed(bytes.get_ref()).unwrap();
            assert_eq!(back.dimensions(), (16, 8));
            let max_err = back.as_raw().iter().zip(img.as_raw()).map(|(a, b)| (*a as i32 - *b as i32).abs()).max().unwrap();
            let tol = if fmt == image::ImageFormat::Png { 0 } else { 40 };
            assert!(max_err <= tol, "{fmt:?}: {max_err}");
        }
    }

    #[test]
    fn tensor_is_nchw_and_normalised() {
        let img = RgbImage::from_fn(4, 2, |x, y| image::Rgb([255, (x + 4 * y) as u8 * 10, 51]));
        let t = to_tensor(&img, &spec(2, 4));
        assert_eq!(t.len(), 3 * 8);
        assert!(t[..8].iter().all(|&v| (v - 1.0).abs() < 1e-6)); // (1 - .5)/.5
        let g = (50.0 / 255.0 - 0.25) / 0.25; // pixel (1,1): x+4y = 5
        assert!((t[8 + 5] - g).abs() < 1e-6);
        assert!((t[16] - 0.2).abs() < 1e-6);
    }

    #[test]
    fn resizing_keeps_a_uniform_image_uniform_and_scales_the_whole_image() {
        let img = RgbImage::from_fn(100, 60, |x, _| image::Rgb([if x < 50 { 0 } else { 255 }, 128, 128]));
        let t = to_tensor(&img, &ImageSpec { height: 8, width: 8, mean: [0.0; 3], std: [1.0; 3] });
        // left half dark, right half bright: no crop
        assert!(t[0] < 0.05 && t[7] > 0.95);
        assert!(t[64..128].iter().all(|&v| (v - 128.0 / 255.0).abs() < 1e-6));
    }
}
