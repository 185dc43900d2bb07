use vat_cmr::dataset::{catalogue, RenderOptions, Split};
use vat_cmr::ros::{core_engine::CoreEngine, Engine, QueryConfig};
use vat_cmr::ros::simulate::generator_sample;
fn main() {
    let models = std::path::Path::new("onnx/models");
    let bundles = vat_cmr::bundle::BundleSet::load(models).unwrap();
    let path = "/tmp/scratch_g.db";
    if !std::path::Path::new(path).exists() {
        vat_cmr::gallery::build::synthetic(&vat_cmr::gallery::build::SyntheticSpec { per_object: 2, ..Default::default() }, &bundles, std::path::Path::new(path), &|_, _| {}).unwrap();
    }
    let e = CoreEngine::open(models, path).unwrap();
    let cat = catalogue();
    for cfg in ["audio->vision+touch", "vision->touch+audio", "touch->vision+audio"] {
        let c = QueryConfig::parse(cfg).unwrap();
        let mut right = 0; let mut n = 0;
        let mut wrong = Vec::new();
        for o in &cat { for i in 0..5 {
            let q = generator_sample(o, 2026, Split::Test, i, &RenderOptions::default());
            let r = e.retrieve(&q, &c, 1, false).unwrap();
            n += 1; if r.matches[0].object_id == o.id { right += 1 } else { wrong.push(format!("{}#{}->{}", o.id, i, r.matches[0].object_id)) }
        }}
        println!("{cfg}: top1 {right}/{n}; wrong {:?}", &wrong[..wrong.len().min(12)]);
    }
}
