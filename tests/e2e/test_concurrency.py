"""Several clients at once each get their own, correct answer."""
import numpy as np

from checks import arrays, check_plan
from conftest import make_client, wait_future

REQUESTS = [
    dict(object_id="obj1", distance=0.2, planner="sampling"),
    dict(object_id="obj2", distance=0.3, planner="scurve"),
    dict(object_id="obj3", distance=0.4, planner="sampling"),
    dict(object_id="obj2", distance=0.25, planner="sampling", sample_time=0.002),
    dict(object_id="obj1", distance=0.35, planner="scurve"),
]


def test_concurrent_clients(ros, planner, tray_node, cfg, start_q):
    reference = [planner.call(start_joint_positions=start_q, **r) for r in REQUESTS]
    nodes = [ros.add_node(f"concurrent_client_{i}") for i in range(len(REQUESTS))]
    try:
        clients = [make_client(n, tray_node) for n in nodes]
        for round_ in range(3):
            futs = [c.call_async(planner.request(start_joint_positions=start_q, **r)) for c, r in zip(clients, REQUESTS)]
            answers = [wait_future(f, 60, "concurrent reply") for f in futs]
            for r, ref, ans in zip(REQUESTS, reference, answers):
                check_plan(ans, cfg, start=start_q, distance=r["distance"], planner=r["planner"],
                           object_id=r["object_id"], sample_time=r.get("sample_time"), fk_step=20)
                assert ans.duration == ref.duration
                np.testing.assert_array_equal(arrays(ans.trajectory)[1], arrays(ref.trajectory)[1])
    finally:
        for n in nodes:
            ros.executor.remove_node(n)
            n.destroy_node()
