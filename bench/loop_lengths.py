"""`auto`'s loops at the lengths a game asks for, not only ×0.5 / ×2 / ×3.3 (issue 12).

    .venv/bin/python bench/loop_lengths.py [--code DIR] [--clips NAME ...] [--lengths N]

For each locomotion clip below, ``--lengths`` (12) loop lengths spread
geometrically from 0.25× to 4× of the clip, plus the lengths a walkthrough
found failing (the circle walk's 3.1 / 7.5 / 11.2 s, NewCaptures10's 7.41 s),
retimed in process with ``method="auto"`` and ``loop=True`` (``duration_s``,
at the input's rate), posed by forward kinematics and scored by
``motioncore.pose_quality`` as the pose bench scores a loop cell
(``bench/retime_quality_pose.py``: against the whole clip, the judged
reading; inputs trimmed of the same data defects).

Per cell: the loop's cycles K (``report.loop_cycles``), the source cycles it
repeats (from ``report.notes``), the frames it plays
(``report.loop_source_frames``), novelty median / p99, foot slide, root
speed, turn, jump / acceleration p90 (÷ pace, ÷ pace²), overshoot p90, the
loop step ratio (seam), the loop pace, the cold and warm (with the clip's
``prepare_retime`` plan) CPU time, and the bars it fails. The bars are the
issue's loop bars (novelty median ≤ 0.5, p99 ≤ 1.5; slide ≤ 2; jump ≤ 1.3,
accel ≤ 2; overshoot ≤ 0.02; seam ≤ 1.1; loop pace 0.8–1.25 where the loop
is at least as long as the clip) and one of this bench's own, not the issue's
(its speed bar is for open cells), in brackets: the cycle pace (``pace``: the
loop's period over the period of the cycles it repeats) within 0.8–1.25 at any
length, and the root's travel per cycle (``travel``: speed × pace) within 10%
of the clip's. A loop keeps the travel per cycle, so a 3.1-s loop of the
circle walk that must play its 2 strides 24% slower reads speed 0.78 (the
walkthrough's) and travel 0.97. A NaN figure (a foot slide with no stance
in the input, a cycle pace with no cycle) passes and fails nothing: the cell
is "unscored" on that bar. A loop motioncore refuses (``ParameterError``: the
service's 422) is "refused"; any other exception is a fault and raises. The
closing lines count failing, unscored and refused cells per tree.

``--code DIR``: every cell is also run by ``DIR/motioncore`` (e.g. ``git archive
main | tar -x -C /tmp/base``), printed on the row above ours, scored by this
tree's ``pose_quality``; the counts of failing cells per tree close the run.

Skips (exit 0, says so) when ``../shared/corpus`` is absent.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
import warnings
from pathlib import Path
from types import ModuleType

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from motioncore import Motion, read_bvh  # noqa: E402
from motioncore.pose_quality import PoseClip, pose_clip, pose_figures  # noqa: E402
from retime_quality_pose import _trimmed, cell_summary, leading_frames_dropped  # noqa: E402

# (clip, the lengths (s) a walkthrough found failing, scored beside the spread).
CLIPS = [("cmu_12_01_walk", ()),
         ("mixamo_walk_in_circle_60fps", (3.1, 7.5, 11.2)),
         ("pfnn_NewCaptures10_000_walk", (7.41,)),
         ("pfnn_LocomotionFlat04_000_jog", ()),
         ("pfnn_LocomotionFlat09_000_jog_run_walk", ()),
         ("xia_old_13_000_run", ()),
         ("xia_neutral_01_000_walk", ())]

# (figure, test of a failing value, its words): the issue's loop bars, then ours.
BARS = [("nov_med", lambda v: v > 0.5, "nov med ≤ 0.5"), ("nov_p99", lambda v: v > 1.5, "nov p99 ≤ 1.5"),
        ("slide", lambda v: v > 2.0, "slide ≤ 2"), ("jump_p90", lambda v: v > 1.3, "jump ≤ 1.3"),
        ("accel_p90", lambda v: v > 2.0, "accel ≤ 2"), ("over_p90", lambda v: v > 0.02, "over ≤ 0.02"),
        ("seam", lambda v: v > 1.1, "seam ≤ 1.1")]
SPEED_BAND = (0.9, 1.1)
PACE_BAND = (0.8, 1.25)
COLUMNS = (("nov_med", "novmed"), ("nov_p99", "novp99"), ("slide", "slide"), ("speed", "speed"),
           ("turn", "turn"), ("jump_p90", "jump90"), ("accel_p90", "acc90"), ("over_p90", "over90"),
           ("seam", "seam"), ("loop_pace", "lpace"), ("pace", "pace"), ("travel", "travel"))


def lengths_s(motion: Motion, n: int, extra: tuple[float, ...]) -> list[float]:
    """``n`` loop lengths (s) from 0.25× to 4× of the clip, geometric, rounded to
    10 ms, and ``extra``, sorted."""
    spread = np.geomspace(0.25, 4.0, n) * motion.n_frames / motion.fps
    return sorted({round(float(s), 2) for s in spread} | set(extra))


def cycle_pace(report) -> float:
    """How much slower than captured the loop plays its cycles: its period
    (``n_out / K``) over the period of the cycles it repeats (the report's
    ``period_frames``: a paced loop's stretch's mean cycle, a phrase loop's phrase)."""
    cycle = report.period_frames
    if not report.loop_period_frames or not cycle:
        return float("nan")
    return float(report.loop_period_frames) / float(cycle)


def failures(summary: dict[str, float], factor: float) -> tuple[list[str], list[str], list[str]]:
    """The bars a loop cell fails: issue 12's loop bars, and this bench's own
    (the cycle pace within 0.8–1.25 at any length; the root's travel per cycle,
    speed × cycle pace, within 10% of the clip's: a loop keeps the travel per
    cycle, so a loop that must play its cycles 24% slower moves 0.8 as fast);
    and the bars it is not scored on: a NaN figure passes no bar and fails
    none, it is named (the bench's own in brackets, as their failures are)."""
    bars = [(summary[key], fails, words, True) for key, fails, words in BARS]
    if factor >= 1.0:  # the loop pace bar reads loops at least the clip's length
        bars.append((summary["loop_pace"], lambda v: not PACE_BAND[0] <= v <= PACE_BAND[1], "lpace 0.8–1.25", True))
    bars += [(summary["pace"], lambda v: not PACE_BAND[0] <= v <= PACE_BAND[1], "pace 0.8–1.25", False),
             (summary["travel"], lambda v: not SPEED_BAND[0] <= v <= SPEED_BAND[1], "travel ±10%", False)]
    issue, ours, unscored = [], [], []
    for value, fails, words, by_issue in bars:
        if not math.isfinite(value):
            unscored.append(words if by_issue else f"({words})")
        elif fails(value):
            (issue if by_issue else ours).append(words)
    return issue, ours, unscored


def stretch_words(report) -> str:
    """The source cycles a loop repeats, as its notes name them, and how many it plays."""
    text = " ".join(report.notes)
    found = re.search(r"repeats source cycles (\d+)–(\d+)", text) or re.search(
        r"one cycle of source cycles (\d+)–(\d+)", text)
    cycles = f"{found.group(1)}–{found.group(2)}" if found else "—"
    return f"K={report.loop_cycles if report.loop_cycles is not None else '—'} c{cycles}"


def try_cell(core: ModuleType, motion, plan, duration: float) -> tuple[tuple | None, str | None]:
    """(:func:`run_cell`'s answer, None), or (None, the refusal's words) where
    ``core`` refuses the loop with its ``ParameterError`` (the service's 422).
    Any other exception is a fault, not a refusal: it raises."""
    try:
        return run_cell(core, motion, plan, duration), None
    except core.ParameterError as exc:
        return None, f"{type(exc).__name__}: {exc}"


def run_cell(core: ModuleType, motion, plan, duration: float) -> tuple[np.ndarray, object, float, float]:
    """(output channels, report, cold ms, warm ms) of one loop by ``core``: the
    process's CPU time (``time.process_time``: a shared machine's load moves wall
    time 3-6× here, CPU time little)."""
    t0 = time.process_time()
    cold = core.retime(motion, duration_s=duration, loop=True, method="auto")
    t1 = time.process_time()
    core.retime(motion, duration_s=duration, loop=True, method="auto", plan=plan)
    t2 = time.process_time()
    return np.asarray(cold.data), cold.report, 1e3 * (t1 - t0), 1e3 * (t2 - t1)


def _f(v: float, width: int = 6) -> str:
    return f"{'—':>{width}s}" if not math.isfinite(v) else f"{v:{width}.3f}"


def clip_motions(name: str, cores: dict[str, ModuleType]) -> tuple[Motion, dict[str, object]]:
    """The trimmed clip (ours) and the same frames as each core's own Motion."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        raw = read_bvh(CORPUS / f"{name}.bvh")
        motion, _ = _trimmed(raw)
        first = leading_frames_dropped(raw, motion)
        own = {}
        for tag, core in cores.items():
            m = core.read_bvh(CORPUS / f"{name}.bvh")
            own[tag] = m.with_data(m.data[:, first : first + motion.n_frames])
    return motion, own


class Outcomes:
    """A tree's cells that did not pass cleanly, as the closing lines count them."""

    def __init__(self) -> None:
        self.failing: list[tuple[str, bool]] = []  # (words, fails an issue bar)
        self.unscored: list[str] = []
        self.refused: list[str] = []

    def add(self, cell: str, issue: list[str], ours: list[str], unscored: list[str]) -> None:
        if issue or ours:
            self.failing.append((f"{cell}: {', '.join(issue + [f'({w})' for w in ours])}", bool(issue)))
        if unscored:
            self.unscored.append(f"{cell}: {', '.join(unscored)}")

    def closing_lines(self, tag: str) -> list[str]:
        """How many cells fail the issue's bars, only the bench's own, are
        unscored on a bar (a NaN figure), or were refused; then each by name."""
        issue = sum(by_issue for _, by_issue in self.failing)
        lines = [f"  {tag}: {issue} cells fail the issue's bars, {len(self.failing) - issue} more only the "
                 f"bench's own; {len(self.unscored)} unscored on a bar (a NaN figure, neither passed nor "
                 f"failed); {len(self.refused)} refused (ParameterError)"]
        lines += [f"    {r}" for r, _ in self.failing]
        lines += [f"    unscored {r}" for r in self.unscored]
        lines += [f"    refused {r}" for r in self.refused]
        return lines


def cores_beside(code: str | None) -> dict[str, ModuleType]:
    """This tree's motioncore as "ours", after ``code``'s as "base" (``--code DIR``)."""
    import motioncore
    cores: dict[str, ModuleType] = {}
    if code:
        from retime_digest import load_core
        cores["base"] = load_core(code)
    cores["ours"] = motioncore
    return cores


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--code", help="another checkout whose motioncore runs each cell too (a baseline)")
    parser.add_argument("--clips", nargs="*", help="clip names (default: the seven below)")
    parser.add_argument("--lengths", type=int, default=12, help="lengths per clip, 0.25×…4× (default 12)")
    args = parser.parse_args()
    if not CORPUS.is_dir():
        print(f"skipped: no corpus at {CORPUS}")
        return
    cores = cores_beside(args.code)
    clips = [c for c in CLIPS if not args.clips or c[0] in args.clips]
    header = (f"  {'tree':4s} {'s':>6s} {'×':>5s} {'loop':14s} {'played':>10s} "
              + " ".join(f"{t:>6s}" for _, t in COLUMNS) + f" {'cold':>5s} {'warm':>5s}  fails")
    outcomes = {tag: Outcomes() for tag in cores}
    cells = 0
    times: dict[str, dict[str, list[float]]] = {tag: {} for tag in cores}
    for name, extra in clips:
        motion, own = clip_motions(name, cores)
        x: PoseClip = pose_clip(motion)
        print(f"\n== {name}: {motion.n_frames} frames at {motion.fps:.4g} fps ({motion.n_frames / motion.fps:.2f} s)")
        print(header)
        plans = {tag: core.prepare_retime(own[tag]) for tag, core in cores.items()}
        for duration in lengths_s(motion, args.lengths, extra):
            cells += 1
            for tag, core in cores.items():
                answer, refusal = try_cell(core, own[tag], plans[tag], duration)
                if answer is None:
                    print(f"  {tag:4s} {duration:6.2f} refused: {refusal}")
                    outcomes[tag].refused.append(f"{name} {duration:g} s: {refusal}")
                    continue
                y, report, cold_ms, warm_ms = answer
                factor = y.shape[1] / motion.n_frames
                summary = cell_summary(pose_figures(x, pose_clip(motion, y), factor, loop=True))
                summary["pace"] = cycle_pace(report)
                summary["travel"] = summary["speed"] * summary["pace"]
                issue, ours, unscored = failures(summary, factor)
                fails = issue + [f"({w})" for w in ours] + ([f"unscored: {', '.join(unscored)}"] if unscored else [])
                outcomes[tag].add(f"{name} {duration:g} s", issue, ours, unscored)
                times[tag].setdefault(name, []).append(warm_ms)
                span = report.loop_source_frames
                played = f"{span[0]}…{span[1]}" if span else "—"
                print(f"  {tag:4s} {duration:6.2f} {factor:5.2f} {stretch_words(report):14s} {played:>10s} "
                      + " ".join(_f(summary[k]) for k, _ in COLUMNS)
                      + f" {cold_ms:5.0f} {warm_ms:5.0f}  {', '.join(fails) or 'ok'}")
    print(f"\n== {cells} loop lengths; issue 12's bars: {'; '.join(w for _, _, w in BARS)}; lpace 0.8–1.25 "
          "(loops at least the clip's length). In brackets, this bench's own: the cycle pace 0.8–1.25 at "
          "any length, the travel per cycle (speed × pace) within 10% of the clip's")
    for tag, outcome in outcomes.items():
        for line in outcome.closing_lines(tag):
            print(line)
        print("  warm CPU ms per clip, median / max: " + "; ".join(
            f"{n.split('_')[0]}_{n.split('_')[1]} {np.median(v):.0f} / {max(v):.0f}" for n, v in times[tag].items()))
    if "base" in times:
        print("  warm CPU, ours / base (median per clip): " + "; ".join(
            f"{n.split('_')[0]}_{n.split('_')[1]} {np.median(v) / np.median(times['base'][n]):.2f}"
            for n, v in times["ours"].items() if n in times["base"]))


if __name__ == "__main__":
    main()
