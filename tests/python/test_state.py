"""State that survives a restart (`serve --state DIR`): parameters, the
mission and the fence come back after a kill -9; a corrupt state file is
set aside with a clear log line; MAV_CMD_PREFLIGHT_STORAGE resets to the
defaults (and is refused while armed, as in PX4)."""

import glob
import os
import time

from pymavlink import mavutil

from conftest import Service
from test_pymavlink import NAN, command, connect, upload_items

FENCE, MISSION = mavutil.mavlink.MAV_MISSION_TYPE_FENCE, mavutil.mavlink.MAV_MISSION_TYPE_MISSION


def upload(m, mission_type, items):
    """items: (frame, command, p1..p4, lat, lon, alt) in degrees; accepted."""
    e7 = [(f, c, p1, p2, p3, p4, int(lat * 1e7), int(lon * 1e7), alt)
          for f, c, p1, p2, p3, p4, lat, lon, alt in items]
    assert upload_items(m, e7, mission_type) == mavutil.mavlink.MAV_MISSION_ACCEPTED


def count(m, mission_type):
    m.mav.mission_request_list_send(1, 1, mission_type)
    msg = m.recv_match(type="MISSION_COUNT", blocking=True, timeout=5)
    assert msg is not None
    return msg.count


def param(m, name):
    m.mav.param_request_read_send(1, 1, name.encode(), -1)
    t_end = time.time() + 5
    while time.time() < t_end:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is not None and p.param_id == name:
            return p.param_value
    raise AssertionError("no PARAM_VALUE for " + name)


def set_param(m, name, value):
    m.mav.param_set_send(1, 1, name.encode(), value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    t_end = time.time() + 5
    while time.time() < t_end:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is not None and p.param_id == name:
            assert abs(p.param_value - value) < 1e-4, p
            return
    raise AssertionError("PARAM_SET %s not echoed" % name)


MISSION_ITEMS = [
    (3, 22, 0, 0, 0, 0, 47.397742, 8.545594, 5.0),
    (3, 16, 0, 0, 0, 0, 47.397842, 8.545594, 5.0),
    (3, 16, 0, 0, 0, 0, 47.397842, 8.545694, 5.0),
]
FENCE_ITEMS = [(0, 5003, 80.0, 1, 0, 0, 47.397742, 8.545594, 0.0)]  # inclusion circle, 80 m


def test_parameters_mission_and_fence_survive_a_kill_9(tmp_path):
    state = tmp_path / "state"
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    m, _ = connect(svc)
    default_cruise = param(m, "MPC_XY_CRUISE")
    set_param(m, "MPC_XY_CRUISE", 7.25)
    set_param(m, "GF_MAX_HOR_DIST", 321.0)
    upload(m, MISSION, MISSION_ITEMS)
    upload(m, FENCE, FENCE_ITEMS)
    time.sleep(1.0)  # the saver follows changes within 0.25 s
    svc.proc.kill()
    svc.proc.wait(timeout=10)
    assert os.path.exists(state / "vehicle-state.json")

    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    try:
        m, _ = connect(svc)
        assert abs(param(m, "MPC_XY_CRUISE") - 7.25) < 1e-4
        assert abs(param(m, "GF_MAX_HOR_DIST") - 321.0) < 1e-3
        assert count(m, MISSION) == len(MISSION_ITEMS)
        assert count(m, FENCE) == len(FENCE_ITEMS)
        # armed, storage is busy (PX4's TEMPORARILY_REJECTED)
        assert command(m, 400, 1) == 0
        assert command(m, 245, 2) == mavutil.mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        assert command(m, 400, 0) == 0
        # reset to the defaults, then the file follows
        assert command(m, 245, 2) == 0
        assert abs(param(m, "MPC_XY_CRUISE") - default_cruise) < 1e-4
        time.sleep(1.0)
        assert command(m, 245, 0) == 0
        assert abs(param(m, "MPC_XY_CRUISE") - default_cruise) < 1e-4
    finally:
        svc.stop()


def test_a_corrupt_state_file_is_set_aside_with_a_clear_line(tmp_path):
    state = tmp_path / "state"
    state.mkdir()
    (state / "vehicle-state.json").write_text('{"version": 1, "params": {"MPC_XY_CRUISE": ')
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    try:
        m, _ = connect(svc)
        assert abs(param(m, "MPC_XY_CRUISE") - 5.0) < 1e-4
    finally:
        svc.stop()
    err = svc.proc.stderr.read()
    assert "vehicle-state.json" in err and "set aside as" in err, err
    assert len(glob.glob(str(state / "vehicle-state.json.corrupt-*"))) == 1


def test_a_kill_9_during_writes_leaves_the_old_state_or_the_new_never_a_torn_one(tmp_path):
    """Parameters change every few milliseconds (the saver rewrites the file
    four times a second) and the service is killed at a random moment, five
    times: the state file always parses, and holds one of the values sent."""
    import json
    import random
    import threading

    state = tmp_path / "state"
    rng = random.Random(7)
    sent = set()
    for round_ in range(5):
        svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
        m, _ = connect(svc)
        stop = threading.Event()

        def spam():
            k = 0
            while not stop.is_set():
                v = 4.0 + (round_ * 1000 + k) % 997 / 100.0
                sent.add(round(v, 4))
                try:
                    m.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", v, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
                except OSError:
                    return
                k += 1
                time.sleep(0.003)

        th = threading.Thread(target=spam, daemon=True)
        th.start()
        time.sleep(rng.uniform(0.4, 1.5))
        svc.proc.kill()
        svc.proc.wait(timeout=10)
        stop.set()
        th.join(timeout=5)
        saved = json.loads((state / "vehicle-state.json").read_text())
        assert saved["version"] == 1
        v = saved["params"].get("MPC_XY_CRUISE")
        assert v is None or round(v, 4) in sent, v
