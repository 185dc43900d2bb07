//! `vat-cmr call retrieve|enroll|list|remove`: service clients of a running node.

use std::time::Duration;

use vat_cmr::live::RosArgs;
use vat_cmr::ros::peer;
use vat_cmr::wire::{EnrollRequest, GalleryListRequest, GalleryListResponse, GalleryRemoveRequest, RetrieveRequest};

#[derive(Debug, clap::Subcommand)]
pub enum CallCommand {
    /// Call /retrieve with the node's latest topic samples.
    Retrieve {
        #[arg(long)]
        query: String,
        #[arg(long)]
        retrieval: String,
        /// Matches (0 = the node's top_k).
        #[arg(long, default_value_t = 0)]
        k: u32,
        /// Ask for the matches' stored samples.
        #[arg(long)]
        samples: bool,
        #[command(flatten)]
        common: Common,
    },
    /// Call /enroll with the node's latest topic samples.
    Enroll {
        #[arg(long)]
        object_id: String,
        #[command(flatten)]
        common: Common,
    },
    /// Call /gallery/list: the node's gallery objects and their entry ids.
    List {
        /// One object (default: all).
        #[arg(long, default_value = "")]
        object_id: String,
        #[command(flatten)]
        common: Common,
    },
    /// Call /gallery/remove: every entry of --object-id, or the entries --gallery-ids (of --object-id if both).
    Remove {
        #[arg(long, default_value = "")]
        object_id: String,
        /// Entry ids, comma-separated.
        #[arg(long, value_delimiter = ',')]
        gallery_ids: Vec<u32>,
        #[command(flatten)]
        common: Common,
    },
}

/// Prints a /gallery/list answer (also `vat-cmr gallery list`), one object a line.
pub fn print_list(r: &GalleryListResponse) {
    let mut ids = r.gallery_ids.iter();
    for (o, &n) in r.object_ids.iter().zip(&r.entry_counts) {
        let mine: Vec<String> = ids.by_ref().take(n as usize).map(|i| i.to_string()).collect();
        println!("{o:<24} {n:>5} entries: {}", mine.join(" "));
    }
}

#[derive(Debug, clap::Args)]
pub struct Common {
    /// Use the Cyclone DDS request/reply mapping (default: from RMW_IMPLEMENTATION).
    #[arg(long)]
    pub cyclone: bool,
    /// Namespace of the node.
    #[arg(long, default_value = "/")]
    pub namespace: String,
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
}

fn setup(c: &Common) -> anyhow::Result<(peer::Peer, bool)> {
    let args = RosArgs::parse(&["--ros-args", "-r", format!("__ns:={}", c.namespace).as_str()])?;
    let cyclone = c.cyclone || std::env::var("RMW_IMPLEMENTATION").is_ok_and(|v| v.contains("cyclonedds"));
    Ok((peer::Peer::new(&format!("vat_cmr_call_{}", std::process::id()), args)?, cyclone))
}

pub fn run(cmd: CallCommand) -> anyhow::Result<()> {
    vat_cmr::ros::netns::enter_private_netns_if_asked()?;
    match cmd {
        CallCommand::Retrieve { query, retrieval, k, samples, common } => {
            let (mut p, cyclone) = setup(&common)?;
            let client = p.retrieve_client(peer::mapping(cyclone))?;
            let t = Duration::from_secs_f64(common.timeout_s);
            anyhow::ensure!(p.wait_for_service(&client, t), "no /retrieve server within {t:?}");
            let r = peer::call(&client, RetrieveRequest { query, retrieval, k, include_samples: samples, ..Default::default() }, t)?;
            println!("success: {}\nmessage: {}", r.success, r.message);
            println!("{} -> {} ({:.1} ms)", r.result.query, r.result.retrieval, r.result.inference_ms);
            for (i, m) in r.result.matches.iter().enumerate() {
                println!("{:>3}  {:<20} gallery {:>6}  distance {:.4}", i + 1, m.object_id, m.gallery_id, m.distance);
            }
            anyhow::ensure!(r.success, "retrieval failed");
        }
        CallCommand::Enroll { object_id, common } => {
            let (mut p, cyclone) = setup(&common)?;
            let client = p.enroll_client(peer::mapping(cyclone))?;
            let t = Duration::from_secs_f64(common.timeout_s);
            anyhow::ensure!(p.wait_for_service(&client, t), "no /enroll server within {t:?}");
            let r = peer::call(&client, EnrollRequest { object_id, ..Default::default() }, t)?;
            println!("success: {}\nmessage: {}\ngallery_id: {}", r.success, r.message, r.gallery_id);
            anyhow::ensure!(r.success, "enrolment failed");
        }
        CallCommand::List { object_id, common } => {
            let (mut p, cyclone) = setup(&common)?;
            let client = p.gallery_list_client(peer::mapping(cyclone))?;
            let t = Duration::from_secs_f64(common.timeout_s);
            anyhow::ensure!(p.wait_for_service(&client, t), "no /gallery/list server within {t:?}");
            let r = peer::call(&client, GalleryListRequest { object_id }, t)?;
            println!("success: {}\nmessage: {}", r.success, r.message);
            print_list(&r);
            anyhow::ensure!(r.success, "listing failed");
        }
        CallCommand::Remove { object_id, gallery_ids, common } => {
            let (mut p, cyclone) = setup(&common)?;
            let client = p.gallery_remove_client(peer::mapping(cyclone))?;
            let t = Duration::from_secs_f64(common.timeout_s);
            anyhow::ensure!(p.wait_for_service(&client, t), "no /gallery/remove server within {t:?}");
            let r = peer::call(&client, GalleryRemoveRequest { object_id, gallery_ids }, t)?;
            println!("success: {}\nmessage: {}\nremoved: {}", r.success, r.message, r.removed);
            anyhow::ensure!(r.success, "removal failed");
        }
    }
    Ok(())
}
