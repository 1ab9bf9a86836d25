//! A DDS writer's live heap does not grow with the number of samples it has written: the
//! node publishes one `/tray_trajectory` per plan for as long as it runs, so anything a
//! writer keeps per sample is a leak (the soak, docs/reliability.md). Its own test binary:
//! the heap figures are the process's, so no other test may allocate meanwhile.
#![cfg(all(feature = "node", target_os = "linux", target_env = "gnu"))]

#[path = "support/dds_client.rs"]
mod dds_client;

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use dds_client::client_node as node;
use ros2_client::{MessageTypeName, Name, QosProfile};
use tray_transport::ros::memory::{heap_bytes, release_free_memory};
use tray_transport::ros::messages as m;
use tray_transport::ros::node::{latched_qos, reliable_qos};

fn trajectory(i: usize) -> m::JointTrajectory {
    let point = |k: usize| m::JointTrajectoryPoint {
        positions: vec![i as f64 + k as f64; 7],
        velocities: vec![0.1; 7],
        accelerations: vec![0.2; 7],
        effort: vec![],
        time_from_start: Default::default(),
    };
    m::JointTrajectory {
        header: Default::default(),
        joint_names: (1..=7).map(|j| format!("fr3_joint{j}")).collect(),
        points: (0..2).map(point).collect(),
    }
}

fn live_heap() -> usize {
    release_free_memory();
    heap_bytes().unwrap().0
}

/// Live heap growth per sample between sample `warm` and sample `n` of a writer with `qos`,
/// with or without a reader (another participant in this process) taking every sample.
fn growth_per_sample(domain: u16, topic: &str, qos: QosProfile, with_reader: bool, warm: usize, n: usize) -> f64 {
    let name = Name::new("/", topic).unwrap();
    let type_name = || MessageTypeName::new("trajectory_msgs", "JointTrajectory");
    let mut writer_node = node(domain, "writer_memory");
    let t = writer_node.create_topic(&name, type_name(), &qos).unwrap();
    let publisher = writer_node.create_publisher::<m::JointTrajectory>(&t, Some(qos.clone())).unwrap();
    let received = Arc::new(AtomicUsize::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let reader = with_reader.then(|| {
        let mut reader_node = node(domain, "reader_memory");
        let t = reader_node.create_topic(&name, type_name(), &qos).unwrap();
        let subscription = reader_node.create_subscription::<m::JointTrajectory>(&t, Some(qos.clone())).unwrap();
        let (received, stop) = (Arc::clone(&received), Arc::clone(&stop));
        let taker = std::thread::spawn(move || {
            while !stop.load(Ordering::SeqCst) {
                match subscription.take() {
                    Ok(Some(_)) => drop(received.fetch_add(1, Ordering::SeqCst)),
                    _ => std::thread::sleep(Duration::from_millis(1)),
                }
            }
        });
        (reader_node, taker)
    });
    if with_reader {
        let deadline = Instant::now() + Duration::from_secs(20);
        while received.load(Ordering::SeqCst) == 0 {
            assert!(Instant::now() < deadline, "{topic}: the reader got nothing within 20 s");
            publisher.publish(trajectory(0)).unwrap();
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    let mut base = 0;
    for i in 0..n {
        if i == warm {
            std::thread::sleep(Duration::from_millis(300)); // acknowledgements arrive
            base = live_heap();
        }
        publisher.publish(trajectory(i)).unwrap();
        if i % 100 == 0 {
            std::thread::sleep(Duration::from_millis(5)); // the reader keeps up
        }
    }
    // Acknowledgements arrive and the reader takes what is left: until nothing changes.
    let mut got = usize::MAX;
    while got != received.load(Ordering::SeqCst) {
        got = received.load(Ordering::SeqCst);
        std::thread::sleep(Duration::from_millis(300));
    }
    let end = live_heap();
    stop.store(true, Ordering::SeqCst);
    if let Some((_node, taker)) = reader {
        taker.join().unwrap();
        assert!(got > n / 2, "{topic}: the reader took {got} of {n} samples");
    }
    let per = (end as f64 - base as f64) / (n - warm) as f64;
    eprintln!("{topic} (reader: {with_reader}, took {got}): live heap {base} -> {end} B over {} samples: {per:.1} B/sample", n - warm);
    per
}

/// Bounds on the live heap's growth per sample written, from the smallest block glibc's malloc
/// hands out (32 B on 64-bit): a writer that kept any allocation per sample would reach it.
/// Without a reader the heap is quiet (measured 0.1-5.5 B/sample over 5,000 samples in 9
/// runs, 2026-12-15): half of it. With a reader the receive side's buffers (its cache of up to
/// 64 samples, the event loop's receive buffer) come and go by +-250 kB between two readings
/// (-51 to +64 B/sample over 5,000 samples), so that case writes 20,000 samples and the bound is
/// the whole block.
const MAX_BYTES_PER_SAMPLE: f64 = 16.0;
const MAX_BYTES_PER_SAMPLE_READ: f64 = 32.0;

#[test]
fn writers_keep_nothing_per_sample() {
    let domain = 160 + (std::process::id() % 50) as u16;
    let cases = [
        ("memory_latched", latched_qos(), false, 5_500, MAX_BYTES_PER_SAMPLE),
        ("memory_volatile", reliable_qos(), false, 5_500, MAX_BYTES_PER_SAMPLE),
        ("memory_latched_read", latched_qos(), true, 20_500, MAX_BYTES_PER_SAMPLE_READ),
        ("memory_volatile_read", reliable_qos(), true, 20_500, MAX_BYTES_PER_SAMPLE_READ),
    ];
    let growth: Vec<(&str, f64, f64)> = cases
        .into_iter()
        .map(|(topic, qos, reader, n, bound)| (topic, growth_per_sample(domain, topic, qos, reader, 500, n), bound))
        .collect();
    for (topic, per, bound) in &growth {
        assert!(per < bound, "/{topic}: the live heap grew by {per:.1} B per sample written (bound {bound}): {growth:?}");
    }
}
