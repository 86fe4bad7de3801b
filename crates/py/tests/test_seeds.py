"""The tuning tools refuse the evaluation block (SPEC.md "Seeds and held-out sets")."""
import pytest

from scoutflow.seeds import EVALUATION, check_tuning_seeds


def test_tuning_seeds_pass_and_evaluation_seeds_are_refused_by_name():
    check_tuning_seeds("train", 0, 20)
    check_tuning_seeds("train", 999_980, 20)
    with pytest.raises(ValueError, match="scoutflow train x.*held out"):
        check_tuning_seeds("scoutflow train x", 999_990, 20)
    with pytest.raises(ValueError):
        check_tuning_seeds("imitate", EVALUATION.start)
    with pytest.raises(ValueError):
        check_tuning_seeds("imitate", -1)
