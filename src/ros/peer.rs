//! The other side of the node, for `sim`, `call`, `demo`, the tests and the
//! benchmark: a ros2-client participant with publishers of the sensor topics,
//! ~/retrieval, ~/retrieval/image and /diagnostics subscribers and /retrieve,
//! /enroll, /gallery/list and /gallery/remove clients.

use std::time::Duration;

use std::future::Future;
use ros2_client::{Client, Context, MessageTypeName, Node, NodeName, NodeOptions, Publisher, QosProfile, ServiceMapping, Subscription};
use serde::{de::DeserializeOwned, Serialize};

use super::node::NodeError;
use crate::live::params::RosArgs;
use super::qos::{image_qos, reliable_qos};
use super::topics::{self, resolved};
use crate::wire::{
    DiagnosticArray, EnrollRequest, Image, EnrollResponse, GalleryListRequest, GalleryListResponse, GalleryRemoveRequest, GalleryRemoveResponse, RetrievalResult,
    RetrieveRequest, RetrieveResponse,
};

/// Extra wait after a service is matched (see [`Peer::wait_for_service`]).
const SERVICE_SETTLE: Duration = Duration::from_millis(300);

pub struct Peer {
    pub args: RosArgs,
    node: Node,
    _context: Context,
}

fn dds<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e:?}"))
}

impl Peer {
    /// A participant named `name` in the namespace of `args`, with its spinner
    /// (graph events, needed to wait for services) on a background thread.
    pub fn new(name: &str, args: RosArgs) -> Result<Peer, NodeError> {
        let context = super::domain::context()?;
        let mut node = context
            .new_node(NodeName::new(&args.namespace(), name).map_err(dds("node name"))?, NodeOptions::new().enable_rosout(false))
            .map_err(dds("node"))?;
        let spinner = node.spinner().map_err(dds("spinner"))?;
        std::thread::Builder::new()
            .name(format!("{name}-spinner"))
            .spawn(move || {
                let _ = smol::block_on(spinner.spin());
            })
            .map_err(|e| NodeError::Dds(format!("spinner thread: {e}")))?;
        Ok(Peer { args, node, _context: context })
    }

    pub fn publisher<M: Serialize>(&mut self, relative: &str, ty: MessageTypeName, qos: QosProfile) -> Result<Publisher<M>, NodeError> {
        let t = self.node.create_topic(&resolved(&self.args, relative)?, ty, &qos).map_err(dds(relative))?;
        self.node.create_publisher(&t, Some(qos)).map_err(dds(relative))
    }

    pub fn subscription<M: DeserializeOwned + 'static>(&mut self, relative: &str, ty: MessageTypeName, qos: QosProfile) -> Result<Subscription<M>, NodeError> {
        let t = self.node.create_topic(&resolved(&self.args, relative)?, ty, &qos).map_err(dds(relative))?;
        self.node.create_subscription(&t, Some(qos)).map_err(dds(relative))
    }

    /// Subscribes to the node's `~/retrieval` (`node` is the node's fully qualified name).
    pub fn results(&mut self, node_fq_name: &str) -> Result<Subscription<RetrievalResult>, NodeError> {
        self.absolute(&format!("{node_fq_name}/retrieval"), topics::result_type(), reliable_qos())
    }

    /// Subscribes to the node's `~/retrieval/image`.
    pub fn retrieval_images(&mut self, node_fq_name: &str) -> Result<Subscription<Image>, NodeError> {
        self.absolute(&format!("{node_fq_name}/retrieval/image"), topics::image_type(), image_qos())
    }

    /// Subscribes to `/diagnostics`.
    pub fn diagnostics(&mut self) -> Result<Subscription<DiagnosticArray>, NodeError> {
        // keep-last 10 on this side: a test reads every report, not only the latest
        self.absolute(topics::DIAGNOSTICS, topics::diagnostics_type(), reliable_qos())
    }

    /// A subscription to an absolute topic name (no namespace or remaps applied).
    fn absolute<M: DeserializeOwned + 'static>(&mut self, full: &str, ty: MessageTypeName, qos: QosProfile) -> Result<Subscription<M>, NodeError> {
        let (ns, base) = crate::live::params::split_name(full);
        let name = ros2_client::Name::new(&ns, &base).map_err(|e| topics::NameError { name: full.to_string(), message: format!("{e:?}") })?;
        let t = self.node.create_topic(&name, ty, &qos).map_err(dds(full))?;
        self.node.create_subscription(&t, Some(qos)).map_err(dds(full))
    }

    pub fn retrieve_client(&mut self, mapping: ServiceMapping) -> Result<Client<RetrieveRequest, RetrieveResponse>, NodeError> {
        self.node
            .create_client(mapping, &resolved(&self.args, topics::RETRIEVE)?, &topics::retrieve_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/retrieve client"))
    }

    pub fn enroll_client(&mut self, mapping: ServiceMapping) -> Result<Client<EnrollRequest, EnrollResponse>, NodeError> {
        self.node
            .create_client(mapping, &resolved(&self.args, topics::ENROLL)?, &topics::enroll_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/enroll client"))
    }

    pub fn gallery_list_client(&mut self, mapping: ServiceMapping) -> Result<Client<GalleryListRequest, GalleryListResponse>, NodeError> {
        self.node
            .create_client(mapping, &resolved(&self.args, topics::GALLERY_LIST)?, &topics::gallery_list_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/gallery/list client"))
    }

    pub fn gallery_remove_client(&mut self, mapping: ServiceMapping) -> Result<Client<GalleryRemoveRequest, GalleryRemoveResponse>, NodeError> {
        self.node
            .create_client(mapping, &resolved(&self.args, topics::GALLERY_REMOVE)?, &topics::gallery_remove_type(), reliable_qos(), reliable_qos())
            .map_err(dds("/gallery/remove client"))
    }

    /// A client of any service by absolute name (`/vat_cmr/list_parameters`), as
    /// `ros2 param` and other tools call them.
    pub fn client<Req: ros2_client::Message + Clone + 'static, Resp: ros2_client::Message + 'static>(
        &mut self,
        mapping: ServiceMapping,
        service: &str,
        ty: &ros2_client::ServiceTypeName,
    ) -> Result<Client<Req, Resp>, NodeError> {
        let (ns, base) = crate::live::params::split_name(service);
        let name = ros2_client::Name::new(&ns, &base).map_err(|e| topics::NameError { name: service.to_string(), message: format!("{e:?}") })?;
        self.node.create_client(mapping, &name, ty, reliable_qos(), reliable_qos()).map_err(dds(service))
    }

    /// Waits (up to `timeout`) until `client`'s server is matched, then a
    /// moment more: discovery is symmetric but not simultaneous, and the
    /// server's reply writer matches our reply reader a little after we see
    /// its endpoints; a request sent in between is answered into the void
    /// (volatile replies), which under load showed up as a lost first call.
    pub fn wait_for_service<Req: ros2_client::Message + 'static, Resp: ros2_client::Message + 'static>(&self, client: &Client<Req, Resp>, timeout: Duration) -> bool {
        let matched = with_timeout(client.wait_for_service(&self.node), timeout).is_some();
        if matched {
            std::thread::sleep(SERVICE_SETTLE);
        }
        matched
    }

    /// Waits (up to `timeout`) until `sub` has a matched writer.
    pub fn wait_for_writer<M: DeserializeOwned + 'static>(&self, sub: &Subscription<M>, timeout: Duration) -> bool {
        with_timeout(sub.wait_for_publisher(&self.node), timeout).is_some()
    }

    /// Waits (up to `timeout`) until `publisher` has a matched reader.
    pub fn wait_for_reader<M: Serialize>(&self, publisher: &Publisher<M>, timeout: Duration) -> bool {
        with_timeout(publisher.wait_for_subscription(&self.node), timeout).is_some()
    }
}

/// One service call with a timeout.
pub fn call<Req: ros2_client::Message + 'static, Resp: ros2_client::Message + 'static>(client: &Client<Req, Resp>, req: Req, timeout: Duration) -> Result<Resp, NodeError> {
    match with_timeout(client.async_call_service(req), timeout) {
        Some(r) => r.map_err(|e| NodeError::Dds(format!("service call: {e:?}"))),
        None => Err(NodeError::Dds(format!("no response within {timeout:?}"))),
    }
}

/// The next message on `sub` within `timeout`.
pub fn next<M: DeserializeOwned + 'static>(sub: &Subscription<M>, timeout: Duration) -> Option<M> {
    with_timeout(sub.async_take(), timeout).and_then(|r| r.ok().map(|(m, _)| m))
}

/// The service mapping for a peer: `cyclone` from a flag or RMW_IMPLEMENTATION.
pub fn mapping(cyclone: bool) -> ServiceMapping {
    if cyclone {
        ServiceMapping::Cyclone
    } else {
        ServiceMapping::Enhanced
    }
}

/// Runs `fut` to completion, or gives up after `timeout`.
pub fn with_timeout<T>(fut: impl Future<Output = T>, timeout: Duration) -> Option<T> {
    smol::block_on(smol::future::or(async { Some(fut.await) }, async {
        smol::Timer::after(timeout).await;
        None
    }))
}
