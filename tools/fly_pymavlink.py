#!/usr/bin/env python3
"""Fly fuzzy-lqr-sitl with pymavlink: take off, climb, inject the paper's
20 % motor fault, print altitude and the fuzzy tuning parameter T, land.

    python tools/fly_pymavlink.py                      # default: udpin:0.0.0.0:14550
    python tools/fly_pymavlink.py --url udpout:127.0.0.1:18570
"""

import argparse
import struct
import time

from pymavlink import mavutil

NAN = float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", default="udpin:0.0.0.0:14550", help="pymavlink connection string")
    ap.add_argument("--takeoff", type=float, default=2.5, help="takeoff altitude [m]")
    ap.add_argument("--climb", type=float, default=5.0, help="altitude to climb to [m]")
    ap.add_argument("--fault", type=float, default=0.2, help="lost fraction of every motor")
    args = ap.parse_args()

    m = mavutil.mavlink_connection(args.url, source_system=255, source_component=190)
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    hb = m.wait_heartbeat(timeout=10)
    if hb is None:
        raise SystemExit("no heartbeat: is `fuzzy-lqr-sitl serve` running?")
    print("connected to system %d (custom mode 0x%08x)" % (m.target_system, hb.custom_mode))

    def command(cmd, *p):
        p = list(p) + [0.0] * (7 - len(p))
        m.mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
        end = time.time() + 3
        while time.time() < end:
            a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if a is not None and a.command == cmd:
                return a.result
        return None

    state = {"alt": 0.0, "T": float("nan")}

    def watch(seconds):
        end = time.time() + seconds
        last = 0.0
        while time.time() < end:
            msg = m.recv_match(type=["GLOBAL_POSITION_INT", "NAMED_VALUE_FLOAT", "STATUSTEXT"], blocking=True, timeout=0.5)
            if msg is None:
                continue
            t = msg.get_type()
            if t == "GLOBAL_POSITION_INT":
                state["alt"] = msg.relative_alt / 1000.0
            elif t == "NAMED_VALUE_FLOAT" and msg.name == "T":
                state["T"] = msg.value
            elif t == "STATUSTEXT":
                print("  [vehicle] " + msg.text)
            if time.time() - last > 0.5:
                last = time.time()
                print("  alt %6.3f m   T %.3f" % (state["alt"], state["T"]))

    print("arm:", command(400, 1))
    print("takeoff:", command(22, NAN, NAN, NAN, NAN, NAN, NAN, args.takeoff))
    watch(6)
    print("climb:", command(186, args.climb, 3))  # MAV_CMD_DO_CHANGE_ALTITUDE, relative frame
    watch(5)
    # failure injection is off at PX4's default: SYS_FAILURE_EN 1 (INT32, bytewise)
    m.mav.param_set_send(m.target_system, m.target_component, b"SYS_FAILURE_EN",
                         struct.unpack("<f", struct.pack("<i", 1))[0], mavutil.mavlink.MAV_PARAM_TYPE_INT32)
    m.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
    # MAV_CMD_INJECT_FAILURE: unit 101 (motor), type 5 (SLOW), instance 0 (all), param4 lost fraction
    print("inject %.0f %% loss on all motors:" % (100 * args.fault), command(420, 101, 5, 0, args.fault))
    watch(5)
    print("clear fault:", command(420, 101, 0, 0))
    print("land:", command(21, NAN, NAN, NAN, NAN, NAN, NAN, NAN))
    end = time.time() + 30
    while time.time() < end:
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
        if hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            print("landed and disarmed")
            return
        watch(0.5)
    print("still armed after 30 s")


if __name__ == "__main__":
    main()
