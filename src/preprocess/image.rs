//! Images: JPEG/PNG bytes to RGB8 (stored samples and `CompressedImage`s;
//! raw `sensor_msgs/Image` encodings are decoded by `live::sample`), then
//! resized (bilinear, whole image) and normalised to an NCHW tensor.

use image::{imageops::FilterType, RgbImage};

use super::resize::{resize_view, PixelView};
use super::PreprocessError;
use super::ImageSpec;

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
    if format == image::ImageFormat::Jpeg {
        check_jpeg_end(data)?;
    }
    let img = image::load_from_memory_with_format(data, format).map_err(|e| PreprocessError::Decode(e.to_string()))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(PreprocessError::ZeroSize { width: img.width(), height: img.height() });
    }
    Ok(img.to_rgb8())
}

/// A JPEG cut short (a lost fragment, a truncated file) lacks its end-of-image
/// marker; the decoders would fill the missing part with grey instead of failing.
fn check_jpeg_end(data: &[u8]) -> Result<(), PreprocessError> {
    let end = data.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    if data[..end].ends_with(&[0xFF, 0xD9]) {
        Ok(())
    } else {
        Err(PreprocessError::Decode(format!("truncated JPEG: {} bytes with no end-of-image marker (FF D9)", data.len())))
    }
}

/// Decodes JPEG or PNG bytes straight to `w x h` RGB8, what `to_tensor`
/// resizes to (the same as `decode_compressed` then that resize, up to the
/// tolerance below). A JPEG is decoded in the DCT domain at the smallest scale
/// of 1/8, 1/4, 1/2 and 1 that keeps both sides at least `w x h` (jpeg-decoder's
/// scaled IDCT: an 8x8 block becomes its 1x1, 2x2 or 4x4 average), then
/// resized; a 1920x1080 frame to 64x64 is decoded at 240x135, most of the
/// cost of a full decode (the IDCT, upsampling and colour conversion of 2 M
/// pixels) skipped. The block average is what the triangle resize over a
/// support of 17-30 pixels does anyway: against the full decode and resize it
/// differs by under 1 level on average and at most a few (4 of 255 at quality
/// 90, 640x480 to 3840x2160) in the worst pixel; the test allows mean 1, max 6
/// (`scaled_jpeg_decoding_matches_the_full_decode_and_resize`). A JPEG the
/// scaled decoder refuses is decoded in full instead; PNG is decoded in full.
pub fn decode_compressed_at(data: &[u8], w: u32, h: u32) -> Result<RgbImage, PreprocessError> {
    if data.starts_with(&[0xFF, 0xD8]) {
        check_jpeg_end(data)?;
        if let Some(img) = decode_jpeg_scaled(data, w, h) {
            return Ok(img);
        }
    }
    let full = decode_compressed(data)?;
    Ok(resize_view(&PixelView::rgb(&full), w, h).unwrap_or(full))
}

/// The scaled JPEG decode, or None where jpeg-decoder fails (or panics) on it.
fn decode_jpeg_scaled(data: &[u8], w: u32, h: u32) -> Option<RgbImage> {
    let decode = || -> Option<RgbImage> {
        let mut d = jpeg_decoder::Decoder::new(data);
        d.read_info().ok()?;
        let info = d.info()?;
        let (fw, fh) = (info.width as u32, info.height as u32);
        let scaled = |len: u32, s: u32| (len * s).div_ceil(8);
        let s = [1, 2, 4].into_iter().find(|&s| scaled(fw, s) >= w && scaled(fh, s) >= h).unwrap_or(8);
        let (sw, sh) = d.scale(scaled(fw, s).min(u16::MAX as u32) as u16, scaled(fh, s).min(u16::MAX as u32) as u16).ok()?;
        let px = d.decode().ok()?;
        let info = d.info()?;
        let (channels, order) = match info.pixel_format {
            jpeg_decoder::PixelFormat::RGB24 => (3, [0, 1, 2]),
            jpeg_decoder::PixelFormat::L8 => (1, [0, 0, 0]),
            _ => return None,
        };
        let v = PixelView { data: &px, width: sw as u32, height: sh as u32, step: sw as usize * channels, channels, order };
        resize_view(&v, w, h)
    };
    std::panic::catch_unwind(decode).ok().flatten()
}

/// Resizes (bilinear over the whole image, no crop) and normalises to a
/// flat NCHW f32 tensor `[1, 3, H, W]`: `(pixel / 255 - mean[c]) / std[c]`.
pub fn to_tensor(img: &RgbImage, spec: &ImageSpec) -> Vec<f32> {
    let (w, h) = (spec.width as u32, spec.height as u32);
    let resized;
    let img = if img.dimensions() == (w, h) {
        img
    } else {
        // The image crate's triangle resize, bit for bit, faster (`resize`).
        resized = resize_view(&PixelView::rgb(img), w, h).unwrap_or_else(|| image::imageops::resize(img, w, h, FilterType::Triangle));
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
    fn bad_compressed_images_are_typed_errors() {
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

    fn jpeg(img: &RgbImage, quality: u8) -> Vec<u8> {
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality).encode_image(img).unwrap();
        out
    }

    /// A camera-like frame: smooth shading, a few hard edges, fine noise.
    fn scene(w: u32, h: u32) -> RgbImage {
        let mut x = 99u32;
        RgbImage::from_fn(w, h, |i, j| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let n = (x >> 28) as i32 - 8;
            let (u, v) = (i as f32 / w as f32, j as f32 / h as f32);
            let disc = ((u - 0.5).powi(2) + (v - 0.5).powi(2)) < 0.06;
            let base = if disc { [200.0, 60.0 + 100.0 * v, 40.0] } else { [40.0 + 150.0 * u, 90.0, 160.0 - 100.0 * v] };
            image::Rgb(base.map(|c| (c as i32 + n).clamp(0, 255) as u8))
        })
    }

    #[test]
    fn scaled_jpeg_decoding_matches_the_full_decode_and_resize() {
        for (w, h) in [(1920, 1080), (640, 480), (3840, 2160), (100, 30)] {
            let data = jpeg(&scene(w, h), 90);
            let full = decode_compressed(&data).unwrap();
            let want = image::imageops::resize(&full, 64, 64, FilterType::Triangle);
            let got = decode_compressed_at(&data, 64, 64).unwrap();
            let d: Vec<i32> = got.as_raw().iter().zip(want.as_raw()).map(|(a, b)| (*a as i32 - *b as i32).abs()).collect();
            let mean = d.iter().sum::<i32>() as f64 / d.len() as f64;
            let max = *d.iter().max().unwrap();
            eprintln!("{w}x{h} JPEG q90 scaled vs full decode + resize to 64x64: mean |diff| {mean:.2}, max {max}");
            assert!(mean <= 1.0 && max <= 6, "{w}x{h}: mean {mean:.2} max {max}");
        }
        // PNG goes through the full decode: exactly the resize.
        let img = scene(300, 200);
        let mut png = std::io::Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png).unwrap();
        assert_eq!(decode_compressed_at(png.get_ref(), 64, 64).unwrap(), image::imageops::resize(&img, 64, 64, FilterType::Triangle));
    }

    #[test]
    fn a_truncated_or_corrupt_jpeg_is_an_error_or_an_image_never_a_panic() {
        let data = jpeg(&scene(640, 480), 90);
        for cut in [2, 20, 200, data.len() / 2, data.len() - 2] {
            let e = decode_compressed_at(&data[..cut], 64, 64).unwrap_err();
            assert!(e.to_string().contains("truncated JPEG"), "{e}");
            assert!(decode_compressed(&data[..cut]).is_err());
        }
        let mut junk = data.clone();
        junk[300..400].iter_mut().for_each(|b| *b = 0xFF);
        let _ = decode_compressed_at(&junk, 64, 64);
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
