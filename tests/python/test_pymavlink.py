"""Fly the service with pymavlink, as a script author would."""

import math
import os
import socket
import struct
import threading
import time

from pymavlink import mavutil

from conftest import Service, sim_deadline, sim_sleep

NAN = float("nan")
TEXTS = []


def wait_text(m, needle, timeout=3):
    for t in TEXTS:
        if needle in t:
            TEXTS.remove(t)
            return t
    end = time.time() + timeout
    while time.time() < end:
        st = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
        if st is not None and needle in st.text:
            return st.text
    raise AssertionError("no STATUSTEXT with %r" % needle)


def keep_alive(m, period=1.0):
    """A ground station's 1 Hz heartbeat on `m`, from a daemon thread, as
    QGroundControl and MAVProxy send it: the service forgets a peer silent
    for 10 s of wall time, which a busy machine can reach within one wait
    of simulated time."""
    def run():
        while True:
            try:
                m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            except (OSError, ValueError, AttributeError):
                return
            time.sleep(period)
    threading.Thread(target=run, daemon=True).start()


def big_receive_buffer(m, size=8 << 20):
    """A socket a test leaves unread while it waits (on the browser, on
    simulated time through another link) fills its default 208 KiB with
    telemetry in about two seconds; the kernel then drops what comes next,
    an ACK or a STATUSTEXT among it. Ground stations read continuously;
    a test gives its socket room instead (SO_RCVBUFFORCE as root, else
    SO_RCVBUF up to the system's limit)."""
    for opt in (33, socket.SO_RCVBUF):  # 33: SO_RCVBUFFORCE (Linux)
        try:
            m.port.setsockopt(socket.SOL_SOCKET, opt, size)
            return
        except OSError:
            continue


def drain(m):
    """Reads what is queued on `m`, keeping its STATUSTEXTs for wait_text."""
    while True:
        msg = m.recv_match(blocking=False)
        if msg is None:
            return
        if msg.get_type() == "STATUSTEXT":
            TEXTS.append(msg.text)


def connect(service):
    m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % service.gcs_port, source_system=255, source_component=190)
    big_receive_buffer(m)
    del TEXTS[:]
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    keep_alive(m)
    hb = m.wait_heartbeat(timeout=5)
    assert hb is not None, "no heartbeat"
    wait_armable(m)
    return m, hb


def wait_armable(m, sim_s=10):
    """As a script written for PX4 does before it arms: waits for SYS_STATUS
    to report the pre-arm checks passed (bit 28; the estimator aligns for
    about two simulated seconds after boot, and arming waits for it)."""
    over = sim_deadline(sim_s)
    while not over():
        s = m.recv_match(type="SYS_STATUS", blocking=True, timeout=1)
        if s is not None and s.onboard_control_sensors_health & (1 << 28):
            return
    raise AssertionError("the pre-arm checks never passed")


def command(m, cmd, *params, timeout=3):
    p = list(params) + [0.0] * (7 - len(params))
    drain(m)
    m.mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
    t0 = time.time()
    while time.time() - t0 < timeout:
        ack = m.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if ack is not None and ack.get_type() == "STATUSTEXT":
            # an event can overtake the ACK of the command that caused it
            TEXTS.append(ack.text)
            continue
        if ack is not None and ack.command == cmd:
            assert ack.target_system == 255 and ack.target_component == 190, ack
            return ack.result
    raise AssertionError("no ACK for %d" % cmd)


def altitude(m):
    msg = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=3)
    assert msg is not None
    return msg.relative_alt / 1000.0


def wait_altitude(m, target, tol, sim_s, service):
    over = sim_deadline(sim_s, service)
    alt = None
    while not over():
        alt = altitude(m)
        if abs(alt - target) < tol:
            return alt
    raise AssertionError("altitude %s never within %s of %s" % (alt, tol, target))


def named_values(m, names, timeout=3):
    out = {}
    t0 = time.time()
    while time.time() - t0 < timeout and len(out) < len(names):
        msg = m.recv_match(type="NAMED_VALUE_FLOAT", blocking=True, timeout=0.5)
        if msg is not None and msg.name in names:
            out[msg.name] = msg.value
    return out


def test_identity(service):
    m, hb = connect(service)
    assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
    assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    assert hb.custom_mode == 0x03040000
    assert not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert command(m, 512, 148) == 0
    av = m.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=3)
    assert av is not None and av.capabilities & mavutil.mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    # VIBRATION streams (0.5 Hz): on the ground the metric is the IMU's
    # white noise (typical sensors: a few hundredths to tenths), nothing clips
    vib = m.recv_match(type="VIBRATION", blocking=True, timeout=5)
    assert vib is not None
    for a in (vib.vibration_x, vib.vibration_y, vib.vibration_z):
        assert 0.0 < a < 1.0, vib
    assert (vib.clipping_0, vib.clipping_1, vib.clipping_2) == (0, 0, 0)


def wait_mode(m, name, timeout=3):
    """Waits until pymavlink's own decoding of the heartbeat shows `name`."""
    t_end = time.time() + timeout
    while time.time() < t_end:
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and m.flightmode == name:
            return
    raise AssertionError("mode %s, wanted %s" % (m.flightmode, name))


def mode_ack(m, timeout=3):
    t0 = time.time()
    while time.time() - t0 < timeout:
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
        if ack is not None and ack.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE:
            return ack.result
    raise AssertionError("no ACK for DO_SET_MODE")


def test_mode_changes_by_name(service):
    """pymavlink's set_mode(name) for every mode of PX4's table, as a script
    author (or MAVProxy's `mode NAME`) changes modes."""
    m, _ = connect(service)
    assert m.flightmode == "LOITER"
    assert "RTL" in m.mode_mapping() and "OFFBOARD" in m.mode_mapping()
    assert command(m, 400, 1) == 0
    m.set_mode("TAKEOFF")
    assert mode_ack(m) == 0
    # the takeoff may be over before the next 1 Hz heartbeat (as on PX4):
    # the climb to MIS_TAKEOFF_ALT shows it
    wait_altitude(m, 2.5, 0.1, 15, service)
    for name in ["LOITER", "ALTCTL", "POSCTL", "FOLLOWME", "LOITER"]:
        m.set_mode(name)
        assert mode_ack(m) == 0, name
        wait_mode(m, name)
    # modes this vehicle does not fly are refused, and it keeps its mode
    for name in ["MANUAL", "STABILIZED", "ACRO"]:
        m.set_mode(name)
        assert mode_ack(m) == mavutil.mavlink.MAV_RESULT_DENIED, name
    wait_mode(m, "LOITER")
    # OFFBOARD without a setpoint stream is refused, as PX4 does
    m.set_mode("OFFBOARD")
    assert mode_ack(m) == mavutil.mavlink.MAV_RESULT_DENIED
    # RTL is a mode of its own: reported as RTL while it descends and lands
    # (from 10 m: long enough for the 1 Hz heartbeat to show it at any speed)
    assert command(m, 186, 10.0, 3) == 0  # DO_CHANGE_ALTITUDE, relative frame
    wait_altitude(m, 10.0, 0.1, 20, service)
    m.set_mode("RTL")
    assert mode_ack(m) == 0
    wait_mode(m, "RTL")
    over = sim_deadline(20, service)
    while not over():
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        if hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            break
    else:
        raise AssertionError("not disarmed after RTL")
    assert abs(altitude(m)) < 0.05
    # LAND by name while flying
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 2.0) == 0
    wait_altitude(m, 2.0, 0.1, 15, service)
    m.set_mode("LAND")
    assert mode_ack(m) == 0
    wait_mode(m, "LAND")


def test_arm_takeoff_climb_fault_land(service):
    m, _ = connect(service)
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 3.0) == 0
    wait_altitude(m, 3.0, 0.05, 15, service)
    assert command(m, 186, 5.0, 3) == 0  # DO_CHANGE_ALTITUDE, relative frame
    wait_altitude(m, 5.0, 0.05, 15, service)
    vals = named_values(m, {"T", "K1", "e"})
    assert set(vals) == {"T", "K1", "e"}
    assert 0.0 <= vals["T"] <= 1.0
    # the paper's 20 % loss on all motors (SLOW, param4 unused -> SIM_FAULT_FRAC)
    assert command(m, 420, 101, 5, 0, NAN) == 0
    assert "80 %" in wait_text(m, "Fault injected")
    worst = 0.0
    over = sim_deadline(3.0, service)
    while not over():
        worst = max(worst, abs(altitude(m) - 5.0))
    assert worst < 0.3, worst
    wait_altitude(m, 5.0, 0.03, 10, service)
    p = m.recv_match(type="SERVO_OUTPUT_RAW", blocking=True, timeout=3)
    assert p is not None and 1000 < p.servo1_raw < 2000
    assert command(m, 21, *([NAN] * 7)) == 0
    over = sim_deadline(40, service)
    while not over():
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        if hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            break
    else:
        raise AssertionError("not disarmed after landing")
    ext = m.recv_match(type="EXTENDED_SYS_STATE", blocking=True, timeout=3)
    assert ext.landed_state == mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND
    assert abs(altitude(m)) < 0.01


def climb_timed_on_the_vehicle_clock(speed):
    """A script that keeps time by the vehicle's time_boot_ms, as scripts
    written for PX4's SITL do: takes off to 20 m and, from the first
    position above 2 m, measures the climb rate over 2 s of the vehicle's
    clock, counting the ATTITUDE_QUATERNION samples meanwhile. Returns
    (samples, largest gap between them [ms], climb rate [m/s])."""
    s = Service(["service.api_target="], speed=speed)
    try:
        m, _ = connect(s)
        assert command(m, 400, 1) == 0
        assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 20.0) == 0
        start, last, n, gap = None, None, 0, 0
        guard = time.time() + 60
        while time.time() < guard:
            msg = m.recv_match(type=["ATTITUDE_QUATERNION", "GLOBAL_POSITION_INT"], blocking=True, timeout=1)
            if msg is None:
                continue
            t = msg.time_boot_ms
            if msg.get_type() == "GLOBAL_POSITION_INT":
                alt = msg.relative_alt / 1000.0
                if start is None and alt > 2.0:
                    start, last = (t, alt), t
                elif start is not None and t >= start[0] + 2000:
                    return n, gap, (alt - start[1]) / ((t - start[0]) / 1000.0)
            elif start is not None:
                gap, last = max(gap, t - last), t
                n += 1
        raise AssertionError("the climb never ended at speed %s" % speed)
    finally:
        s.stop()


def test_a_script_timed_on_the_vehicle_clock_flies_the_same_at_speed_1_and_10():
    """Streams keep simulated time, as PX4's SITL does: ATTITUDE_QUATERNION
    at 10 Hz of the vehicle's clock at speed 1 and at speed 10, so a script
    that times itself on time_boot_ms sees the same samples and measures
    the same climb (at a wall-clock rate it would see a tenth of them at
    speed 10, a second of climb apart)."""
    n1, gap1, v1 = climb_timed_on_the_vehicle_clock(1)
    n10, gap10, v10 = climb_timed_on_the_vehicle_clock(10)
    print("speed 1: %d samples, gap %d ms, %.2f m/s; speed 10: %d, %d ms, %.2f m/s" % (n1, gap1, v1, n10, gap10, v10))
    for n, gap in ((n1, gap1), (n10, gap10)):
        # a late sample is caught up (the gap bound leaves room for a busy
        # host; wall-clock streams at speed 10 would leave 1,000 ms)
        assert 19 <= n <= 21 and gap <= 300, (n, gap)
    assert v1 > 1.0, "not climbing: %.2f m/s" % v1
    assert abs(v1 - v10) < 0.1 * v1, (v1, v10)


def test_bad_input_acks(service):
    m, _ = connect(service)
    assert command(m, 31000) == mavutil.mavlink.MAV_RESULT_UNSUPPORTED
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, float("inf")) == mavutil.mavlink.MAV_RESULT_DENIED
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 2.0) == 0
    wait_altitude(m, 2.0, 0.05, 15, service)
    assert command(m, 186, NAN, 3) == mavutil.mavlink.MAV_RESULT_DENIED
    assert command(m, 420, 101, 5, 9) == mavutil.mavlink.MAV_RESULT_DENIED
    assert command(m, 420, 101, 5, 1, float("inf")) == mavutil.mavlink.MAV_RESULT_DENIED
    assert command(m, 400, 0) == mavutil.mavlink.MAV_RESULT_DENIED  # in the air, not forced
    m.write(b"\xfd\x05\x00\x00junk-bytes")
    assert abs(altitude(m) - 2.0) < 0.05


def test_parameters(service):
    m, _ = connect(service)
    m.mav.param_request_list_send(m.target_system, m.target_component)
    seen = {}
    count = None
    t0 = time.time()
    while time.time() - t0 < 5 and (count is None or len(seen) < count):
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if p is not None:
            count = p.param_count
            seen[p.param_id] = p
    assert count is not None and len(seen) == count
    assert "FLQR_MODE" in seen and "SIM_FAULT_FRAC" in seen
    assert math.isclose(seen["SIM_FAULT_FRAC"].param_value, 0.2, rel_tol=1e-6)
    m.mav.param_set_send(m.target_system, m.target_component, b"SIM_FAULT_FRAC", 0.3, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
    while p is not None and p.param_id != "SIM_FAULT_FRAC":
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
    assert p is not None and math.isclose(p.param_value, 0.3, rel_tol=1e-6)
    # out of range: the current value is echoed
    m.mav.param_set_send(m.target_system, m.target_component, b"SIM_FAULT_FRAC", 4.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
    while p is not None and p.param_id != "SIM_FAULT_FRAC":
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
    assert p is not None and math.isclose(p.param_value, 0.3, rel_tol=1e-6)


KEY = bytes(range(32))


def test_signing_on_the_ground_station_link():
    """MAVLink 2 signing, checked against pymavlink's own implementation."""
    from conftest import Service

    old = os.environ.get("MAVLINK20")
    os.environ["MAVLINK20"] = "1"  # signing needs pymavlink's MAVLink 2 module
    s = Service(["service.api_target=", "service.signing.gcs_key_hex=" + KEY.hex()])
    try:
        good = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % s.gcs_port, source_system=255, source_component=190, dialect="common")
        good.setup_signing(KEY, sign_outgoing=True)
        good.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        hb = good.wait_heartbeat(timeout=5)
        assert hb is not None and hb.get_signed(), "no signed heartbeat"
        assert command(good, 512, 148) == 0  # the hand-built ACK is signed and verified too
        # unsigned and wrongly signed clients are ignored: no peer, no answer
        for key in (None, bytes(32)):
            bad = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % s.gcs_port, source_system=254, source_component=190, dialect="common")
            if key is not None:
                bad.setup_signing(key, sign_outgoing=True)
            bad.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            bad.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
            assert bad.recv_match(type=["HEARTBEAT", "COMMAND_ACK"], blocking=True, timeout=2) is None
    finally:
        s.stop()
        if old is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = old


def test_qgc_wpl_file_uploaded_like_mavproxy_wp_load(service, tmp_path):
    """A QGC WPL 110 file (line 0 is home, 488 m AMSL) loaded with pymavlink's
    MAVWPLoader and uploaded item by item as MAVProxy's `wp load` does: it
    flies as written and never descends toward line 0's altitude."""
    from pymavlink import mavwp
    wpl = "\n".join([
        "QGC WPL 110",
        "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.000000\t1",
        "1\t0\t3\t22\t0\t0\t0\t0\t47.397742\t8.545594\t6.000000\t1",
        "2\t0\t3\t16\t0\t0\t0\t0\t47.397842\t8.545594\t6.000000\t1",
        "3\t0\t3\t16\t0\t0\t0\t0\t47.397842\t8.545694\t6.000000\t1",
        "4\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1",
    ]) + "\n"
    f = tmp_path / "square.txt"
    f.write_text(wpl)
    m, _ = connect(service)
    wp = mavwp.MAVWPLoader(target_system=1, target_component=1)
    assert wp.load(str(f)) == 5
    m.mav.mission_count_send(1, 1, wp.count())
    t_end = time.time() + 10
    while time.time() < t_end:
        msg = m.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=1)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            assert msg.type == mavutil.mavlink.MAV_MISSION_ACCEPTED, msg
            break
        it = wp.wp(msg.seq)
        m.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue,
                                    it.param1, it.param2, it.param3, it.param4,
                                    int(round(it.x * 1e7)), int(round(it.y * 1e7)), it.z)
    else:
        raise AssertionError("no MISSION_ACK")
    # already flying at 6 m when the mission starts (the case)
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 6.0) == 0
    wait_altitude(m, 6.0, 0.1, 15, service)
    m.set_mode("MISSION")
    wait_mode(m, "MISSION")
    climbed, lowest_after, far = False, 99.0, 0.0
    over = sim_deadline(60, service)
    reached = set()
    while not over() and 3 not in reached:
        msg = m.recv_match(type=["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED"], blocking=True, timeout=1)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ITEM_REACHED":
            reached.add(msg.seq)
            continue
        alt = msg.relative_alt / 1000.0
        if alt > 5.5:
            climbed = True
        if climbed:
            lowest_after = min(lowest_after, alt)
            far = max(far, abs(msg.lat - 473977420) * 0.0111)
    assert climbed and {2, 3} <= reached, reached
    assert lowest_after > 5.0, "descended to %.2f m mid-mission" % lowest_after
    assert far > 10.0, "never flew north: %.1f m" % far


def quat(roll, pitch, yaw):
    """FRD-to-NED quaternion (w, x, y, z) from ZYX Euler angles [rad]."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


class AttitudeStream:
    """A script's own height loop around SET_ATTITUDE_TARGET, as a user of
    PX4's offboard attitude mode writes one: the collective (normalized
    thrust) holds the vertical speed near zero from LOCAL_POSITION_NED,
    the attitude or body rates are the test's."""

    def __init__(self, m, service):
        self.m, self.service = m, service
        self.base, self.vz, self.att = 0.5, 0.0, None

    def fly(self, sim_s, roll=0.0, pitch=0.0, yaw=None, rates=None, watch=None):
        over = sim_deadline(sim_s, self.service)
        last = 0.0
        while not over():
            if time.time() - last > 0.04:
                last = time.time()
                # integral on the climb rate plus damping: a P-I height-rate loop
                self.base = min(max(self.base + 0.01 * self.vz, 0.05), 0.9)
                thrust = min(max(self.base + 0.05 * self.vz, 0.0), 1.0)
                if rates is None:
                    y = yaw if yaw is not None else (self.att.yaw if self.att else 0.0)
                    self.m.mav.set_attitude_target_send(
                        0, self.m.target_system, self.m.target_component, 0b00000111,
                        quat(roll, pitch, y), 0, 0, 0, thrust)
                else:
                    self.m.mav.set_attitude_target_send(
                        0, self.m.target_system, self.m.target_component, 0b10000000,
                        [1, 0, 0, 0], rates[0], rates[1], rates[2], thrust)
            msg = self.m.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE"], blocking=True,
                                    timeout=0.02)
            if msg is None:
                continue
            if msg.get_type() == "LOCAL_POSITION_NED":
                self.vz = msg.vz
            else:
                self.att = msg
                if watch is not None:
                    watch(msg)


def test_offboard_attitude_and_rates(service):
    """SET_ATTITUDE_TARGET flown as PX4's offboard attitude and body-rate
    modes: the attitude is held, the rates followed, and when the stream
    stops the offboard-loss failsafe takes over with the vehicle in the air."""
    m, _ = connect(service)
    assert command(m, 511, 32, 50000) == 0  # LOCAL_POSITION_NED at 20 Hz
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 15.0) == 0
    wait_altitude(m, 15.0, 0.2, 30, service)
    s = AttitudeStream(m, service)
    s.fly(0.5)
    # DO_SET_MODE to Offboard (PX4 main mode 6): accepted on a fresh stream
    assert command(m, 176, 1, 6, 0) == 0
    s.fly(3.0)
    heading = s.att.yaw
    seen = []
    s.fly(3.0, roll=math.radians(20), yaw=heading,
          watch=lambda a: seen.append((service.clock.now(), a.roll, a.pitch)))
    t_end = seen[-1][0]
    late = [r for t, r, _ in seen if t > t_end - 1.0]
    assert late and all(abs(math.degrees(r) - 20.0) < 2.0 for r in late), [round(math.degrees(r), 2) for r in late]
    s.fly(2.0, yaw=heading)
    assert abs(math.degrees(s.att.roll)) < 3.0, s.att
    rates = []
    s.fly(3.0, rates=(0.0, 0.0, 0.5),
          watch=lambda a: rates.append((service.clock.now(), a.yawspeed, a.roll, a.pitch)))
    t_end = rates[-1][0]
    late = [(y, r, p) for t, y, r, p in rates if t > t_end - 1.5]
    assert late and all(abs(y - 0.5) < 0.05 for y, _, _ in late), late
    assert all(abs(math.degrees(r)) < 5 and abs(math.degrees(p)) < 5 for _, r, p in late), late
    # a target that is not a rotation is refused with a reason, nothing changes
    m.mav.set_attitude_target_send(0, m.target_system, m.target_component, 0b00000111,
                                   [NAN, 0, 0, 0], 0, 0, 0, 0.5)
    assert "not a rotation" in wait_text(m, "attitude target")
    # the stream stops: after COM_OF_LOSS_T the failsafe leaves Offboard
    # and the vehicle keeps flying
    over = sim_deadline(5.0, service)
    mode = None
    while not over():
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None:
            mode = m.flightmode
    assert mode not in (None, "OFFBOARD"), mode
    assert altitude(m) > 5.0


def set_int_param(m, name, v):
    raw = struct.unpack("<f", struct.pack("<i", v))[0]
    m.mav.param_set_send(m.target_system, m.target_component, name.encode(), raw,
                         mavutil.mavlink.MAV_PARAM_TYPE_INT32)
    end = time.time() + 3
    while time.time() < end:
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if p is not None and p.param_id == name:
            assert struct.unpack("<i", struct.pack("<f", p.param_value))[0] == v, p
            return
    raise AssertionError("no PARAM_VALUE for %s" % name)


def sticks_for(m, service, sim_s):
    """Centred sticks (MANUAL_CONTROL, the RC here) at 20 Hz of wall time
    for `sim_s`, and until two heartbeats were seen (1 Hz of simulated
    time); the modes the heartbeats show meanwhile."""
    over = sim_deadline(sim_s, service)
    cap = sim_deadline(max(sim_s, 30.0), service)
    modes = []
    while not (over() and len(modes) >= 2) and not cap():
        m.mav.manual_control_send(m.target_system, 0, 0, 500, 0, 0)
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
        if hb is not None and hb.get_srcComponent() == 1:
            modes.append(m.flightmode)
    return modes


def modes_for(m, service, sim_s):
    """The modes the heartbeats show for `sim_s` (and at least two of them,
    at 1 Hz of simulated time), and the texts seen."""
    over = sim_deadline(sim_s, service)
    cap = sim_deadline(max(sim_s, 30.0), service)
    modes, texts = [], []
    while not (over() and len(modes) >= 2) and not cap():
        msg = m.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is None:
            continue
        if msg.get_type() == "STATUSTEXT":
            texts.append(msg.text)
        elif msg.get_srcComponent() == 1:
            modes.append(m.flightmode)
    return modes, texts


def test_rc_loss_returns_unless_the_mode_is_excepted(service):
    """PX4's manual-control-loss failsafe with MANUAL_CONTROL as the RC (PX4
    SITL's COM_RC_IN_MODE 1): sticks heard in flight then silent for
    COM_RC_LOSS_T act on NAV_RCL_ACT (1 hold, 2 return); with
    COM_RCL_EXCEPT's Hold bit a silence in Hold is ignored."""
    m, _ = connect(service)
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 5.0) == 0
    wait_altitude(m, 5.0, 0.1, 20, service)
    # excepted: Hold ignores the silence
    set_int_param(m, "COM_RCL_EXCEPT", 2)
    sticks_for(m, service, 2.0)
    modes, texts = modes_for(m, service, 3.0)
    assert modes and set(modes) == {"LOITER"}, modes
    assert not [t for t in texts if "Manual control lost" in t], texts
    # Position mode is not excepted: NAV_RCL_ACT 1 holds, 2 returns (the
    # sticks heard again re-arm the failsafe)
    for action, mode, said in [(1, "LOITER", "holding"), (2, "RTL", "returning")]:
        set_int_param(m, "NAV_RCL_ACT", action)
        sticks_for(m, service, 1.0)
        m.mav.manual_control_send(m.target_system, 0, 0, 500, 0, 0)
        del TEXTS[:]
        assert command(m, 176, 1, 3, 0) == 0  # DO_SET_MODE: POSCTL (PX4 main mode 3)
        assert "POSCTL" in sticks_for(m, service, 3.0)
        modes, texts = modes_for(m, service, 3.0)
        texts += TEXTS
        # (a return from above home lands soon after, in Hold)
        assert mode in modes, (action, modes)
        assert [t for t in texts if "Manual control lost" in t and said in t], texts


def until_disarmed(m, service, sim_s, also):
    """Reads, with a ground station's 1 Hz heartbeat going (a silent peer
    is forgotten), until the vehicle disarms or `sim_s` simulated seconds
    pass: whether it is still armed, the STATUSTEXTs, each vehicle heartbeat
    as (mode, the last `also` message before it), and the last `also`."""
    L = mavutil.mavlink
    over = sim_deadline(sim_s, service)
    armed, texts, beats, last, beat = True, [], [], None, 0.0
    while not over() and armed:
        if time.time() - beat > 1.0:
            m.mav.heartbeat_send(L.MAV_TYPE_GCS, L.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            beat = time.time()
        msg = m.recv_match(type=["HEARTBEAT", "STATUSTEXT", also], blocking=True, timeout=1)
        if msg is None:
            continue
        if msg.get_type() == "STATUSTEXT":
            texts.append(msg.text)
        elif msg.get_type() == also:
            last = msg
        elif msg.get_srcComponent() == 1:
            armed = bool(msg.base_mode & L.MAV_MODE_FLAG_SAFETY_ARMED)
            beats.append((m.flightmode, last))
    return armed, texts, beats, last


def upload_items(m, items, mission_type=0):
    """Uploads MISSION_ITEM_INTs of `mission_type`, each (frame, command,
    p1, p2, p3, p4, lat e7, lon e7, z); the MISSION_ACK type."""
    m.mav.mission_count_send(1, 1, len(items), mission_type)
    end = time.time() + 10
    while time.time() < end:
        msg = m.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=1)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        f, c, p1, p2, p3, p4, x, y, z = items[msg.seq]
        m.mav.mission_item_int_send(1, 1, msg.seq, f, c, 0, 1, p1, p2, p3, p4, x, y, z, mission_type)
    raise AssertionError("no MISSION_ACK")


def test_fly_through_waypoints_and_a_mission_landing_by_rtl_type(service):
    """A straight mission of fly-through waypoints keeps its cruise speed
    between them (PX4 slows only for turns); DO_LAND_START as a command is
    CANCELLED without a planned landing, as PX4 answers; with RTL_TYPE 1 an
    RTL from mid-mission flies to the mission landing and lands where its
    NAV_LAND is, reported as RTL."""
    m, _ = connect(service)
    L = mavutil.mavlink
    assert command(m, L.MAV_CMD_DO_LAND_START) == 6  # MAV_RESULT_CANCELLED (not in pymavlink 2.4.50)
    home = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=3)
    north = lambda n: home.lat + int(round(n / 0.0111))  # 1e-7 deg of latitude is 1.11 cm
    east = lambda e: home.lon + int(round(e / (0.0111 * math.cos(math.radians(home.lat * 1e-7)))))
    wp = lambda n, e: (6, L.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, NAN, north(n), east(e), 10)
    items = [(6, L.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 10)]
    items += [wp(40 * i, 0) for i in range(1, 5)]
    items += [(2, L.MAV_CMD_DO_LAND_START, 0, 0, 0, 0, 0, 0, 0), wp(160, 30),
              (6, L.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, north(160), east(50), 0)]
    assert upload_items(m, items) == L.MAV_MISSION_ACCEPTED
    set_int_param(m, "RTL_TYPE", 1)
    m.mav.param_set_send(1, 1, b"RTL_RETURN_ALT", 15.0, L.MAV_PARAM_TYPE_REAL32)
    assert command(m, 400, 1) == 0
    m.set_mode("MISSION")
    over = sim_deadline(90, service)
    slowest, x = 99.0, 0.0
    while not over() and x < 125:
        p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
        if p is None:
            continue
        x = p.x
        if 45 < p.x < 120 and abs(p.y) < 2:
            slowest = min(slowest, math.hypot(p.vx, p.vy))
    assert x >= 125, "never got past the third waypoint: %.1f m" % x
    assert slowest > 4.5, "slowed to %.2f m/s between fly-through waypoints" % slowest
    assert command(m, L.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
    armed, texts, beats, pos = until_disarmed(m, service, 150, "LOCAL_POSITION_NED")
    modes = {mode for mode, p in beats if p is not None and -p.z > 1.0}
    assert not armed, "never landed: %s" % " | ".join(texts)
    assert modes == {"RTL"}, modes
    assert math.hypot(pos.x - 160, pos.y - 50) < 2.0, (pos.x, pos.y)


def test_gps_loss_in_a_mission_lands_under_either_height_reference(service):
    """EKF2_HGT_REF 0 (barometer) and 1 (GNSS, PX4's default): GNSS lost
    mid-leg, the position failsafe lands the vehicle where it is (PX4's
    Land without a position), and it touches down and disarms with no
    crash, under either reference."""
    m, _ = connect(service)
    L = mavutil.mavlink
    home = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=3)
    north = lambda n: home.lat + int(round(n / 0.0111))
    for ref in (0, 1):
        set_int_param(m, "EKF2_HGT_REF", ref)
        wait_armable(m, 30)
        items = [(6, L.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 10),
                 (6, L.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, NAN, north(60), home.lon, 10),
                 (6, L.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, NAN, home.lat, home.lon, 10)]
        assert upload_items(m, items) == L.MAV_MISSION_ACCEPTED
        assert command(m, 400, 1) == 0
        m.set_mode("MISSION")
        over = sim_deadline(60, service)
        x = 0.0
        while not over() and x < 20:
            p = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=1)
            if p is not None:
                x = p.x
        assert x >= 20, "EKF2_HGT_REF %d: the mission never got going (%.1f m)" % (ref, x)
        assert command(m, L.MAV_CMD_INJECT_FAILURE, L.FAILURE_UNIT_SENSOR_GPS, L.FAILURE_TYPE_OFF, 0) == 0
        armed, texts, beats, last = until_disarmed(m, service, 90, "ALTITUDE")
        texts = TEXTS + texts
        modes = {mode for mode, _ in beats}
        alt = last.altitude_relative if last is not None else None
        assert not armed, "EKF2_HGT_REF %d: never landed: %s" % (ref, " | ".join(texts))
        assert "LAND" in modes, modes
        assert any("Position estimate lost" in t for t in texts), texts
        assert not any("rash" in t for t in texts), texts
        assert alt is not None and abs(alt) < 1.0, alt
        assert command(m, L.MAV_CMD_INJECT_FAILURE, L.FAILURE_UNIT_SENSOR_GPS, L.FAILURE_TYPE_OK, 0) == 0
    set_int_param(m, "EKF2_HGT_REF", 1)


def follow_for(m, service, sim_s, report):
    """Sends `report(t)` (a FOLLOW_TARGET's lat, lon, alt, vel, est_capabilities
    at simulated time t) at 1 Hz, as MAVSDK's follow_me does, for `sim_s`
    simulated seconds; the last LOCAL_POSITION_NED and the modes seen."""
    c = service.clock
    t0 = c.now()
    over = sim_deadline(sim_s, service)
    sent, pos, modes = -1.0, None, set()
    while not over():
        t = c.now() - t0
        if t - sent >= 1.0:
            lat, lon, alt, vel, cap = report(t)
            m.mav.follow_target_send(0, cap, lat, lon, alt, vel, [NAN] * 3, [1, NAN, NAN, NAN],
                                     [NAN] * 3, [NAN] * 3, 0)
            sent = t
        msg = m.recv_match(type=["LOCAL_POSITION_NED", "HEARTBEAT"], blocking=True, timeout=0.2)
        if msg is None:
            continue
        if msg.get_type() == "HEARTBEAT":
            if msg.get_srcComponent() == 1:
                modes.add(msg.custom_mode)
        else:
            pos = msg
    return pos, modes


def test_follow_target_with_position_velocity_or_velocity_only(service):
    """Follow Target entered as MAVSDK enters it (DO_SET_MODE, PX4 main mode
    4, sub mode 8: 0x08040000 in the heartbeat); arming in it is refused;
    FOLLOW_TARGET with the position, with position and velocity, and with
    the velocity alone (est_capabilities 2) of a target walking north at
    2 m/s: the vehicle keeps FLW_TGT_DST (5 m here) behind it at FLW_TGT_HT."""
    m, _ = connect(service)
    L = mavutil.mavlink
    FOLLOW = (4 << 16) | (8 << 24)
    m.mav.param_set_send(1, 1, b"FLW_TGT_DST", 5.0, L.MAV_PARAM_TYPE_REAL32)
    assert command(m, L.MAV_CMD_DO_SET_MODE, 1, 4, 8) == 0
    assert command(m, 400, 1) != 0, "armed in Follow Target"
    assert command(m, L.MAV_CMD_DO_SET_MODE, 1, 4, 3) == 0
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 8.0) == 0
    wait_altitude(m, 8.0, 0.3, 20, service)
    home = m.recv_match(type="HOME_POSITION", blocking=True, timeout=5)
    if home is None:
        assert command(m, L.MAV_CMD_REQUEST_MESSAGE, L.MAVLINK_MSG_ID_HOME_POSITION) == 0
        home = m.recv_match(type="HOME_POSITION", blocking=True, timeout=5)
    assert home is not None
    assert command(m, L.MAV_CMD_DO_SET_MODE, 1, 4, 8) == 0
    north = lambda n: home.latitude + int(round(n / 0.0111))
    start = m.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=3).x + 10.0
    amsl = home.altitude / 1000.0
    t_all = [0.0]

    def walker(cap, with_pos=True):
        def report(t):
            x = start + 2.0 * (t_all[0] + t)
            vel = [2.0, 0.0, 0.0] if cap & 2 else [NAN] * 3
            lat = north(x) if with_pos else 0
            lon = home.longitude if with_pos else 0
            return lat, lon, amsl, vel, cap
        return report

    # the velocity alone with latitude and longitude 0 (PX4 ignores
    # est_capabilities and would fly there; here the velocity moves the
    # estimate from its last position)
    for name, cap, secs in (("position", 1, 30), ("position and velocity", 3, 20), ("velocity", 2, 20)):
        pos, modes = follow_for(m, service, secs, walker(cap, with_pos=cap != 2))
        t_all[0] += secs
        target_x = start + 2.0 * t_all[0]
        assert modes == {FOLLOW}, (name, modes)
        assert pos is not None
        # 5 m behind (south of) the target, within what the 1 Hz reports
        # and the filter's lag allow
        assert abs(pos.x - (target_x - 5.0)) < 2.5, (name, pos.x, target_x)
        assert abs(pos.y) < 1.5, (name, pos.y)
        assert abs(-pos.z - 8.0) < 0.8, (name, pos.z)
        assert abs(pos.vx - 2.0) < 0.6, (name, pos.vx)
    assert command(m, L.MAV_CMD_NAV_LAND) == 0
    m.mav.param_set_send(1, 1, b"FLW_TGT_DST", 8.0, L.MAV_PARAM_TYPE_REAL32)


def actuator_status(m, timeout=3):
    msg = m.recv_match(type="ACTUATOR_OUTPUT_STATUS", blocking=True, timeout=timeout)
    assert msg is not None, "no ACTUATOR_OUTPUT_STATUS"
    return msg


def test_actuator_set_on_peripheral_outputs_by_command_and_mission(service):
    """PWM_MAIN_FUNC5/6 = 301/302 (PX4's "Peripheral via Actuator Set" 1
    and 2): DO_SET_ACTUATOR is ACCEPTED in any state and latched; the
    outputs read PX4 SITL's 900 us disarmed and 1000-2000 us armed in
    ACTUATOR_OUTPUT_STATUS (streamed on request; `active` is the channel
    count, 16, as PX4 fills it); a mission's DO_SET_ACTUATOR item (frame 2)
    sets them in flight; NaN leaves a value as it was."""
    m, _ = connect(service)
    L = mavutil.mavlink
    set_int_param(m, "PWM_MAIN_FUNC5", 301)
    set_int_param(m, "PWM_MAIN_FUNC6", 302)
    assert command(m, L.MAV_CMD_SET_MESSAGE_INTERVAL, 375, 100000) == 0
    assert command(m, L.MAV_CMD_DO_SET_ACTUATOR, 0.5, -0.5, NAN, NAN, NAN, NAN, 0) == 0
    s = actuator_status(m)
    assert s.active == 16 and s.actuator[4] == 900 and s.actuator[0] == 900, s
    # another index is accepted and sets nothing (PX4)
    assert command(m, L.MAV_CMD_DO_SET_ACTUATOR, 1.0, 1.0, NAN, NAN, NAN, NAN, 1) == 0
    home = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=3)
    items = [(6, L.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, 0, 0, 5),
             (2, L.MAV_CMD_DO_SET_ACTUATOR, 1.0, NAN, 0, 0, 0, 0, 0),
             (6, L.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, NAN, home.lat + 900, home.lon, 5)]
    assert upload_items(m, items) == L.MAV_MISSION_ACCEPTED
    assert command(m, 400, 1) == 0
    drain(m)
    s = actuator_status(m)
    assert (s.actuator[4], s.actuator[5]) == (1750, 1250), list(s.actuator[:6])
    assert all(1000 <= a <= 1200 for a in s.actuator[:4]), list(s.actuator[:4])
    assert all(a == 900 for a in s.actuator[6:16]), list(s.actuator[6:16])
    m.set_mode("MISSION")
    over = sim_deadline(40, service)
    seen = None
    while not over():
        msg = m.recv_match(type=["ACTUATOR_OUTPUT_STATUS", "MISSION_ITEM_REACHED"], blocking=True, timeout=1)
        if msg is not None and msg.get_type() == "ACTUATOR_OUTPUT_STATUS" and msg.actuator[4] == 2000:
            seen = msg
            break
    assert seen is not None, "the mission's DO_SET_ACTUATOR never set output 5"
    # output 6 kept its -0.5 (NaN in the item)
    assert seen.actuator[5] == 1250, list(seen.actuator[:6])
    # written armed, a function waits for the disarm (PX4 re-maps disarmed)
    set_int_param(m, "PWM_MAIN_FUNC5", 0)
    drain(m)
    assert actuator_status(m).actuator[4] == 2000
    assert command(m, L.MAV_CMD_NAV_RETURN_TO_LAUNCH) == 0
    over = sim_deadline(60, service)
    while not over():
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        if hb is not None and hb.get_srcComponent() == 1 and not hb.base_mode & L.MAV_MODE_FLAG_SAFETY_ARMED:
            break
    drain(m)
    s = actuator_status(m)
    assert s.actuator[4] == 900 and s.actuator[5] == 900, list(s.actuator[:6])
    set_int_param(m, "PWM_MAIN_FUNC6", 0)
    assert command(m, L.MAV_CMD_SET_MESSAGE_INTERVAL, 375, -1) == 0


def test_ca_failure_mode_takes_a_stopped_motor_out_of_the_allocation(service):
    """CA_FAILURE_MODE 1, set over the parameter protocol as a PX4 script
    sets it: a motor turned OFF in flight is found by the ESC-current
    detector and leaves the allocation with its opposite ("Removing motor
    from allocation (0x1)", PX4's control allocator's words); on this plant
    the vehicle still flips (a crash, never a landing), and the motors are
    restored at the disarm."""
    L = mavutil.mavlink
    m, _ = connect(service)
    set_int_param(m, "CA_FAILURE_MODE", 1)
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 10.0) == 0
    wait_altitude(m, 10.0, 0.2, 20, service)
    assert command(m, L.MAV_CMD_INJECT_FAILURE, L.FAILURE_UNIT_SYSTEM_MOTOR, L.FAILURE_TYPE_OFF, 1) == 0
    armed, texts, _, _ = until_disarmed(m, service, 15, "GLOBAL_POSITION_INT")
    assert not armed, texts
    # the crash and the restoring are announced at the disarm, which the
    # heartbeat may report first: read on for what follows it
    end = time.time() + 3
    while time.time() < end and not any(t.startswith("Restoring all motors") for t in texts):
        st = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
        if st is not None:
            texts.append(st.text)
    removed = [t for t in texts if t.startswith("Removing motor from allocation (0x1)")]
    assert len(removed) == 1, texts
    assert any(t.startswith("Motor failure detected (motor 1)") for t in texts), texts
    assert any(t.startswith("Crash") for t in texts), texts
    assert "Landed" not in texts, texts
    assert any(t.startswith("Restoring all motors") for t in texts), texts
