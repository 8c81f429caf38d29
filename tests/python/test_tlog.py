"""Flight logs (.tlog) as a user reads them: pymavlink and mavlogdump.py
parse them, a kill -9 loses at most the last 200 ms, files rotate at their
size limit, and MAVSDK's log_files lists, downloads and erases them."""

import asyncio
import glob
import os
import struct
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from conftest import Service, sim_deadline
from test_mavsdk import wait_for, wait_sim
from test_pymavlink import command, connect, wait_altitude

NAN = float("nan")


def records(path):
    """(timestamp us, frame) of every complete record, and the bytes left over."""
    data = open(path, "rb").read()
    out, i = [], 0
    while i + 8 + 12 <= len(data):
        t = struct.unpack(">Q", data[i:i + 8])[0]
        f = data[i + 8:]
        if f[0] == 0xFD:
            n = 12 + f[1] + (13 if f[2] & 1 else 0)
        elif f[0] == 0xFE:
            n = 8 + f[1]
        else:
            raise AssertionError("no frame at offset %d" % (i + 8))
        if i + 8 + n > len(data):
            break
        out.append((t, f[:n]))
        i += 8 + n
    return out, len(data) - i


def read_all(path):
    m = mavutil.mavlink_connection(path)
    msgs = []
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        msgs.append(msg)
    return msgs


def wait_disarmed(m, sim_s):
    over = sim_deadline(sim_s)
    while not over():
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        if hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            return
    raise AssertionError("still armed")


def test_a_flight_log_holds_the_flight_and_pymavlink_and_mavlogdump_read_it(tmp_path):
    svc = Service(["service.api_target=", 'tlog.dir="%s"' % tmp_path])
    try:
        m, _ = connect(svc)
        assert command(m, 400, 1) == 0
        assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 3.0) == 0
        wait_altitude(m, 3.0, 0.3, 20, svc)
        assert command(m, 21, NAN, NAN, NAN, NAN, NAN, NAN, NAN) == 0
        wait_disarmed(m, 40)
        time.sleep(0.3)
    finally:
        svc.stop()
    logs = sorted(glob.glob(str(tmp_path / "*.tlog")))
    assert len(logs) == 1, logs  # one flight, arming to disarming
    recs, rest = records(logs[0])
    assert rest == 0 and len(recs) > 100
    ts = [t for t, _ in recs]
    assert ts == sorted(ts)
    msgs = read_all(logs[0])
    assert len(msgs) == len(recs)
    kinds = {msg.get_type() for msg in msgs}
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "COMMAND_ACK", "COMMAND_LONG", "STATUSTEXT"} <= kinds, kinds
    # the frames received are there too: our land command and its answer
    land = [x for x in msgs if x.get_type() == "COMMAND_LONG" and x.command == 21]
    acks = [x for x in msgs if x.get_type() == "COMMAND_ACK" and x.command == 21]
    assert land and acks and land[0]._timestamp <= acks[0]._timestamp
    assert any(x.get_type() == "STATUSTEXT" and "Landed" in x.text for x in msgs)
    dump = subprocess.run([os.path.join(os.path.dirname(sys.executable), "mavlogdump.py"),
                           "--types", "HEARTBEAT", logs[0]], capture_output=True, text=True, timeout=60)
    assert dump.returncode == 0, dump.stderr
    assert dump.stdout.count("HEARTBEAT") >= 3


def test_a_kill_9_loses_at_most_200_ms_and_leaves_a_log_read_to_its_end(tmp_path):
    svc = Service(["service.api_target=", 'tlog.dir="%s"' % tmp_path, "tlog.split=run"])
    m, _ = connect(svc)
    # telemetry streams to us; let it run, then kill without warning
    t_end = time.time() + 2.0
    while time.time() < t_end:
        m.recv_match(blocking=True, timeout=0.1)
    t_kill = time.time()
    svc.proc.kill()
    svc.proc.wait(timeout=10)
    logs = glob.glob(str(tmp_path / "*.tlog"))
    assert len(logs) == 1
    recs, rest = records(logs[0])
    assert rest == 0, "a partial record at the end (%d bytes)" % rest
    msgs = read_all(logs[0])
    assert len(msgs) == len(recs) > 50
    lost = t_kill - recs[-1][0] / 1e6
    assert lost < 0.2, "the last record is %.3f s before the kill" % lost


def test_log_files_rotate_at_their_size_limit_and_the_oldest_go(tmp_path):
    svc = Service(["service.api_target=", 'tlog.dir="%s"' % tmp_path, "tlog.split=run",
                   "tlog.max_file_mb=0.02", "tlog.max_files=3"])
    try:
        m, _ = connect(svc)
        # about 10 kB/s of telemetry: several 20 kB files
        end = time.time() + 8
        while time.time() < end:
            m.recv_match(blocking=True, timeout=0.1)
            if len(glob.glob(str(tmp_path / "*.tlog"))) >= 3:
                sizes = [os.path.getsize(p) for p in sorted(glob.glob(str(tmp_path / "*.tlog")))]
                if sizes[0] >= 20000:
                    break
    finally:
        svc.stop()
    logs = sorted(glob.glob(str(tmp_path / "*.tlog")))
    assert len(logs) == 3, logs
    for p in logs[:-1]:
        assert 20000 <= os.path.getsize(p) < 20000 + 400, (p, os.path.getsize(p))
    for p in logs:
        recs, rest = records(p)
        assert rest == 0 and len(read_all(p)) == len(recs)


async def mavsdk_logs(url, speed, folder, tmp):
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.log_files import LogFilesAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        action, tel, logs = ActionAsync(system), TelemetryAsync(system), LogFilesAsync(system)
        # no flight yet: no logs
        with pytest.raises(Exception):
            await logs.get_entries()
        async def healthy():
            h = await tel.health()
            return h.is_global_position_ok and h.is_home_position_ok
        assert await wait_for(healthy, 10)
        await action.set_takeoff_altitude(3.0)
        await action.arm()
        await action.takeoff()
        over = sim_deadline(6.0)
        while not over():
            await asyncio.sleep(0.02)
        await action.land()
        async def disarmed():
            return not await tel.armed()
        assert await wait_sim(disarmed, 40)
        await asyncio.sleep(0.3)
        entries = await logs.get_entries()
        assert len(entries) == 1, entries
        e = entries[0]
        on_disk = sorted(glob.glob(os.path.join(folder, "*.tlog")))
        assert e.size_bytes == os.path.getsize(on_disk[0]) > 46080, e.size_bytes  # more than one chunk
        assert e.date.startswith(time.strftime("%Y-", time.gmtime())), e.date
        path = os.path.join(tmp, "downloaded.tlog")
        last = None
        async for result, progress in logs.download_log_file(e, path):
            last = progress.progress
        assert last == pytest.approx(1.0)
        assert open(path, "rb").read() == open(on_disk[0], "rb").read()
        assert len(read_all(path)) > 100
        await logs.erase_all_log_files()
        await asyncio.sleep(0.5)
        assert glob.glob(os.path.join(folder, "*.tlog")) == []


def test_mavsdk_log_files_lists_downloads_and_erases_the_flight(tmp_path):
    folder = tmp_path / "logs"
    # with ULog off, the log protocol serves the .tlogs
    svc = Service(["service.api_target=", 'tlog.dir="%s"' % folder, "ulog.mode=off"])
    try:
        asyncio.run(asyncio.wait_for(
            mavsdk_logs("udpout://127.0.0.1:%d" % svc.api_port, svc.speed, str(folder), str(tmp_path)), 120))
    finally:
        svc.stop()
