"""The JSON sidecar of a policy file (SPEC.md "Policies", format ``scoutflow-policy/1``).

A policy is ``NAME.onnx`` plus ``NAME.json`` in one folder. The sidecar says what the ONNX graph
takes and gives, the observation layout and ranges it was trained on, how it was trained (vehicle
model, environment, algorithm, hyper-parameters, seed, steps, wall time, the command that made it)
and the sha256 of the ONNX file, so that the Rust runtime can refuse a file that disagrees.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from typing import Any, Dict, List, Optional, Sequence

FORMAT = "scoutflow-policy/1"

#: Room diagonal of a full 10 m x 10 m room: the sector distance where a sector has no cell left.
ROOM_DIAGONAL_M = round(10.0 * math.sqrt(2.0), 6)

#: Velocity limit (body x and y, m/s) and yaw-rate limit (rad/s); SPEC.md "Vehicle".
VELOCITY_LIMIT = 0.5

#: Action range of the local policies after the graph's clip and scale (SPEC.md "Action").
ACTION_LOW, ACTION_HIGH = -0.25, 0.25

#: Room kinds a search policy is meant for, by the ``room_gen`` it was trained on.
ROOM_KINDS_BY_GEN = {
    "general": ["empty", "one-obstacle"],
    "empty": ["empty"],
    "one-obstacle": ["one-obstacle"],
}


def _block(name: str, count: int, low: float, high: float) -> Dict[str, Any]:
    return {"name": name, "count": int(count), "low": float(low), "high": float(high)}


def observation_layout(kind: str, obs_size: int, location: str = "index") -> List[Dict[str, Any]]:
    """The observation layout (blocks in order) of an env kind, checked against ``obs_size``.

    search (47): 36 hazard rays clipped to 6 m, 8 sector distances, 3 velocities.
    transit (48): 36 hazard rays clipped to 2.5 m, 8 sector distances, bearing, 3 velocities.
    global (paper form, 11): 6 adjacency bits of the 4-room graph's upper triangle, location
    (room index), 4 searched flags. global (N rooms): ``n(n-1)/2`` adjacency bits, location,
    ``n`` searched flags, where ``n`` follows from ``obs_size``. With ``location="one-hot"``
    (the global env's option) the location block is ``n`` flags in [0, 1].
    """
    vel = _block("velocity", 3, -VELOCITY_LIMIT, VELOCITY_LIMIT)
    if kind == "search":
        blocks = [
            _block("hazard", 36, 0.0, 6.0),
            _block("sector", 8, 0.0, ROOM_DIAGONAL_M),
            vel,
        ]
    elif kind == "transit":
        blocks = [
            _block("hazard", 36, 0.0, 2.5),
            _block("sector", 8, 0.0, ROOM_DIAGONAL_M),
            _block("bearing", 1, -round(math.pi, 6), round(math.pi, 6)),
            vel,
        ]
    elif kind == "global":
        if location not in ("index", "one-hot"):
            raise ValueError(f"unknown location encoding {location!r} (index or one-hot)")
        n = global_rooms_from_obs(obs_size, location)
        where = (
            _block("location", 1, 0.0, float(n - 1))
            if location == "index"
            else _block("location", n, 0.0, 1.0)
        )
        blocks = [
            _block("adjacency", n * (n - 1) // 2, 0.0, 1.0),
            where,
            _block("searched", n, 0.0, 1.0),
        ]
    else:
        raise ValueError(f"unknown policy kind {kind!r} (search, transit or global)")
    total = sum(b["count"] for b in blocks)
    if total != obs_size:
        raise ValueError(
            f"{kind} observation layout has {total} values but the env gives {obs_size}"
        )
    return blocks


def global_rooms_from_obs(obs_size: int, location: str = "index") -> int:
    """The room count ``n`` of a global observation of ``n(n-1)/2 + 1 + n`` values (``n(n-1)/2
    + 2n`` with a one-hot location)."""
    width = (lambda n: 1) if location == "index" else (lambda n: n)
    for n in range(2, 65):
        if n * (n - 1) // 2 + width(n) + n == obs_size:
            return n
    raise ValueError(f"no room count gives a global observation of {obs_size} values")


def sha256_of(path: str) -> str:
    """Hex sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 16), b""):
            h.update(chunk)
    return h.hexdigest()


def build_sidecar(
    *,
    name: str,
    kind: str,
    onnx_path: str,
    obs_size: int,
    action_size: int,
    training: Dict[str, Any],
    room_kinds: Optional[Sequence[str]] = None,
    observation: Optional[List[Dict[str, Any]]] = None,
) -> Dict[str, Any]:
    """The sidecar object of a policy whose ONNX file is already written at ``onnx_path``."""
    if kind == "global":
        output = {"name": "logits", "size": int(action_size)}
    else:
        output = {
            "name": "action",
            "size": int(action_size),
            "low": ACTION_LOW,
            "high": ACTION_HIGH,
        }
    sidecar: Dict[str, Any] = {
        "format": FORMAT,
        "name": name,
        "kind": kind,
        "onnx": os.path.basename(onnx_path),
        "sha256": sha256_of(onnx_path),
        "input": {"name": "obs", "size": int(obs_size)},
        "output": output,
        "observation": observation or observation_layout(kind, obs_size),
    }
    if kind == "search":
        gen = training.get("environment", {}).get("room_gen", "general")
        sidecar["room_kinds"] = list(room_kinds or ROOM_KINDS_BY_GEN.get(gen, [gen]))
    elif room_kinds:
        sidecar["room_kinds"] = list(room_kinds)
    sidecar["training"] = training
    sidecar["evaluation"] = None
    return sidecar


def write_sidecar(path: str, sidecar: Dict[str, Any]) -> None:
    """Writes the sidecar as pretty JSON (keys in the documented order) with a final newline."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump(sidecar, f, indent=2)
        f.write("\n")
