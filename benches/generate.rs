//! Generation throughput: each renderer on its own, one whole sample (paper
//! and procedural objects, nominal and harsh conditions), and a 200-sample
//! dataset written to disk (the full 34,500-sample run is measured by
//! `scripts/bench_generate.sh`).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use vat_cmr::dataset::{self, procedural, rng::Rng, Conditions, GenerateOptions, RenderOptions, SampleParams, Split};

fn renderers(c: &mut Criterion) {
    let objects = dataset::catalogue();
    let opts = RenderOptions::default();
    let mut group = c.benchmark_group("render");
    group.sample_size(20);
    let params: Vec<SampleParams> = objects.iter().map(|o| SampleParams::draw(o, &opts.variation, &mut Rng::new(1))).collect();
    group.bench_function("vision_128px_all_objects", |b| {
        b.iter(|| for (o, p) in objects.iter().zip(&params) { black_box(dataset::vision::render(o, p, 128, &mut Rng::new(2))); })
    });
    group.bench_function("touch_128px_all_objects", |b| {
        b.iter(|| for (o, p) in objects.iter().zip(&params) { black_box(dataset::touch::render(o, p, 128, &mut Rng::new(2))); })
    });
    group.bench_function("audio_1s_44k_all_objects", |b| {
        b.iter(|| for (o, p) in objects.iter().zip(&params) { black_box(dataset::audio::render(o, p, 44_100, 1.0, &mut Rng::new(2))); })
    });
    group.bench_function("sample_all_objects", |b| {
        b.iter(|| for o in &objects { black_box(dataset::render_sample(o, 0, Split::Train, 0, &opts)); })
    });
    let drawn: Vec<dataset::Object> = (0..20).map(|i| procedural::object(0, i)).collect();
    group.bench_function("sample_20_procedural_objects", |b| {
        b.iter(|| for o in &drawn { black_box(dataset::render_sample(o, 0, Split::Train, 0, &opts)); })
    });
    let harsh = RenderOptions { conditions: Conditions::preset("harsh").expect("preset"), ..Default::default() };
    group.bench_function("sample_20_procedural_objects_harsh", |b| {
        b.iter(|| for o in &drawn { black_box(dataset::render_sample(o, 0, Split::Train, 0, &harsh)); })
    });
    group.finish();

    let mut group = c.benchmark_group("generate");
    group.sample_size(10);
    group.bench_function("dataset_200_samples_to_disk", |b| {
        b.iter(|| {
            let dir = tempfile::tempdir().expect("tempdir");
            let opts = GenerateOptions { train: 200, val: 0, test: 0, ..Default::default() };
            black_box(dataset::generate(&opts, &dir.path().join("d"), &|| {}).expect("generate"));
        })
    });
    group.finish();
}

criterion_group!(benches, renderers);
criterion_main!(benches);
