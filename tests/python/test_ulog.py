"""ULog flight logs as PX4 users read them: MAVSDK's log_files downloads the
log of a flight with a fault, pyulog (and Flight Review's loading path)
reads it, ulog_info / ulog_messages / ulog_params print it, the same file
is under /fs/microsd/log over MAVLink FTP, and a kill -9 leaves a file
pyulog reads to its last whole message."""

import asyncio
import glob
import os
import subprocess
import time

import numpy
import pytest
from pymavlink import mavutil
from pyulog import ULog
from pyulog.px4 import PX4ULog

from conftest import ROOT, Service, sim_deadline, sim_sleep
from test_mavsdk import wait_for, wait_sim
from test_pymavlink import NAN, command, connect, wait_altitude

VENV_BIN = os.path.dirname(__import__("sys").executable)
TOPICS = [
    "vehicle_local_position", "vehicle_attitude", "vehicle_status", "actuator_outputs",
    "sensor_combined", "vehicle_gps_position", "battery_status", "estimator_status",
    "vehicle_land_detected", "vehicle_local_position_groundtruth", "vehicle_attitude_groundtruth",
    "fuzzy_lqr", "fuzzy_membership", "motor_effectiveness",
]


def fly_with_a_fault(svc):
    """Takeoff, the paper's motor fault (every motor loses 20 %), land; the
    telemetry's (time_boot_ms, T) samples."""
    m, _ = connect(svc)
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 4.0) == 0
    wait_altitude(m, 4.0, 0.3, 30, svc)
    assert command(m, 420, 101, 5, 0, 0.2) == 0
    t_samples = []
    over = sim_deadline(6.0)
    while not over():
        msg = m.recv_match(type="NAMED_VALUE_FLOAT", blocking=True, timeout=0.5)
        if msg is not None and msg.name == "T":
            t_samples.append((msg.time_boot_ms, msg.value))
    assert command(m, 21) == 0
    over = sim_deadline(40.0)
    while not over():
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        if hb is not None and hb.get_srcSystem() == 1 and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            break
    else:
        raise AssertionError("still armed")
    return t_samples


async def download(url, folder):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.ftp import FtpAsync
    from mavsdk.asyncio.plugins.log_files import LogFilesAsync

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        logs, ftp = LogFilesAsync(system), FtpAsync(system)
        entries = await logs.get_entries()
        assert len(entries) == 1, entries
        path = os.path.join(folder, "flight.ulg")
        async for _result, _progress in logs.download_log_file(entries[0], path):
            pass
        # the same file over FTP, where PX4 keeps it
        days = (await ftp.list_directory("/fs/microsd/log")).entries
        day = [d.name for d in days if d.entry_type.name == "DIRECTORY"][0]
        files = (await ftp.list_directory("/fs/microsd/log/" + day)).entries
        name = [f.name for f in files if f.name.endswith(".ulg")][0]
        sub = os.path.join(folder, "ftp")
        os.makedirs(sub)
        async for _ in ftp.download("/fs/microsd/log/%s/%s" % (day, name), sub, True):
            pass
        return path, os.path.join(sub, name)


def test_a_downloaded_ulog_of_a_flight_with_a_fault_reads_in_pyulog_with_every_topic(tmp_path):
    state = tmp_path / "state"
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    try:
        t_samples = fly_with_a_fault(svc)
        time.sleep(0.5)
        path, via_ftp = asyncio.run(asyncio.wait_for(
            download("udpout://127.0.0.1:%d" % svc.api_port, str(tmp_path)), 120))
    finally:
        svc.stop()
    assert open(path, "rb").read() == open(via_ftp, "rb").read()
    on_disk = glob.glob(str(state / "rootfs/fs/microsd/log/*/*.ulg"))
    assert len(on_disk) == 1 and open(on_disk[0], "rb").read() == open(path, "rb").read()
    u = ULog(path)
    assert not u.file_corruption
    names = {d.name for d in u.data_list}
    assert set(TOPICS) <= names, set(TOPICS) - names
    for d in u.data_list:
        ts = d.data["timestamp"]
        assert len(ts) > 100, d.name
        assert (ts[1:] >= ts[:-1]).all(), "%s: timestamps go back" % d.name
    # simulated microseconds: the log spans the flight, arming to disarming
    span = (u.last_timestamp - u.start_timestamp) / 1e6
    assert 10 < span < 80, span
    assert u.msg_info_dict["sys_name"] == "PX4"
    assert "MPC_XY_CRUISE" in u.initial_parameters
    texts = [m.message for m in u.logged_messages]
    assert any("Motor" in t or "motor" in t or "fault" in t.lower() for t in texts), texts
    # the fuzzy-LQR's T in the log is the T the telemetry showed
    lqr = u.get_dataset("fuzzy_lqr").data
    # records every 20 ms of simulated time exactly (the simulation thread
    # takes them, whatever the wall clock and the speed factor do)
    gaps = numpy.diff(lqr["timestamp"].astype(numpy.int64))
    assert (numpy.abs(gaps - 20000) <= 1).all(), sorted(set(gaps.tolist()))[:10]
    assert len(t_samples) > 10
    ts_ms = lqr["timestamp"] / 1000.0
    for ms, val in t_samples:
        # the records on either side of the sample's time: T between them
        before, after = ts_ms <= ms, ts_ms >= ms
        if not before.any() or not after.any():
            continue
        i, j = before.nonzero()[0][-1], after.nonzero()[0][0]
        lo, hi = min(lqr["t"][i], lqr["t"][j]), max(lqr["t"][i], lqr["t"][j])
        assert lo - 0.02 <= val <= hi + 0.02, (ms, val, lo, hi)
    # the fault shows in the motors' effectiveness
    eff = u.get_dataset("motor_effectiveness").data
    assert eff["effectiveness[0]"].min() < 0.85 < eff["effectiveness[0]"].max()
    # Flight Review's loading path: pyulog, then the PX4 helper's Euler angles
    PX4ULog(u).add_roll_pitch_yaw()
    att = u.get_dataset("vehicle_attitude").data
    assert "roll" in att and abs(att["roll"]).max() < 0.6
    # pyulog's command-line tools read it
    for tool, want in (("ulog_info", "vehicle_local_position"), ("ulog_messages", "logging started"),
                       ("ulog_params", "MPC_XY_CRUISE")):
        out = subprocess.run([os.path.join(VENV_BIN, tool), path], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, (tool, out.stderr)
        assert want in out.stdout, (tool, out.stdout[:500])


def test_a_kill_9_leaves_a_ulog_read_to_its_last_whole_message(tmp_path):
    state = tmp_path / "state"
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state, "ulog.mode=run"])
    m, _ = connect(svc)
    sim_sleep(svc, 3.0)
    svc.proc.kill()
    svc.proc.wait(timeout=10)
    logs = glob.glob(str(state / "rootfs/fs/microsd/log/*/*.ulg"))
    assert len(logs) == 1
    u = ULog(logs[0])
    pos = u.get_dataset("vehicle_local_position").data
    # about 50 records a simulated second up to the kill (at most 100 ms lost)
    assert len(pos["timestamp"]) > 100
    assert (pos["timestamp"][1:] > pos["timestamp"][:-1]).all()
