"""A fleet as PX4's multi-instance SITL lays it out: every vehicle's
ground-station link sends to the same port (14550 in PX4; here a port the
OS chose), so one pymavlink listener there sees every system id, and flies
one of them."""

import time

from pymavlink import mavutil

from conftest import Service, free_udp_port, sim_deadline

NAN = float("nan")


def test_one_listener_on_the_ground_station_port_sees_the_whole_fleet_and_flies_vehicle_3():
    port = free_udp_port()
    m = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % port, source_system=255, source_component=190)
    svc = Service(["service.api_target=", "service.vehicles=5", "service.gcs_target=127.0.0.1:%d" % port])
    try:
        addr = {}
        seen = set()
        t_end = time.time() + 20
        while time.time() < t_end and len(seen) < 5:
            msg = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
            if msg is not None and msg.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4:
                seen.add(msg.get_srcSystem())
                addr[msg.get_srcSystem()] = m.last_address
        assert seen == {1, 2, 3, 4, 5}, seen

        def to3(cmd, *p):
            p = list(p) + [0.0] * (7 - len(p))
            m.last_address = addr[3]
            m.mav.command_long_send(3, 1, cmd, 0, *p)
            over = sim_deadline(5, svc)
            while not over():
                a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
                if a is not None and a.get_srcSystem() == 3 and a.command == cmd:
                    return a.result
            raise AssertionError("no ACK from vehicle 3 for %d" % cmd)

        # armable once its estimator has aligned (SYS_STATUS pre-arm bit)
        over = sim_deadline(10, svc)
        while not over():
            s = m.recv_match(type="SYS_STATUS", blocking=True, timeout=1)
            if s is not None and s.get_srcSystem() == 3 and s.onboard_control_sensors_health & (1 << 28):
                break
        assert to3(400, 1) == 0
        assert to3(22, NAN, NAN, NAN, NAN, NAN, NAN, 3.0) == 0
        alt = {}
        over = sim_deadline(15, svc)
        while not over():
            g = m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
            if g is not None:
                alt[g.get_srcSystem()] = g.relative_alt / 1000.0
                if alt.get(3, 0) > 2.7 and len(alt) == 5:
                    break
        assert alt.get(3, 0) > 2.7, alt
        # only vehicle 3 took off
        assert all(abs(a) < 0.3 for s, a in alt.items() if s != 3), alt
    finally:
        svc.stop()
        m.close()
