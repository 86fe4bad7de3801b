"""Scoutflow's off-board messages, decoded in Python by the Rust code every node uses.

Every frame Scoutflow puts on Zenoh is ``[version, kind, postcard body...]``; ``decode`` reads
any of them by its kind byte (``scoutflow._native.decode_wire``, the Rust decoder of
``scoutflow_transport::inspect::decode_any``: the same strict checks as the nodes) and returns
``{"kind": int, "type": str, "message": dict}``, the message in its serde form. A frame that is
not one raises ``ValueError`` saying why.

``KEYS`` says what travels on each key of a mission ``M`` (``<id>`` a vehicle number, ``<node>``
a graph node's id, ``<output>`` one of its outputs); a client of the launcher's router (Python
``eclipse-zenoh``, mode client) subscribes to ``scoutflow/M/**`` and decodes every sample::

    import zenoh, scoutflow.wire as wire
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", '["tcp/127.0.0.1:7447"]')
    with zenoh.open(conf) as s:
        sub = s.declare_subscriber("scoutflow/demo/**",
                                   lambda x: print(x.key_expr, wire.decode(x.payload.to_bytes())))
"""

from __future__ import annotations

import json

from ._native import decode_wire, wire_kinds

#: Every kind byte and its message type's name.
KINDS: dict[int, str] = dict(wire_kinds())

#: What each key of mission ``M`` carries (the message type, and when).
KEYS: dict[str, str] = {
    "scoutflow/M/uav/<id>/status": "VehicleStatus: pose, mode, room, per-room progress, hazard "
    "rays; each vehicle, once a simulated second and at every event",
    "scoutflow/M/uav/<id>/alive": "liveliness token of a vehicle (no payload)",
    "scoutflow/M/state": "queryable answering MissionState (phase, rooms searched, vehicles)",
    "scoutflow/M/node/<node>/<output>": "a graph edge over Zenoh, its output's type: "
    "global-planner/plan PlanSample, map-manager/global GlobalObsSample, simulator/pose "
    "PoseSample, ... (docs/dataflow.md); in a fleet graph simulator/tick/<vehicle node> "
    "FleetTick, vehicleK/report FleetReport, vehicleK/swarm SwarmFrame (map deltas, room claims "
    "and poses as its items)",
    "scoutflow/M/uav/<id>/delta": "SwarmDelta: a vehicle's newly explored cells (scoutflow swarm)",
    "scoutflow/M/uav/<id>/claim": "SwarmClaim: the room a vehicle claims (scoutflow swarm)",
    "scoutflow/M/uav/<id>/pose": "SwarmPose: a vehicle's pose for the others (scoutflow swarm)",
    "scoutflow/M/uav/<id>/swarm-map": "queryable answering SwarmMap, a vehicle's whole map",
    "scoutflow/M/swarm/map": "queryable answering SwarmMap, the ground station's merged map",
    "scoutflow/M/command": "MissionCommand: the ground station's start and abort orders",
}


def decode(frame: bytes) -> dict:
    """Decodes one frame: ``{"kind": int, "type": str, "message": dict}``."""
    kind, name, text = decode_wire(bytes(frame))
    return {"kind": kind, "type": name, "message": json.loads(text)}


def swarm_items(message: dict) -> list[tuple[str, dict]]:
    """The items of a decoded ``SwarmFrame`` message: ``[("Delta" | "Claim" | "Pose", item)]``."""
    out = []
    for item in message.get("items", []):
        ((tag, body),) = item.items()
        out.append((tag, body))
    return out


__all__ = ["KEYS", "KINDS", "decode", "swarm_items"]
