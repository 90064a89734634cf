"""Fuzz: 10,000 mutated BVH texts give a BVHParseError or a valid Motion, nothing else.

Seeded and deterministic (the same 10,000 texts every run); each case must
take well under a second. The mutations include what found issue 15: long
digit runs ending in a non-number (quadratic in the old number pattern),
huge and tiny values, extreme frame times. ``bench/fuzz.py --bvh N`` runs
more cases with another seed.
"""

from __future__ import annotations

import random
import re
import time
import warnings

import numpy as np

from motioncore import BVHParseError, Motion, parse_bvh
from motioncore.motion import FRAME_TIME_RANGE, VALUE_LIMIT

N_CASES = 10_000
SEED = 20260412


def run_cases(bases: list[str], n_cases: int, seed: int) -> tuple[dict[str, int], float]:
    """``n_cases`` mutations of ``bases`` through parse_bvh: (outcomes, slowest s);
    raises AssertionError on anything but a BVHParseError or a valid Motion."""
    rng = random.Random(seed)
    outcomes = {"motion": 0, "error": 0}
    slowest = 0.0
    for case in range(n_cases):
        text = _mutate(rng, rng.choice(bases))
        start = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a Frames: mismatch warns; fine
                m = parse_bvh(text)
        except BVHParseError as exc:
            outcomes["error"] += 1
            assert exc.line is None or exc.line >= 1, (case, text[:2000])
            assert len(str(exc)) < 400, (case, str(exc)[:500])  # errors quote a bounded part
        except Exception as exc:  # noqa: BLE001 - the point of the test
            raise AssertionError(f"case {case}: {type(exc).__name__}: {exc}\n--- text ---\n{text[:2000]}") from exc
        else:
            outcomes["motion"] += 1
            assert isinstance(m, Motion)
            assert m.data.shape == (len(m.channels), m.n_frames) and m.n_frames >= 1
            # inside the range of a motion (motioncore.motion): |value| ≤ 1e9, frame time 1e-6..3600 s
            assert np.isfinite(m.data).all() and np.abs(m.data).max() <= VALUE_LIMIT
            assert FRAME_TIME_RANGE[0] <= m.frame_time <= FRAME_TIME_RANGE[1]
        slowest = max(slowest, time.perf_counter() - start)
    return outcomes, slowest
WORDS = ["abc", "nan", "inf", "-", "{", "}", "JOINT", "ROOT", "End", "Site", "MOTION", "Frames:", "OFFSET",
         "CHANNELS", "Xrotation", "1e999", "999999999999999999999", "0x1F", "1_0", "\x00", "١", "", "Frame", "Time:"]
# issue 15: long digit runs ending in a letter, huge and tiny values
HOSTILE = ["9" * 20000 + "x", "1." + "9" * 8000 + "e", "+-" * 3000, "1e308", "-1e308", "1e200", "2e9", "1e-300",
           "4.9e-324", "1" * 400, "0." + "0" * 5000 + "1"]
WORDS += HOSTILE
HUGE = ["999999999999", "99999999999999999999999999", "9" * 5000, "-1", "0", "7", "1e9"]
FRAME_TIMES = ["1e-300", "1e300", "0", "-0.01", "1e-7", "3601", "3600", "1e-6", "9" * 20000 + "x",
               "0." + "0" * 5000 + "1", "nan", "inf"]


def _bases(fixtures_dir) -> list[str]:
    names = ["mixed_orders_rotations_first.bvh", "channel_counts_leaf_without_end_site.bvh",
             "two_roots_end_site_case.bvh", "crlf_bom.bvh", "cr_only.bvh",
             "layout_split_frames_scientific.bvh", "punctuated_joint_names.bvh", "frames_count_mismatch.bvh"]
    return [(fixtures_dir / n).read_bytes().decode("utf-8") for n in names]


def _mutate(rng: random.Random, text: str, *, single: bool = False) -> str:
    tokens = list(re.finditer(r"\S+", text))
    kind = rng.randrange(7 if single else 8)
    if kind == 0:  # truncation
        return text[: rng.randrange(len(text) + 1)]
    if kind == 1 and tokens:  # delete a token
        t = rng.choice(tokens)
        return text[: t.start()] + text[t.end():]
    if kind == 2 and tokens:  # a number (or anything) swapped for a word
        t = rng.choice(tokens)
        return text[: t.start()] + rng.choice(WORDS) + text[t.end():]
    if kind == 3:  # huge or absurd counts, extreme frame times
        for key in ("Frames:", "CHANNELS"):
            if rng.random() < 0.5 and key in text:
                text = re.sub(rf"({key}\s+)\S+", lambda m: m.group(1) + rng.choice(HUGE), text, count=1)
        if rng.random() < 0.5 and "Time:" in text:
            text = re.sub(r"(Time:\s*)\S+", lambda m: m.group(1) + rng.choice(FRAME_TIMES), text, count=1)
        return text
    if kind == 4 and tokens:  # duplicate a token
        t = rng.choice(tokens)
        return text[: t.end()] + " " + t.group() + text[t.end():]
    if kind == 5:  # random characters flipped
        chars = list(text)
        for _ in range(rng.randint(1, 4)):
            if chars:
                chars[rng.randrange(len(chars))] = chr(rng.choice([0, 9, 10, 13, 32, 45, 46, 123, 125, 0xFEFF, rng.randrange(33, 127)]))
        return "".join(chars)
    if kind == 6:  # a line deleted or repeated
        lines = text.splitlines(keepends=True)
        if lines:
            i = rng.randrange(len(lines))
            return "".join(lines[:i] + lines[i + 1:] if rng.random() < 0.5 else lines[: i + 1] + lines[i:])
        return text
    if single or kind != 7:  # a mutation that found nothing to act on
        return text
    # several mutations at once
    for _ in range(rng.randint(2, 5)):
        text = _mutate(rng, text, single=True)
    return text


def test_ten_thousand_mutations(fixtures_dir):
    outcomes, slowest = run_cases(_bases(fixtures_dir), N_CASES, SEED)
    assert slowest < 1.0, slowest
    # both outcomes occur, so the mutations are neither all harmless nor all fatal
    assert outcomes["motion"] > 500 and outcomes["error"] > 5000, outcomes
