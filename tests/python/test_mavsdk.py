"""Fly the service with MAVSDK-Python 4 (the native binding), as an API user would."""

import asyncio
import math

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.failure import FailureAsync, FailureType, FailureUnit
from mavsdk.asyncio.plugins.follow_me import Config as FollowConfig, FollowMeAsync, TargetLocation
from mavsdk.asyncio.plugins.offboard import OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

from conftest import LAST, sim_deadline


async def wait_for(pred, timeout):
    """Polls `pred` for `timeout` wall seconds (for what takes no simulated time)."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while loop.time() < end:
        if await pred():
            return True
        await asyncio.sleep(0.05)
    return False


async def wait_sim(pred, sim_s):
    """Polls `pred` for `sim_s` seconds of simulated time."""
    over = sim_deadline(sim_s)
    while True:
        if await pred():
            return True
        if over():
            return False
        await asyncio.sleep(0.05)


async def armable(tel):
    """Home and a global position known, the pre-arm checks passed."""
    h = await tel.health()
    return h.is_home_position_ok and h.is_armable and h.is_global_position_ok


async def fly(url, speed):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK found no autopilot"
        action, tel = ActionAsync(system), TelemetryAsync(system)
        failure, param = FailureAsync(system), ParamAsync(system)

        assert await wait_for(lambda: armable(tel), 10), await tel.health()
        params = await param.get_all_params()
        assert any(p.name == "FLQR_MODE" for p in params.int_params)
        # PX4's parameters exist with PX4's types, emulated or not
        ints = {p.name: p.value for p in params.int_params}
        floats = {p.name: p.value for p in params.float_params}
        assert ints["COM_RCL_EXCEPT"] == 0 and ints["RTL_TYPE"] == 0 and ints["MC_AIRMODE"] == 0
        assert abs(floats["MPC_XY_P"] - 0.95) < 1e-6 and ints["PWM_MAIN_FUNC1"] == 101
        assert ints["SYS_FAILURE_EN"] == 1, "the bench starts with failure injection on"
        await action.set_takeoff_altitude(3.0)
        await action.arm()
        assert await wait_for(tel.armed, 3)
        await action.takeoff()

        async def at(alt, tol):
            async def check():
                return abs((await tel.position()).relative_altitude_m - alt) < tol
            return check

        assert await wait_sim(await at(3.0, 0.1), 15)
        assert await wait_for(tel.in_air, 2)

        async def landed_in_air():
            return await tel.landed_state() == LandedState.IN_AIR
        assert await wait_for(landed_in_air, 2)
        # climb with goto at the current position (altitude change only)
        pos = await tel.position()
        home = await tel.home()
        target = 5.0
        await action.goto_location(pos.latitude_deg, pos.longitude_deg, home.absolute_altitude_m + target, 0.0)
        assert await wait_sim(await at(target, 0.05), 15)
        # goto_location 20 m north and 10 m east, facing east (the first failing call)
        n0, e0 = pos.latitude_deg, pos.longitude_deg
        to = (n0 + 20.0 / 111195.0, e0 + 10.0 / (111195.0 * math.cos(math.radians(n0))))
        await action.goto_location(to[0], to[1], home.absolute_altitude_m + target, 90.0)

        async def arrived():
            p = await tel.position()
            dn = (p.latitude_deg - to[0]) * 111195.0
            de = (p.longitude_deg - to[1]) * 111195.0 * math.cos(math.radians(n0))
            return math.hypot(dn, de) < 0.5 and abs(p.relative_altitude_m - target) < 0.1
        assert await wait_sim(arrived, 30)

        async def facing_east():
            return abs((await tel.heading()).heading_deg - 90.0) < 3.0
        assert await wait_sim(facing_east, 5)
        # a target 20 km away is refused
        with pytest.raises(Exception):
            await action.goto_location(n0 + 0.2, e0, home.absolute_altitude_m + target, 0.0)
        # the paper's fault: 20 % loss of all motors
        await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.SLOW, 0)
        worst = 0.0
        over = sim_deadline(3.0)
        while not over():
            worst = max(worst, abs((await tel.position()).relative_altitude_m - target))
            await asyncio.sleep(0.02)
        assert worst < 0.3, worst
        assert await wait_sim(await at(target, 0.03), 10)
        # an unsupported failure is refused, the vehicle keeps flying
        with pytest.raises(Exception):
            await failure.inject(FailureUnit.SENSOR_OPTICAL_FLOW, FailureType.OFF, 0)
        # offboard: a position setpoint 1 m lower
        offboard = OffboardAsync(system)
        await offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -4.0, 0.0))
        await offboard.start()
        assert await wait_sim(await at(4.0, 0.1), 10)

        async def offboard_mode():
            return await tel.flight_mode() == FlightMode.OFFBOARD
        assert await wait_for(offboard_mode, 3)
        await offboard.stop()
        await action.land()

        async def disarmed():
            return not await tel.armed()
        assert await wait_sim(disarmed, 40)
        assert not await tel.in_air()
        assert math.isclose((await tel.position()).relative_altitude_m, 0.0, abs_tol=0.02)


def test_mavsdk_udpout(service):
    asyncio.run(asyncio.wait_for(fly("udpout://127.0.0.1:%d" % service.api_port, service.speed), 120))


def test_mavsdk_udpin_px4_convention(service_api_target):
    s = service_api_target
    asyncio.run(asyncio.wait_for(fly("udpin://0.0.0.0:%d" % s.mavsdk_port, s.speed), 120))


async def fly_mission(url, speed):
    from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        action, tel, mission = ActionAsync(system), TelemetryAsync(system), MissionAsync(system)

        async def home_ok():
            # as a PX4 script waits before it arms: home, and the pre-arm
            # checks passed (the estimator aligns for 2 s after boot)
            h = await tel.health()
            return h.is_home_position_ok and h.is_armable
        assert await wait_for(home_ok, 10)
        home = await tel.home()
        lat, lon = home.latitude_deg, home.longitude_deg

        def item(alt, action_=MissionItem.VehicleAction.NONE, loiter=None):
            return MissionItem(
                latitude_deg=lat, longitude_deg=lon, relative_altitude_m=alt, speed_m_s=2.0,
                is_fly_through=False, loiter_time_s=loiter, acceptance_radius_m=0.5,
                camera_action=MissionItem.CameraAction.NONE, vehicle_action=action_)

        def at(dn, de, alt, action_=MissionItem.VehicleAction.NONE, loiter=None):
            return MissionItem(
                latitude_deg=lat + dn / 111195.0,
                longitude_deg=lon + de / (111195.0 * math.cos(math.radians(lat))),
                relative_altitude_m=alt, speed_m_s=4.0, is_fly_through=True, loiter_time_s=loiter,
                acceptance_radius_m=1.0, camera_action=MissionItem.CameraAction.NONE, vehicle_action=action_)

        # a waypoint 22 km away is refused
        with pytest.raises(Exception):
            await mission.upload_mission(MissionPlan([item(5.0), at(22000.0, 0.0, 5.0)]))
        # takeoff, a 15 m square at 5 m, land at its last corner
        plan = MissionPlan([
            item(3.0, MissionItem.VehicleAction.TAKEOFF),
            at(15.0, 0.0, 5.0, loiter=1.0),
            at(15.0, 15.0, 5.0),
            at(0.0, 15.0, 4.0, MissionItem.VehicleAction.LAND),
        ])
        await mission.upload_mission(plan)
        got = await mission.download_mission()
        assert len(got.mission_items) == 4
        assert math.isclose(got.mission_items[1].relative_altitude_m, 5.0, abs_tol=1e-3)
        assert math.isclose(got.mission_items[2].longitude_deg, plan.mission_items[2].longitude_deg, abs_tol=1e-7)
        await action.arm()
        await mission.start_mission()

        async def finished():
            return await mission.is_mission_finished()
        assert await wait_sim(finished, 60)

        async def disarmed():
            return not await tel.armed()
        assert await wait_sim(disarmed, 20)
        p = await mission.mission_progress()
        assert p.current == p.total == 4
        # landed at the last corner: 15 m east of home
        pos = await tel.position()
        dn = (pos.latitude_deg - lat) * 111195.0
        de = (pos.longitude_deg - lon) * 111195.0 * math.cos(math.radians(lat))
        assert math.hypot(dn - 0.0, de - 15.0) < 1.0, (dn, de)


def test_mavsdk_horizontal_mission(service):
    asyncio.run(asyncio.wait_for(fly_mission("udpout://127.0.0.1:%d" % service.api_port, service.speed), 120))


async def fly_anywhere(url, speed):
    """Geofence upload, offboard with yaw, orbit, sticks and RTL, as MAVSDK's examples use them."""
    from mavsdk.asyncio.plugins.geofence import Circle, FenceType, GeofenceAsync, GeofenceData, Point, Polygon
    from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
    from mavsdk.plugins.action import OrbitYawBehavior

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        action, tel = ActionAsync(system), TelemetryAsync(system)
        geofence, offboard = GeofenceAsync(system), OffboardAsync(system)
        manual = ManualControlAsync(system)

        async def home_ok():
            # as a PX4 script waits before it arms: home, and the pre-arm
            # checks passed (the estimator aligns for 2 s after boot)
            h = await tel.health()
            return h.is_home_position_ok and h.is_armable
        assert await wait_for(home_ok, 10)
        home = await tel.home()
        lat, lon = home.latitude_deg, home.longitude_deg
        k = 111195.0 * math.cos(math.radians(lat))

        def pt(n, e):
            return Point(lat + n / 111195.0, lon + e / k)

        def ne(p):
            return (p.latitude_deg - lat) * 111195.0, (p.longitude_deg - lon) * k

        # an inclusion square of 120 m and an exclusion circle, as geofence.py does
        square = Polygon([pt(-60, -60), pt(60, -60), pt(60, 60), pt(-60, 60)], FenceType.INCLUSION)
        hole = Circle(pt(-30.0, 30.0), 8.0, FenceType.EXCLUSION)
        await geofence.upload_geofence(GeofenceData([square], [hole]))
        got = await geofence.download_geofence()
        assert len(got.polygons) == 1 and len(got.polygons[0].points) == 4
        assert len(got.circles) == 1 and math.isclose(got.circles[0].radius, 8.0, abs_tol=1e-3)

        await action.set_takeoff_altitude(5.0)
        await action.set_return_to_launch_altitude(8.0)
        await action.arm()
        await action.takeoff()

        async def at_alt(alt, tol):
            async def check():
                return abs((await tel.position()).relative_altitude_m - alt) < tol
            return check
        assert await wait_sim(await at_alt(5.0, 0.15), 20)
        # targets outside the fence, or inside the exclusion circle, are refused
        amsl = home.absolute_altitude_m + 5.0
        for n, e in ((90.0, 0.0), (-30.0, 30.0)):
            p = pt(n, e)
            with pytest.raises(Exception):
                await action.goto_location(p.latitude_deg, p.longitude_deg, amsl, 0.0)

        # offboard position with a heading: 12 m north, facing east
        await offboard.set_position_ned(PositionNedYaw(12.0, 0.0, -5.0, 90.0))
        await offboard.start()

        async def there_facing_east():
            n, e = ne(await tel.position())
            hdg = (await tel.heading()).heading_deg
            return math.hypot(n - 12.0, e) < 0.5 and abs(hdg - 90.0) < 3.0
        assert await wait_sim(there_facing_east, 30)
        await offboard.stop()

        # orbit 10 m around a point 12 m north of home, facing its centre
        c = pt(24.0, 0.0)
        await action.do_orbit(10.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                              c.latitude_deg, c.longitude_deg, float("nan"))

        async def on_circle():
            n, e = ne(await tel.position())
            v = await tel.velocity_ned()
            return abs(math.hypot(n - 24.0, e) - 10.0) < 0.7 and math.hypot(v.north_m_s, v.east_m_s) > 1.5
        assert await wait_sim(on_circle, 30)

        # sticks in position mode, as manual_control.py does: centred first, then forward
        for _ in range(10):
            await manual.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.02)
        await manual.start_position_control()

        async def posctl():
            return await tel.flight_mode() == FlightMode.POSCTL
        assert await wait_for(posctl, 3)
        start = ne(await tel.position())
        heading = math.radians((await tel.heading()).heading_deg)
        # 3 simulated seconds forward (about 12 m), so that the return's
        # braking stays well inside the 60 m fence the vehicle heads for
        over = sim_deadline(3.0)
        while not over():
            await manual.set_manual_control_input(0.6, 0.0, 0.5, 0.0)
            await asyncio.sleep(0.02)
        n, e = ne(await tel.position())
        fwd = (n - start[0]) * math.cos(heading) + (e - start[1]) * math.sin(heading)
        assert fwd > 3.0, fwd
        assert abs((await tel.position()).relative_altitude_m - 5.0) < 0.6

        # return to launch: climbs to 8 m, returns and lands at home
        await action.return_to_launch()

        async def rtl_mode():
            return await tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH
        assert await wait_for(rtl_mode, 3)
        top = 0.0
        over = sim_deadline(90)
        while not over() and await tel.armed():
            top = max(top, (await tel.position()).relative_altitude_m)
            await asyncio.sleep(0.05)
        assert not await tel.armed()
        assert top > 7.5, top
        n, e = ne(await tel.position())
        assert math.hypot(n, e) < 1.5, (n, e)
        await geofence.clear_geofence()
        assert len((await geofence.download_geofence()).polygons) == 0


def test_mavsdk_fence_offboard_yaw_orbit_sticks_rtl(service):
    asyncio.run(asyncio.wait_for(fly_anywhere("udpout://127.0.0.1:%d" % service.api_port, service.speed), 150))


async def sensors_and_gps_failure(url, speed):
    """Real sensor telemetry, then a GPS failure in flight ends in a landing."""
    from mavsdk.asyncio.plugins.failure import FailureAsync, FailureType, FailureUnit
    import statistics

    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        action, tel, failure = ActionAsync(system), TelemetryAsync(system), FailureAsync(system)

        async def healthy():
            h = await tel.health()
            return h.is_global_position_ok and h.is_home_position_ok
        assert await wait_for(healthy, 10)
        # the sensors are noisy: the accelerometer's z (FRD, about -9.8 at
        # rest) varies from sample to sample, the barometer reads the
        # standard atmosphere at home (488 m AMSL), GNSS reports its fix
        acc = []
        for _ in range(15):
            acc.append((await tel.imu()).acceleration_frd.down_m_s2)
            await asyncio.sleep(0.15)  # HIGHRES_IMU streams at 10 Hz
        assert all(math.isfinite(a) for a in acc)
        assert abs(statistics.mean(acc) + 9.81) < 0.5, acc
        assert statistics.pstdev(acc) > 0.01, acc
        p = await tel.scaled_pressure()
        assert 940.0 < p.absolute_pressure_hpa < 970.0, p.absolute_pressure_hpa
        g = await tel.gps_info()
        assert g.num_satellites == 12
        raw = await tel.raw_gps()
        assert raw.horizontal_uncertainty_m > 0.0

        await action.set_takeoff_altitude(6.0)
        await action.arm()
        await action.takeoff()

        async def up():
            return abs((await tel.position()).relative_altitude_m - 6.0) < 0.3
        assert await wait_sim(up, 20)
        # the degraded-sensor failures of PX4's list: each accepted (MAVSDK
        # raises on any other result), and the hover holds through them
        for unit in (FailureUnit.SENSOR_GPS, FailureUnit.SENSOR_BARO):
            for kind in (FailureType.SLOW, FailureType.DELAYED, FailureType.INTERMITTENT):
                await failure.inject(unit, kind, 0)
                over = sim_deadline(2.0)
                while not over():
                    await asyncio.sleep(0.02)
                await failure.inject(unit, FailureType.OK, 0)
        assert abs((await tel.position()).relative_altitude_m - 6.0) < 0.7
        assert await tel.flight_mode() == FlightMode.HOLD
        # a type the magnetometer does not simulate is refused (UNSUPPORTED)
        with pytest.raises(Exception):
            await failure.inject(FailureUnit.SENSOR_MAG, FailureType.SLOW, 0)
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)

        async def landing():
            return await tel.flight_mode() == FlightMode.LAND
        assert await wait_sim(landing, 10)

        async def disarmed():
            return not await tel.armed()
        assert await wait_sim(disarmed, 60)

        # EXTENDED_SYS_STATE and HEARTBEAT are separate 1 Hz streams on the
        # wall clock: at a speed factor the 2 s disarm delay can pass between
        # two EXTENDED_SYS_STATEs, so the disarmed heartbeat may come first
        async def on_ground():
            return await tel.landed_state() == LandedState.ON_GROUND
        assert await wait_sim(on_ground, 10)
        # landed and disarmed, PX4 takes any mode: the failsafe's land is
        # accepted again (it raised DENIED "not armed" before)
        await action.land()
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)


def test_mavsdk_sensor_telemetry_and_gps_failure(service):
    asyncio.run(asyncio.wait_for(sensors_and_gps_failure("udpout://127.0.0.1:%d" % service.api_port, service.speed), 120))


async def failure_disabled(url):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        failure, param = FailureAsync(system), ParamAsync(system)
        assert await param.get_param_int("SYS_FAILURE_EN") == 0
        # MAVSDK reads SYS_FAILURE_EN and answers Disabled without asking,
        # as it does with PX4 at PX4's default
        await asyncio.sleep(1.0)
        try:
            await failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 0)
            raise AssertionError("a failure was injected with SYS_FAILURE_EN 0")
        except AssertionError:
            raise
        except Exception as refused:
            assert "DISABLED" in str(refused).upper(), refused


def test_mavsdk_failure_injection_is_disabled_at_px4s_default():
    from conftest import Service
    s = Service(["service.api_target="], bench=False)
    try:
        asyncio.run(asyncio.wait_for(failure_disabled("udpout://127.0.0.1:%d" % s.api_port), 60))
        # the same command from pymavlink gets PX4's DENIED
        from pymavlink import mavutil
        m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % s.gcs_port, source_system=255, source_component=190)
        m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert m.wait_heartbeat(timeout=5) is not None
        m.mav.command_long_send(1, 1, 420, 0, 101, 1, 1, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        while ack is not None and ack.command != 420:
            ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack is not None and ack.result == mavutil.mavlink.MAV_RESULT_DENIED, ack
    finally:
        s.stop()


async def follow_me(url, speed):
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as mav:
        await mav.add_any_connection(url)
        system = await mav.first_autopilot(timeout_s=10.0)
        assert system is not None
        action, tel, follow = ActionAsync(system), TelemetryAsync(system), FollowMeAsync(system)

        assert await wait_for(lambda: armable(tel), 10), await tel.health()
        # 5 m behind, 8 m above home (FLW_TGT_* written by the plugin)
        await follow.set_config(FollowConfig(8.0, 5.0, 0.1, FollowConfig.FollowAltitudeMode.CONSTANT,
                                             5.0, 180.0))
        await action.set_takeoff_altitude(8.0)
        await action.arm()
        await action.takeoff()

        async def up():
            return abs((await tel.position()).relative_altitude_m - 8.0) < 0.3
        assert await wait_sim(up, 30)
        home = await tel.home()
        await follow.start()

        async def active():
            return await follow.is_active() and await tel.flight_mode() == FlightMode.FOLLOW_ME
        assert await wait_sim(active, 5)
        # a target walking east at 2 m/s from 10 m east of home, its
        # position and velocity sent once a simulated second
        m_per_deg_lon = 111_195.0 * math.cos(math.radians(home.latitude_deg))
        clock = LAST["service"].clock
        t0 = clock.now()
        while clock.now() - t0 < 40.0:
            # where a target walking at 2 m/s is at this simulated time
            east = 10.0 + 2.0 * (clock.now() - t0)
            await follow.set_target_location(TargetLocation(
                home.latitude_deg, home.longitude_deg + east / m_per_deg_lon,
                home.absolute_altitude_m, 0.0, 2.0, 0.0))
            tick = sim_deadline(1.0)
            while not tick():
                await asyncio.sleep(0.02)
        pv = await tel.position_velocity_ned()
        # where the target is now (its estimate runs on between reports)
        east = 10.0 + 2.0 * (clock.now() - t0)
        p, v = pv.position, pv.velocity
        # behind the course (east): 5 m west of the target
        assert abs(p.east_m - (east - 5.0)) < 2.0, (p.east_m, east)
        assert abs(p.north_m) < 1.5, p.north_m
        assert abs(-p.down_m - 8.0) < 0.8, p.down_m
        assert abs(v.east_m_s - 2.0) < 0.5, v.east_m_s
        await follow.stop()

        async def holding():
            return await tel.flight_mode() == FlightMode.HOLD
        assert await wait_sim(holding, 5)
        await action.land()


def test_mavsdk_follow_me(service):
    asyncio.run(asyncio.wait_for(follow_me("udpout://127.0.0.1:%d" % service.api_port, service.speed), 120))
