"""``scoutflow.wire``: the off-board messages decoded in Python by the nodes' own Rust decoder.

The unit part needs nothing else. The network part follows launched missions with an
independent Zenoh client (PyPI ``eclipse-zenoh`` 1.x, mode client, connected to the launcher's
router) and decodes what it hears: the demo graph in realtime (vehicle status, plans) and a
two-vehicle fleet graph in realtime (status, and the swarm frames' map deltas and room claims).
It needs ``eclipse-zenoh`` and the ``scoutflow`` binary (``SCOUTFLOW_BIN``, else
``$CARGO_TARGET_DIR/debug/scoutflow``, else ``target/debug/scoutflow``); it is skipped without
them unless ``SCOUTFLOW_REQUIRE_ZENOH=1`` (CI), which turns the skip into a failure.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time

import pytest
from _scoutflow_bin import ROOT, scoutflow_binary

from scoutflow import wire

REQUIRE = os.environ.get("SCOUTFLOW_REQUIRE_ZENOH") == "1"


def test_every_kind_has_a_name_and_garbage_is_refused_saying_why():
    assert wire.KINDS[1] == "VehicleStatus"
    assert "PlanSample" in wire.KINDS.values() and "SwarmFrame" in wire.KINDS.values()
    assert len(set(wire.KINDS)) == len(wire.KINDS)
    for bad, why in [(b"", "shorter"), (b"\x01", "shorter"), (b"\x01\xc8\x00", "kind 200")]:
        with pytest.raises(ValueError, match="not a Scoutflow frame") as e:
            wire.decode(bad)
        assert why in str(e.value).lower(), str(e.value)


def _needs(what: str):
    if REQUIRE:
        pytest.fail(f"SCOUTFLOW_REQUIRE_ZENOH=1 but {what}")
    pytest.skip(what)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _follow(args: list[str], mission: str, done, timeout_s: float) -> list[tuple[str, dict]]:
    """Launches ``scoutflow launch ARGS``, follows ``scoutflow/<mission>/**`` with eclipse-zenoh
    until ``done(decoded)`` holds (or the launch ends), stops the launch; every sample decoded,
    as (key, decoded)."""
    zenoh = pytest.importorskip("zenoh") if not REQUIRE else __import__("zenoh")
    exe = scoutflow_binary()
    if exe is None:
        _needs("no scoutflow binary (build it, or set SCOUTFLOW_BIN)")
    port = _free_port()
    launch = subprocess.Popen(
        [exe, "launch", *args, "--mission", mission, "--listen", f"tcp/127.0.0.1:{port}",
         "--quiet", "--health-every", "0"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    got: list[tuple[str, dict]] = []
    refused: list[str] = []
    lock = threading.Lock()

    def on_sample(sample):
        key = str(sample.key_expr)
        try:
            d = wire.decode(sample.payload.to_bytes())
        except ValueError as e:
            with lock:
                refused.append(f"{key}: {e}")
            return
        with lock:
            got.append((key, d))

    session = None
    try:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", f'["tcp/127.0.0.1:{port}"]')
        deadline = time.monotonic() + 20
        while session is None:
            try:
                session = zenoh.open(conf)
            except Exception:  # the router is not up yet
                if time.monotonic() > deadline or launch.poll() is not None:
                    raise
                time.sleep(0.05)
        sub = session.declare_subscriber(f"scoutflow/{mission}/**", on_sample)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and launch.poll() is None:
            with lock:
                if done(got):
                    break
            time.sleep(0.1)
        sub.undeclare()
    finally:
        if session is not None:
            session.close()
        if launch.poll() is None:
            launch.send_signal(signal.SIGTERM)
        out, _ = launch.communicate(timeout=30)
    assert not refused, refused[:5]
    assert got, out
    return got


def _types(got):
    return {d["type"] for _, d in got}


def test_an_outside_client_decodes_a_launched_missions_status_and_plans():
    mission = f"pywire{os.getpid()}"
    want = {"VehicleStatus", "PlanSample"}
    got = _follow(
        ["dataflow.yaml", "--clock", "realtime", "--map",
         "tests/graphs/maps/two-small-rooms.yaml"],
        mission,
        lambda g: want <= _types(g),
        timeout_s=40,
    )
    assert want <= _types(got), sorted(_types(got))
    status = next(d["message"] for k, d in got if d["type"] == "VehicleStatus")
    assert status["vehicle_id"] == 0 and len(status["rooms"]) == 2, status
    plans = [(k, d["message"]) for k, d in got if d["type"] == "PlanSample"]
    key, plan = plans[0]
    assert key == f"scoutflow/{mission}/node/global-planner/plan", key
    assert plan["vehicle_id"] == 0, plan
    print(f"keys followed: {sorted({k for k, _ in got})}; {len(got)} messages decoded")


def test_an_outside_client_decodes_a_fleets_map_deltas_and_claims():
    mission = f"pyfleet{os.getpid()}"

    def items(got):
        return [
            (tag, body)
            for _, d in got
            if d["type"] == "SwarmFrame"
            for tag, body in wire.swarm_items(d["message"])
        ]

    def done(got):
        tags = {t for t, _ in items(got)}
        return {"Delta", "Claim"} <= tags and "VehicleStatus" in _types(got)

    got = _follow(
        ["dataflow-fleet.yaml", "--clock", "realtime", "--vehicles", "2", "--map",
         "tests/graphs/maps/two-small-rooms.yaml"],
        mission,
        done,
        timeout_s=40,
    )
    assert done(got), sorted(_types(got))
    deltas = [b for t, b in items(got) if t == "Delta"]
    claims = [b for t, b in items(got) if t == "Claim"]
    assert any(d["cells"] for d in deltas), deltas[:3]
    assert {c["vehicle"] for c in claims} <= {0, 1}, claims
    print(
        f"keys followed: {sorted({k for k, _ in got})}; {len(got)} messages, "
        f"{len(deltas)} deltas, {len(claims)} claims decoded"
    )
