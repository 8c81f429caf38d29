"""PX4's parameters over the wire (pymavlink): every one of PX4 v1.16.0's
table (tests/data/px4_params.csv) is listed with PX4's type and default, none
answers DOES_NOT_EXIST, and a write to one that is not emulated is kept and
answered with one STATUSTEXT saying it has no effect."""
import csv
import struct
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from conftest import Service

TABLE = Path(__file__).parent.parent / "data" / "px4_params.csv"
SITL = Path(__file__).parent.parent / "data" / "px4_sitl_defaults.csv"


def connect(service):
    m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % service.gcs_port, source_system=255, source_component=190)
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert m.wait_heartbeat(timeout=5) is not None
    return m


def value(p):
    """PX4 encodes INT32 bytewise in the float field."""
    if p.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32:
        return struct.unpack("<i", struct.pack("<f", p.param_value))[0]
    return p.param_value


@pytest.fixture
def px4_defaults():
    s = Service(["service.api_target="], bench=False)
    yield s
    s.stop()


def test_every_px4_parameter_is_listed_with_its_type_and_default(px4_defaults):
    service = px4_defaults
    rows = list(csv.DictReader(TABLE.open()))
    assert len(rows) > 1000
    m = connect(service)
    m.mav.param_request_list_send(1, 1)
    got, count = {}, None
    end = time.time() + 60
    while time.time() < end and (count is None or len(got) < count):
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if p is not None:
            got[p.param_id] = p
            count = p.param_count
    assert count is not None and len(got) == count, f"{len(got)} of {count}"
    missing = [r["name"] for r in rows if r["name"] not in got]
    assert not missing, missing[:20]
    # types everywhere; defaults where the vehicle does not decide them
    # (the emulated ones follow the configuration: src/service/params tests)
    own = {"BAT1_CAPACITY", "MAV_SYS_ID", "MIS_TAKEOFF_ALT", "MPC_LAND_SPEED", "COM_DISARM_LAND",
           "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "MPC_TILTMAX_AIR", "COM_LOW_BAT_ACT"}
    # PX4 SITL's own settings over the module defaults (rc.mc_defaults, the
    # quadrotor airframe, rcS), each with its script
    sitl = {r["name"]: float(r["value"]) for r in csv.DictReader(SITL.open())}
    for r in rows:
        p = got[r["name"]]
        want_int = r["type"] == "INT32"
        assert (p.param_type == mavutil.mavlink.MAV_PARAM_TYPE_INT32) == want_int, r["name"]
        if r["name"] in own:
            continue
        want = sitl.get(r["name"], float(r["default"]))
        assert abs(value(p) - want) <= 1e-6 * max(1.0, abs(want)), (r["name"], value(p), want)


def test_a_write_to_a_kept_parameter_is_stored_and_said_to_have_no_effect(service):
    m = connect(service)
    for name, v, kind in [("COM_DLL_EXCEPT", 4, "int"), ("MPC_XY_P", 1.25, "float")]:
        if kind == "int":
            raw = struct.unpack("<f", struct.pack("<i", v))[0]
            ptype = mavutil.mavlink.MAV_PARAM_TYPE_INT32
        else:
            raw, ptype = v, mavutil.mavlink.MAV_PARAM_TYPE_REAL32
        m.mav.param_set_send(1, 1, name.encode(), raw, ptype)
        echo, texts = None, []
        end = time.time() + 5
        while time.time() < end and (echo is None or not texts):
            x = m.recv_match(type=["PARAM_VALUE", "STATUSTEXT", "PARAM_ERROR"], blocking=True, timeout=0.5)
            if x is None:
                continue
            assert x.get_type() != "PARAM_ERROR", x
            if x.get_type() == "PARAM_VALUE" and x.param_id == name:
                echo = x
            elif x.get_type() == "STATUSTEXT" and name in x.text:
                texts.append(x.text)
        assert echo is not None and abs(value(echo) - v) < 1e-6, echo
        assert len(texts) == 1 and "no effect" in texts[0], texts
        # and it reads back
        m.mav.param_request_read_send(1, 1, name.encode(), -1)
        back = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
        while back is not None and back.param_id != name:
            back = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
        assert back is not None and abs(value(back) - v) < 1e-6
    # out of PX4's range: refused with the current value
    raw = struct.unpack("<f", struct.pack("<i", 9))[0]
    m.mav.param_set_send(1, 1, b"COM_DLL_EXCEPT", raw, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
    err = m.recv_match(type="PARAM_ERROR", blocking=True, timeout=3)
    assert err is not None
