//! The image resize of the encoders' preprocessing, straight from a strided
//! buffer of interleaved 8-bit pixels (a raw `sensor_msgs/Image`'s data in any
//! channel order, or an `RgbImage`), with no full-size RGB copy.
//!
//! It is `image::imageops::resize(.., FilterType::Triangle)` (what the models'
//! inputs were always made with, the counterpart of PIL's bilinear resize in
//! `onnx/vatcmr/data.py`) computed the same way: the same triangle weights
//! over a support scaled by the ratio, a vertical pass into f32 then a
//! horizontal pass, each output a sum in tap order from 0.0, clamped and
//! rounded to u8. So the result is bit-identical (checked by the tests), only
//! faster: the vertical pass runs over whole rows (vectorised, AVX2 where the
//! CPU has it), the image crate's per pixel through a generic accessor.

use image::RgbImage;

/// Interleaved 8-bit pixels: `height` rows of `step` bytes, `channels` bytes
/// a pixel, red, green and blue at the byte offsets `order` within a pixel.
#[derive(Clone, Copy, Debug)]
pub struct PixelView<'a> {
    pub data: &'a [u8],
    pub width: u32,
    pub height: u32,
    pub step: usize,
    pub channels: usize,
    pub order: [usize; 3],
}

impl<'a> PixelView<'a> {
    /// An RGB8 image as a view.
    pub fn rgb(img: &'a RgbImage) -> PixelView<'a> {
        PixelView { data: img.as_raw(), width: img.width(), height: img.height(), step: img.width() as usize * 3, channels: 3, order: [0, 1, 2] }
    }

    /// Whether the buffer holds `height` rows of `width` pixels (the caller checks the message).
    fn is_valid(&self) -> bool {
        let row = self.width as usize * self.channels;
        self.width > 0
            && self.height > 0
            && self.channels > 0
            && self.order.iter().all(|&c| c < self.channels)
            && self.step >= row
            && self.step.checked_mul(self.height as usize - 1).and_then(|n| n.checked_add(row)).is_some_and(|n| n <= self.data.len())
    }

    /// The pixels as an `RgbImage` (no resize).
    fn to_rgb(self) -> RgbImage {
        let mut out = Vec::with_capacity(self.width as usize * self.height as usize * 3);
        for y in 0..self.height as usize {
            let line = &self.data[y * self.step..y * self.step + self.width as usize * self.channels];
            if self.channels == 3 && self.order == [0, 1, 2] {
                out.extend_from_slice(line);
            } else {
                line.chunks_exact(self.channels).for_each(|px| out.extend_from_slice(&[px[self.order[0]], px[self.order[1]], px[self.order[2]]]));
            }
        }
        RgbImage::from_raw(self.width, self.height, out).expect("w x h x 3 bytes by construction")
    }
}

/// The taps of one output sample: the first input index and the normalised weights.
struct Taps {
    first: usize,
    weights: Vec<f32>,
}

/// The triangle-filter taps of each of `dst` outputs from `src` inputs, as
/// `image::imageops::sample`'s `vertical_sample`/`horizontal_sample` compute them.
fn triangle_taps(src: u32, dst: u32) -> Vec<Taps> {
    let ratio = src as f32 / dst as f32;
    let sratio = if ratio < 1.0 { 1.0 } else { ratio };
    let support = sratio; // the triangle's support is 1
    (0..dst)
        .map(|o| {
            let centre = (o as f32 + 0.5) * ratio;
            let left = ((centre - support).floor() as i64).clamp(0, src as i64 - 1);
            let right = ((centre + support).ceil() as i64).clamp(left + 1, src as i64);
            let centre = centre - 0.5;
            let mut weights: Vec<f32> = (left..right)
                .map(|i| {
                    let x = (i as f32 - centre) / sratio;
                    if x.abs() < 1.0 {
                        1.0 - x.abs()
                    } else {
                        0.0
                    }
                })
                .collect();
            let sum: f32 = weights.iter().sum();
            weights.iter_mut().for_each(|w| *w /= sum);
            Taps { first: left as usize, weights }
        })
        .collect()
}

/// `acc[i] += row[i] as f32 * w`, the vertical pass's inner loop.
#[inline(always)]
fn accumulate_row(acc: &mut [f32], row: &[u8], w: f32) {
    for (a, &p) in acc.iter_mut().zip(row) {
        *a += p as f32 * w;
    }
}

/// The vertical pass: `dst_h` rows of `width x channels` f32 sums.
#[inline(always)]
fn vertical_pass(v: &PixelView, dst_h: u32) -> Vec<f32> {
    let row_len = v.width as usize * v.channels;
    let mut out = vec![0f32; dst_h as usize * row_len];
    for (acc, taps) in out.chunks_exact_mut(row_len).zip(triangle_taps(v.height, dst_h)) {
        for (i, &w) in taps.weights.iter().enumerate() {
            let y = taps.first + i;
            accumulate_row(acc, &v.data[y * v.step..y * v.step + row_len], w);
        }
    }
    out
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn vertical_pass_avx2(v: &PixelView, dst_h: u32) -> Vec<f32> {
    // The same code compiled for AVX2: no FMA, so the sums round as the portable loop's.
    vertical_pass(v, dst_h)
}

/// Resizes `v` to `w x h` RGB8 with the triangle filter (see the module header).
/// None when the view does not hold its pixels or a size is zero.
pub fn resize_view(v: &PixelView, w: u32, h: u32) -> Option<RgbImage> {
    if !v.is_valid() || w == 0 || h == 0 {
        return None;
    }
    if (v.width, v.height) == (w, h) {
        return Some(v.to_rgb());
    }
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the CPU has AVX2, checked first.
    let rows = if std::is_x86_feature_detected!("avx2") { unsafe { vertical_pass_avx2(v, h) } } else { vertical_pass(v, h) };
    #[cfg(not(target_arch = "x86_64"))]
    let rows = vertical_pass(v, h);
    let row_len = v.width as usize * v.channels;
    let taps = triangle_taps(v.width, w);
    let mut out = Vec::with_capacity(w as usize * h as usize * 3);
    for row in rows.chunks_exact(row_len) {
        for t in &taps {
            for &c in &v.order {
                let mut s = 0f32;
                for (i, &wt) in t.weights.iter().enumerate() {
                    s += row[(t.first + i) * v.channels + c] * wt;
                }
                out.push(s.clamp(0.0, 255.0).round() as u8);
            }
        }
    }
    RgbImage::from_raw(w, h, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::imageops::{resize, FilterType};

    /// A deterministic textured image (edges, gradients and noise).
    fn textured(w: u32, h: u32) -> RgbImage {
        let mut x = 7u32;
        RgbImage::from_fn(w, h, |i, j| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            let n = (x >> 24) as u8;
            image::Rgb([if (i / 7 + j / 5) % 2 == 0 { 255 } else { n / 4 }, (i * 255 / w) as u8, n])
        })
    }

    #[test]
    fn it_is_bit_identical_to_the_image_crates_triangle_resize() {
        for (sw, sh, dw, dh) in [(640, 480, 64, 64), (1920, 1080, 64, 64), (333, 97, 64, 64), (64, 64, 128, 96), (100, 60, 8, 8), (7, 3, 64, 64), (64, 64, 64, 32), (1, 1, 4, 4)] {
            let img = textured(sw, sh);
            let want = resize(&img, dw, dh, FilterType::Triangle);
            let got = resize_view(&PixelView::rgb(&img), dw, dh).unwrap();
            assert_eq!(got, want, "{sw}x{sh} -> {dw}x{dh}");
        }
    }

    #[test]
    fn other_channel_orders_and_padded_rows_give_the_rgb_result() {
        let img = textured(200, 150);
        let want = resize(&img, 64, 64, FilterType::Triangle);
        // bgra8 with 12 bytes of padding a row.
        let step = 200 * 4 + 12;
        let mut data = vec![0xEEu8; step * 150];
        for (x, y, p) in img.enumerate_pixels() {
            let o = y as usize * step + x as usize * 4;
            data[o..o + 4].copy_from_slice(&[p.0[2], p.0[1], p.0[0], 9]);
        }
        let v = PixelView { data: &data, width: 200, height: 150, step, channels: 4, order: [2, 1, 0] };
        assert_eq!(resize_view(&v, 64, 64).unwrap(), want);
        assert_eq!(v.to_rgb(), img);
    }

    #[test]
    fn a_view_that_does_not_hold_its_pixels_is_refused() {
        let data = vec![0u8; 10];
        let v = PixelView { data: &data, width: 2, height: 2, step: 6, channels: 3, order: [0, 1, 2] };
        assert!(resize_view(&v, 1, 1).is_none());
        assert!(resize_view(&PixelView { height: 1, ..v }, 1, 1).is_some());
        assert!(resize_view(&PixelView { height: 1, ..v }, 0, 1).is_none());
        assert!(resize_view(&PixelView { order: [0, 1, 3], height: 1, ..v }, 1, 1).is_none());
        assert!(resize_view(&PixelView { width: 0, ..v }, 1, 1).is_none());
    }
}
