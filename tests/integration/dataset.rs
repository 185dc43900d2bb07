//! The dataset generator: layout, determinism, recorded parameters, physics of
//! each modality, and its refusal of impossible arguments.

use std::collections::BTreeMap;
use std::path::Path;
use vat_cmr::dataset::{self, audio::spectrum, material::Material, procedural, rng::Rng, shape::build, Catalogue, Conditions, GenerateOptions, Object, RenderOptions, SampleParams, Split};

fn small(seed: u64) -> GenerateOptions {
    GenerateOptions {
        seed,
        train: 40,
        val: 20,
        test: 20,
        render: RenderOptions { image_size: 32, duration_s: 0.1, ..Default::default() },
        ..Default::default()
    }
}

fn tree(root: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.insert(path.strip_prefix(root).unwrap().to_string_lossy().into_owned(), std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

fn generate_with_threads(opts: &GenerateOptions, out: &Path, threads: usize) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| dataset::generate(opts, out, &|| {})).unwrap();
}

#[test]
fn same_arguments_give_identical_bytes_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    generate_with_threads(&small(7), &dir.path().join("a"), 1);
    generate_with_threads(&small(7), &dir.path().join("b"), 2);
    let (a, b) = (tree(&dir.path().join("a")), tree(&dir.path().join("b")));
    assert_eq!(a.len(), b.len());
    for (name, bytes) in &a {
        assert!(b.get(name) == Some(bytes), "{name} differs between runs");
    }
    // A different seed changes the samples.
    generate_with_threads(&small(8), &dir.path().join("c"), 2);
    let c = tree(&dir.path().join("c"));
    assert_ne!(a["vision/train/steel_pan/0.png"], c["vision/train/steel_pan/0.png"]);
    assert_ne!(a["samples.csv"], c["samples.csv"]);
}

#[test]
fn layout_counts_and_recorded_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let opts = small(1);
    dataset::generate(&opts, &out, &|| {}).unwrap();
    let objects = dataset::catalogue();
    for (split, per_object) in [("train", 2), ("val", 1), ("test", 1)] {
        for o in &objects {
            for (modality, ext) in [("vision", "png"), ("touch", "png"), ("audio", "wav")] {
                let d = out.join(modality).join(split).join(&o.id);
                let mut names: Vec<String> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
                names.sort();
                let expected: Vec<String> = (0..per_object).map(|i| format!("{i}.{ext}")).collect();
                assert_eq!(names, expected, "{}", d.display());
            }
        }
    }
    let img = image::open(out.join("touch/val/glass_cup/0.png")).unwrap();
    assert_eq!((img.width(), img.height()), (32, 32));
    let wav = hound::WavReader::open(out.join("audio/test/wood_box/0.wav")).unwrap();
    assert_eq!((wav.spec().sample_rate, wav.spec().channels, wav.spec().bits_per_sample), (44_100, 1, 16));
    assert_eq!(wav.len(), 4410);

    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["seed"], 1);
    assert_eq!(manifest["splits"]["train"], 40);
    assert_eq!(manifest["objects"].as_array().unwrap().len(), 20);
    assert_eq!(manifest["objects"][16]["material"], "steel");
    assert_eq!(manifest["objects"][16]["physical"]["density_kg_m3"], 7850.0);

    let csv = std::fs::read_to_string(out.join("samples.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 22);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 80);
    let v = opts.render.variation;
    for row in &rows {
        let f = |name: &str| row[col(name)].parse::<f32>().unwrap();
        let object = objects.iter().find(|o| o.id == row[col("object")]).unwrap();
        assert_eq!(row[col("label")].parse::<usize>().unwrap(), object.label);
        let cam = nalgebra::Vector3::new(f("camera_x"), f("camera_y"), f("camera_z")).norm() / object.shape.bound_radius;
        assert!(cam > v.camera_distance.0 - 1e-3 && cam < v.camera_distance.1 + 1e-3, "camera distance {cam}");
        let force = nalgebra::Vector3::new(f("force_x"), f("force_y"), f("force_z")).norm();
        assert!(force >= v.force_n.0 - 1e-3 && force <= v.force_n.1 + 1e-3, "force {force}");
        assert!((0.0..=15.0).contains(&f("gel_theta")));
        assert!((0.0..360.0).contains(&f("gel_phi")));
        assert!((0.5..=2.0).contains(&f("gel_d")));
        for p in ["audio", "touch"] {
            let point = nalgebra::Vector3::new(f(&format!("{p}_x")), f(&format!("{p}_y")), f(&format!("{p}_z")));
            assert!(object.shape.distance(&point).abs() < 1e-4, "{p} point lies on the surface of {}", object.id);
        }
    }
}

/// A cup of one geometry in any material, for like-for-like physics checks.
fn cup_of(material: Material) -> Object {
    Object::keyed("test_cup", 0, "cup", material, build::vessel(0.04, 0.042, 0.1, 0.003, false), [0.5; 3])
}

fn strike(object: &Object) -> Vec<f32> {
    let mut params = SampleParams::draw(object, &Default::default(), &mut Rng::new(11));
    params.force = params.force.normalize() * 8.0;
    dataset::audio::render(object, &params, 44_100, 1.0, &mut Rng::new(5))
}

#[test]
fn steel_rings_higher_and_longer_than_plastic_of_the_same_shape() {
    let (steel, plastic) = (strike(&cup_of(Material::Steel)), strike(&cup_of(Material::Plastic)));
    let (fs, fp) = (spectrum::dominant_frequency(&steel, 44_100), spectrum::dominant_frequency(&plastic, 44_100));
    assert!(fs > 2.0 * fp, "steel dominant partial {fs} Hz vs plastic {fp} Hz");
    let (ts, tp) = (spectrum::decay_time(&steel, 44_100), spectrum::decay_time(&plastic, 44_100));
    assert!(ts > 2.0 * tp, "steel rings {ts} s vs plastic {tp} s");
}

#[test]
fn wood_impacts_decay_faster_than_glass() {
    let (wood, glass) = (strike(&cup_of(Material::Wood)), strike(&cup_of(Material::Glass)));
    let (tw, tg) = (spectrum::decay_time(&wood, 44_100), spectrum::decay_time(&glass, 44_100));
    assert!(tw < 0.5 * tg, "wood decays in {tw} s, glass in {tg} s");
}

/// Presses each object three times at 0.5, 1.2 and 2 mm: on a flat face the
/// whole pad is in contact at any depth; elsewhere the contact patch must grow
/// with depth. Returns how many presses had a partial patch.
fn assert_contact_area_grows_with_depth(objects: &[Object]) -> usize {
    let mut unsaturated = 0;
    for object in objects {
        for seed in 0..3 {
            let mut params = SampleParams::draw(object, &Default::default(), &mut Rng::new(seed));
            let mut area = |depth_mm: f32| {
                params.gel_depth_mm = depth_mm;
                dataset::touch::indentation(object, &params, 64).iter().filter(|&&d| d > 1e-6).count()
            };
            let (shallow, mid, deep) = (area(0.5), area(1.2), area(2.0));
            assert!(shallow <= mid && mid <= deep, "{}: contact area {shallow} / {mid} / {deep} px", object.id);
            if shallow < 64 * 64 {
                unsaturated += 1;
                assert!(deep > shallow, "{}: contact area {shallow} px at 0.5 mm, {deep} px at 2 mm", object.id);
            }
        }
    }
    unsaturated
}

#[test]
fn deeper_gel_press_gives_a_larger_contact_area() {
    let unsaturated = assert_contact_area_grows_with_depth(&dataset::catalogue());
    assert!(unsaturated >= 20, "only {unsaturated} presses had a partial contact patch");
}

/// Fraction of pixels whose colour differs by more than sensor noise can explain.
fn changed_fraction(a: &image::RgbImage, b: &image::RgbImage) -> f32 {
    let changed = a.pixels().zip(b.pixels()).filter(|(p, q)| p.0.iter().zip(q.0).any(|(x, y)| (*x as i32 - y as i32).abs() > 12)).count();
    changed as f32 / (a.width() * a.height()) as f32
}

#[test]
fn camera_pose_changes_the_image_and_noise_alone_does_not() {
    let objects = dataset::catalogue();
    let mug = &objects[0];
    let params = SampleParams::draw(mug, &Default::default(), &mut Rng::new(4));
    let mut moved = params;
    moved.camera = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), 1.2) * params.camera;
    let a = dataset::vision::render(mug, &params, 64, &mut Rng::new(1));
    let a_noise = dataset::vision::render(mug, &params, 64, &mut Rng::new(2));
    let b = dataset::vision::render(mug, &moved, 64, &mut Rng::new(1));
    let (pose, noise) = (changed_fraction(&a, &b), changed_fraction(&a, &a_noise));
    assert!(noise < 0.002, "sensor noise alone changes {noise} of the pixels");
    assert!(pose > 0.05, "a new camera pose changes only {pose} of the pixels");
}

#[test]
fn objects_of_the_same_material_differ_in_vision_and_touch() {
    let objects = dataset::catalogue();
    let opts = RenderOptions { image_size: 64, ..Default::default() };
    let (mug, bowl) = (&objects[0], &objects[1]);
    assert_eq!(mug.material, bowl.material);
    let params = SampleParams::draw(mug, &opts.variation, &mut Rng::new(9));
    // Same viewpoint and light for both objects.
    let mut bowl_params = SampleParams::draw(bowl, &opts.variation, &mut Rng::new(9));
    bowl_params.camera = params.camera;
    bowl_params.light = params.light;
    let v = changed_fraction(&dataset::vision::render(mug, &params, 64, &mut Rng::new(1)), &dataset::vision::render(bowl, &bowl_params, 64, &mut Rng::new(1)));
    assert!(v > 0.05, "mug and bowl differ in only {v} of the pixels");
    // Touch: averaged over many presses, their tactile statistics differ.
    let mean_touch = |o: &Object| -> f32 {
        (0..12u64)
            .map(|i| dataset::render_sample(o, 3, Split::Train, i, &opts).touch)
            .map(|t| t.as_raw().iter().map(|&x| (x as f32 - 140.0).abs()).sum::<f32>() / t.as_raw().len() as f32)
            .sum::<f32>()
            / 12.0
    };
    let (tm, tb) = (mean_touch(mug), mean_touch(bowl));
    assert!((tm - tb).abs() > 0.5, "mean tactile contrast {tm} vs {tb}");
}

fn cli(args: &[&str]) -> std::process::Output {
    crate::util::vat_cmr().args(args).output().unwrap()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn impossible_arguments_are_refused_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--train", "0", "--val", "0", "--test", "0"], "zero samples"),
        (&["--train", "30"], "not divisible by the 20 objects"),
        (&["--objects", "0"], "--objects must be between 1 and 20"),
        (&["--image-size", "4"], "--image-size must be within"),
        (&["--duration", "0"], "--duration must be within"),
    ];
    for (extra, message) in cases {
        let mut args = vec!["dataset", "generate", "--out", o];
        args.extend_from_slice(extra);
        let result = cli(&args);
        assert!(!result.status.success());
        assert!(stderr(&result).contains(message), "{extra:?}: {}", stderr(&result));
        assert!(!out.exists(), "nothing is written for {extra:?}");
    }
}

#[test]
fn unwritable_or_occupied_targets_are_refused_and_force_overwrites() {
    let dir = tempfile::tempdir().unwrap();
    let tiny = ["--train", "20", "--val", "0", "--test", "0", "--image-size", "16", "--duration", "0.05"];
    // A path below a regular file cannot be created.
    let file = dir.path().join("file");
    std::fs::write(&file, b"x").unwrap();
    let bad = file.join("d");
    let mut args = vec!["dataset", "generate", "--out", bad.to_str().unwrap()];
    args.extend_from_slice(&tiny);
    let result = cli(&args);
    assert!(!result.status.success());
    assert!(stderr(&result).contains("cannot write"), "{}", stderr(&result));

    // A non-empty directory is refused without --force and left untouched.
    let occupied = dir.path().join("occupied");
    std::fs::create_dir(&occupied).unwrap();
    std::fs::write(occupied.join("notes.txt"), b"keep me").unwrap();
    let mut args = vec!["dataset", "generate", "--out", occupied.to_str().unwrap()];
    args.extend_from_slice(&tiny);
    let result = cli(&args);
    assert!(stderr(&result).contains("is not empty; pass --force"), "{}", stderr(&result));
    assert_eq!(std::fs::read_dir(&occupied).unwrap().count(), 1);

    // With --force the dataset is written beside the user's file, twice.
    args.push("--force");
    for _ in 0..2 {
        let result = cli(&args);
        assert!(result.status.success(), "{}", stderr(&result));
    }
    assert_eq!(std::fs::read(occupied.join("notes.txt")).unwrap(), b"keep me");
    assert!(occupied.join("manifest.json").exists());
    assert_eq!(std::fs::read_dir(occupied.join("vision/train")).unwrap().count(), 20);
    // No staging directory is left behind.
    assert!(std::fs::read_dir(dir.path()).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".partial")));
}

#[test]
fn preview_sheet_has_one_row_per_object() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d");
    let opts = GenerateOptions { train: 20, val: 0, test: 0, render: RenderOptions { image_size: 32, duration_s: 0.1, ..Default::default() }, ..Default::default() };
    dataset::generate(&opts, &data, &|| {}).unwrap();
    let sheet_path = dir.path().join("sheet.png");
    let result = cli(&["dataset", "preview", "--data", data.to_str().unwrap(), "--out", sheet_path.to_str().unwrap()]);
    assert!(result.status.success(), "{}", stderr(&result));
    let sheet = image::open(&sheet_path).unwrap().to_rgb8();
    // 20 rows of 128 px cells plus padding and a header.
    assert!(sheet.height() > 20 * 128 && sheet.height() < 20 * 150, "height {}", sheet.height());
    let missing = cli(&["dataset", "preview", "--data", dir.path().join("nope").to_str().unwrap(), "--out", sheet_path.to_str().unwrap()]);
    assert!(!missing.status.success() && stderr(&missing).contains("manifest.json"));
}

/// sha256 over the sorted (path, sha256 of the bytes) of a dataset directory.
fn tree_digest(root: &Path) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for (name, bytes) in tree(root) {
        h.update(format!("{name}\0{}\n", vat_cmr::hash::hex(&Sha256::digest(&bytes))));
    }
    vat_cmr::hash::hex(&h.finalize())
}

fn procedural(object_seed: u64, objects: usize, per_object: (usize, usize, usize)) -> GenerateOptions {
    GenerateOptions {
        seed: 5,
        train: objects * per_object.0,
        val: objects * per_object.1,
        test: objects * per_object.2,
        catalogue: Catalogue::procedural(object_seed),
        objects,
        render: RenderOptions { image_size: 32, duration_s: 0.1, ..Default::default() },
        ..Default::default()
    }
}

/// Guards the paper catalogue against any change of output: these digests of
/// every file (images, sounds, samples.csv, manifest.json) were taken from
/// generator 1.1.0 before the procedural catalogue and conditions existed.
#[test]
fn paper_catalogue_output_is_byte_identical_to_generator_1_1_0() {
    let dir = tempfile::tempdir().unwrap();
    let small_run = dir.path().join("small");
    dataset::generate(&small(7), &small_run, &|| {}).unwrap();
    let full_size = dir.path().join("full");
    dataset::generate(&GenerateOptions { seed: 3, train: 20, val: 0, test: 20, ..Default::default() }, &full_size, &|| {}).unwrap();
    assert_eq!(tree_digest(&small_run), GOLDEN_SMALL, "32 px / 0.1 s paper dataset changed");
    assert_eq!(tree_digest(&full_size), GOLDEN_FULL, "128 px / 1 s paper dataset changed");
}

/// `tree_digest` of `small(7)` and of seed 3 / 20 train + 20 test at the
/// defaults, both written by generator 1.1.0 (`vat-cmr dataset generate`).
const GOLDEN_SMALL: &str = "4bd128509bc3c48b502082afae3fede83d05b8c46882261bda173e599ad108c5";
const GOLDEN_FULL: &str = "5d26fdfb2e12812bbb6f4810428d8d110e931d5f53b7e9d6282a1a15c9f52153";

#[test]
fn procedural_datasets_are_deterministic_per_seed_pair_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let mut opts = procedural(4, 12, (2, 1, 1));
    opts.render.conditions = Conditions::preset("robot").unwrap();
    generate_with_threads(&opts, &dir.path().join("a"), 1);
    generate_with_threads(&opts, &dir.path().join("b"), 2);
    let (a, b) = (tree(&dir.path().join("a")), tree(&dir.path().join("b")));
    assert_eq!(a, b, "thread count changed the output");
    // Another sample seed keeps the objects and changes the samples.
    let mut reseeded = opts.clone();
    reseeded.seed = 6;
    generate_with_threads(&reseeded, &dir.path().join("c"), 2);
    let c = tree(&dir.path().join("c"));
    let objects = |t: &BTreeMap<String, Vec<u8>>| serde_json::from_slice::<serde_json::Value>(&t["manifest.json"]).unwrap()["objects"].clone();
    assert_eq!(objects(&a), objects(&c));
    assert_ne!(a["samples.csv"], c["samples.csv"]);
    // Another object seed gives other objects.
    generate_with_threads(&procedural(5, 12, (2, 1, 1)), &dir.path().join("d"), 2);
    let d = tree(&dir.path().join("d"));
    let ids = |t: &BTreeMap<String, Vec<u8>>| objects(t).as_array().unwrap().iter().map(|o| o["id"].as_str().unwrap().to_string()).collect::<Vec<_>>();
    assert!(ids(&a).iter().all(|id| !ids(&d).contains(id)));
}

#[test]
fn object_i_is_byte_identical_in_a_catalogue_of_10_and_of_50() {
    let dir = tempfile::tempdir().unwrap();
    dataset::generate(&procedural(0, 10, (1, 1, 0)), &dir.path().join("ten"), &|| {}).unwrap();
    dataset::generate(&procedural(0, 50, (1, 1, 0)), &dir.path().join("fifty"), &|| {}).unwrap();
    let (ten, fifty) = (tree(&dir.path().join("ten")), tree(&dir.path().join("fifty")));
    let mut compared = 0;
    for (name, bytes) in &ten {
        if name.ends_with(".png") || name.ends_with(".wav") {
            assert_eq!(fifty.get(name), Some(bytes), "{name}");
            compared += 1;
        }
    }
    assert_eq!(compared, 10 * 2 * 3);
    let objects = |t: &BTreeMap<String, Vec<u8>>| serde_json::from_slice::<serde_json::Value>(&t["manifest.json"]).unwrap()["objects"].clone();
    assert_eq!(objects(&ten).as_array().unwrap()[..], objects(&fifty).as_array().unwrap()[..10]);
    // The manifest records every drawn parameter.
    let first = &objects(&fifty)[0]["procedural"];
    for key in ["kind", "dimensions", "material", "physical", "colour_linear_rgb", "finish", "relief"] {
        assert!(!first[key].is_null(), "{key} missing from {first}");
    }
    let csv = String::from_utf8(fifty["samples.csv"].clone()).unwrap();
    let sixth = ten.keys().find(|k| k.starts_with("vision/train/s0_0005")).unwrap().split('/').nth(2).unwrap().to_string();
    assert!(csv.lines().any(|l| l.starts_with(&format!("train,{sixth},5,0,"))), "labels are catalogue positions");
}

/// A procedural object of one drawn geometry in another material.
fn procedural_in(material: Material, index: usize) -> Object {
    let mut spec = procedural::spec(0, index);
    spec.material = material;
    spec.physical = material.physical();
    spec.finish = dataset::surface::Finish::Matte;
    procedural::from_spec(spec)
}

#[test]
fn procedural_objects_keep_the_physics_of_materials_contact_and_size() {
    // Material frequency order: steel rings higher and longer than plastic of the same shape.
    let vessels: Vec<usize> = (0..60).filter(|&i| matches!(procedural::spec(0, i).kind, procedural::Kind::Cup | procedural::Kind::Mug | procedural::Kind::Pot)).take(3).collect();
    assert_eq!(vessels.len(), 3);
    for &i in &vessels {
        let (steel, plastic) = (strike(&procedural_in(Material::Steel, i)), strike(&procedural_in(Material::Plastic, i)));
        let (fs, fp) = (spectrum::dominant_frequency(&steel, 44_100), spectrum::dominant_frequency(&plastic, 44_100));
        assert!(fs > 2.0 * fp, "object {i}: steel {fs} Hz vs plastic {fp} Hz");
        assert!(spectrum::decay_time(&steel, 44_100) > 2.0 * spectrum::decay_time(&plastic, 44_100), "object {i}");
    }
    // Contact area grows with pressing depth.
    let drawn: Vec<Object> = (0..20).map(|i| procedural::object(0, i)).collect();
    let unsaturated = assert_contact_area_grows_with_depth(&drawn);
    assert!(unsaturated >= 20, "only {unsaturated} presses had a partial contact patch");
    // Size against pitch: of a pair differing only in size, the larger rings lower, by about the square of the scale.
    let mut pairs = 0;
    for i in 0..200 {
        let s = procedural::spec(0, i);
        let Some(sib) = s.sibling.filter(|sib| sib.varies == procedural::Varies::Size) else { continue };
        let (small_or_large, original) = (procedural::from_spec(s.clone()), procedural::object(0, sib.of));
        let scale = s.dimensions.radius_m / procedural::spec(0, sib.of).dimensions.radius_m;
        // The same mode of both (the lowest they share: a larger object's
        // lowest modes may fall below the audible floor).
        let (ma, mb) = (dataset::audio::modes(&small_or_large, 22_050.0), dataset::audio::modes(&original, 22_050.0));
        let (a, b) = ma.iter().find_map(|a| mb.iter().find(|b| b.order == a.order).map(|b| (a, b))).expect("a shared mode");
        let ratio = a.frequency_hz / b.frequency_hz;
        assert!((ratio * scale * scale - 1.0).abs() < 0.05, "scale {scale}: frequency ratio {ratio}");
        pairs += 1;
    }
    assert!(pairs >= 5, "{pairs} size pairs");
}

#[test]
fn confusable_groups_are_confused_by_one_modality_and_separated_by_another() {
    let options = RenderOptions { image_size: 64, sample_rate_hz: 22_050, duration_s: 0.5, ..Default::default() };
    let table = dataset::probe::probe(0, 80, 10, &options);
    println!("{}", table.markdown());
    // Chance is 0.5: the modality that must not tell a pair apart stays near it,
    // the one that must is well above it.
    let (confused, separated) = (0.65, 0.75);
    let [v, t, a] = table.row("colour").unwrap();
    assert!(v > separated && t < confused && a < confused, "colour pairs: vision {v}, touch {t}, audio {a}");
    for group in ["material", "size", "wall"] {
        let [v, _, a] = table.row(group).unwrap();
        assert!(a > separated && v < confused, "{group} pairs: vision {v}, audio {a}");
    }
    let [v, t, a] = table.row("independent objects").unwrap();
    assert!(v > 0.85 && t > separated && a > 0.85, "independent objects: {v} {t} {a}");
}

#[test]
fn a_share_of_robot_conditions_renders_each_sample_as_the_robot_or_the_worlds_nominal_catalogue_does() {
    // `--conditions robot --condition share=0.5` in a world with its own viewpoints: every sample
    // is byte for byte the robot catalogue's or the world's nominal catalogue's, and both occur
    let object = procedural::object(1, 3);
    let with = |preset: &str, extra: &[&str]| {
        let mut c = Conditions::preset(preset).unwrap();
        for k in ["camera.elevation_deg=20:40", "touch.contact_elevation_deg=20"].iter().chain(extra) {
            c.set(k).unwrap();
        }
        RenderOptions { image_size: 32, duration_s: 0.1, conditions: c, ..Default::default() }
    };
    let (nominal, robot, mixed) = (with("nominal", &[]), with("robot", &[]), with("robot", &["share=0.5"]));
    let (mut as_robot, mut as_nominal) = (0, 0);
    for i in 0..16 {
        let [n, r, m] = [&nominal, &robot, &mixed].map(|o| dataset::render_sample(&object, 0, Split::Train, i, o));
        let same = |a: &dataset::Sample, b: &dataset::Sample| a.vision == b.vision && a.touch == b.touch && a.audio == b.audio;
        assert!(!same(&n, &r), "sample {i}: robot conditions changed nothing");
        if same(&m, &r) {
            as_robot += 1;
        } else {
            assert!(same(&m, &n), "sample {i} is neither the robot's nor the nominal world's");
            as_nominal += 1;
        }
    }
    assert!(as_robot > 2 && as_nominal > 2, "{as_robot} robot, {as_nominal} nominal of 16");
}

#[test]
fn conditions_degrade_each_sensor_and_keep_the_sample_parameters() {
    let object = procedural::object(1, 3);
    let nominal = RenderOptions { image_size: 64, ..Default::default() };
    let harsh = RenderOptions { image_size: 64, conditions: Conditions::preset("harsh").unwrap(), ..Default::default() };
    let (mut vision, mut touch, mut audio) = (0.0, 0.0, 0.0);
    for i in 0..6 {
        let (a, b) = (dataset::render_sample(&object, 0, Split::Test, i, &nominal), dataset::render_sample(&object, 0, Split::Test, i, &harsh));
        assert_eq!((a.params.light, a.params.touch_point, a.params.force), (b.params.light, b.params.touch_point, b.params.force));
        vision += changed_fraction(&a.vision, &b.vision);
        touch += changed_fraction(&a.touch, &b.touch);
        audio += a.audio.iter().zip(&b.audio).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.audio.len() as f32;
    }
    assert!(vision / 6.0 > 0.2 && touch / 6.0 > 0.05 && audio / 6.0 > 1e-3, "vision {vision} touch {touch} audio {audio}");
    // Background noise lands at the SNR asked for, against the strike's power
    // over the 20 ms from its peak (the noise is the only difference).
    let mut noisy = Conditions::default();
    noisy.set("audio.snr_db=10").unwrap();
    for object in [&dataset::catalogue()[8], &dataset::catalogue()[16], &object] {
        let clip = |c: &Conditions| dataset::render_sample(object, 0, Split::Train, 0, &RenderOptions { conditions: c.clone(), ..Default::default() }).audio;
        let (clean, with_noise) = (clip(&Conditions::default()), clip(&noisy));
        let peak = clean.iter().enumerate().fold((0, 0.0f32), |b, (i, x)| if x.abs() > b.1 { (i, x.abs()) } else { b }).0;
        let power = |x: &[f32]| x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / x.len() as f64;
        let noise: Vec<f32> = with_noise.iter().zip(&clean).map(|(a, b)| a - b).collect();
        let snr = 10.0 * (power(&clean[peak..peak + 882]) / power(&noise)).log10();
        assert!((snr - 10.0).abs() < 1.5, "{}: SNR {snr:.1} dB for 10 dB asked", object.id);
    }
    // A left-out modality is blank and named in samples.csv.
    let mut missing = Conditions::default();
    missing.set("missing.touch=1").unwrap();
    let s = dataset::render_sample(&object, 0, Split::Train, 0, &RenderOptions { image_size: 32, duration_s: 0.1, conditions: missing.clone(), ..Default::default() });
    assert!(s.touch.as_raw().iter().all(|&x| x == 0) && s.vision.as_raw().iter().any(|&x| x > 0));
    let dir = tempfile::tempdir().unwrap();
    let mut opts = procedural(1, 4, (1, 0, 0));
    opts.render.conditions = missing;
    dataset::generate(&opts, &dir.path().join("m"), &|| {}).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("m/samples.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"missing"));
    assert!(csv.lines().skip(1).all(|l| l.ends_with(",touch") && l.split(',').count() == header.len()));
    let manifest: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("m/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["conditions"]["knobs"]["missing"]["touch"], 1.0);
    assert_eq!(manifest["conditions"]["knobs"]["preset"], "custom");
}

#[test]
fn bad_catalogue_and_condition_arguments_are_refused_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--catalogue", "procedural", "--objects", "0"], "--objects must be between 1 and 10000 for the procedural catalogue, got 0"),
        (&["--catalogue", "procedural", "--objects", "99999999"], "--objects must be between 1 and 10000"),
        (&["--catalogue", "ycb"], "unknown catalogue `ycb`"),
        (&["--object-seed", "3"], "--object-seed only applies to --catalogue procedural"),
        (&["--conditions", "foggy"], "unknown condition preset `foggy`: expected nominal, robot or harsh"),
        (&["--condition", "camera.zoom=2"], "unknown condition knob `camera.zoom`"),
        (&["--condition", "audio.snr_db=9:3"], "condition audio.snr_db=9:3"),
        (&["--catalogue", "procedural", "--objects", "7"], "not divisible by the 7 objects"),
    ];
    for (extra, message) in cases {
        let mut args = vec!["dataset", "generate", "--out", o];
        args.extend_from_slice(extra);
        let result = cli(&args);
        assert!(!result.status.success(), "{extra:?}");
        assert!(stderr(&result).contains(message), "{extra:?}: {}", stderr(&result));
        assert!(!out.exists(), "nothing is written for {extra:?}");
    }
}

#[test]
fn preview_shows_any_catalogue_from_a_position_or_an_id() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d");
    dataset::generate(&procedural(2, 30, (1, 0, 0)), &data, &|| {}).unwrap();
    let sheet_path = dir.path().join("sheet.png");
    let run = |extra: &[&str]| {
        let mut args = vec!["dataset", "preview", "--data", data.to_str().unwrap(), "--out", sheet_path.to_str().unwrap()];
        args.extend_from_slice(extra);
        cli(&args)
    };
    let rows = |extra: &[&str]| {
        let result = run(extra);
        assert!(result.status.success(), "{extra:?}: {}", stderr(&result));
        (image::open(&sheet_path).unwrap().height() - 24 - 6) / 134
    };
    assert_eq!(rows(&[]), 20);
    assert_eq!(rows(&["--objects", "5", "--objects-from", "27"]), 3);
    let id = procedural::object(2, 10).id;
    assert_eq!(rows(&["--objects", "4", "--objects-from", &id]), 4);
    for (extra, message) in [(&["--objects-from", "30"][..], "cannot show 20 from position 30"), (&["--objects-from", "nope"][..], "no object `nope`")] {
        let result = run(extra);
        assert!(!result.status.success() && stderr(&result).contains(message), "{extra:?}: {}", stderr(&result));
    }
}

#[test]
fn procedural_objects_with_equal_parameters_are_indistinguishable() {
    let spec = procedural::spec(0, 5);
    let mut twin = spec.clone();
    twin.index = 77;
    let (a, b) = (procedural::from_spec(spec), procedural::from_spec(twin));
    assert_ne!(a.id, b.id);
    let opts = RenderOptions { image_size: 48, duration_s: 0.3, ..Default::default() };
    let params = SampleParams::draw(&a, &opts.variation, &mut Rng::new(3));
    let (sa, sb) = (dataset::render_with(&a, &params, &opts, &mut Rng::new(4)), dataset::render_with(&b, &params, &opts, &mut Rng::new(4)));
    assert!(sa.vision == sb.vision && sa.touch == sb.touch && sa.audio == sb.audio, "identity leaked from the id or index");
    // The paper catalogue's objects are keyed by id (generator 1.1.0): the same
    // geometry under another id feels and sounds different.
    let mug = &dataset::catalogue()[0];
    let renamed = Object::keyed("another_mug", 0, mug.shape_name, mug.material, mug.shape.clone(), mug.colour);
    let params = SampleParams::draw(mug, &opts.variation, &mut Rng::new(3));
    let (sa, sb) = (dataset::render_with(mug, &params, &opts, &mut Rng::new(4)), dataset::render_with(&renamed, &params, &opts, &mut Rng::new(4)));
    assert!(sa.touch != sb.touch && sa.audio != sb.audio);
}
