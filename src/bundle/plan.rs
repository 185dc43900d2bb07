//! One ONNX file as a tract plan: concrete input facts, optimised and made
//! runnable once at load, then only run. Every error names the file.

use std::path::{Path, PathBuf};

use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;

use super::BundleError;

/// The optimised model, ready to run (tract 0.23: shared, `Arc`).
type Compiled = Arc<TypedSimplePlan>;

/// A loaded model with fixed f32 input shapes and one `[1, dim]` output.
pub struct Plan {
    file: PathBuf,
    runnable: Compiled,
    input_shapes: Vec<Vec<usize>>,
    output_dim: usize,
}

impl std::fmt::Debug for Plan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plan").field("file", &self.file).field("inputs", &self.input_shapes).finish()
    }
}

impl Plan {
    /// Loads `file`, whose inputs are named `inputs` (in the order `run`
    /// takes them; a single input may have any name), and checks that the
    /// output is `[1, output_dim]`.
    pub fn load(file: &Path, inputs: &[(&str, Vec<usize>)], output_dim: usize) -> Result<Plan, BundleError> {
        let model_err = |e: TractError| BundleError::Model { file: file.to_path_buf(), reason: format!("{e:#}") };
        if !file.is_file() {
            return Err(BundleError::Missing { file: file.to_path_buf() });
        }
        let mut model = tract_onnx::onnx().model_for_path(file).map_err(model_err)?;
        let outlets = model.input_outlets().map_err(model_err)?.to_vec();
        if outlets.len() != inputs.len() {
            return Err(BundleError::Inputs {
                file: file.to_path_buf(),
                reason: format!("has {} inputs, the manifest implies {}", outlets.len(), inputs.len()),
            });
        }
        // Model input index for each of our inputs, matched by name when
        // there are several.
        let mut order = Vec::with_capacity(inputs.len());
        for (name, _) in inputs {
            let ix = if inputs.len() == 1 {
                0
            } else {
                outlets.iter().position(|o| model.node(o.node).name == *name).ok_or_else(|| {
                    BundleError::Inputs { file: file.to_path_buf(), reason: format!("no input named {name:?}") }
                })?
            };
            order.push(ix);
        }
        for (ix, (name, shape)) in order.iter().zip(inputs) {
            // the file's own declared shape (where concrete) must agree
            let declared = &model.input_fact(*ix).map_err(model_err)?.shape;
            let dims: Vec<Option<usize>> = declared.dims().map(|d| d.concretize().and_then(|d| d.to_i64().ok().and_then(|v| usize::try_from(v).ok()))).collect();
            let rank_ok = if declared.is_open() { dims.len() <= shape.len() } else { dims.len() == shape.len() };
            let dims_ok = dims.iter().zip(shape).all(|(d, s)| d.is_none_or(|d| d == *s));
            if !rank_ok || !dims_ok {
                return Err(BundleError::Inputs {
                    file: file.to_path_buf(),
                    reason: format!("input {name:?} is declared {declared:?}, the manifest says {shape:?}"),
                });
            }
            model.set_input_fact(*ix, f32::fact(shape.as_slice()).into()).map_err(model_err)?;
        }
        // Keep the caller's order in the typed model's inputs.
        let new_outlets: Vec<OutletId> = order.iter().map(|&ix| outlets[ix]).collect();
        model.set_input_outlets(&new_outlets).map_err(model_err)?;
        let typed = model.into_optimized().map_err(model_err)?;
        let out = typed.output_fact(0).map_err(model_err)?;
        let dims: Option<Vec<usize>> = out.shape.as_concrete().map(|s| s.to_vec());
        if dims.as_deref() != Some(&[1, output_dim][..]) || out.datum_type != f32::datum_type() {
            return Err(BundleError::OutputShape {
                file: file.to_path_buf(),
                expected: vec![1, output_dim],
                got: format!("{:?}", out),
            });
        }
        let runnable = typed.into_runnable().map_err(model_err)?;
        Ok(Plan {
            file: file.to_path_buf(),
            runnable,
            input_shapes: inputs.iter().map(|(_, s)| s.clone()).collect(),
            output_dim,
        })
    }

    pub fn file(&self) -> &Path {
        &self.file
    }

    pub fn input_shapes(&self) -> &[Vec<usize>] {
        &self.input_shapes
    }

    /// Runs on flat f32 inputs (each with the length of its shape).
    pub fn run(&self, inputs: &[&[f32]]) -> Result<Vec<f32>, BundleError> {
        if inputs.len() != self.input_shapes.len() {
            return Err(BundleError::Inputs {
                file: self.file.clone(),
                reason: format!("given {} inputs, needs {}", inputs.len(), self.input_shapes.len()),
            });
        }
        let mut tensors: TVec<TValue> = tvec!();
        for (data, shape) in inputs.iter().zip(&self.input_shapes) {
            let t = Tensor::from_shape(shape, data).map_err(|e| BundleError::Inputs {
                file: self.file.clone(),
                reason: format!("input of {} values does not fit shape {shape:?}: {e}", data.len()),
            })?;
            tensors.push(t.into());
        }
        let run_err = |e: TractError| BundleError::Run { file: self.file.clone(), reason: format!("{e:#}") };
        let out = self.runnable.run(tensors).map_err(run_err)?;
        // tract 0.23: a tensor's storage may live elsewhere; read it as plain host memory
        let plain = out[0].try_as_plain_ram().map_err(run_err)?;
        let view = plain.as_slice::<f32>().map_err(run_err)?;
        if view.len() != self.output_dim {
            return Err(BundleError::Run {
                file: self.file.clone(),
                reason: format!("output has {} values, expected {}", view.len(), self.output_dim),
            });
        }
        Ok(view.to_vec())
    }
}
