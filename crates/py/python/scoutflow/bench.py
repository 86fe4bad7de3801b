"""Env steps per second, native and from Python, beside the peers' published rates (issue 20,
item 4).

    python -m scoutflow.bench [--model iris] [--seconds 5] [--envs 16]

Rows: the search env stepped by Rust alone (``_native.bench_native``: one env, and a ``VecEnv`` on
one and two threads), then from Python: one Gymnasium env made by
``gym.make("scoutflow/Search-v0")`` (its wrappers included, what a user gets), the same env class
without ``gym.make``, and the SB3 ``VecEnv`` of ``make_vec_env`` on one and two threads (the
training path; infos and terminal observations built as SB3 wants them).
Each row steps a fixed, gently turning action and resets finished episodes, for ``--seconds`` of
wall time after a short warm-up. The peers' figures are gym-pybullet-drones' ``HoverAviary`` and
PyFlyt's ``QuadX-Hover``, stepped from Python the same way on this dev machine earlier (issue 20).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import scoutflow
from scoutflow.envs import SearchEnv

PEERS = (("gym-pybullet-drones HoverAviary", 614.0), ("PyFlyt QuadX-Hover", 358.0))
"""Steps per second from Python, measured side by side on the 2-core dev machine (issue 20)."""

ACTION = np.array([0.2, 0.0, 0.12], np.float32)
"""In [-1, 1]; times ACTION_SCALE it is the Rust bench's (0.05, 0, 0.03)."""


def _timed(step, seconds: float, warmup_s: float = 0.5) -> float:
    """Calls ``step()`` (which returns how many env steps it took) for ``seconds``; steps/s."""
    end = time.perf_counter() + warmup_s
    while time.perf_counter() < end:
        step()
    steps, t0 = 0, time.perf_counter()
    end = t0 + seconds
    while True:
        for _ in range(50):
            steps += step()
        now = time.perf_counter()
        if now >= end:
            return steps / (now - t0)


def single(env, seconds: float) -> float:
    env.reset(seed=1)

    def step() -> int:
        _, _, terminated, truncated, _ = env.step(ACTION)
        if terminated or truncated:
            env.reset()
        return 1

    return _timed(step, seconds)


def vec(model: str, n: int, threads: int, seconds: float) -> float:
    venv = scoutflow.make_vec_env("search", n, seed=1, threads=threads, model=model)
    venv.reset()
    actions = np.tile(ACTION, (n, 1))

    def step() -> int:
        venv.step(actions)
        return n

    return _timed(step, seconds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default="iris", choices=["basic", "approximate", "iris"])
    ap.add_argument("--seconds", type=float, default=5.0, help="wall time per row")
    ap.add_argument("--envs", type=int, default=16, help="copies of the VecEnv rows")
    args = ap.parse_args()
    m, n, s = args.model, args.envs, args.seconds
    native = getattr(scoutflow._native, "bench_native", None)
    rows = []
    if native is not None:
        rows += [
            (f"Rust alone: one env ({m})", native(s, model=m)),
            (f"Rust alone: VecEnv of {n}, 1 thread", native(s, n, 1, model=m)),
            (f"Rust alone: VecEnv of {n}, 2 threads", native(s, n, 2, model=m)),
        ]
    rows += [
        (f'Python: gym.make("scoutflow/Search-v0", model="{m}")',
         single(gym.make("scoutflow/Search-v0", model=m), s)),
        (f'Python: scoutflow.SearchEnv(model="{m}")', single(SearchEnv(model=m), s)),
        (f'Python: make_vec_env("search", {n}, model="{m}"), 1 thread', vec(m, n, 1, s)),
        (f'Python: make_vec_env("search", {n}, model="{m}"), 2 threads', vec(m, n, 2, s)),
    ]
    print(f"scoutflow {m} search env, 10 m x 10 m room ({platform.python_version()}, "
          f"{os.cpu_count()} CPUs, {s:g} s a row)\n")
    head = " | ".join(f"x {name.split()[-1]}" for name, _ in PEERS)
    print(f"| env | steps/s | {head} |")
    print("| --- | ---: |" + " ---: |" * len(PEERS))
    for name, rate in rows:
        ratios = " | ".join(f"{rate / peer:.0f}x" for _, peer in PEERS)
        print(f"| {name} | {rate:,.0f} | {ratios} |")
    for name, rate in PEERS:
        ratios = " | ".join("1x" if n2 == name else f"{rate / p:.2f}x" for n2, p in PEERS)
        print(f"| {name} (published, this machine) | {rate:,.0f} | {ratios} |")


if __name__ == "__main__":
    main()
