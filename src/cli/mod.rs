//! Command-line surface: one clap subcommand per area, each in its own file.
//! Arguments are parsed and validated here; the work is done by the library.

mod bag;
mod call;
mod dataset;
mod demo;
mod eval;
mod gallery;
mod node;
mod sim;

use clap::{Parser, Subcommand};

/// How the simulated sensors sense: a conditions preset and knob overrides
/// (`docs/dataset.md`), shared by `dataset generate`, `sim`, `demo` and `bag record-sim`.
#[derive(Debug, Clone, clap::Args)]
pub struct SensingArgs {
    /// Sensing conditions: nominal (studio), robot or harsh.
    #[arg(long, default_value = "nominal")]
    pub conditions: String,
    /// Override one condition knob, KEY=VALUE or KEY=LO:HI (repeatable), e.g.
    /// `--condition audio.snr_db=10:20 --condition missing.touch=0.2`; the
    /// default models were trained on `--condition touch.contact_elevation_deg=20
    /// --condition camera.elevation_deg=20:40` (a grasp on the side, the camera in a height band).
    #[arg(long = "condition", value_name = "KEY=VALUE")]
    pub condition: Vec<String>,
}

impl SensingArgs {
    pub fn conditions(&self) -> anyhow::Result<vat_cmr::dataset::Conditions> {
        let mut c = vat_cmr::dataset::Conditions::preset(&self.conditions)?;
        for assignment in &self.condition {
            c.set(assignment)?;
        }
        Ok(c)
    }

    /// The preset and knobs asked for, then `world`'s conditions where no knob names them.
    pub fn conditions_in(&self, world: &vat_cmr::dataset::world::World) -> anyhow::Result<vat_cmr::dataset::Conditions> {
        let mut c = self.conditions()?;
        let key = |c: &str| c.split('=').next().unwrap_or_default().to_string();
        for w in world.conditions.iter().filter(|w| !self.condition.iter().any(|u| key(u) == key(w))) {
            c.set(w)?;
        }
        Ok(c)
    }
}

#[derive(Debug, Parser)]
#[command(name = "vat-cmr", version, about = "Visual-audio-tactile cross-modal retrieval for robots")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate or inspect the synthetic visual-audio-tactile dataset.
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// Build a gallery file from a dataset split, show one, list or remove its entries.
    #[command(subcommand)]
    Gallery(gallery::GalleryCommand),
    /// Evaluate MAP@k and mAP (test queries, train gallery) for every served configuration.
    Eval(eval::EvalArgs),
    /// Recorded rosbag2 bags: offline evaluation, replay into a node, simulated recordings.
    #[command(subcommand)]
    Bag(bag::BagCommand),
    /// Run the ROS 2 node (ROS 2 arguments: --params-file F --ros-args -r a:=b -p n:=v).
    Node(node::NodeArgs),
    /// Publish simulated camera, tactile and microphone streams of objects.
    Sim(sim::SimArgs),
    /// Call a running node's /retrieve, /enroll, /gallery/list or /gallery/remove.
    #[command(subcommand)]
    Call(call::CallCommand),
    /// Node + simulated sensors + client in a private network namespace, with a live accuracy table.
    Demo(demo::DemoArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Dataset(cmd) => dataset::run(cmd),
        Command::Gallery(cmd) => gallery::run(cmd),
        Command::Eval(args) => eval::run(args),
        Command::Bag(cmd) => bag::run(cmd),
        Command::Node(args) => node::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Call(cmd) => call::run(cmd),
        Command::Demo(args) => demo::run(args),
    }
}
