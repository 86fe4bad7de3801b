"""Smoke training of every kind of policy: search, transit, global (``scoutflow.train``) and DART
imitation (``scoutflow.imitate``), each tiny, each checked for a usable file pair.

For each run: the ONNX file and its sidecar exist, the sidecar validates against
``policies/policy.schema.json``, its sha256 is the ONNX file's, its sizes and layout agree with
the kind, it says ``"smoke": true``, and onnxruntime runs the graph on a zero observation within
the sidecar's output bounds. Nothing is written under ``policies/``.

Needs the training extras (torch, stable-baselines3, sb3-contrib, onnx, onnxruntime) and
jsonschema; skipped when they are missing (the plain binding step of CI), unless
``SCOUTFLOW_REQUIRE_TRAIN=1`` (the smoke-training step of CI), which turns the skip into a
failure so that the real run cannot pass by skipping.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
CONFIGS = os.path.join(ROOT, "policies", "configs")
TRAIN_MODULES = ("torch", "stable_baselines3", "sb3_contrib", "onnx", "onnxruntime", "jsonschema")


def _missing_modules():
    return [m for m in TRAIN_MODULES if importlib.util.find_spec(m) is None]


MISSING = _missing_modules()
if MISSING:
    reason = (
        f"smoke training needs {', '.join(MISSING)}: "
        "pip install './crates/py[train]' jsonschema (the CI smoke-training step does)"
    )
    if os.environ.get("SCOUTFLOW_REQUIRE_TRAIN") == "1":
        raise RuntimeError(f"SCOUTFLOW_REQUIRE_TRAIN=1 but {reason}")
    pytest.skip(reason, allow_module_level=True)

import jsonschema  # noqa: E402
from scoutflow import imitate, train  # noqa: E402

#: Steps per tiny training run: one iteration of a 1000-step batch.
STEPS = 1000

#: (config, kind, observation size, output name, output size) of the trainer's smoke configs.
TRAIN_CASES = [
    ("smoke-search.toml", "search", 47, "action", 3),
    ("smoke-transit.toml", "transit", 48, "action", 3),
    ("smoke-global.toml", "global", 10 * 9 // 2 + 1 + 10, "logits", 10),
]


@pytest.fixture(scope="module")
def validator():
    with open(os.path.join(ROOT, "policies", "policy.schema.json"), encoding="utf-8") as f:
        schema = json.load(f)
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.fixture(autouse=True)
def at_repo_root(monkeypatch):
    # The configs' map paths (maps/...) are relative to the repository root.
    monkeypatch.chdir(ROOT)


def check_policy_pair(out_dir, name, kind, obs_size, out_name, out_size, validator,
                      state_size=0):
    """The checks every smoke output must pass (``state_size``: a recurrent graph's memory,
    fed as zeros); returns the sidecar."""
    onnx_path = os.path.join(out_dir, f"{name}.onnx")
    json_path = os.path.join(out_dir, f"{name}.json")
    assert os.path.isfile(onnx_path), f"{onnx_path} was not written"
    assert os.path.isfile(json_path), f"{json_path} was not written"
    with open(json_path, encoding="utf-8") as f:
        doc = json.load(f)
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(doc)]
    assert not errors, errors
    with open(onnx_path, "rb") as f:
        assert doc["sha256"] == hashlib.sha256(f.read()).hexdigest()
    assert doc["onnx"] == f"{name}.onnx"
    assert doc["kind"] == kind
    assert doc["input"] == {"name": "obs", "size": obs_size}
    assert doc["output"]["name"] == out_name and doc["output"]["size"] == out_size
    assert sum(b["count"] for b in doc["observation"]) == obs_size
    assert doc["training"]["smoke"] is True

    import onnxruntime as ort

    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    feed = {"obs": np.zeros((2, obs_size), np.float32)}
    if state_size:
        feed["state"] = np.zeros((2, state_size), np.float32)
    out = sess.run(None, feed)[0]
    assert out.shape == (2, out_size) and np.all(np.isfinite(out))
    if out_name == "action":
        assert np.all(np.abs(out) <= doc["output"]["high"] + 1e-6)
    return doc


@pytest.mark.parametrize("config,kind,obs_size,out_name,out_size", TRAIN_CASES)
def test_trainer_smoke_config_makes_a_valid_policy(
    tmp_path, validator, config, kind, obs_size, out_name, out_size
):
    path = os.path.join(CONFIGS, config)
    rc = train.main([path, "--steps", str(STEPS), "--out-dir", str(tmp_path)])
    assert rc == 0
    name = config[: -len(".toml")]
    doc = check_policy_pair(tmp_path, name, kind, obs_size, out_name, out_size, validator)
    assert doc["training"]["steps"] >= STEPS
    assert doc["training"]["config"] == path
    assert os.path.isfile(tmp_path / "training" / f"{name}-curve.csv")


def test_smoke_config_without_out_dir_writes_a_temporary_folder(tmp_path, monkeypatch):
    # A smoke config never writes into policies/: its default is a fresh temporary folder.
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", None)
    before = sorted(os.listdir(os.path.join(ROOT, "policies")))
    rc = train.main([os.path.join(CONFIGS, "smoke-global.toml"), "--steps", "200"])
    assert rc == 0
    assert sorted(os.listdir(os.path.join(ROOT, "policies"))) == before
    made = [d for d in os.listdir(tmp_path) if d.startswith("scoutflow-smoke-")]
    assert len(made) == 1
    assert os.path.isfile(tmp_path / made[0] / "smoke-global.onnx")


def test_smoke_key_must_be_a_bool(tmp_path):
    bad = tmp_path / "bad.toml"
    with open(os.path.join(CONFIGS, "smoke-global.toml"), encoding="utf-8") as f:
        bad.write_text(f.read().replace("smoke = true", 'smoke = "yes"'))
    with pytest.raises(train.ConfigError, match="`smoke` must be true or false"):
        train.load_config(str(bad))


def write_dart_dataset(prefix: str, episodes: int = 3, steps: int = 400, seed: int = 0,
                       target: bool = False) -> int:
    """A small data set in ``scoutflow collect``'s format (docs/imitation.md): real observations of
    ``scoutflow.SearchEnv`` flown by a noisy wall-avoiding rule, labelled with its clean action
    (``target``: with the velocity it steers toward, the target-label format, and the rows of
    each episode). (The expert itself is Rust; CI's smoke step collects with it. Here the
    format and the training pipeline are under test.) Returns the row count."""
    import scoutflow

    rng = np.random.default_rng(seed)
    env = scoutflow.SearchEnv(model="iris", max_steps=steps)
    rows, lengths = [], []
    for ep in range(episodes):
        lengths.append(len(rows))
        obs, _ = env.reset(seed=seed + ep)
        done = False
        while not done:
            # Fly toward the longest hazard ray, slowly: a clean label in [-0.25, 0.25].
            ray = int(np.argmax(obs[:36]))
            bearing = 2.0 * np.pi * ray / 36.0
            clean = np.array([0.2 * np.cos(bearing), 0.2 * np.sin(bearing), 0.0], np.float32)
            noisy = np.clip(clean + rng.normal(0.0, 0.08, 3), -0.25, 0.25).astype(np.float32)
            label = 2.0 * clean if target else clean
            rows.append(np.concatenate([obs.astype(np.float32), label]))
            obs, _, term, trunc, _ = env.step(noisy / 0.25)
            done = term or trunc
    data = np.stack(rows).astype("<f4")
    data.tofile(prefix + ".bin")
    lengths = [b - a for a, b in zip(lengths, lengths[1:] + [len(rows)])]
    header = {
        "format": "scoutflow-dart-target/1" if target else "scoutflow-dart/1",
        "rows": len(rows),
        "obs_len": 47,
        "action_len": 3,
        "dtype": "<f4",
        "episodes": episodes,
        "seed": seed,
        "sigma": [0.08, 0.08, 0.08],
        "expert": "test-rule",
        "vehicle_model": "iris",
        "mean_area_pct": 0.0,
        "collisions": 0,
        "wall_time_s": 0.0,
        "command": "crates/py/tests/test_smoke_train.py",
        **({"episode_rows": lengths} if target else {}),
    }
    with open(prefix + ".json", "w", encoding="utf-8") as f:
        json.dump(header, f)
    return len(rows)


def test_dart_smoke_config_makes_a_valid_policy(tmp_path, validator):
    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    n = write_dart_dataset(prefix)
    out = tmp_path / "out"
    path = os.path.join(CONFIGS, "smoke-dart.toml")
    rc = imitate.main([path, "--dataset", prefix, "--out-dir", str(out)])
    assert rc == 0
    doc = check_policy_pair(out, "smoke-dart", "search", 47, "action", 3, validator)
    assert doc["training"]["algorithm"] == "dart"
    assert doc["training"]["dataset"]["prefix"] == prefix
    assert doc["training"]["dataset"]["rows"] == n
    assert doc["room_kinds"] == ["empty"]
    assert os.path.isfile(out / "training" / "smoke-dart-loss.csv")


def test_dart_missing_dataset_is_a_clear_error(tmp_path, capsys):
    prefix = str(tmp_path / "nothing-here")
    rc = imitate.main(
        [os.path.join(CONFIGS, "smoke-dart.toml"), "--dataset", prefix, "--out-dir", str(tmp_path)]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert f"{prefix}.bin: no data set; run with --collect" in err
    assert not os.listdir(tmp_path)


def test_dart_collect_command_takes_the_prefix():
    cmd = imitate.collect_command("cargo run --example dart_collect -- {prefix} 6 0", "a b/c")
    assert cmd == ["cargo", "run", "--example", "dart_collect", "--", "a b/c", "6", "0"]


def test_cli_entry_point_runs_as_a_module(tmp_path):
    # What CI and `scoutflow train` run: `python -m scoutflow.train CONFIG --out-dir DIR`.
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "scoutflow.train",
            os.path.join(CONFIGS, "smoke-search.toml"),
            "--steps",
            "200",
            "--out-dir",
            str(tmp_path),
        ],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "wrote " in proc.stdout
    assert os.path.isfile(tmp_path / "smoke-search.onnx")


def write_imitate2_config(tmp_path, prefix: str, period: str) -> str:
    """A tiny ``scoutflow.imitate2`` config with ``[policy] ray_period_m = period``."""
    path = tmp_path / "lanes.toml"
    path.write_text(
        f'''name = "tiny-lanes"
kind = "search"
seed = 0
room_kinds = ["empty"]

[dataset]
prefix = "{prefix}"

[env]
model = "iris"
view_radius = 0.5

[policy]
hidden = [8]
ray_period_m = {period}

[train]
epochs = 1
batch_size = 256
''',
        encoding="utf-8",
    )
    return str(path)


def test_imitate2_ray_period_features_live_in_the_graph(tmp_path):
    from scoutflow import imitate2

    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix)
    out = tmp_path / "out"
    weights = tmp_path / "w.json"
    cfg = write_imitate2_config(tmp_path, prefix, "[1.0, 2.0]")
    rc = imitate2.main([cfg, "--out-dir", str(out), "--weights", str(weights)])
    assert rc == 0
    with open(weights, encoding="utf-8") as f:
        w = json.load(f)
    assert w["ray_period_m"] == [1.0, 2.0]
    # 47 observation values plus sin and cos of 36 rays at two periods feed the first layer.
    assert len(w["layers"][0][0][0]) == 47 + 2 * 36 * 2
    with open(out / "tiny-lanes.json", encoding="utf-8") as f:
        doc = json.load(f)
    assert doc["training"]["hyperparameters"]["ray_period_m"] == [1.0, 2.0]
    # The graph takes the raw 47 values: the features are computed inside it.
    import onnxruntime as ort

    sess = ort.InferenceSession(str(out / "tiny-lanes.onnx"))
    assert sess.get_inputs()[0].shape[1] == 47


def test_imitate2_mlp_starts_from_an_earlier_policy_file(tmp_path, capsys):
    # A DAgger round of a memoryless policy (search-iris-cover) fine-tunes the last round's
    # policy file: its weights and its normalisation.
    import onnx
    from onnx import numpy_helper

    from scoutflow import imitate2

    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix)
    first, second = tmp_path / "first", tmp_path / "second"
    cfg = write_imitate2_config(tmp_path, prefix, "[1.0, 2.0]")
    assert imitate2.main([cfg, "--out-dir", str(first)]) == 0
    assert imitate2.main([cfg, "--out-dir", str(second), "--init",
                          str(first / "tiny-lanes.onnx")]) == 0
    docs = []
    for d in (first, second):
        with open(d / "tiny-lanes.json", encoding="utf-8") as f:
            docs.append(json.load(f))
    assert docs[1]["training"]["hyperparameters"]["init"] == str(first / "tiny-lanes.onnx")
    assert docs[1]["training"]["final_train_mse"] < docs[0]["training"]["final_train_mse"]

    def init(d):
        graph = onnx.load(str(d / "tiny-lanes.onnx")).graph
        return {i.name: numpy_helper.to_array(i) for i in graph.initializer}

    a, b = init(first), init(second)
    np.testing.assert_array_equal(a["normalizer.mean"], b["normalizer.mean"])
    assert np.max(np.abs(a["net.0.weight"] - b["net.0.weight"])) > 0.0
    # A net of another input width (one ray period, not two) is refused by name.
    other = tmp_path / "other"
    other.mkdir()
    rc = imitate2.main([write_imitate2_config(other, prefix, "1.0"), "--out-dir",
                        str(tmp_path / "third"), "--init", str(first / "tiny-lanes.onnx")])
    assert rc == 2
    assert "`net.0.weight` is (8, 191), the config's net has (8, 119)" in capsys.readouterr().err
    assert not (tmp_path / "third").exists()


def test_imitate2_refuses_a_ray_period_that_is_not_a_length(tmp_path, capsys):
    from scoutflow import imitate2

    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix)
    cfg = write_imitate2_config(tmp_path, prefix, "-1.0")
    rc = imitate2.main([cfg, "--out-dir", str(tmp_path / "out")])
    assert rc == 2
    assert "ray_period_m" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def memory_dataset(tmp_path) -> str:
    """A tiny target-label data set with its episode boundaries; returns its prefix."""
    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix, target=True)
    return prefix


def write_memory_config(tmp_path, prefix: str, memory: str = "8", sees: str = "all") -> str:
    """A tiny recurrent ``scoutflow.imitate2`` config (``[policy] memory``, ``memory_sees``)."""
    path = tmp_path / "memory.toml"
    path.write_text(
        f'''name = "tiny-memory"
kind = "search"
seed = 0
room_kinds = ["empty"]
smoke = true

[dataset]
prefix = "{prefix}"

[env]
model = "iris"
view_radius = 0.5

[policy]
memory = {memory}
memory_sees = "{sees}"
encoder = 8
hidden = [8]
ray_period_m = 1.0

[train]
epochs = 1
chunk = 50
batch_episodes = 2
step_gain = 0.6
''',
        encoding="utf-8",
    )
    return str(path)


def test_imitate2_memory_makes_a_recurrent_graph_whose_state_matters(tmp_path, validator):
    from scoutflow import imitate2

    prefix = memory_dataset(tmp_path)
    out = tmp_path / "out"
    rc = imitate2.main([write_memory_config(tmp_path, prefix), "--out-dir", str(out)])
    assert rc == 0
    doc = check_policy_pair(out, "tiny-memory", "search", 47, "action", 3, validator,
                            state_size=8)
    assert doc["state"] == {"input": "state", "output": "state_out", "size": 8}
    assert doc["training"]["hyperparameters"]["memory"] == 8
    import onnxruntime as ort

    sess = ort.InferenceSession(str(out / "tiny-memory.onnx"), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["obs", "state"]
    assert [o.name for o in sess.get_outputs()] == ["action", "state_out"]
    obs = np.full((1, 47), 2.0, np.float32)
    obs[0, 44:] = 0.0  # hovering: the step toward the target is not clipped
    a0, h1 = sess.run(None, {"obs": obs, "state": np.zeros((1, 8), np.float32)})
    a1, h2 = sess.run(None, {"obs": obs, "state": h1})
    # The state carries something, and the next action reads it.
    assert np.max(np.abs(h1)) > 0.0 and np.max(np.abs(h2 - h1)) > 0.0
    assert np.max(np.abs(a1 - a0)) > 0.0


def test_imitate2_memory_needs_the_episode_boundaries(tmp_path, capsys):
    from scoutflow import imitate2

    prefix = memory_dataset(tmp_path)
    with open(prefix + ".json", encoding="utf-8") as f:
        header = json.load(f)
    del header["episode_rows"]
    with open(prefix + ".json", "w", encoding="utf-8") as f:
        json.dump(header, f)
    rc = imitate2.main([write_memory_config(tmp_path, prefix), "--out-dir", str(tmp_path / "out")])
    assert rc == 2
    assert "episode_rows" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_imitate2_memory_refuses_a_size_that_is_not_positive(tmp_path, capsys):
    from scoutflow import imitate2

    prefix = memory_dataset(tmp_path)
    rc = imitate2.main([write_memory_config(tmp_path, prefix, "0"), "--out-dir",
                        str(tmp_path / "out")])
    assert rc == 2
    assert "[policy] memory = 0" in capsys.readouterr().err


def test_imitate2_memory_starts_from_an_earlier_policy_file(tmp_path, capsys):
    # A DAgger round fine-tunes the last round's policy: --init NAME.onnx.
    from scoutflow import imitate2

    prefix = memory_dataset(tmp_path)
    first, second = tmp_path / "first", tmp_path / "second"
    cfg = write_memory_config(tmp_path, prefix)
    assert imitate2.main([cfg, "--out-dir", str(first)]) == 0
    assert imitate2.main([cfg, "--out-dir", str(second), "--init",
                          str(first / "tiny-memory.onnx")]) == 0
    with open(second / "tiny-memory.json", encoding="utf-8") as f:
        doc = json.load(f)
    assert doc["training"]["hyperparameters"]["init"] == str(first / "tiny-memory.onnx")
    # The starting weights are the first run's: a second run from them fits the data better.
    with open(first / "tiny-memory.json", encoding="utf-8") as f:
        before = json.load(f)["training"]["final_train_mse"]
    assert doc["training"]["final_train_mse"] < before
    # A net of another size is refused by name, and nothing is written.
    bigger = write_memory_config(tmp_path, prefix, "16")
    rc = imitate2.main([bigger, "--out-dir", str(tmp_path / "third"), "--init",
                        str(first / "tiny-memory.onnx")])
    assert rc == 2
    assert "gru.weight_ih_l0` is (24, 8), the config's net has (48, 8)" in capsys.readouterr().err
    assert not (tmp_path / "third").exists()


def test_imitate2_memory_that_sees_rays_and_sectors_ignores_the_velocities(tmp_path, capsys):
    from scoutflow import imitate2

    prefix = memory_dataset(tmp_path)
    out = tmp_path / "out"
    cfg = write_memory_config(tmp_path, prefix, sees="rays-and-sectors")
    assert imitate2.main([cfg, "--out-dir", str(out)]) == 0
    import onnxruntime as ort

    sess = ort.InferenceSession(str(out / "tiny-memory.onnx"), providers=["CPUExecutionProvider"])
    slow = np.full((1, 47), 2.0, np.float32)
    slow[0, 44:] = 0.0
    fast = slow.copy()
    fast[0, 44:] = [0.4, -0.3, 0.2]
    h = np.zeros((1, 8), np.float32)
    a_slow, h_slow = sess.run(None, {"obs": slow, "state": h})
    a_fast, h_fast = sess.run(None, {"obs": fast, "state": h})
    # The memory is the same whatever the measured velocity; the action is not.
    assert np.array_equal(h_slow, h_fast)
    assert np.max(np.abs(a_slow - a_fast)) > 0.0
    moved = slow.copy()
    moved[0, 0] = 0.5  # one hazard ray nearer: the memory reads it
    assert np.max(np.abs(sess.run(None, {"obs": moved, "state": h})[1] - h_slow)) > 0.0
    bad = write_memory_config(tmp_path, prefix, sees="everything")
    assert imitate2.main([bad, "--out-dir", str(tmp_path / "bad")]) == 2
    assert "memory_sees = 'everything'" in capsys.readouterr().err
