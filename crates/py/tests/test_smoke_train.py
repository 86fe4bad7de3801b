"""Smoke training of every kind of policy: search, transit, global (``scoutflow.train``) and DART /
DAgger imitation (``scoutflow.imitate``), each tiny, each checked for a usable file pair.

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
    assert [d["prefix"] for d in doc["training"]["dataset"]] == [prefix]
    assert doc["training"]["dataset"][0]["rows"] == n
    assert doc["training"]["command"] == (
        f"python -m scoutflow.imitate {path} --dataset {prefix} --out-dir {out}")
    assert doc["room_kinds"] == ["empty"]
    assert os.path.isfile(out / "training" / "smoke-dart-loss.csv")


def test_dart_missing_dataset_is_a_clear_error(tmp_path, capsys):
    prefix = str(tmp_path / "nothing-here")
    rc = imitate.main(
        [os.path.join(CONFIGS, "smoke-dart.toml"), "--dataset", prefix, "--out-dir", str(tmp_path)]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {prefix}.bin: no data set")
    assert "Traceback" not in err
    assert not os.listdir(tmp_path)


def test_dart_dropped_flags_are_refused(tmp_path, capsys):
    # `scoutflow train` collects and evaluates in Rust: --collect and --eval-episodes are gone.
    # (A config of its own, without a `collect` command: nothing could be built or run here.)
    cfg = write_plain_config(tmp_path, dataset=f'prefix = "{tmp_path / "none"}"')
    for flag in (["--collect"], ["--eval-episodes", "3"]):
        with pytest.raises(SystemExit) as e:
            imitate.main([cfg, "--out-dir", str(tmp_path / "out"), *flag])
        assert e.value.code == 2
        assert "unrecognized arguments" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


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


def write_imitate_config(tmp_path, prefix: str, period: str) -> str:
    """A tiny ``scoutflow.imitate`` config with ``[policy] ray_period_m = period``."""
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


def test_imitate_ray_period_features_live_in_the_graph(tmp_path):
    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix)
    out = tmp_path / "out"
    weights = tmp_path / "w.json"
    cfg = write_imitate_config(tmp_path, prefix, "[1.0, 2.0]")
    rc = imitate.main([cfg, "--out-dir", str(out), "--weights", str(weights)])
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


def test_imitate_mlp_starts_from_an_earlier_policy_file(tmp_path, capsys):
    # A DAgger round of a memoryless policy (search-iris-cover) fine-tunes the last round's
    # policy file: its weights and its normalisation.
    import onnx
    from onnx import numpy_helper

    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix)
    first, second = tmp_path / "first", tmp_path / "second"
    cfg = write_imitate_config(tmp_path, prefix, "[1.0, 2.0]")
    assert imitate.main([cfg, "--out-dir", str(first)]) == 0
    assert imitate.main([cfg, "--out-dir", str(second), "--init",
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
    rc = imitate.main([write_imitate_config(other, prefix, "1.0"), "--out-dir",
                       str(tmp_path / "third"), "--init", str(first / "tiny-lanes.onnx")])
    assert rc == 2
    assert "`net.0.weight` is (8, 191), the config's net has (8, 119)" in capsys.readouterr().err
    assert not (tmp_path / "third").exists()


def test_imitate_refuses_a_ray_period_that_is_not_a_length(tmp_path, capsys):
    prefix = str(tmp_path / "data" / "dart")
    os.makedirs(os.path.dirname(prefix))
    write_dart_dataset(prefix)
    cfg = write_imitate_config(tmp_path, prefix, "-1.0")
    rc = imitate.main([cfg, "--out-dir", str(tmp_path / "out")])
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
    """A tiny recurrent ``scoutflow.imitate`` config (``[policy] memory``, ``memory_sees``)."""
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


def test_imitate_memory_makes_a_recurrent_graph_whose_state_matters(tmp_path, validator):
    prefix = memory_dataset(tmp_path)
    out = tmp_path / "out"
    rc = imitate.main([write_memory_config(tmp_path, prefix), "--out-dir", str(out)])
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


def test_imitate_memory_needs_the_episode_boundaries(tmp_path, capsys):
    prefix = memory_dataset(tmp_path)
    with open(prefix + ".json", encoding="utf-8") as f:
        header = json.load(f)
    del header["episode_rows"]
    with open(prefix + ".json", "w", encoding="utf-8") as f:
        json.dump(header, f)
    rc = imitate.main([write_memory_config(tmp_path, prefix), "--out-dir", str(tmp_path / "out")])
    assert rc == 2
    assert "episode_rows" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_imitate_memory_refuses_a_size_that_is_not_positive(tmp_path, capsys):
    prefix = memory_dataset(tmp_path)
    rc = imitate.main([write_memory_config(tmp_path, prefix, "0"), "--out-dir",
                       str(tmp_path / "out")])
    assert rc == 2
    assert "[policy] memory = 0" in capsys.readouterr().err


def test_imitate_memory_starts_from_an_earlier_policy_file(tmp_path, capsys):
    # A DAgger round fine-tunes the last round's policy: --init NAME.onnx.
    prefix = memory_dataset(tmp_path)
    first, second = tmp_path / "first", tmp_path / "second"
    cfg = write_memory_config(tmp_path, prefix)
    assert imitate.main([cfg, "--out-dir", str(first)]) == 0
    assert imitate.main([cfg, "--out-dir", str(second), "--init",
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
    rc = imitate.main([bigger, "--out-dir", str(tmp_path / "third"), "--init",
                       str(first / "tiny-memory.onnx")])
    assert rc == 2
    assert "gru.weight_ih_l0` is (24, 8), the config's net has (48, 8)" in capsys.readouterr().err
    assert not (tmp_path / "third").exists()


def test_imitate_memory_that_sees_rays_and_sectors_ignores_the_velocities(tmp_path, capsys):
    prefix = memory_dataset(tmp_path)
    out = tmp_path / "out"
    cfg = write_memory_config(tmp_path, prefix, sees="rays-and-sectors")
    assert imitate.main([cfg, "--out-dir", str(out)]) == 0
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
    assert imitate.main([bad, "--out-dir", str(tmp_path / "bad")]) == 2
    assert "memory_sees = 'everything'" in capsys.readouterr().err


def write_plain_config(tmp_path, *, dataset: str = "", train: str = "", batch: int = 256) -> str:
    """A tiny plain search config (action labels, one 8-wide layer, 2 epochs); ``dataset``: the
    body of its ``[dataset]`` table (none when empty); ``train``: more ``[train]`` lines."""
    path = tmp_path / "plain.toml"
    table = f"[dataset]\n{dataset}\n\n" if dataset else ""
    path.write_text(
        f'''name = "tiny-plain"
kind = "search"
seed = 0
room_kinds = ["empty"]

{table}[env]
model = "iris"

[policy]
hidden = [8]

[train]
epochs = 2
batch_size = {batch}
{train}
''',
        encoding="utf-8",
    )
    return str(path)


def onnx_bytes(path) -> bytes:
    with open(path, "rb") as f:
        return f.read()


def test_imitate_datasets_in_order_and_the_summary(tmp_path, validator):
    # --dataset, repeated, is the config's [dataset] prefix + extra (the table may then be
    # absent); --summary gives the loss per epoch for `scoutflow train`'s learning curve.
    a, b = str(tmp_path / "a"), str(tmp_path / "b")
    rows_a = write_dart_dataset(a, episodes=2, steps=300, seed=0)
    rows_b = write_dart_dataset(b, episodes=1, steps=300, seed=5)
    by_config = write_plain_config(tmp_path, dataset=f'prefix = "{a}"\nextra = ["{b}"]')
    assert imitate.main([by_config, "--out-dir", str(tmp_path / "cfg")]) == 0
    (tmp_path / "flags").mkdir()
    by_flags = write_plain_config(tmp_path / "flags")
    summary = tmp_path / "rounds" / "r0.json"
    rc = imitate.main([by_flags, "--dataset", a, "--dataset", b, "--out-dir",
                       str(tmp_path / "out"), "--algorithm", "dagger", "--command",
                       "scoutflow train plain.toml --rounds 1", "--summary", str(summary)])
    assert rc == 0
    assert onnx_bytes(tmp_path / "cfg" / "tiny-plain.onnx") == onnx_bytes(
        tmp_path / "out" / "tiny-plain.onnx")
    with open(tmp_path / "out" / "tiny-plain.json", encoding="utf-8") as f:
        doc = json.load(f)
    errors = [e.message for e in validator.iter_errors(doc)]
    assert not errors, errors
    training = doc["training"]
    assert [d["prefix"] for d in training["dataset"]] == [a, b]
    assert [d["rows"] for d in training["dataset"]] == [rows_a, rows_b]
    assert training["algorithm"] == "dagger"
    assert training["command"] == "scoutflow train plain.toml --rounds 1"
    with open(summary, encoding="utf-8") as f:
        s = json.load(f)
    assert s["name"] == "tiny-plain"
    assert s["onnx"] == str(tmp_path / "out" / "tiny-plain.onnx")
    assert s["sidecar"] == str(tmp_path / "out" / "tiny-plain.json")
    assert s["rows"] == rows_a + rows_b
    assert s["epochs"] == 2 and [r["epoch"] for r in s["loss"]] == [1, 2]
    assert s["final_train_mse"] == s["loss"][-1]["train_mse"] > 0.0
    assert s["final_val_mse"] == s["loss"][-1]["val_mse"] > 0.0
    assert round(s["final_train_mse"], 6) == training["final_train_mse"]
    assert s["wall_time_s"] >= 0.0
    # The loss curve's CSV holds the same figures.
    with open(tmp_path / "out" / "training" / "tiny-plain-loss.csv", encoding="utf-8") as f:
        csv = f.read().splitlines()
    assert csv[0] == "epoch,train_mse,val_mse" and len(csv) == 3
    assert float(csv[2].split(",")[1]) == pytest.approx(s["final_train_mse"], rel=1e-5)


def test_imitate_summary_says_null_without_held_out_rows(tmp_path):
    prefix = str(tmp_path / "d")
    write_dart_dataset(prefix, episodes=1, steps=60)
    cfg = write_plain_config(tmp_path, train="val_fraction = 0.0")
    summary = tmp_path / "s.json"
    rc = imitate.main([cfg, "--dataset", prefix, "--out-dir", str(tmp_path / "out"),
                       "--summary", str(summary)])
    assert rc == 0
    with open(summary, encoding="utf-8") as f:
        text = f.read()
    assert "NaN" not in text
    s = json.loads(text)
    assert s["final_val_mse"] is None and all(r["val_mse"] is None for r in s["loss"])


def test_imitate_overrides_epochs_and_learning_rate(tmp_path):
    prefix = str(tmp_path / "d")
    write_dart_dataset(prefix, episodes=1, steps=300)
    out = {}
    for label, extra in (("config", []), ("same", ["--learning-rate", "0.002"]),
                         ("other", ["--learning-rate", "0.01", "--epochs", "3"])):
        cfg = write_plain_config(tmp_path, train="learning_rate = 0.002")
        assert imitate.main([cfg, "--dataset", prefix, "--out-dir", str(tmp_path / label),
                             *extra]) == 0
        with open(tmp_path / label / "tiny-plain.json", encoding="utf-8") as f:
            out[label] = (json.load(f)["training"]["hyperparameters"],
                          onnx_bytes(tmp_path / label / "tiny-plain.onnx"))
    assert out["config"][1] == out["same"][1]
    assert out["other"][1] != out["config"][1]
    assert out["other"][0]["learning_rate"] == 0.01 and out["other"][0]["epochs"] == 3
    assert out["config"][0]["learning_rate"] == 0.002 and out["config"][0]["epochs"] == 2


def test_imitate_reduction_keeps_both_trainers(tmp_path, capsys):
    # `reduction = "elements"` (the first trainer's plain mean, policies/search-iris-dart) and the
    # default "weighted-rows" are the same loss rounded differently: on a last batch of 25 rows
    # (1 / 75 and (1 / 25) / 3 differ in float32) their nets differ. Both are recorded.
    prefix = str(tmp_path / "d")
    n = write_dart_dataset(prefix, episodes=2, steps=300)
    train_rows = n - int(n * 0.05)
    got = {}
    for red in ("", 'reduction = "weighted-rows"', 'reduction = "elements"'):
        d = tmp_path / (red.split('"')[1] if red else "default")
        d.mkdir()
        cfg = write_plain_config(d, train=red, batch=train_rows - 25)
        assert imitate.main([cfg, "--dataset", prefix, "--out-dir", str(d / "out")]) == 0
        with open(d / "out" / "tiny-plain.json", encoding="utf-8") as f:
            doc = json.load(f)
        assert doc["training"]["hyperparameters"]["batch_size"] == train_rows - 25
        got[d.name] = (doc["training"]["hyperparameters"]["reduction"],
                       onnx_bytes(d / "out" / "tiny-plain.onnx"))
    assert got["default"] == got["weighted-rows"]
    assert got["default"][0] == "weighted-rows" and got["elements"][0] == "elements"
    assert got["elements"][1] != got["default"][1]
    # The plain mean has no row weights: a hazard weight with it is refused.
    bad = write_plain_config(tmp_path, train='reduction = "elements"\nhazard_weight = 2.0')
    assert imitate.main([bad, "--dataset", prefix, "--out-dir", str(tmp_path / "bad")]) == 2
    assert "hazard_weight" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(
    "dataset,train,message",
    [
        ("", "", "no data set: missing key `prefix` in [dataset]"),
        ('prefix = 3', "", "[dataset] prefix must be a string"),
        ('prefix = "x"\nextra = "y"', "", "[dataset] extra must be a list"),
        ('prefix = "x"', "learning_rate = -1.0", "[train] learning_rate = -1.0"),
        ('prefix = "x"', 'hazard_weight = "much"', "[train] hazard_weight = 'much'"),
        ('prefix = "x"', "torch_threads = 0", "[train] torch_threads = 0"),
        ('prefix = "x"', 'reduction = "sum"', "[train] reduction = 'sum'"),
        ('prefix = "x"', "val_fraction = 1.0", "[train] val_fraction = 1.0"),
    ],
)
def test_imitate_bad_config_is_a_clear_error(tmp_path, capsys, dataset, train, message):
    cfg = write_plain_config(tmp_path, dataset=dataset, train=train)
    assert imitate.main([cfg, "--out-dir", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {cfg}: ") and message in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_imitate_bad_data_sets_are_clear_errors(tmp_path, capsys):
    search, transit = str(tmp_path / "s"), str(tmp_path / "t")
    write_dart_dataset(search, episodes=1, steps=50)
    write_dart_dataset(transit, episodes=1, steps=50, target=True)
    cfg = write_plain_config(tmp_path)
    # Label formats mixed.
    assert imitate.main([cfg, "--dataset", search, "--dataset", transit, "--out-dir",
                         str(tmp_path / "out")]) == 2
    assert "different label formats" in capsys.readouterr().err
    # Rows of the wrong width for the kind.
    with open(search + ".json", encoding="utf-8") as f:
        header = json.load(f)
    with open(search + ".json", "w", encoding="utf-8") as f:
        json.dump({**header, "obs_len": 48}, f)
    assert imitate.main([cfg, "--dataset", search, "--out-dir", str(tmp_path / "out")]) == 2
    assert f"{search}.json: rows of 48 + 3 values, expected 47 + 3" in capsys.readouterr().err
    # A truncated .bin.
    with open(search + ".json", "w", encoding="utf-8") as f:
        json.dump({**header, "rows": header["rows"] + 1}, f)
    assert imitate.main([cfg, "--dataset", search, "--out-dir", str(tmp_path / "out")]) == 2
    assert f"{search}.bin has" in capsys.readouterr().err
    # A missing --evaluation file is found before any training.
    with open(search + ".json", "w", encoding="utf-8") as f:
        json.dump(header, f)
    assert imitate.main([cfg, "--dataset", search, "--out-dir", str(tmp_path / "out"),
                         "--evaluation", str(tmp_path / "nope.json")]) == 2
    assert "nope.json: cannot read the evaluation" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_imitate_attach_and_weights_subcommands(tmp_path, capsys):
    prefix = str(tmp_path / "d")
    write_dart_dataset(prefix, episodes=1, steps=300)
    cfg = write_plain_config(tmp_path)
    out = tmp_path / "out"
    evaluation = tmp_path / "eval.json"
    evaluation.write_text('{"case1": {"mean_area_pct": 71.5}}', encoding="utf-8")
    trained_w = tmp_path / "w-trained.json"
    assert imitate.main([cfg, "--dataset", prefix, "--out-dir", str(out), "--evaluation",
                         str(evaluation), "--weights", str(trained_w)]) == 0
    sidecar_path = out / "tiny-plain.json"
    with open(sidecar_path, encoding="utf-8") as f:
        assert json.load(f)["training"]["closed_loop_check"] == {"case1": {"mean_area_pct": 71.5}}
    evaluation.write_text('{"case1": {"mean_area_pct": 80.0}}', encoding="utf-8")
    assert imitate.main(["attach", str(sidecar_path), str(evaluation)]) == 0
    with open(sidecar_path, encoding="utf-8") as f:
        assert json.load(f)["training"]["closed_loop_check"] == {"case1": {"mean_area_pct": 80.0}}
    assert imitate.main(["attach", str(sidecar_path), str(tmp_path / "none.json")]) == 2
    assert "none.json" in capsys.readouterr().err
    # weights: the same MLP read back from the graph as written beside the training.
    from_graph = tmp_path / "w-graph.json"
    assert imitate.main(["weights", str(out / "tiny-plain.onnx"), str(from_graph)]) == 0
    with open(trained_w, encoding="utf-8") as f:
        a = json.load(f)
    with open(from_graph, encoding="utf-8") as f:
        b = json.load(f)
    assert b["target"] is False and len(b["layers"]) == len(a["layers"]) == 2
    for (wa, ba), (wb, bb) in zip(a["layers"], b["layers"]):
        np.testing.assert_allclose(wa, wb, rtol=0, atol=0)
        np.testing.assert_allclose(ba, bb, rtol=0, atol=0)
    np.testing.assert_allclose(a["mean"], b["mean"], rtol=0, atol=0)
    assert imitate.main(["weights", str(evaluation), str(tmp_path / "x.json")]) == 2
    assert "error: " in capsys.readouterr().err
    assert imitate.main(["weights", str(out / "tiny-plain.onnx")]) == 2
    assert "usage:" in capsys.readouterr().err
