"""MAVSDK-Python's published examples, run unmodified against `serve`.

The examples (tests/python/mavsdk_examples/, MAVSDK-Python tag 3.15.3, BSD-3,
see README.md there) are the scripts a PX4 user runs first. Each connects
with `udpin://0.0.0.0:14540`, the port PX4 SITL's API link sends to, so they
run one at a time against a vehicle started on its defaults whose API link
sends there. They run in their own venv (`.venv-examples`, mavsdk 3.15.3: the
gRPC package whose API they are written for; `mavsdk` 4 is a different API).

Each example's entry says what it must show: its exit status (or, for the
ones that stream forever, that it ran until stopped), lines of its output,
and what the vehicle did (seen by a pymavlink ground station on the GCS link).
"""
import os
import shutil
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import free_udp_port

HERE = Path(__file__).parent
EXAMPLES = HERE / "mavsdk_examples"
ROOT = HERE.parent.parent
PYTHON = Path(os.environ.get("FLQR_EXAMPLES_PY", ROOT / ".venv-examples" / "bin" / "python"))
BIN = os.environ.get("FLQR_BIN", str(ROOT / "target" / "release" / "fuzzy-lqr-sitl"))
# simulated seconds per wall second: the examples sleep on the wall clock
SPEED = 8.0
# MAVSDK's offboard plugin stops its setpoints (and start() answers
# NO_SETPOINT_SET) when a heartbeat that is not Offboard arrives between the
# example's first setpoint and its start(), a window of a few milliseconds.
# The vehicle sends its 1 Hz HEARTBEAT and no extra one on arming, as PX4
# does, so (as against PX4 SITL) the window is crossed about once in 300
# runs. These run in real time: MAVSDK's setpoints and its 3 s grace after
# start() are wall-clock, the vehicle's offboard timeout simulated
REAL_TIME = {"offboard_attitude", "offboard_position_ned", "offboard_position_velocity_ned",
             "offboard_velocity_body", "offboard_velocity_ned"}
# what no example may print: the offboard examples print this and disarm
# when start() or stop() is refused, and still exit 0
REFUSED = ["failed with error code"]

# Examples that apply but do not yet do what they say here, so they are not
# run; each with what happens (none now)
OPEN = {}
# Examples that do not apply to this vehicle (hardware it does not have):
# camera, camera_params, gimbal, gripper, winch, rtk_base_ublox, rtcm (RTK),
# shell (PX4's NSH shell), px4_ev_automation* (external vision), calibration
# (a person turns the vehicle), ftp_list_dir and ftp_download_file (a serial
# link to /dev/ttyACM0 and a separate mavsdk_server); FTP itself is tested in
# test_ftp.py.

# name: (wall timeout [s], runs forever, output lines it must print); an
# example listed in FIRST runs before it against the same vehicle
FIRST = {"logfile_download": "takeoff_and_land"}
# command-line examples: their arguments ({dir}: where the example runs)
ARGS = {"upload_params": ["udpin://0.0.0.0:14540", "{dir}/upload_params.params"]}
DATA = HERE / "data"
# what the vehicle must hold after the example, read by a pymavlink ground
# station: {name: value} (upload_params: the file's values, its unknown
# name skipped, as the example skips names the vehicle does not list)
AFTER = {"upload_params": {"COM_RCL_EXCEPT": 4, "MIS_TAKEOFF_ALT": 4.0, "MPC_XY_CRUISE": 7.0,
                           "NAV_ACC_RAD": 3.0, "SYS_FAILURE_EN": 1}}
CASES = {
    "firmware_version": (60, False, ["flight_sw_major"]),
    "all_params": (90, False, ["MPC_XY_CRUISE", "SYS_FAILURE_EN", "COM_RCL_EXCEPT"]),
    "telemetry": (20, True, ["Battery:", "GPS info:", "In air: False"]),
    "telemetry_flight_mode": (20, True, ["FlightMode: HOLD"]),
    "telemetry_is_armed_is_in_air": (20, True, ["Is_armed: False", "Is_in_air: False"]),
    "highres_imu": (20, True, ["HIGHRES_IMU (105)", "Z Acceleration"]),
    "takeoff_and_land": (120, False, ["-- Arming", "-- Taking off", "-- Landing"]),
    "telemetry_takeoff_and_land": (120, False, ["-- Arming", "-- Landing"]),
    "goto": (120, True, ["-- Arming", "-- Taking off"]),
    "geofence": (60, False, ["Geofence uploaded!"]),
    "logfile_download": (120, False, ["Downloading: log", "100 %"]),
    "send_status_message": (30, False, []),
    "do_orbit": (150, False, ["--- Landing"]),
    "failure_injection": (120, False, ["-- Injecting GPS failure"]),
    "mission": (240, False, ["-- Starting mission"]),
    "mission_raw": (120, False, []),
    "mission_import": (120, False, []),
    "manual_control": (60, True, []),
    "show_debug_output": (20, True, []),
    "telemetry_status_text": (20, True, []),
    "transponder": (20, True, []),
    "tune": (30, False, []),
    "upload_params": (120, False, ["Connected to the Vehicle", "Params uploaded!"]),
    # FLW_TGT_ALT_M 2 with the targets at 480 m AMSL and home at 488 m:
    # the follow height 8 m above the target is the ground, so the vehicle
    # hovers at PX4's 1 m safety altitude until stop() (as PX4 SITL does);
    # set_target_location raises unless MAVSDK saw Follow Target in the
    # heartbeat (main 4, sub 8)
    "follow_me_example": (120, False, ["-- Starting Follow Me Mode", "-- Following Target",
                                       "-- Stopping Follow Me Mode", "-- Landing"]),
    # normalized thrust as PX4 counts it (1: the most the input constraint
    # allows): serve's x500 hovers at about 0.56 of it, so the example's
    # 60-70 % climbs gently, as on PX4's x500 (MPC_THR_HOVER 0.60)
    "offboard_attitude": (60, False, ["-- Starting offboard", "-- Roll -30 at 60% thrust",
                                      "-- Stopping offboard"]),
    "offboard_position_ned": (110, False, ["-- Starting offboard", "-- Stopping offboard"]),
    "offboard_velocity_ned": (90, False, ["-- Starting offboard", "-- Stopping offboard"]),
    "offboard_velocity_body": (120, False, ["-- Starting offboard", "-- Fly a circle sideways",
                                            "-- Stopping offboard"]),
    "offboard_position_velocity_ned": (90, False, ["-- Starting offboard",
                                                    "-- Stopping offboard"]),
}


def _port_free(port):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(("0.0.0.0", port))
        return True
    except OSError:
        return False
    finally:
        s.close()


@pytest.fixture(scope="module", autouse=True)
def examples_python():
    if not PYTHON.exists():
        pytest.fail(f"{PYTHON} missing: tools/test.sh sets up .venv-examples "
                    "(tests/python/mavsdk_examples/requirements.txt)")
    if not _port_free(14540):
        pytest.fail("UDP 14540 is taken: the examples listen there (stop the PX4 SITL or "
                    "fuzzy-lqr-sitl instance that owns it)")


def _read_params(port, names):
    """Each parameter's value as a ground station reads it (PARAM_REQUEST_READ)."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % port, source_system=255,
                                   source_component=190)
    try:
        m.mav.heartbeat_send(6, 8, 0, 0, 0)
        assert m.wait_heartbeat(timeout=5) is not None, "no heartbeat on the GCS link"
        out = {}
        for name in names:
            for _ in range(3):
                m.mav.param_request_read_send(1, 1, name.encode(), -1)
                v = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
                while v is not None and v.param_id != name:
                    v = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=2)
                if v is not None:
                    # PX4 encodes integers byte-wise in the float field
                    ints = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}
                    if v.param_type in ints:
                        raw = struct.pack("<f", v.param_value)
                        n = struct.calcsize(ints[v.param_type])
                        out[name] = struct.unpack(ints[v.param_type], raw[:n])[0]
                    else:
                        out[name] = v.param_value
                    break
        return out
    finally:
        m.close()


def serve(tmp_path, speed, gcs_port=0):
    args = [
        BIN, "serve",
        "--set", f"service.gcs_bind=127.0.0.1:{gcs_port}",
        "--set", "service.api_bind=127.0.0.1:0",
        "--set", "service.payload_bind=",
        "--set", "service.gcs_target=",
        "--set", "service.api_target=127.0.0.1:14540",
        "--set", f"service.speed={speed}",
        "--set", "dashboard.bind=",
        "--state", str(tmp_path / "state"),
    ]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return p


@pytest.mark.parametrize("name", sorted(CASES))
def test_mavsdk_example(name, tmp_path):
    timeout, forever, lines = CASES[name]
    speed = 1.0 if name in REAL_TIME else SPEED
    gcs_port = free_udp_port() if name in AFTER else 0
    vehicle = serve(tmp_path, speed, gcs_port)
    try:
        if name in FIRST:
            first = subprocess.run(
                [str(PYTHON), "-u", str(EXAMPLES / f"{FIRST[name]}.py")], cwd=tmp_path,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                timeout=CASES[FIRST[name]][0])
            assert first.returncode == 0, f"{FIRST[name]} (before {name}):\n{first.stdout[-2000:]}"
            # the vehicle lands and disarms after the script's land command
            time.sleep(30 / speed)
        # examples read their data files from where they run
        for plan in EXAMPLES.glob("*.plan"):
            shutil.copy(plan, tmp_path)
        for f in DATA.glob(f"{name}.*"):
            shutil.copy(f, tmp_path)
        argv = [a.format(dir=tmp_path) for a in ARGS.get(name, [])]
        ex = subprocess.Popen(
            [str(PYTHON), "-u", str(EXAMPLES / f"{name}.py"), *argv],
            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            out, _ = ex.communicate(timeout=timeout)
            ended = True
        except subprocess.TimeoutExpired:
            ex.terminate()
            try:
                out, _ = ex.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                ex.kill()
                out, _ = ex.communicate()
            ended = False
        tail = out[-3000:]
        if forever:
            assert not ended or ex.returncode == 0, f"{name} stopped early:\n{tail}"
        else:
            assert ended, f"{name} did not finish within {timeout} s:\n{tail}"
            assert ex.returncode == 0, f"{name} exited {ex.returncode}:\n{tail}"
        assert "Traceback" not in out, f"{name} raised:\n{tail}"
        for line in lines:
            assert line in out, f"{name}: no '{line}' in its output:\n{tail}"
        for line in REFUSED:
            assert line not in out, f"{name}: '{line}' in its output:\n{tail}"
        assert vehicle.poll() is None, "the vehicle exited"
        if name in AFTER:
            got = _read_params(gcs_port, AFTER[name])
            for k, want in AFTER[name].items():
                assert k in got, f"{name}: {k} not readable after the example"
                assert abs(got[k] - want) < 1e-4, f"{name}: {k} = {got[k]}, the file says {want}"
    finally:
        vehicle.terminate()
        try:
            vehicle.wait(timeout=10)
        except subprocess.TimeoutExpired:
            vehicle.kill()
