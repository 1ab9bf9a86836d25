"""Bad requests: success = false, an empty trajectory, a message naming the problem, and the
node keeps serving."""
import math
import re

import pytest

from checks import check_plan

NAN = float("nan")


def _cases(cfg_limits, cfg_obj):
    bad_limits = dict(cfg_limits, jerk_max=0.0)
    bad_object = dict(cfg_obj, radius=-0.01)
    return [
        ("unknown object", dict(object_id="obj99"), r"obj99|object"),
        ("unknown planner", dict(planner="teleport"), r"teleport|planner"),
        ("NaN distance", dict(distance=NAN), r"distance"),
        ("zero distance", dict(distance=0.0), r"distance"),
        ("negative distance", dict(distance=-0.2), r"distance"),
        ("NaN direction", dict(direction=(NAN, 0.0, 0.0)), r"direction"),
        ("six joints", dict(start_joint_positions=[0.0] * 6), r"start_joint_positions|joint"),
        ("NaN joint", dict(start_joint_positions="nan4"), r"start_joint_positions|joint"),
        ("joint out of limits", dict(start_joint_positions="q4_over"), r"joint4|limit"),
        ("unreachable distance", dict(distance=5.0), r"reach|joint|limit|workspace"),
        ("negative sample time", dict(sample_time=-0.001), r"sample_time"),
        ("zero jerk limit", dict(use_limits=True, limits=bad_limits), r"jerk_max|limits"),
        ("negative radius", dict(use_object=True, object=bad_object), r"radius|object"),
    ]


CASE_NAMES = [c[0] for c in _cases({"jerk_max": 1}, {"radius": 1})]


@pytest.mark.parametrize("name", CASE_NAMES)
def test_bad_request_is_refused_and_node_still_serves(planner, cfg, start_q, name):
    case = {c[0]: c for c in _cases(cfg.limits, cfg.objects["obj2"])}[name]
    _, fields, pattern = case
    req = dict(object_id="obj2", distance=0.3, planner="sampling", start_joint_positions=start_q)
    req.update(fields)
    if req["start_joint_positions"] == "nan4":
        req["start_joint_positions"] = list(start_q[:3]) + [NAN] + list(start_q[4:])
    elif req["start_joint_positions"] == "q4_over":
        q = list(start_q)
        q[3] = cfg.joint_limits["q_max"][3] + 0.3
        req["start_joint_positions"] = q
    resp = planner.call(**req)
    assert resp.success is False, f"{name}: accepted"
    assert len(resp.trajectory.points) == 0
    assert resp.message.strip(), f"{name}: empty message"
    assert re.search(pattern, resp.message, re.IGNORECASE), f"{name}: message {resp.message!r} does not name the problem ({pattern})"
    good = planner.call(object_id="obj2", distance=0.3, start_joint_positions=start_q)
    check_plan(good, cfg, start=start_q, distance=0.3, object_id="obj2", fk_step=10)
