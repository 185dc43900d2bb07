//! Bag decoding throughput: a 4 s simulated recording (30 Hz 640x480 rgb8
//! camera, 30 Hz 128x128 tactile, 16 kHz S16LE audio in 50 ms packets) written
//! as an MCAP bag (zstd and uncompressed chunks), then read and decoded.
//! Real-time factor = 4 s / reported time.
//!   cargo bench --bench bag_read

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use vat_cmr::bag::{Bag, BagWriter, WriteOptions};
use vat_cmr::wire::{AudioDataStamped, AudioData, Header, Image, Time};

const SECONDS: u64 = 4;

fn image(width: u32, height: u32, t_ns: u64, seed: u8) -> Image {
    let data = (0..width * height * 3).map(|i| (i as u8).wrapping_mul(seed).wrapping_add(t_ns as u8)).collect();
    Image {
        header: Header { stamp: Time::from_nanos(t_ns as i64), frame_id: "cam".into() },
        height,
        width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: width * 3,
        data,
    }
}

/// Writes the recording; returns its message count.
fn write_recording(dir: &Path, options: WriteOptions) -> u64 {
    let mut writer = BagWriter::create(dir, options).unwrap();
    let mut count = 0;
    let frame_ns = 1_000_000_000 / 30;
    for i in 0..SECONDS * 30 {
        let t = i * frame_ns;
        writer.write("/camera/image_raw", t, &image(640, 480, t, 3)).unwrap();
        writer.write("/tactile/image_raw", t + 1, &image(128, 128, t, 5)).unwrap();
        count += 2;
    }
    for i in 0..SECONDS * 20 {
        let t = i * 50_000_000;
        let pcm: Vec<u8> = (0..800i32).flat_map(|s| ((s * 37 % 2000 - 1000) as i16).to_le_bytes()).collect();
        let msg = AudioDataStamped {
            header: Header { stamp: Time::from_nanos(t as i64), frame_id: "mic".into() },
            audio: AudioData { data: pcm },
        };
        writer.write("/audio_stamped", t + 2, &msg).unwrap();
        count += 1;
    }
    writer.finish().unwrap();
    count
}

fn bench(c: &mut Criterion) {
    let tmp = tempfile::tempdir().unwrap();
    let mut group = c.benchmark_group("bag_read");
    group.sample_size(10);
    for (name, options) in [
        ("mcap_zstd", WriteOptions::default()),
        ("mcap_plain", WriteOptions::default().with_compression(None)),
    ] {
        let dir = tmp.path().join(name);
        let count = write_recording(&dir, options);
        group.throughput(Throughput::Elements(count));
        group.bench_function(format!("{name}_{SECONDS}s_decode"), |b| {
            b.iter(|| {
                let bag = Bag::open(&dir).unwrap();
                let decoded = bag.sensor_messages().try_fold(0u64, |n, m| m.map(|_| n + 1)).unwrap();
                assert_eq!(decoded, count);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
