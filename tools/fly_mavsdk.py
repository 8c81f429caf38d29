#!/usr/bin/env python3
"""Fly fuzzy-lqr-sitl with MAVSDK-Python 4 (pip install mavsdk): take off,
climb, inject the paper's 20 % motor fault, print altitude, land.

    python tools/fly_mavsdk.py                          # default: udpin://0.0.0.0:14540
    python tools/fly_mavsdk.py --url udpout://127.0.0.1:14580
"""

import argparse
import asyncio

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.failure import FailureAsync, FailureType, FailureUnit
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def show(tel, seconds):
    loop = asyncio.get_running_loop()
    end = loop.time() + seconds
    while loop.time() < end:
        p = await tel.position()
        print("  alt %6.3f m  mode %s" % (p.relative_altitude_m, (await tel.flight_mode()).name))
        await asyncio.sleep(0.5)


async def run(url, takeoff, climb):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        if system is None:
            raise SystemExit("no autopilot found: is `fuzzy-lqr-sitl serve` running?")
        # failure injection is off at PX4's default (SYS_FAILURE_EN 0); MAVSDK's
        # failure plugin reads the parameter when it starts, so set it first
        await ParamAsync(system).set_param_int("SYS_FAILURE_EN", 1)
        action, tel, failure = ActionAsync(system), TelemetryAsync(system), FailureAsync(system)
        while not (await tel.health()).is_armable:
            await asyncio.sleep(0.2)
        await action.set_takeoff_altitude(takeoff)
        await action.arm()
        await action.takeoff()
        await show(tel, 6)
        home = await tel.home()
        pos = await tel.position()
        await action.goto_location(pos.latitude_deg, pos.longitude_deg, home.absolute_altitude_m + climb, 0.0)
        await show(tel, 5)
        print("injecting a 20 % loss of effectiveness on all motors")
        await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.SLOW, 0)
        await show(tel, 5)
        await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OK, 0)
        await action.land()
        while await tel.armed():
            await show(tel, 1)
        print("landed and disarmed")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", default="udpin://0.0.0.0:14540")
    ap.add_argument("--takeoff", type=float, default=2.5)
    ap.add_argument("--climb", type=float, default=5.0)
    a = ap.parse_args()
    asyncio.run(run(a.url, a.takeoff, a.climb))


if __name__ == "__main__":
    main()
