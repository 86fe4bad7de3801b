"""Where the tests that run the command line find the ``scoutflow`` binary."""

from __future__ import annotations

import os

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))


def scoutflow_binary() -> str | None:
    """``SCOUTFLOW_BIN``, else ``$CARGO_TARGET_DIR/debug/scoutflow``, else
    ``target/debug/scoutflow`` of the repository: the first that is executable, or None."""
    target = os.environ.get("CARGO_TARGET_DIR")
    for path in [
        os.environ.get("SCOUTFLOW_BIN"),
        os.path.join(target, "debug", "scoutflow") if target else None,
        os.path.join(ROOT, "target", "debug", "scoutflow"),
    ]:
        if path and os.access(path, os.X_OK):
            return path
    return None
