"""MAVLink FTP with MAVSDK-Python's `ftp` plugin, as a PX4 user would: list,
upload, download (burst and plain), CRC compare, remove, the sandbox's
refusals, PX4's packed parameter file, and the parameter metadata that
COMPONENT_METADATA points at."""

import asyncio
import json
import os
import struct
import zlib

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.ftp import FtpAsync, FtpError
from mavsdk.asyncio.plugins.param import ParamAsync
from pymavlink import mavutil

from test_pymavlink import command, connect


DOWNLOADED = {}


def px4_crc(b):
    """PX4's CRC-32 (MAVLink FTP, component metadata)."""
    return zlib.crc32(b, 0xFFFFFFFF) ^ 0xFFFFFFFF


def entries(listing):
    """(name, is_dir, size) of a MAVSDK directory listing (either API)."""
    out = []
    if hasattr(listing, "entries"):
        for e in listing.entries:
            kind = e.entry_type.name
            out.append((e.name, "DIRECTORY" in kind, getattr(e, "size_bytes", getattr(e, "size", 0))))
    else:
        out += [(d, True, 0) for d in listing.dirs]
        for f in listing.files:
            name, _, size = f.partition("\t")
            out.append((name, False, int(size or 0)))
    return out


async def transfer(gen):
    last = None
    async for item in gen:
        last = item
    return last


def unpack_param_pck(b):
    """PX4's @PARAM/param.pck, read as QGroundControl reads it."""
    magic, num, total = struct.unpack_from("<HHH", b, 0)
    assert magic in (0x671B, 0x671C), hex(magic)
    assert num == total
    i, prev, out = 6, "", {}
    while len(out) < num:
        while b[i] == 0:
            i += 1
        t, ni = b[i], b[i + 1]
        common, n = ni & 15, (ni >> 4) + 1
        name = prev[:common] + b[i + 2 : i + 2 + n].decode()
        i += 2 + n
        kind = t & 15
        fmt = {3: "<i", 4: "<f"}[kind]
        (v,) = struct.unpack_from(fmt, b, i)
        i += 4
        if (t >> 4) & 1:
            i += 4
        out[name] = (kind, v)
        prev = name
    assert i == len(b), (i, len(b))
    return out


async def ftp_session(url, tmp):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        ftp, param = FtpAsync(system), ParamAsync(system)
        top = {n for n, _, _ in entries(await ftp.list_directory("/"))}
        assert {"etc", "fs"} <= top, top
        # upload, list, compare, download both ways, remove
        body = os.urandom(20_000)
        local = tmp / "payload.bin"
        local.write_bytes(body)
        await transfer(ftp.upload(str(local), "/fs/microsd"))
        listed = entries(await ftp.list_directory("/fs/microsd"))
        assert ("payload.bin", False, len(body)) in listed or any(
            n == "payload.bin" and not d for n, d, _ in listed
        ), listed
        assert await ftp.are_files_identical(str(local), "/fs/microsd/payload.bin")
        for burst, sub in ((True, "burst"), (False, "plain")):
            d = tmp / sub
            d.mkdir()
            await transfer(ftp.download("/fs/microsd/payload.bin", str(d), burst))
            assert (d / "payload.bin").read_bytes() == body, sub
        await ftp.remove_file("/fs/microsd/payload.bin")
        assert not any(n == "payload.bin" for n, _, _ in entries(await ftp.list_directory("/fs/microsd")))
        # the sandbox: no way out, no writes outside /fs/microsd
        for bad in ("/fs/microsd/../../..", "/../../etc"):
            with pytest.raises(FtpError):
                await ftp.list_directory(bad)
        with pytest.raises(FtpError):
            await transfer(ftp.download("/../../../etc/passwd", str(tmp), False))
        with pytest.raises(FtpError):
            await transfer(ftp.upload(str(local), "/etc"))
        # PX4's packed parameter file is the live list
        pd = tmp / "pck"
        pd.mkdir()
        await transfer(ftp.download("@PARAM/param.pck", str(pd), True))
        packed = unpack_param_pck((pd / "param.pck").read_bytes())
        live = await param.get_all_params()
        want = {p.name: (3, p.value) for p in live.int_params}
        want.update({p.name: (4, p.value) for p in live.float_params})
        assert set(packed) == set(want)
        for name, (kind, v) in want.items():
            assert packed[name][0] == kind, name
            assert packed[name][1] == pytest.approx(v, rel=1e-6, abs=1e-6), name
        # the metadata COMPONENT_METADATA names, downloaded over FTP
        md = tmp / "meta"
        md.mkdir()
        await transfer(ftp.download("/etc/extras/component_general.json", str(md), False))
        DOWNLOADED["general"] = (md / "component_general.json").read_bytes()
        general = json.loads(DOWNLOADED["general"])
        assert general["version"] == 1
        uri = [t["uri"] for t in general["metadataTypes"] if t["type"] == 1][0]
        assert uri.startswith("mftp://")
        await transfer(ftp.download(uri[len("mftp://") :], str(md), False))
        raw = (md / os.path.basename(uri)).read_bytes()
        assert [t["fileCrc"] for t in general["metadataTypes"] if t["type"] == 1][0] == px4_crc(raw)
        meta = json.loads(raw)
        by_name = {p["name"]: p for p in meta["parameters"]}
        assert set(by_name) == set(want)
        for name, (kind, v) in want.items():
            m = by_name[name]
            assert m["type"] == ("Int32" if kind == 3 else "Float"), (name, m["type"])
            # a fresh vehicle: every value is its default, within the range
            assert m["default"] == pytest.approx(v, rel=1e-6, abs=1e-6), name
            assert m["min"] - 1e-6 <= v <= m["max"] + 1e-6, (name, v, m["min"], m["max"])
        return general


def test_mavsdk_ftp_lists_transfers_removes_and_serves_the_parameters(service, tmp_path):
    general = asyncio.run(
        asyncio.wait_for(ftp_session("udpout://127.0.0.1:%d" % service.api_port, tmp_path), 120)
    )
    # COMPONENT_METADATA (REQUEST_MESSAGE 397) names the same file, with its CRC
    m, _ = connect(service)
    assert command(m, 512, 397) == 0
    # pymavlink's bundled dialect predates message 397: read it raw
    cm = m.recv_match(type=["COMPONENT_METADATA", "UNKNOWN_397"], blocking=True, timeout=5)
    assert cm is not None
    buf = bytes(cm.get_msgbuf())
    payload = buf[10 : 10 + buf[1]].ljust(108, b"\0")
    (crc,) = struct.unpack_from("<I", payload, 4)
    uri = payload[8:108].split(b"\0")[0].decode()
    assert uri == "mftp://etc/extras/component_general.json"
    # the CRC is PX4's (zlib's without its pre- and post-inversion) of the file
    assert crc == px4_crc(DOWNLOADED["general"]) != 0, hex(crc)
    m.mav.command_long_send(m.target_system, m.target_component, 520, 0, 1, 0, 0, 0, 0, 0, 0)
    caps = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=5)
    assert caps is not None and caps.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_FTP
