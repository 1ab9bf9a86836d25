//! The node binary over real DDS, from a Rust (ros2-client) client on loopback: it joins the
//! domain given by `ROS_DOMAIN_ID`, answers `/plan_transport` (bad requests with
//! `success = false` and a message naming the field; concurrent clients each get their own
//! answer), and exits cleanly on SIGTERM. The rclpy suite checks interoperability with
//! Fast DDS; this one runs with `cargo test` alone.
#![cfg(feature = "node")]

#[path = "support/dds_client.rs"]
mod dds_client;

use std::process::Command;
use std::time::{Duration, Instant};

use dds_client::{client_node, plan_client, start_node};
use tray_transport::ros::messages::PlanTransportRequest;

fn with_timeout<T>(what: &str, secs: u64, f: impl std::future::Future<Output = T>) -> T {
    smol::block_on(smol::future::or(async { Some(f.await) }, async {
        smol::Timer::after(Duration::from_secs(secs)).await;
        None
    }))
    .unwrap_or_else(|| panic!("timed out after {secs} s: {what}"))
}

#[test]
fn node_serves_plan_transport_over_dds_and_stops_on_sigterm() {
    // A domain of our own so parallel runs and other tests do not meet.
    let domain = 120 + (std::process::id() % 100) as u16;
    let mut node_process = start_node(domain);

    let mut client_node = client_node(domain, "node_dds_test");
    let clients: Vec<_> = (0..4).map(|_| plan_client(&mut client_node)).collect();
    smol::spawn(client_node.spinner().unwrap().spin()).detach();
    for c in &clients {
        with_timeout("service discovery", 30, c.wait_for_service(&client_node));
    }
    smol::block_on(smol::Timer::after(Duration::from_millis(200)));

    // A bad request: success = false, the message names the field.
    let bad = PlanTransportRequest { distance: -1.0, ..Default::default() };
    let r = with_timeout("bad request", 10, clients[0].async_call_service(bad)).unwrap();
    assert!(!r.success);
    assert!(r.message.contains("distance"), "{}", r.message);

    // Concurrent clients, each with a different mistake, each get their own answer.
    let requests = [
        (PlanTransportRequest { distance: f64::NAN, ..Default::default() }, "distance"),
        (PlanTransportRequest { distance: 0.4, planner: "rrt".into(), ..Default::default() }, "planner"),
        (PlanTransportRequest { distance: 0.4, start_joint_positions: vec![0.0; 3], ..Default::default() }, "start_joint_positions"),
        (PlanTransportRequest { distance: 0.4, sample_time: -1.0, ..Default::default() }, "sample_time"),
    ];
    let answers = with_timeout(
        "concurrent requests",
        10,
        futures::future::join_all(clients.iter().zip(requests.iter()).map(|(c, (q, _))| c.async_call_service(q.clone()))),
    );
    for (answer, (_, field)) in answers.into_iter().zip(requests.iter()) {
        let answer = answer.unwrap();
        assert!(!answer.success && answer.message.contains(field), "{field}: {}", answer.message);
    }

    // A well-formed request is answered and the node keeps serving. (The outcome depends
    // on the planner; a success must carry the robot's 7 joints.)
    let good = PlanTransportRequest { object_id: "obj2".into(), distance: 0.4, ..Default::default() };
    let r = with_timeout("good request", 30, clients[1].async_call_service(good)).unwrap();
    if r.success {
        assert_eq!(r.trajectory.joint_names.len(), 7);
        assert!(!r.trajectory.points.is_empty());
    } else {
        assert!(!r.message.is_empty());
    }

    // SIGTERM: clean exit, status 0.
    let pid = node_process.0.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let started = Instant::now();
    loop {
        if let Some(status) = node_process.0.try_wait().unwrap() {
            assert!(status.success(), "node exited with {status}");
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(5), "node still running 5 s after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    }
}
