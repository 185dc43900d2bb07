//! The dataset generator: layout, determinism, recorded parameters, physics of
//! each modality, and its refusal of impossible arguments.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use vat_cmr::dataset::{self, audio::spectrum, material::Material, rng::Rng, shape::build, GenerateOptions, Object, RenderOptions, SampleParams, Split};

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
                let d = out.join(modality).join(split).join(o.id);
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
    Object { id: "test_cup", label: 0, material, shape: build::vessel(0.04, 0.042, 0.1, 0.003, false), colour: [0.5; 3], shape_name: "cup" }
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

#[test]
fn deeper_gel_press_gives_a_larger_contact_area() {
    // On a flat face the whole pad is in contact at any depth; elsewhere the
    // contact patch must grow with depth.
    let mut unsaturated = 0;
    for object in dataset::catalogue() {
        for seed in 0..3 {
            let mut params = SampleParams::draw(&object, &Default::default(), &mut Rng::new(seed));
            let mut area = |depth_mm: f32| {
                params.gel_depth_mm = depth_mm;
                dataset::touch::indentation(&object, &params, 64).iter().filter(|&&d| d > 1e-6).count()
            };
            let (shallow, mid, deep) = (area(0.5), area(1.2), area(2.0));
            assert!(shallow <= mid && mid <= deep, "{}: contact area {shallow} / {mid} / {deep} px", object.id);
            if shallow < 64 * 64 {
                unsaturated += 1;
                assert!(deep > shallow, "{}: contact area {shallow} px at 0.5 mm, {deep} px at 2 mm", object.id);
            }
        }
    }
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
    Command::new(env!("CARGO_BIN_EXE_vat-cmr")).args(args).output().unwrap()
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
