//! The simulated sensors' publishers: `sim`'s streams published in
//! real time on the node's sensor topics (`vat-cmr sim`, `demo`, the tests
//! and the bench).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use ros2_client::Publisher;

use super::node::NodeError;
use super::peer::Peer;
use super::qos::{latched_qos, sensor_qos};
use super::topics;
use crate::live::clock::system_now as now_stamp;
use crate::sim::{SimMessage, SimOptions, SimStream};
use crate::live::truth::Truth;
use crate::wire::{AudioData, AudioInfo, Image};

pub struct SimPublishers {
    camera: Publisher<Image>,
    tactile: Publisher<Image>,
    audio: Publisher<AudioData>,
    info: Publisher<AudioInfo>,
}

impl SimPublishers {
    pub fn new(peer: &mut Peer) -> Result<SimPublishers, NodeError> {
        Ok(SimPublishers {
            camera: peer.publisher(topics::CAMERA, topics::image_type(), sensor_qos())?,
            tactile: peer.publisher(topics::TACTILE, topics::image_type(), sensor_qos())?,
            audio: peer.publisher(topics::AUDIO, topics::audio_type(), sensor_qos())?,
            info: peer.publisher(topics::AUDIO_INFO, topics::audio_info_type(), latched_qos())?,
        })
    }

    /// Waits until the node's camera reader is matched (or `timeout`).
    pub fn wait_for_node(&self, peer: &Peer, timeout: Duration) -> bool {
        peer.wait_for_reader(&self.camera, timeout) && peer.wait_for_reader(&self.audio, timeout)
    }
}

/// Publishes until `stop` or the duration, in real time; records the truth per stamp.
pub fn run(pubs: &SimPublishers, o: &SimOptions, stop: &AtomicBool, truth: Option<&Mutex<Truth>>) -> Result<(), NodeError> {
    let start = Instant::now();
    let start_ns = now_stamp().as_nanos();
    for (t, msg) in SimStream::new(o, start_ns)? {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let wait = t - start.elapsed().as_secs_f64();
        if wait > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(wait));
        }
        let r = match msg {
            SimMessage::Camera(i) => pubs.camera.publish(i).map_err(|e| format!("{e:?}")),
            SimMessage::Tactile(i) => pubs.tactile.publish(i).map_err(|e| format!("{e:?}")),
            SimMessage::Audio(a) => pubs.audio.publish(a).map_err(|e| format!("{e:?}")),
            SimMessage::AudioInfo(i) => pubs.info.publish(i).map_err(|e| format!("{e:?}")),
            SimMessage::Truth(id) => {
                if let Some(tr) = truth {
                    if let Ok(mut v) = tr.lock() {
                        v.push((start_ns + (t * 1e9) as i64) as u64, id);
                    }
                }
                Ok(())
            }
        };
        if let Err(e) = r {
            log::warn!("sim publish: {e}");
        }
    }
    Ok(())
}
