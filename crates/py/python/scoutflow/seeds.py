"""The seed blocks of SPEC.md ("Seeds and held-out sets"), as the Rust side has them
(``scoutflow_runner::seeds``).

Seeds below 1,000,000 are the tuning block: training, data collection, DAgger rounds, gain
sweeps and every choice between candidates use only these. Seeds 1,000,000 to 1,999,999 are the
evaluation block, held out for ``scoutflow eval``; no tuning tool takes them (nor seeds from
2,000,000 up, so that a slip in seed arithmetic cannot walk into the block unseen).
"""

TUNING_END = 1_000_000
EVALUATION = range(1_000_000, 2_000_000)


def check_tuning_seeds(tool: str, first: int, count: int = 1) -> None:
    """Raises ``ValueError``, naming ``tool``, unless seeds ``first .. first + count - 1`` all
    lie in the tuning block."""
    last = first + max(count, 1) - 1
    if first < 0 or last >= TUNING_END:
        raise ValueError(
            f"{tool}: seeds {first}..={last} reach outside the tuning block (seeds below "
            f"1,000,000; SPEC.md \"Seeds and held-out sets\"): seeds 1,000,000 to 1,999,999 are "
            f"held out for `scoutflow eval`, and no tuning tool takes them"
        )
