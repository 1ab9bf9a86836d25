//! The `/plan_transport` service. Each request is planned on its own blocking thread and
//! answered when done, so a long DP request never delays the others and concurrent clients
//! each get their own answer (responses are matched to requests by their request id).

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use futures::{FutureExt, StreamExt};
use ros2_client::service::Server;
use ros2_client::RmwRequestId;

use super::messages::{PlanTransportRequest, PlanTransportResponse};
use super::{Core, Outcome};

/// How often the request reader is polled besides the async wakeups.
const POLL: std::time::Duration = std::time::Duration::from_millis(100);

/// Serves until `stop` resolves.
pub async fn serve(
    core: Arc<Core>,
    server: Server<PlanTransportRequest, PlanTransportResponse>,
    stop: impl std::future::Future<Output = ()>,
) {
    let (tx, rx) = smol::channel::unbounded::<(RmwRequestId, Outcome)>();
    let requests = server.receive_request_stream();
    futures::pin_mut!(requests);
    let stop = stop.fuse();
    futures::pin_mut!(stop);
    // Safety net: also look for requests now and then without waiting for a wakeup. Once, a
    // request that RustDDS had acknowledged was never delivered through the async stream
    // (a lost wakeup under heavy CPU load); a poll would have found it.
    let mut poll = StreamExt::fuse(smol::Timer::interval(POLL));
    let handle = |req_id: RmwRequestId, request: PlanTransportRequest| {
        let core = Arc::clone(&core);
        let tx = tx.clone();
        smol::spawn(async move {
            let origin = format!("service, client {} seq {}", short_gid(&req_id), req_id.sequence_number);
            let outcome = core.plan(&origin, request, Arc::new(AtomicBool::new(false)), Box::new(|_, _| {})).await;
            let _ = tx.send((req_id, outcome)).await;
        })
        .detach();
    };
    loop {
        // Biased: the stream wins over the poll when both are ready, so the poll only finds
        // requests the stream missed.
        futures::select_biased! {
            _ = stop => break,
            r = requests.select_next_some() => match r {
                Ok((req_id, request)) => handle(req_id, request),
                Err(e) => log::warn!("plan_transport service: cannot read a request: {e:?}"),
            },
            done = rx.recv().fuse() => if let Ok((req_id, outcome)) = done {
                let publish = outcome.plan.is_some().then(|| outcome.response.trajectory.clone());
                if let Err(e) = server.async_send_response(req_id, outcome.response).await {
                    log::error!("plan_transport service: cannot send a response: {e}");
                }
                if let Some(trajectory) = publish {
                    (core.publish_trajectory)(trajectory);
                }
            },
            _ = poll.select_next_some() => loop {
                match server.receive_request() {
                    Ok(Some((req_id, request))) => {
                        log::warn!("plan_transport service: request found by polling, not by the DDS wakeup");
                        handle(req_id, request);
                    }
                    Ok(None) => break,
                    Err(e) => {
                        log::warn!("plan_transport service: cannot read a request: {e:?}");
                        break;
                    }
                }
            },
        }
    }
}

/// A short printable id of the requesting client's writer.
fn short_gid(id: &RmwRequestId) -> String {
    let s = format!("{:?}", id.writer_gid);
    s.chars().rev().take(8).collect::<Vec<_>>().into_iter().rev().collect()
}
