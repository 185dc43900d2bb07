//! Puts a dataset on disk in the reference implementation's layout:
//! `DIR/{vision,touch,audio}/{train,val,test}/{object_id}/{index}.png|wav`,
//! `DIR/manifest.json` and `DIR/samples.csv`.
//!
//! Everything is written into a hidden staging directory beside `DIR` and
//! moved into place only when complete, so a failed run leaves no
//! half-written dataset behind.

use super::catalogue::{Catalogue, CatalogueError};
use crate::codec::{encode_png, encode_wav, CodecError};
use super::conditions::{SampleConditions, CONDITIONS_VERSION};
use super::procedural::ObjectSpec;
use super::{render_sample, Object, RenderOptions, Split, GENERATOR_VERSION};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("the dataset would have zero samples: give --train, --val or --test a positive count")]
    Empty,
    #[error("--{split} {count} is not divisible by the {objects} objects (samples are split evenly over objects)")]
    Uneven { split: &'static str, count: usize, objects: usize },
    #[error(transparent)]
    Catalogue(#[from] CatalogueError),
    #[error("{name} must be within {min}..={max}, got {got}")]
    OutOfRange { name: &'static str, got: f64, min: f64, max: f64 },
    #[error("{} is not empty; pass --force to overwrite the dataset in it", .0.display())]
    NotEmpty(PathBuf),
    #[error("{} exists and is not a directory", .0.display())]
    NotADirectory(PathBuf),
    #[error("cannot write {}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Encode(#[from] CodecError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io { path: path.to_path_buf(), source }
}

/// What to generate. `Default` is the paper's protocol: 34,500 samples over
/// the paper's 20 objects, split 25,500 / 4,500 / 4,500, nominal conditions.
#[derive(Clone, Debug)]
pub struct GenerateOptions {
    pub seed: u64,
    pub train: usize,
    pub val: usize,
    pub test: usize,
    pub catalogue: Catalogue,
    pub objects: usize,
    pub render: RenderOptions,
    pub force: bool,
    /// The named world the catalogue and conditions come from (`dataset::world`), recorded in the manifest.
    pub world: Option<&'static str>,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self { seed: 0, train: 25_500, val: 4_500, test: 4_500, catalogue: Catalogue::Paper, objects: 20, render: RenderOptions::default(), force: false, world: None }
    }
}

impl GenerateOptions {
    pub fn count(&self, split: Split) -> usize {
        match split {
            Split::Train => self.train,
            Split::Val => self.val,
            Split::Test => self.test,
        }
    }

    /// Checks the arguments without touching the file system.
    pub fn validate(&self) -> Result<(), DatasetError> {
        self.catalogue.check(self.objects)?;
        if self.train + self.val + self.test == 0 {
            return Err(DatasetError::Empty);
        }
        for split in Split::ALL {
            let count = self.count(split);
            if count % self.objects != 0 {
                return Err(DatasetError::Uneven { split: split.name(), count, objects: self.objects });
            }
        }
        let r = &self.render;
        let check = |name, got: f64, min: f64, max: f64| {
            if got.is_finite() && (min..=max).contains(&got) {
                Ok(())
            } else {
                Err(DatasetError::OutOfRange { name, got, min, max })
            }
        };
        check("--image-size", r.image_size as f64, 16.0, 1024.0)?;
        check("--sample-rate", r.sample_rate_hz as f64, 8000.0, 192_000.0)?;
        check("--duration", r.duration_s as f64, 0.05, 10.0)?;
        Ok(())
    }
}

#[derive(Debug, Clone)]
pub struct GenerateSummary {
    pub out: PathBuf,
    pub samples: usize,
    pub manifest_sha256: String,
}

/// One sample to render: (split, object, index within that object and split).
#[derive(Clone, Copy)]
struct Key {
    split: Split,
    object: usize,
    index: u64,
}

/// Generates the dataset into `out`. `progress` is called once per finished sample.
pub fn generate(opts: &GenerateOptions, out: &Path, progress: &(dyn Fn() + Sync)) -> Result<GenerateSummary, DatasetError> {
    opts.validate()?;
    check_target(out, opts.force)?;
    let objects = opts.catalogue.objects(opts.objects)?;
    let staging = staging_dir(out);
    if staging.exists() {
        std::fs::remove_dir_all(&staging).map_err(io_err(&staging))?;
    }
    let result = write_all(opts, &objects, &staging, progress).and_then(|summary| {
        move_into_place(&staging, out, opts.force)?;
        Ok(GenerateSummary { out: out.to_path_buf(), ..summary })
    });
    if result.is_err() && staging.exists() {
        // Best effort: a failure to clean up is reported with the original error by the caller.
        let _ = std::fs::remove_dir_all(&staging);
    }
    result
}

fn staging_dir(out: &Path) -> PathBuf {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "dataset".into());
    out.with_file_name(format!(".{name}.partial"))
}

fn check_target(out: &Path, force: bool) -> Result<(), DatasetError> {
    match std::fs::read_dir(out) {
        Ok(mut entries) => {
            if entries.next().is_some() && !force {
                return Err(DatasetError::NotEmpty(out.to_path_buf()));
            }
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(_) if out.exists() => Err(DatasetError::NotADirectory(out.to_path_buf())),
        Err(e) => Err(DatasetError::Io { path: out.to_path_buf(), source: e }),
    }
}

/// The dataset's own top-level entries: the only things `--force` replaces.
const OWNED: [&str; 5] = ["vision", "touch", "audio", "manifest.json", "samples.csv"];

fn move_into_place(staging: &Path, out: &Path, force: bool) -> Result<(), DatasetError> {
    std::fs::create_dir_all(out).map_err(io_err(out))?;
    for name in OWNED {
        let target = out.join(name);
        if force && target.exists() {
            let removed = if target.is_dir() { std::fs::remove_dir_all(&target) } else { std::fs::remove_file(&target) };
            removed.map_err(io_err(&target))?;
        }
        let from = staging.join(name);
        std::fs::rename(&from, &target).map_err(io_err(&target))?;
    }
    std::fs::remove_dir(staging).map_err(io_err(staging))
}

/// Samples rendered between two appends to `samples.csv`: memory stays flat
/// whatever the dataset's size.
const CHUNK: usize = 2048;

fn write_all(opts: &GenerateOptions, objects: &[Object], root: &Path, progress: &(dyn Fn() + Sync)) -> Result<GenerateSummary, DatasetError> {
    let mut keys = Vec::new();
    for split in Split::ALL {
        let per_object = (opts.count(split) / opts.objects) as u64;
        for (object, o) in objects.iter().enumerate() {
            if per_object == 0 {
                continue;
            }
            for modality in ["vision", "touch", "audio"] {
                let dir = root.join(modality).join(split.name()).join(&o.id);
                std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
            }
            keys.extend((0..per_object).map(|index| Key { split, object, index }));
        }
    }
    let with_conditions = !opts.render.conditions.is_nominal();
    let csv_path = root.join("samples.csv");
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path).map_err(io_err(&csv_path))?);
    let header = if with_conditions { format!("{CSV_HEADER},{}", SampleConditions::CSV_COLUMNS) } else { CSV_HEADER.to_string() };
    writeln!(csv, "{header}").map_err(io_err(&csv_path))?;
    for chunk in keys.chunks(CHUNK) {
        let rows: Vec<String> = chunk
            .par_iter()
            .map(|key| {
                let row = write_sample(opts, &objects[key.object], *key, root, with_conditions);
                progress();
                row
            })
            .collect::<Result<_, _>>()?;
        for row in &rows {
            writeln!(csv, "{row}").map_err(io_err(&csv_path))?;
        }
    }
    csv.into_inner().map_err(|e| DatasetError::Io { path: csv_path.clone(), source: e.into_error() })?.sync_all().map_err(io_err(&csv_path))?;
    let manifest = serde_json::to_vec_pretty(&Manifest::new(opts, objects)).expect("manifest serialises");
    write_file(&root.join("manifest.json"), &manifest)?;
    Ok(GenerateSummary { out: root.to_path_buf(), samples: keys.len(), manifest_sha256: crate::hash::sha256_hex(&manifest) })
}

pub const CSV_HEADER: &str = "split,object,label,index,camera_x,camera_y,camera_z,light_x,light_y,light_z,\
audio_x,audio_y,audio_z,force_x,force_y,force_z,touch_x,touch_y,touch_z,gel_theta,gel_phi,gel_d";

fn write_sample(opts: &GenerateOptions, object: &Object, key: Key, root: &Path, with_conditions: bool) -> Result<String, DatasetError> {
    let sample = render_sample(object, opts.seed, key.split, key.index, &opts.render);
    let rel = |modality: &str, ext: &str| root.join(modality).join(key.split.name()).join(&object.id).join(format!("{}.{ext}", key.index));
    write_file(&rel("vision", "png"), &encode_png(&sample.vision, &rel("vision", "png"))?)?;
    write_file(&rel("touch", "png"), &encode_png(&sample.touch, &rel("touch", "png"))?)?;
    write_file(&rel("audio", "wav"), &encode_wav(&sample.audio, opts.render.sample_rate_hz))?;
    let mut row = format!("{},{},{},{}", key.split.name(), object.id, object.label, key.index);
    let (audio_point, force) = sample.params.audio_arrays();
    let (touch_point, gel) = sample.params.touch_arrays();
    for v in sample.params.vision_array().iter().chain(&audio_point).chain(&force).chain(&touch_point).chain(&gel) {
        write!(row, ",{v:.6}").expect("string write");
    }
    if with_conditions {
        write!(row, ",{}", sample.conditions.csv_fields()).expect("string write");
    }
    Ok(row)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let mut f = std::fs::File::create(path).map_err(io_err(path))?;
    f.write_all(bytes).map_err(io_err(path))
}



#[derive(Serialize)]
struct Manifest<'a> {
    generator: &'static str,
    generator_version: &'static str,
    seed: u64,
    image_size: u32,
    sample_rate_hz: u32,
    duration_s: f32,
    audio_format: &'static str,
    splits: SplitCounts,
    layout: &'static str,
    parameter_units: serde_json::Value,
    variation: super::Variation,
    objects: Vec<ManifestObject<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    catalogue: Option<ManifestCatalogue>,
    #[serde(skip_serializing_if = "Option::is_none")]
    conditions: Option<ManifestConditions<'a>>,
    /// The named world (`--world`); absent when the flags were given one by one.
    #[serde(skip_serializing_if = "Option::is_none")]
    world: Option<&'static str>,
}

#[derive(Serialize)]
struct ManifestCatalogue {
    kind: &'static str,
    version: &'static str,
    object_seed: u64,
    /// The material coupling (`procedural::material_look`); absent at 0 (catalogue 1.0.0).
    #[serde(skip_serializing_if = "Option::is_none")]
    coupling: Option<f32>,
    /// The sibling share; absent at catalogue 1.0.0's one half.
    #[serde(skip_serializing_if = "Option::is_none")]
    siblings: Option<f32>,
    /// Graded looks (`procedural::Rules::graded`); absent when off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    graded: bool,
    /// Graded dimensions (`procedural::Rules::graded_size`); absent when off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    graded_size: bool,
    /// How many objects are drawn independently and how many copy an earlier one, by what they vary.
    groups: BTreeMap<&'static str, usize>,
}

#[derive(Serialize)]
struct ManifestConditions<'a> {
    version: &'static str,
    knobs: &'a super::Conditions,
    csv_columns: &'static str,
}

#[derive(Serialize)]
struct SplitCounts {
    train: usize,
    val: usize,
    test: usize,
}

#[derive(Serialize)]
struct ManifestObject<'a> {
    id: &'a str,
    label: usize,
    shape: &'static str,
    family: super::shape::Family,
    material: super::material::Material,
    size_m: f32,
    thickness_m: f32,
    colour_linear_rgb: [f32; 3],
    physical: super::material::Physical,
    /// Every drawn parameter of a procedural object.
    #[serde(skip_serializing_if = "Option::is_none")]
    procedural: Option<&'a ObjectSpec>,
}

impl<'a> Manifest<'a> {
    fn new(opts: &'a GenerateOptions, objects: &'a [Object]) -> Self {
        Self {
            generator: "vat-cmr",
            generator_version: GENERATOR_VERSION,
            seed: opts.seed,
            image_size: opts.render.image_size,
            sample_rate_hz: opts.render.sample_rate_hz,
            duration_s: opts.render.duration_s,
            audio_format: "wav pcm s16 mono",
            splits: SplitCounts { train: opts.train, val: opts.val, test: opts.test },
            layout: "{vision,touch,audio}/{split}/{object_id}/{index}.{png,wav}",
            parameter_units: serde_json::json!({
                "camera_*, light_*": "m, object frame (y up), camera looks at the origin",
                "audio_*": "m, contact point on the surface",
                "force_*": "N",
                "touch_*": "m, contact point on the surface",
                "gel_theta": "deg, gel tilt from the surface normal",
                "gel_phi": "deg, azimuth of the tilt",
                "gel_d": "mm, pressing depth"
            }),
            variation: opts.render.variation.clone(),
            objects: objects
                .iter()
                .map(|o| ManifestObject {
                    id: &o.id,
                    label: o.label,
                    shape: o.shape_name,
                    family: o.shape.family,
                    material: o.material,
                    size_m: o.size_m(),
                    thickness_m: o.shape.thickness,
                    colour_linear_rgb: o.colour,
                    physical: o.physical,
                    procedural: o.spec.as_ref(),
                })
                .collect(),
            catalogue: match opts.catalogue {
                Catalogue::Paper => None,
                Catalogue::Procedural { object_seed, rules } => Some(ManifestCatalogue {
                    kind: "procedural",
                    version: rules.version(),
                    object_seed,
                    coupling: (rules.coupling_pct > 0).then(|| rules.coupling_pct as f32 / 100.0),
                    siblings: (rules.sibling_pct != 50).then(|| rules.sibling_pct as f32 / 100.0),
                    graded: rules.graded,
                    graded_size: rules.graded_size,
                    groups: super::procedural::group_counts(objects.iter().map(|o| o.spec.as_ref().and_then(|s| s.sibling))).into_iter().collect(),
                }),
            },
            conditions: (!opts.render.conditions.is_nominal()).then(|| ManifestConditions {
                version: CONDITIONS_VERSION,
                knobs: &opts.render.conditions,
                csv_columns: SampleConditions::CSV_COLUMNS,
            }),
            world: opts.world,
        }
    }
}
