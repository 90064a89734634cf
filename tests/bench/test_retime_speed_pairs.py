"""bench/retime_speed.py's A/B against another tree: paired rounds in a seeded
random order, the median of their ratios, and a control of this tree against itself."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tests.bench.bench_module import load_bench


def _load():
    return load_bench("retime_speed", "retime_speed_pairs")


def test_each_round_times_every_function_once_in_a_seeded_order() -> None:
    bench = _load()
    order: list[str] = []
    fns = {label: (lambda label=label: order.append(label)) for label in ("ours", "baseline")}
    times = bench.paired_rounds(fns, 40, np.random.default_rng(3))
    assert {label: len(v) for label, v in times.items()} == {"ours": 40, "baseline": 40}
    rounds = [tuple(order[i : i + 2]) for i in range(0, len(order), 2)]
    assert all(sorted(r) == ["baseline", "ours"] for r in rounds)
    firsts = [r[0] for r in rounds]
    assert 5 <= firsts.count("ours") <= 35  # both orders occur: no side always runs second
    again: list[str] = []
    fns = {label: (lambda label=label: again.append(label)) for label in ("ours", "baseline")}
    bench.paired_rounds(fns, 40, np.random.default_rng(3))
    assert again == order


def test_the_change_is_the_median_of_the_paired_ratios() -> None:
    bench = _load()
    change, low, high = bench.paired_change([0.9, 1.0, 1.1, 1.2, 5.0])
    assert change == pytest.approx(0.1)
    assert low == pytest.approx(0.0) and high == pytest.approx(0.2)


def test_control_times_this_tree_against_itself(capsys: pytest.CaptureFixture[str]) -> None:
    bench = _load()
    assert bench.main(["--control", "--frames", "400", "--repeat", "1", "--pairs", "3",
                       "--no-wsola", "--no-warm"]) == 0
    text = capsys.readouterr().out
    assert "control: this tree again" in text
    assert re.search(r"median of 3 paired rounds", text)
    assert "outputs bit-identical" in text


def test_control_and_code_are_exclusive() -> None:
    bench = _load()
    with pytest.raises(SystemExit):
        bench.main(["--control", "--code", ".", "--no-wsola", "--no-warm"])
