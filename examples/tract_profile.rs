//! Per-node time of one ONNX file through tract (median of N runs):
//! `cargo run --release --example tract_profile -- FILE.onnx 1,3,64,64 [N]`
use std::time::Instant;
use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let args: Vec<String> = std::env::args().collect();
    let shape: Vec<usize> = args[2].split(',').map(|s| s.parse().unwrap()).collect();
    let n: usize = args.get(3).map_or(200, |s| s.parse().unwrap());
    let model = tract_onnx::onnx().model_for_path(&args[1])?.with_input_fact(0, f32::fact(&shape).into())?;
    let plan = model.into_optimized()?.into_runnable()?;
    let x: Tensor = Tensor::zero::<f32>(&shape)?;
    let mut state = TypedSimpleState::new(&plan)?;
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); plan.model().nodes().len()];
    let mut total = Vec::new();
    for _ in 0..n {
        let t0 = Instant::now();
        state.run_plan_with_eval(tvec!(x.clone().into()), |session, op_state, node, inputs| {
            let t = Instant::now();
            let r = tract_onnx::tract_core::plan::eval(session, op_state, node, inputs);
            times[node.id].push(t.elapsed().as_secs_f64());
            r
        })?;
        total.push(t0.elapsed().as_secs_f64());
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v.get(v.len() / 2).copied().unwrap_or(0.0)
    };
    let mut plain = Vec::new();
    for _ in 0..n {
        let t0 = Instant::now();
        plan.run(tvec!(x.clone().into()))?;
        plain.push(t0.elapsed().as_secs_f64());
    }
    let mut reuse = Vec::new();
    for _ in 0..n {
        let t0 = Instant::now();
        state.run(tvec!(x.clone().into()))?;
        reuse.push(t0.elapsed().as_secs_f64());
    }
    for (node, t) in plan.model().nodes().iter().zip(times.iter_mut()) {
        println!("{:>8.1} us  {:<40} {}", med(t) * 1e6, node.name, node.op().name());
    }
    println!("total (profiled) {:.3} ms, plan.run {:.3} ms, state reused {:.3} ms", med(&mut total) * 1e3, med(&mut plain) * 1e3, med(&mut reuse) * 1e3);
    Ok(())
}
