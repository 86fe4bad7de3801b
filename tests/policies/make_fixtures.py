#!/usr/bin/env python3
"""Regenerates the policy-runtime test fixtures in tests/policies/ (docs/policy-format.md).

1. search-mlp-torch.onnx + .json: a torch MLP 47-32-32-3 (seed 0, tanh, clip(-1, 1) * 0.25)
   exported with the TorchScript exporter, the way trained policies are exported.
2. expected.json: a fixed batch of 64 observations (seeded, within the SPEC ranges) and
   onnxruntime's outputs for them (and torch's, for reference). If the Rust-written fixture
   search-linear-rust.onnx exists, it is checked with onnx.checker and its onnxruntime outputs
   are stored too.

Run from the repository root, with torch, onnx, onnxruntime, onnxscript and numpy installed:
    python tests/policies/make_fixtures.py
"""

import hashlib
import json
import pathlib

import numpy as np
import onnx
import onnxruntime as ort
import torch

HERE = pathlib.Path(__file__).resolve().parent
OBS_LEN, HIDDEN, ACT_LEN, BATCH = 47, 32, 3, 64
TORCH_NAME = "search-mlp-torch"
RUST_NAME = "search-linear-rust"
SECTOR_MAX_M = 14.142136


class Actor(torch.nn.Module):
    """SB3-like actor mean, then the export head: clip(-1, 1) * 0.25."""

    def __init__(self):
        super().__init__()
        self.net = torch.nn.Sequential(
            torch.nn.Linear(OBS_LEN, HIDDEN),
            torch.nn.Tanh(),
            torch.nn.Linear(HIDDEN, HIDDEN),
            torch.nn.Tanh(),
            torch.nn.Linear(HIDDEN, ACT_LEN),
        )

    def forward(self, obs):
        return torch.clamp(self.net(obs), -1.0, 1.0) * 0.25


def search_layout():
    return [
        {"name": "hazard", "count": 36, "low": 0.0, "high": 6.0},
        {"name": "sector", "count": 8, "low": 0.0, "high": SECTOR_MAX_M},
        {"name": "velocity", "count": 3, "low": -0.5, "high": 0.5},
    ]


def observations():
    rng = np.random.default_rng(0)
    hazard = rng.uniform(0.0, 6.0, (BATCH, 36))
    sector = rng.uniform(0.0, SECTOR_MAX_M, (BATCH, 8))
    velocity = rng.uniform(-0.5, 0.5, (BATCH, 3))
    return np.concatenate([hazard, sector, velocity], axis=1).astype(np.float32)


def export_torch_fixture():
    torch.manual_seed(0)
    actor = Actor().eval()
    with torch.no_grad():
        # Larger final weights so that some outputs saturate and the clip is exercised.
        actor.net[4].weight.mul_(4.0)
    path = HERE / f"{TORCH_NAME}.onnx"
    torch.onnx.export(
        actor,
        (torch.zeros(1, OBS_LEN),),
        str(path),
        dynamo=False,
        opset_version=17,
        input_names=["obs"],
        output_names=["action"],
        dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
    )
    onnx.checker.check_model(onnx.load(str(path)))
    sidecar = {
        "format": "scoutflow-policy/1",
        "name": TORCH_NAME,
        "kind": "search",
        "onnx": path.name,
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "input": {"name": "obs", "size": OBS_LEN},
        "output": {"name": "action", "size": ACT_LEN, "low": -0.25, "high": 0.25},
        "observation": search_layout(),
        "room_kinds": ["general"],
        "training": {
            "algorithm": "none (seeded random weights, a test fixture)",
            "seed": 0,
            "steps": 0,
            "command": "python tests/policies/make_fixtures.py",
            "exporter": f"torch {torch.__version__} torch.onnx.export(dynamo=False, opset_version=17)",
        },
        "evaluation": None,
    }
    (HERE / f"{TORCH_NAME}.json").write_text(json.dumps(sidecar, indent=2) + "\n")
    return actor, path


def ort_outputs(path, obs):
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(None, {"obs": obs})[0]


def main():
    actor, torch_path = export_torch_fixture()
    obs = observations()
    ort_out = ort_outputs(torch_path, obs)
    with torch.no_grad():
        torch_out = actor(torch.from_numpy(obs)).numpy()
    diff = float(np.max(np.abs(torch_out - ort_out)))
    print(f"{TORCH_NAME}: torch vs onnxruntime max abs diff {diff:.3g}")
    saturated = int(np.sum(np.abs(ort_out) >= 0.25 - 1e-7))
    print(f"{TORCH_NAME}: {saturated} of {ort_out.size} outputs saturated at +-0.25")
    expected = {
        "comment": "written by tests/policies/make_fixtures.py; observations row-major [64, 47]",
        "batch": BATCH,
        "observations": [[float(v) for v in row] for row in obs],
        TORCH_NAME: {
            "onnxruntime": [[float(v) for v in row] for row in ort_out],
            "torch": [[float(v) for v in row] for row in torch_out],
            "onnxruntime_version": ort.__version__,
        },
    }
    rust_path = HERE / f"{RUST_NAME}.onnx"
    if rust_path.exists():
        onnx.checker.check_model(onnx.load(str(rust_path)))
        rust_out = ort_outputs(rust_path, obs)
        expected[RUST_NAME] = {"onnxruntime": [[float(v) for v in row] for row in rust_out]}
        print(f"{RUST_NAME}: passes onnx.checker; onnxruntime outputs stored")
    else:
        print(f"{RUST_NAME}.onnx not found: run the Rust fixture writer first (docs/policy-format.md)")
    (HERE / "expected.json").write_text(json.dumps(expected, indent=1) + "\n")


if __name__ == "__main__":
    main()
