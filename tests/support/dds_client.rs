//! The node binary and a ros2-client client of its `/plan_transport` service, over DDS on
//! loopback: shared by `tests/node_dds.rs`, `tests/dds_writer_memory.rs` and `benches/ros_roundtrip.rs` (included with
//! `#[path]`, since it needs the `node` feature and the other tests do not).
#![allow(dead_code)]

use std::net::{IpAddr, Ipv4Addr};
use std::process::{Child, Command, Stdio};

use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::{Client, Context, Name, Node, NodeName, NodeOptions, ServiceMapping, ServiceTypeName};
use tray_transport::ros::messages::{PlanTransportRequest, PlanTransportResponse};
use tray_transport::ros::node::reliable_qos;

/// The node process; killed when dropped.
pub struct NodeProcess(pub Child);

impl Drop for NodeProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts the node binary on `domain`, discovery on loopback only, output discarded.
pub fn start_node(domain: u16) -> NodeProcess {
    let child = Command::new(env!("CARGO_BIN_EXE_tray_transport_node"))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("node binary starts");
    NodeProcess(child)
}

/// A client ROS node named `name` on `domain`, on loopback, without rosout or parameters.
pub fn client_node(domain: u16, name: &str) -> Node {
    let participant =
        DomainParticipantBuilder::new(domain).with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]).build().unwrap();
    let context = Context::from_domain_participant(participant).unwrap();
    context
        .new_node(NodeName::new("/", name).unwrap(), NodeOptions::new().enable_rosout(false).start_parameter_services(false))
        .unwrap()
}

/// A `/plan_transport` client with the QoS and service mapping the node uses.
pub fn plan_client(node: &mut Node) -> Client<PlanTransportRequest, PlanTransportResponse> {
    node.create_client::<PlanTransportRequest, PlanTransportResponse>(
        ServiceMapping::Enhanced,
        &Name::new("/", "plan_transport").unwrap(),
        &ServiceTypeName::new("tray_transport", "PlanTransport"),
        reliable_qos(),
        reliable_qos(),
    )
    .unwrap()
}
