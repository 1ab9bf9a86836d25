//! Round trip of `/plan_transport` from a Rust (ros2-client) client to the node binary over
//! DDS on loopback: the node's whole per-request cost plus DDS, without rclpy's Python-side
//! deserialisation (`tools/ros_roundtrip_bench.py` measures the rclpy round trip).
//!
//! `cargo bench --bench ros_roundtrip` (starts the node itself on a domain of its own).
//! Prints median / p90 of the round trip after a first call, and the node's planning_time.

#[path = "../tests/support/dds_client.rs"]
mod dds_client;

use std::time::{Duration, Instant};

use dds_client::{client_node, plan_client, start_node};
use tray_transport::ros::messages::PlanTransportRequest;

fn quantiles(mut x: Vec<f64>) -> (f64, f64) {
    x.sort_by(f64::total_cmp);
    (x[x.len() / 2], x[((0.9 * x.len() as f64).round() as usize).clamp(1, x.len()) - 1])
}

fn main() {
    let domain = 180 + (std::process::id() % 40) as u16;
    let calls: usize = std::env::var("ROUNDTRIP_CALLS").ok().and_then(|s| s.parse().ok()).unwrap_or(50);
    let _node = start_node(domain);
    let mut node = client_node(domain, "ros_roundtrip_bench");
    let client = plan_client(&mut node);
    smol::spawn(node.spinner().unwrap().spin()).detach();
    smol::block_on(async {
        smol::future::or(client.wait_for_service(&node), async {
            smol::Timer::after(Duration::from_secs(30)).await;
            panic!("/plan_transport not found within 30 s");
        })
        .await;
        smol::Timer::after(Duration::from_millis(300)).await;
        for (object, distance) in [("obj2", 0.4), ("obj2", 0.05), ("obj3", 0.4)] {
            let request = PlanTransportRequest { object_id: object.into(), distance, ..Default::default() };
            let first = client.async_call_service(request.clone()).await.expect("first call");
            assert!(first.success, "{}", first.message);
            let (mut round_trips, mut planning) = (Vec::new(), Vec::new());
            for _ in 0..calls {
                let t0 = Instant::now();
                let r = client.async_call_service(request.clone()).await.expect("call");
                round_trips.push(t0.elapsed().as_secs_f64());
                planning.push(r.planning_time);
            }
            let (rt, rt90) = quantiles(round_trips);
            let (pt, _) = quantiles(planning);
            println!(
                "{object} {distance} m sampling, {} points: round trip median {:.2} ms (p90 {:.2} ms), node planning_time median {:.2} ms",
                first.trajectory.points.len(),
                rt * 1e3,
                rt90 * 1e3,
                pt * 1e3
            );
        }
    });
}
