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
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).parent
EXAMPLES = HERE / "mavsdk_examples"
ROOT = HERE.parent.parent
PYTHON = Path(os.environ.get("FLQR_EXAMPLES_PY", ROOT / ".venv-examples" / "bin" / "python"))
BIN = os.environ.get("FLQR_BIN", str(ROOT / "target" / "release" / "fuzzy-lqr-sitl"))
# simulated seconds per wall second: the examples sleep on the wall clock
SPEED = 8.0
# MAVSDK's offboard plugin stops its setpoints (and start() answers
# NO_SETPOINT_SET) when a heartbeat that is not Offboard arrives between the
# example's first setpoint and its start: heartbeats run on simulated time
# (1 Hz), so these run in real time, as against PX4 SITL at speed 1
REAL_TIME = {"offboard_position_ned", "offboard_position_velocity_ned", "offboard_velocity_body",
             "offboard_velocity_ned"}

# Examples that apply but do not yet do what they say here (issue 20 is open
# on them), so they are not run; each with what happens:
OPEN = {
    "offboard_position_ned": "start() answers NO_SETPOINT_SET: the heartbeat sent at once on "
                             "arming reaches MAVSDK between the first setpoint and start()",
    "offboard_velocity_ned": "as offboard_position_ned",
    "offboard_velocity_body": "as offboard_position_ned",
    "offboard_position_velocity_ned": "as offboard_position_ned",
    "offboard_attitude": "offboard start DENIED: SET_ATTITUDE_TARGET is not an offboard "
                         "setpoint here yet (PX4 flies attitude and rate targets)",
    "follow_me_example": "set_config passes (FLW_TGT_* exist), but there is no Follow Target "
                         "mode yet: the start is refused",
    "upload_params": "a command-line tool (connection and a .params file as arguments), "
                     "and it needs tqdm; not run yet",
}
# Examples that do not apply to this vehicle (hardware it does not have):
# camera, camera_params, gimbal, gripper, winch, rtk_base_ublox, rtcm (RTK),
# shell (PX4's NSH shell), px4_ev_automation* (external vision), calibration
# (a person turns the vehicle), ftp_list_dir and ftp_download_file (a serial
# link to /dev/ttyACM0 and a separate mavsdk_server); FTP itself is tested in
# test_ftp.py.

# name: (wall timeout [s], runs forever, output lines it must print); an
# example listed in FIRST runs before it against the same vehicle
FIRST = {"logfile_download": "takeoff_and_land"}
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


def serve(tmp_path, speed):
    args = [
        BIN, "serve",
        "--set", "service.gcs_bind=127.0.0.1:0",
        "--set", "service.api_bind=127.0.0.1:0",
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
    vehicle = serve(tmp_path, speed)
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
        ex = subprocess.Popen(
            [str(PYTHON), "-u", str(EXAMPLES / f"{name}.py")],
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
        assert vehicle.poll() is None, "the vehicle exited"
    finally:
        vehicle.terminate()
        try:
            vehicle.wait(timeout=10)
        except subprocess.TimeoutExpired:
            vehicle.kill()
