//! Images: JPEG/PNG bytes to RGB8 (stored samples and `CompressedImage`s;
//! raw `sensor_msgs/Image` encodings are decoded by `live::sample`), then
//! resized (bilinear, whole image) and normalised to an NCHW tensor.

use image::{imageops::FilterType, RgbImage};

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
