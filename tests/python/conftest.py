"""Fixtures: start the real service binary on OS-chosen loopback ports."""

import json
import os
import signal
import socket
import subprocess
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("FLQR_BIN", os.path.join(ROOT, "target", "release", "fuzzy-lqr-sitl"))
SPEED = float(os.environ.get("FLQR_TEST_SPEED", "4"))


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Service:
    def __init__(self, extra=()):
        args = [
            BIN,
            "serve",
            "--speed",
            str(SPEED),
            "--log",
            "warn",
            "--set",
            "service.gcs_bind=127.0.0.1:0",
            "--set",
            "service.api_bind=127.0.0.1:0",
            "--set",
            "service.gcs_target=",
        ]
        for e in extra:
            args += ["--set", e]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("service did not start: " + self.proc.stderr.read())
        info = json.loads(line)
        assert info["event"] == "listening"
        self.gcs_port = int(info["links"]["gcs"].rsplit(":", 1)[1])
        self.api_port = int(info["links"]["api"].rsplit(":", 1)[1])
        self.speed = info["speed"]

    def stop(self):
        """SIGTERM and check a graceful, clean exit."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                rc = self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                raise AssertionError("service did not stop on SIGTERM")
            assert rc == 0, "exit code %s: %s" % (rc, self.proc.stderr.read())
        else:
            raise AssertionError("service died: " + self.proc.stderr.read())


@pytest.fixture
def service():
    s = Service(["service.api_target="])
    yield s
    s.stop()


@pytest.fixture
def service_api_target():
    """A service whose API link sends to a port MAVSDK listens on (PX4 convention)."""
    port = free_udp_port()
    s = Service(["service.api_target=127.0.0.1:%d" % port])
    s.mavsdk_port = port
    yield s
    s.stop()


def sim_sleep(service, seconds):
    """Sleep `seconds` of simulated time."""
    time.sleep(seconds / service.speed)
