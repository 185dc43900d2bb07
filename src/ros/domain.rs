//! The DDS domain every participant of the crate joins (node, peer, so `sim`,
//! `call`, `demo` and `bag play`): `ROS_DOMAIN_ID` as rcl reads it, parsed by
//! `live::params::domain_id`.

use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder};
use ros2_client::Context;

use super::node::NodeError;
use crate::live::params::{self, DOMAIN_ID_VAR};

/// The domain named by `ROS_DOMAIN_ID` (0 when unset or empty).
pub fn domain_id() -> Result<u16, NodeError> {
    params::domain_id(std::env::var(DOMAIN_ID_VAR).ok().as_deref()).map_err(|e| NodeError::Dds(e.to_string()))
}

/// A participant in the `ROS_DOMAIN_ID` domain, with the given socket
/// receive buffer (None: RustDDS's default), and its domain id.
pub fn participant(socket_receive_buffer_bytes: Option<usize>) -> Result<(DomainParticipant, u16), NodeError> {
    let domain = domain_id()?;
    let mut builder = DomainParticipantBuilder::new(domain);
    if let Some(bytes) = socket_receive_buffer_bytes {
        builder = builder.socket_receive_buffer_size(bytes);
    }
    let p = builder.build().map_err(|e| NodeError::Dds(format!("participant in domain {domain}: {e:?}")))?;
    Ok((p, domain))
}

/// A ros2-client context on a participant in the `ROS_DOMAIN_ID` domain.
pub fn context() -> Result<Context, NodeError> {
    let (p, _) = participant(None)?;
    Context::from_domain_participant(p).map_err(|e| NodeError::Dds(format!("context: {e:?}")))
}
