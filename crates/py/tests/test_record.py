"""A recording (``scoutflow run --record FILE.mcap``) read by an MCAP reader we did not write.

PyPI ``mcap`` (Foxglove's reader) opens the file ``scoutflow run`` wrote for a Case 1 mission
and checks its channels, their schemas, the message counts against the mission (one pose,
truth, observation and command per tick, a setpoint every second tick, a plan per global
question, progress once a simulated second) and the metadata (map, settings, stack). Needs
``mcap`` and the ``scoutflow`` binary; skipped without them unless ``SCOUTFLOW_REQUIRE_MCAP=1``
(CI), which turns the skip into a failure.
"""

from __future__ import annotations

import json
import os
import subprocess

import pytest
from _scoutflow_bin import ROOT, scoutflow_binary

REQUIRE = os.environ.get("SCOUTFLOW_REQUIRE_MCAP") == "1"


def test_a_recording_opens_in_the_mcap_reader_with_its_channels_schemas_and_counts(tmp_path):
    try:
        from mcap.reader import make_reader
    except ImportError:
        if REQUIRE:
            pytest.fail("SCOUTFLOW_REQUIRE_MCAP=1 but PyPI mcap is not installed")
        pytest.skip("PyPI mcap is not installed")
    exe = scoutflow_binary()
    if exe is None:
        if REQUIRE:
            pytest.fail("SCOUTFLOW_REQUIRE_MCAP=1 but no scoutflow binary")
        pytest.skip("no scoutflow binary (build it, or set SCOUTFLOW_BIN)")
    rec = tmp_path / "case1.mcap"
    run = subprocess.run(
        [exe, "run", "--map", "maps/case1-one-obstacle.yaml", "--noisy", "--seed", "2",
         "--record", str(rec), "--json"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )
    assert run.returncode in (0, 2), run.stderr
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert "recorded" in run.stderr, run.stderr
    with open(rec, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        topics = {c.topic: c for c in s.channels.values()}
        assert set(topics) == {
            "/uav0/pose", "/uav0/truth", "/uav0/global", "/uav0/plan", "/uav0/observation",
            "/uav0/setpoint", "/uav0/command", "/mission/progress", "/uav0/explored",
            "/uav0/hazards",
        }, sorted(topics)
        for c in topics.values():
            assert c.message_encoding == "json"
            schema = s.schemas[c.schema_id]
            assert schema.encoding == "jsonschema"
            json.loads(schema.data)
        assert s.schemas[topics["/uav0/truth"].schema_id].name == "foxglove.PoseInFrame"
        assert s.schemas[topics["/uav0/explored"].schema_id].name == "foxglove.Grid"
        assert s.schemas[topics["/uav0/hazards"].schema_id].name == "foxglove.LaserScan"
        counts = {t: s.statistics.channel_message_counts[c.id] for t, c in topics.items()}
        ticks = counts["/uav0/pose"]
        # The recorded ticks are the mission's: 20 a simulated second.
        assert abs(ticks - round(summary["sim_time_s"] / 0.05)) <= 1, (ticks, summary["sim_time_s"])
        for t in ["/uav0/truth", "/uav0/observation"]:
            assert counts[t] == ticks, counts
        # The last tick's status may end the mission before anything is commanded.
        assert counts["/uav0/command"] in (ticks - 1, ticks), counts
        assert abs(counts["/uav0/setpoint"] - (ticks + 1) // 2) <= 1, counts
        assert counts["/uav0/plan"] == counts["/uav0/global"] >= 1, counts
        assert abs(counts["/mission/progress"] - ticks / 20) <= 1, counts
        assert counts["/uav0/explored"] == counts["/mission/progress"], counts
        # The hazard rays every second tick (none while hovering with no task).
        assert 0 < counts["/uav0/hazards"] <= (ticks + 1) // 2, counts
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        # The map file travels with the recording; the settings are whole as JSON.
        maps = [a for a in reader.iter_attachments() if a.name == "map.yaml"]
        assert len(maps) == 1 and b"case1-one-obstacle" in maps[0].data, maps
        assert json.loads(meta["scoutflow"]["settings"])["seed"] == 2, meta
        assert meta["scoutflow"]["map"] == "case1-one-obstacle", meta
        assert meta["scoutflow"]["seed"] == "2" and meta["scoutflow"]["noisy"] == "true", meta
        assert len(meta["scoutflow"]["map_sha256"]) == 64, meta
        # Messages decode as JSON, in time order, the truth as a pose in the map frame.
        last = -1
        final = None
        for schema, channel, message in make_reader(open(rec, "rb")).iter_messages(
            topics=["/uav0/truth", "/mission/progress"]
        ):
            assert message.log_time >= last
            last = message.log_time
            body = json.loads(message.data)
            if channel.topic == "/uav0/truth":
                assert body["frame_id"] == "map" and "orientation" in body["pose"]
            else:
                assert len(body["rooms"]) == 1
                final = body["rooms"][0]
        assert final is not None and final["true_pct"] > 0, final
    print(f"recording: {sum(counts.values())} messages, {rec.stat().st_size} bytes, "
          f"{counts}; last progress {final}")
