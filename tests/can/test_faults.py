"""Sessions over socketcand under faults: a reset connection, strays, drops and a server restart."""

import json
import random

import can
import numpy as np
import pytest

from rig.can import e2e
from rig.can.client import RigClient, bus_failure
from rig.can.errors import RigLost
from rig.can.node import RigNode
from rig.can.session import run_session
from rig.can.transport import open_bus
from rig.runfiles import read_campaign
from rig.runspec import damping_plan


def plan(currents=(0.0, 1.0)):
    return damping_plan(temperatures=[50], currents=list(currents), frequencies=[2.0], cycles=3)


def test_python_cans_traceback_becomes_one_line_in_words():
    try:
        try:
            raise ConnectionResetError(104, "Connection reset by peer")
        except OSError as exc:
            import traceback

            raise can.CanError(f"Failed to receive: {exc}  {traceback.format_exc()}") from exc  # as python-can does
    except can.CanError as exc:
        error = exc
    assert "Traceback" in str(error) and str(error).count("\n") > 3
    words = bus_failure(error)
    assert words == "the connection was reset: the server stopped or was killed (ConnectionResetError)"
    assert bus_failure(can.CanError("Failed to receive: bad  Traceback (most recent call last):\n  File x")) == \
        "Failed to receive: bad"


def test_a_killed_server_is_one_line_in_words_and_so_is_the_sidecars_interrupted(isu, tmp_path, in_process_server,
                                                                                  faulty_bus, codec):
    """The server goes away mid-run with data in flight (a reset): python-can's error carries a traceback."""
    server = in_process_server(RigNode(isu))

    class ResetAt(faulty_bus):
        def _recv_internal(self, timeout):
            if self.samples_seen == 600:
                server.reset_clients()
            return super()._recv_internal(timeout)

    spec = plan()[0]
    with ResetAt(open_bus("socketcand", channel="isu0", port=server.port), codec.by_id) as bus:
        with pytest.raises(RigLost) as err:
            run_session(RigClient(bus), isu.unit, [spec], tmp_path, fast=False, progress=False)
    message = str(err.value)
    assert "\n" not in message and "Traceback" not in message and "File " not in message
    assert "the server stopped or was killed" in message and "run the same command again to resume" in message
    interrupted = json.loads((tmp_path / f"{spec.stem}.json").read_text())["can"]["interrupted"]
    assert "\n" not in interrupted and "Traceback" not in interrupted and "the server stopped or was killed" in interrupted
