"""SETUP_SIGNING as MAVProxy's `signing setup PASS` + `signing key PASS` do
it (the key is sha256 of the passphrase, sent with the current timestamp,
then the ground station signs): the vehicle signs from then on, a signed
client flies it, an unsigned one is refused, a restart with the same
--state keeps the key, and the request is refused while armed."""

import hashlib
import os
import stat
import time

import pytest
from pymavlink import mavutil

from conftest import Service
from test_pymavlink import NAN, command

KEY = hashlib.sha256(b"fuzzy passphrase").digest()


@pytest.fixture(autouse=True)
def mavlink2():
    old = os.environ.get("MAVLINK20")
    os.environ["MAVLINK20"] = "1"  # signing needs pymavlink's MAVLink 2 module
    yield
    if old is None:
        os.environ.pop("MAVLINK20", None)
    else:
        os.environ["MAVLINK20"] = old


def client(svc, sysid, key=None):
    m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % svc.gcs_port, source_system=sysid,
                                   source_component=190, dialect="common")
    if key is not None:
        m.setup_signing(key, sign_outgoing=True)
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return m


def text(m, needle, timeout=5):
    t_end = time.time() + timeout
    while time.time() < t_end:
        s = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
        if s is not None and needle in s.text:
            return s.text
    raise AssertionError("no STATUSTEXT with %r" % needle)


def signing_setup(m):
    """MAVProxy's `signing setup`: SETUP_SIGNING to the vehicle, then sign."""
    epoch = 1420070400
    ts = int((time.time() - epoch) * 1e5)
    m.mav.setup_signing_send(1, 1, KEY, ts)


# Once the vehicle signs, the fixture's unsigned clock connection hears
# nothing: these waits are for a state, bounded generously in wall time.
def wait_armable(m):
    t_end = time.time() + 30
    while time.time() < t_end:
        s = m.recv_match(type="SYS_STATUS", blocking=True, timeout=1)
        if s is not None and s.onboard_control_sensors_health & (1 << 28):
            return
    raise AssertionError("never armable")


def wait_up(m, alt):
    t_end = time.time() + 30
    while time.time() < t_end:
        g = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
        if g is not None and abs(g.relative_alt / 1000.0 - alt) < 0.3:
            return
    raise AssertionError("never reached %.1f m" % alt)


def test_signing_set_up_from_the_ground_station_flies_signed_and_survives_a_restart(tmp_path):
    state = tmp_path / "state"
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    try:
        m = client(svc, 255)
        assert m.wait_heartbeat(timeout=5) is not None
        signing_setup(m)
        assert "Signing key set" in text(m, "Signing")
        m.setup_signing(KEY, sign_outgoing=True)
        m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        assert hb is not None and hb.get_signed(), "the vehicle does not sign"
        key_file = state / "signing.key"
        assert key_file.read_bytes()[:32] == KEY
        assert stat.S_IMODE(os.stat(key_file).st_mode) == 0o600
        # a signed client flies it: takeoff, and the request is refused armed
        wait_armable(m)
        assert command(m, 400, 1) == 0
        assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 3.0) == 0
        wait_up(m, 3.0)
        signing_setup(m)
        assert "armed" in text(m, "Signing setup refused")
        assert command(m, 21) == 0
        # an unsigned client gets nothing: no peer, no answer
        bad = client(svc, 254)
        bad.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert bad.recv_match(type=["HEARTBEAT", "COMMAND_ACK"], blocking=True, timeout=2) is None
    finally:
        svc.stop()
    # the same state folder: the key holds after a restart
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    try:
        m = client(svc, 255, KEY)
        hb = m.wait_heartbeat(timeout=5)
        assert hb is not None and hb.get_signed()
        assert command(m, 512, 148) == 0
        bad = client(svc, 254)
        bad.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert bad.recv_match(type=["HEARTBEAT", "COMMAND_ACK"], blocking=True, timeout=2) is None
        # an all-zero key, signed, switches signing off
        m.mav.setup_signing_send(1, 1, bytes(32), 0)
        m.disable_signing()  # the answer comes unsigned
        assert "disabled" in text(m, "Signing")
        assert not (state / "signing.key").exists()
    finally:
        svc.stop()


def test_mavproxy_in_tmux_sets_up_signing_and_flies_a_takeoff_and_landing_signed(tmp_path):
    """MAVProxy 1.8.75, driven in tmux as a user types: `signing setup`,
    `signing key`, `arm throttle`, `takeoff 3`, `long NAV_LAND`; its parameter
    download goes over MAVLink FTP (`@PARAM/param.pck`)."""
    import shutil
    import subprocess
    import sys

    tmux = shutil.which("tmux")
    assert tmux, "tmux is missing (tools/test.sh installs it)"
    mavproxy = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    assert os.path.exists(mavproxy), "MAVProxy is missing from the test venv"
    state = tmp_path / "state"
    svc = Service(["service.api_target=", 'service.state_dir="%s"' % state])
    session = "flqr-mavproxy-%d" % os.getpid()
    log = tmp_path / "mavproxy.out"

    def pane():
        return log.read_text(errors="replace") if log.exists() else ""

    def until(needle, timeout=30):
        t_end = time.time() + timeout
        while time.time() < t_end:
            if needle in pane():
                return
            time.sleep(0.2)
        raise AssertionError("MAVProxy never printed %r:\n%s" % (needle, pane()[-3000:]))

    def type_(line):
        subprocess.run([tmux, "send-keys", "-t", session, line, "Enter"], check=True)

    try:
        cmd = "%s --master=udpout:127.0.0.1:%d --source-system=255 --mav20 --nowait --state-basedir=%s 2>&1 | tee %s" % (
            mavproxy, svc.gcs_port, tmp_path, log)
        subprocess.run([tmux, "new-session", "-d", "-s", session, "-x", "200", "-y", "50", cmd], check=True)
        until("online system 1")
        until("Received")  # the parameter list
        assert "(ftp)" in pane(), pane()[-2000:]
        type_("signing setup fuzzypass")
        until("Signing key set")
        type_("signing key fuzzypass")
        # a signed observer with the same key: the vehicle signs now
        key = hashlib.sha256(b"fuzzypass").digest()
        obs = client(svc, 250, key)
        hb = obs.wait_heartbeat(timeout=5)
        assert hb is not None and hb.get_signed()
        wait_armable(obs)
        type_("arm throttle")
        until("COMPONENT_ARM_DISARM: ACCEPTED")
        type_("takeoff 3")
        until("NAV_TAKEOFF: ACCEPTED")
        wait_up(obs, 3.0)
        until("Takeoff complete")
        type_("long NAV_LAND")
        until("NAV_LAND: ACCEPTED")
        until("Landed", timeout=60)
        assert "FTP: request timed out" not in pane(), pane()[-3000:]
        # an unsigned client is refused
        bad = client(svc, 254)
        bad.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert bad.recv_match(type=["HEARTBEAT", "COMMAND_ACK"], blocking=True, timeout=2) is None
    finally:
        subprocess.run([tmux, "kill-session", "-t", session], capture_output=True)
        svc.stop()
