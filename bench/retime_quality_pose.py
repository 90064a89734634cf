"""The pose-space section of bench/retime_quality.py (issue 12's "Done when" table).

Every MANIFEST walk/run/jog clip, factors 0.5, 2 and 3.3, open and loop; our
methods ``auto``, ``lct``, ``harmonic`` and the baselines ``resample`` and
pytsmod ``wsola`` (open only: they have no loop mode), each output posed by
forward kinematics and scored by ``motioncore.pose_quality``. Inputs are the
files as they are, except two data defects dropped with a note (as the channel
section does): CMU's leading T-pose frame and the PFNN jog's frozen tail.

``--yardstick`` writes every cell of ``--yardstick-methods`` (default auto) as
BVH, runs ``../shared/yardstick/posemetrics.py`` on it and prints both figures,
then per figure the worst disagreement. Ours reads every figure as the
yardstick does (its YIN: first dip of d' below 0.2, else the lowest dip; the
envelope's window that lag and its trend a local quadratic over four windows;
Welch zero-padded to 1024) except, by design:

- loops' jump and acceleration ratios are ÷ the loop pace and ÷ pace² (a loop
  that plays faster takes larger steps; issue 12's bar is rate-adjusted). The
  check compares the raw figure (ours × pace), which agrees to the digit.
- envelope error on a clip of under three windows: the yardstick reads its
  sliding RMS with zero-padded edges (a half-empty window reads as lost
  amplitude where the input's edge and the output's do not meet at s·t), ours
  only where both windows lie inside the clips, and under two windows one RMS
  per clip (``quality.envelope_error``). The short clips (Xia runs, the in-place
  walk, Bandai, the CMU 08 walks) differ; the long ones agree to the digit.
- the period track: a window whose YIN lag is the last one searched (a cycle of
  1.25 s or more, in 2.5-s windows searched to half a window) shows no period
  in ours; the yardstick takes that lag in both clips and scores the ratio
  74.5 / 74.5 as 0 (the CMU walks, the circle walk at 1.25 s, Xia neutral).
- the period track skips a cell where the input holds under 3 cycles (issue 12);
  the yardstick scores it.

Every loop cell of ours is read twice. As written (and judged): against the
whole input clip. And against the input frames the loop played
(``report.loop_source_frames``, the input cropped to them): a row ``↳ a…b``
under the cell, the table "loop cells, against the frames played" (slide,
loop pace, novelty, whole → played, and the per-cell bars each reading
fails), and each method's bars under both readings side by side. A loop of a
clip whose pace changes (PFNN Flat09: stand, jog, run, walk) plays one
section; the whole clip's stands make any jog loop's feet read as sliding.
Against the frames played, the loop pace is scored where the loop is at least
as long as those frames (the factor the yardstick reads on them), whatever
the factor asked. With ``--yardstick``, the yardstick is also run on the
cropped input of those cells.

A third reading holds a loop cell against the gait section it plays, as the
corpus labels it (MANIFEST ``motion_type``, e.g. Flat09's
``stand->jog(178)->run(673)->stand(1005)->walk(1173)``): a row ``↳ jog a…b``
under the played row, a column of each loop table and a column of the bars.
The rule (:func:`labelled_sections`, :func:`section_reference`):

- the labels are ``name(start)->name(start)…``, the first section starting at
  frame 0 whatever it says, each ending where the next starts, the last at the
  clip's end; or ``name@a[..b]`` (Flat04's ``stand@1, jog@86..1712,
  walk@1842``), each from its ``a`` to ``b`` inclusive when given, else to
  where the next starts, frames outside every section (1713–1841) in none; a
  motion type with neither is one section, the whole clip.
  Starts are the file's frames: a dropped leading T-pose frame shifts them.
- a loop's reference is every section holding at least a quarter of the
  frames it played (``report.loop_source_frames``, first…last), from the first
  such section's start to the last one's end; where no section holds a
  quarter, every section the span touches. So Flat09's jog loop [157, 341]
  (21 frames in the stand, 164 in the jog) is read against the jog, 178–672.

That labelling is the corpus's, not our code's. With ``--yardstick``, the
yardstick is run on the section crop (written by ``motioncore.write_bvh``).

Beside the period-track bar, per clip and pooled, what the figure reads with
no cadence fault (``pose_ptrack_reference``): a retime made of the input's own
cycles (left-foot swing to swing, by FK), each played whole and repeated or
skipped by a running count, and the input against itself ⅛ s on (the time
matching's rounding). Under each method's bars, its open cells more than 0.01
above that reference, with how many of the cell's coordinate-windows the
figure was read on.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from motioncore import Motion, ParameterError, detect_cycles, read_bvh, retime, unwrap_rotations, write_bvh
from motioncore.pose_quality import PoseClip, envelope_self_reference, pose_clip, pose_figures
from motioncore.reparam import resample_linear
from pose_ptrack_reference import period_track_coverage, period_track_references

FACTORS = (0.5, 2.0, 3.3)
OURS = ("auto", "lct", "lct-coefficients", "harmonic")  # lct: overlap-add; lct-coefficients: the paper's path
BASELINES = ("resample", "wsola")
QUICK_CLIPS = ("cmu_12_01_walk", "mixamo_walk_in_circle_60fps", "pfnn_NewCaptures10_000_walk",
               "xia_old_13_000_run")
YARDSTICK = Path(__file__).resolve().parents[1].parent / "shared" / "yardstick" / "posemetrics.py"


def motion_types(corpus: Path) -> dict[str, str]:
    """Each MANIFEST clip's ``motion_type`` (its section labels where it has them), by name."""
    with open(corpus / "MANIFEST.tsv", newline="", encoding="utf-8") as f:
        return {r["local_file"][:-4]: r["motion_type"] for r in csv.DictReader(f, delimiter="\t")}


def locomotion_names(corpus: Path) -> list[str]:
    return [name for name, kind in motion_types(corpus).items()
            if any(w in kind.split("(")[0].lower() for w in ("walk", "run", "jog"))]


def _trimmed(motion: Motion) -> tuple[Motion, list[str]]:
    """Drop a leading T-pose frame and a frozen tail after a jump (retime_quality.trimmed)."""
    from retime_quality import trimmed

    motion, _, notes = trimmed(motion)
    return motion, notes


def leading_frames_dropped(original: Motion, trimmed: Motion) -> int:
    """How many of the file's first frames ``trimmed`` starts after (its first
    frame is the file's frame this many on): what the MANIFEST's frame labels
    are shifted by."""
    for k in range(original.n_frames - trimmed.n_frames + 1):
        if np.array_equal(original.data[:, k], trimmed.data[:, 0]):
            return k
    raise ValueError("the trimmed clip does not start on a frame of the file")


def run(method: str, motion: Motion, factor: float, loop: bool, period: float
        ) -> tuple[np.ndarray, tuple[int, int] | None]:
    """The output channels [shape=(n_channels, n_out)] of one method, and the
    input frames (first, last) a loop of ours played (``report.loop_source_frames``;
    None open, and for the baselines, which have no loop mode)."""
    if method in OURS:
        res = retime(motion, factor=factor, method=method, loop=loop)
        return res.data, res.report.loop_source_frames
    x = unwrap_rotations(motion.data, motion.channels)
    n_out = int(round(factor * motion.n_frames))
    if method == "resample":
        return resample_linear(x, n_frames_out=n_out), None
    if method == "wsola":
        try:
            import pytsmod
        except ImportError:
            raise LookupError("pytsmod is not installed (pip install '.[bench]')") from None
        win = max(4, int(2 * round(period / 2))) if math.isfinite(period) else 64
        mean = x.mean(axis=1, keepdims=True)
        rows = [np.asarray(pytsmod.wsola(r, factor, win_size=win, syn_hop_size=win // 2,
                                         tolerance=win // 2), dtype=np.float64) for r in x - mean]
        y = np.stack(rows) + mean
        return (y[:, :n_out] if y.shape[1] >= n_out else resample_linear(y, n_frames_out=n_out)), None
    raise LookupError(method)


def played_input(motion: Motion, span: tuple[int, int]) -> Motion:
    """The input frames ``span`` = (first, last, inclusive) a loop played, as a
    Motion of their own: the reference of the second loop reading."""
    a, b = (int(v) for v in span)
    if not 0 <= a <= b < motion.n_frames:
        raise ValueError(f"span {span} is not inside the clip's {motion.n_frames} frames")
    return dataclasses.replace(motion, data=motion.data[:, a : b + 1].copy())


def read_against_played(motion: Motion, posed: PoseClip, span: tuple[int, int]
                        ) -> tuple[dict[str, float], dict, Motion]:
    """A loop cell's figures (:func:`cell_summary`, the full figures, the cropped
    input) with the frames it played as the input: foot slide, loop pace and
    novelty against what the loop shows, not against a whole clip whose other
    sections (a stand, a run) it never plays."""
    crop = played_input(motion, span)
    # The loop's length over the frames it plays (what the yardstick reads on
    # the cropped input): a ×0.5 loop of a clip that plays a tenth of it is a
    # stretch of those frames, and its loop pace is scored.
    fig = pose_figures(pose_clip(crop), posed, posed.n_frames / crop.n_frames, loop=True)
    return cell_summary(fig), fig, crop


class Section(NamedTuple):  # not a dataclass: the tests load this script without registering it
    """One gait section of a clip as the MANIFEST labels it: frames first…last (inclusive)."""

    name: str
    first: int
    last: int


_FIRST_LABEL = re.compile(r"\s*(\w+)(?:\s*\(\d+\))?\s*(?=->)")
_NEXT_LABEL = re.compile(r"\s*->\s*(\w+)\s*\((\d+)\)")
_AT_LABEL = re.compile(r"(\w+)@(\d+)(?:\.\.(\d+))?")


def _labels(motion_type: str) -> list[tuple[str, int, int | None]] | None:
    """The (name, start, written end or None) of each label, in either form; None without labels."""
    if at := _AT_LABEL.findall(motion_type):
        return [(name, int(a), int(b) if b else None) for name, a, b in at]
    first = _FIRST_LABEL.match(motion_type)
    if first is None:
        return None
    labels, pos = [(first[1], 0, None)], first.end()
    while (m := _NEXT_LABEL.match(motion_type, pos)) is not None:  # each label right after the last
        labels.append((m[1], int(m[2]), None))
        pos = m.end()
    if len(labels) < 2:
        raise ValueError(f"section labels {motion_type!r}: starts must rise after frame 0")
    return labels


def labelled_sections(motion_type: str, n_frames: int, offset: int = 0) -> list[Section]:
    """The gait sections of a clip of ``n_frames`` frames labelled by its
    MANIFEST ``motion_type``, in either of the corpus's two forms:

    - ``name(start)->name(start)…`` (Flat09): the first section starts at 0
      whatever it says, each ends where the next starts, the last at the
      clip's end; text after the last label, such as ``, turning path``, is
      not read.
    - ``name@a`` or ``name@a..b`` anywhere in the text, e.g. Flat04's
      ``jog (gait file: stand@1, jog@86..1712, walk@1842)``: each section
      starts at its ``a`` as written (frame 0 is not stretched to), and runs
      to ``b`` when given (inclusive: ``jog@86..1712`` is frames 86…1712),
      else to the frame before the next one's start, the last to the clip's
      end. Frames before the first start or between a ``..b`` end and the
      next start belong to no section: :func:`section_reference` counts them
      in a loop's span (the quarter's denominator) but in no section, so a
      span mostly in such a gap is read against every section it touches,
      and one wholly in it is refused (``ValueError``).

    Without labels the clip is one section: the whole clip. ``offset`` is how
    many leading frames of the file were dropped (the labels count the file's
    frames); a section cut off by the clip's ends is clipped, and dropped if
    nothing of it is left.
    """
    if n_frames < 1:
        raise ValueError(f"a clip of {n_frames} frames has no sections")
    labels = _labels(motion_type)
    if labels is None:
        return [Section("whole clip", 0, n_frames - 1)]
    starts = [start for _, start, _ in labels]
    stops = [b + 1 if b is not None else nxt for (_, _, b), nxt in zip(labels, starts[1:] + [offset + n_frames])]
    ends_ok = all(end is None or start <= end for _, start, end in labels)
    if not ends_ok or any(b <= a for a, b in zip(starts, starts[1:])) or any(
            stop > nxt for stop, nxt in zip(stops, starts[1:])):
        raise ValueError(f"section labels {motion_type!r}: starts must rise after frame 0, each end lie "
                         "from its start to before the next start")
    out = []
    for (name, _, _), start, stop in zip(labels, starts, stops):
        a, b = max(start - offset, 0), min(stop - offset, n_frames) - 1
        if a <= b:
            out.append(Section(name, a, b))
    return out


def section_reference(sections: Sequence[Section], span: tuple[int, int]) -> list[Section]:
    """The sections a loop that played input frames ``span`` (first, last) is
    read against: every section holding at least a quarter of those frames,
    the first such to the last one (those between included); where none holds
    a quarter, every section the span touches."""
    a, b = (int(v) for v in span)
    if b < a:
        raise ValueError(f"span {span} is empty")
    held = [min(s.last, b) - max(s.first, a) + 1 for s in sections]
    chosen = [i for i, n in enumerate(held) if 4 * n >= b - a + 1] or [i for i, n in enumerate(held) if n > 0]
    if not chosen:
        raise ValueError(f"span {span} lies in no section")
    return list(sections[chosen[0] : chosen[-1] + 1])


def _p(v, q):
    a = np.asarray(v, dtype=float).ravel()
    a = a[np.isfinite(a)]
    return float(np.percentile(a, q)) if a.size else float("nan")


def _f(v: float, width: int = 6) -> str:
    if not math.isfinite(v):
        return f"{'—':>{width}s}"
    return f"{v:{width}.3f}" if abs(v) < 100 else f"{v:{width}.0f}"


def cell_summary(fig: dict) -> dict[str, float]:
    """One number per figure for a cell (the statistic each bar reads)."""
    return {
        "nov_med": _p(fig.get("novelty_rel", []), 50), "nov_p99": _p(fig.get("novelty_rel", []), 99),
        "slide": float(fig["foot_slide_ratio"]), "speed": float(fig["root_speed_ratio"]),
        "turn": float(fig["turn_rate_ratio"]),
        "jump_p90": _p(fig["jump_ratio"], 90), "accel_p90": _p(fig["accel_ratio"], 90),
        "over_p90": _p(fig["overshoot"], 90),
        "spec_med": _p(fig["spectral_dist"], 50), "env_med": _p(fig["envelope_err"], 50),
        "ptrack": float(fig.get("ptrack_skel", float("nan"))),
        "seam": float(fig.get("seam_ratio", float("nan"))),
        "loop_pace": float(fig.get("loop_pace", float("nan"))),
    }


COLUMNS = (("nov_med", "nov med"), ("nov_p99", "nov p99"), ("slide", "slide"), ("speed", "speed"),
           ("turn", "turn"), ("jump_p90", "jump90"), ("accel_p90", "acc90"), ("over_p90", "over90"),
           ("spec_med", "spec"), ("env_med", "env"), ("ptrack", "ptrack"), ("seam", "seam"),
           ("loop_pace", "lpace"))


def bars(cells: list[dict]) -> list[tuple[str, str, str, bool]]:
    """(bar, its text, our figure, pass) for the issue's table, over one method's cells."""
    open_ = [c for c in cells if not c["loop"]]
    loops = [c for c in cells if c["loop"]]

    def vals(key, which=cells):
        return np.array([c[key] for c in which], dtype=float)

    def finite(a):
        return a[np.isfinite(a)]

    out = []
    nm, n99 = finite(vals("nov_med")), finite(vals("nov_p99"))
    out.append(("pose novelty per cell", "median ≤ 0.5, p99 ≤ 1.5",
                f"worst median {_f(nm.max())}, worst p99 {_f(n99.max())}",
                bool(nm.size and nm.max() <= 0.5 and n99.max() <= 1.5)))
    sl = finite(vals("slide"))
    out.append(("foot slide ratio", "median ≤ 1.3, every cell ≤ 2",
                f"median {_f(np.median(sl))}, max {_f(sl.max())}",
                bool(sl.size and np.median(sl) <= 1.3 and sl.max() <= 2)))
    sp = finite(vals("speed", open_))
    out.append(("root speed ratio, open", "within 3% of 1", f"worst |r−1| {_f(np.abs(sp - 1).max())}",
                bool(sp.size and np.abs(sp - 1).max() <= 0.03)))
    tr = finite(vals("turn", open_))
    out.append(("turn rate ratio, open", "within 5% of 1",
                f"worst |r−1| {_f(np.abs(tr - 1).max()) if tr.size else '—'} ({tr.size} cells)",
                bool(tr.size == 0 or np.abs(tr - 1).max() <= 0.05)))
    jp, ac = finite(vals("jump_p90")), finite(vals("accel_p90"))
    out.append(("jump p90 / accel p90", "≤ 1.3 / ≤ 2 every cell", f"max {_f(jp.max())} / {_f(ac.max())}",
                bool(jp.max() <= 1.3 and ac.max() <= 2)))
    ov = finite(vals("over_p90"))
    out.append(("overshoot p90", "≤ 0.02 every cell", f"max {_f(ov.max())}", bool(ov.max() <= 0.02)))
    spec = finite(np.concatenate([c["spectral"] for c in open_])) if open_ else np.array([])
    out.append(("spectral distance, open", "median ≤ 0.01, p90 ≤ 0.05",
                f"{_f(np.median(spec))} / {_f(np.percentile(spec, 90))}",
                bool(spec.size and np.median(spec) <= 0.01 and np.percentile(spec, 90) <= 0.05)))
    env = finite(np.concatenate([c["envelope"] for c in open_])) if open_ else np.array([])
    out.append(("envelope error, open", "median ≤ 0.15, p90 ≤ 0.4",
                f"{_f(np.median(env))} / {_f(np.percentile(env, 90))}",
                bool(env.size and np.median(env) <= 0.15 and np.percentile(env, 90) <= 0.4)))
    pt = finite(vals("ptrack", open_))
    out.append(("period track, skeleton, open", "median ≤ 0.01, p90 ≤ 0.05 over cells",
                f"{_f(np.median(pt)) if pt.size else '—'} / {_f(np.percentile(pt, 90)) if pt.size else '—'}"
                f" ({pt.size} cells)",
                bool(pt.size and np.median(pt) <= 0.01 and np.percentile(pt, 90) <= 0.05)))
    if loops:
        se = finite(vals("seam", loops))
        out.append(("loop step ratio", "≤ 1.1 every cell", f"max {_f(se.max())}", bool(se.max() <= 1.1)))
        lp = finite(np.array([c["loop_pace"] for c in loops if c.get("pace_scored", c["factor"] >= 1)],
                             dtype=float))
        out.append(("loop pace (factor ≥ 1)", "within 0.8–1.25", f"{_f(lp.min())} … {_f(lp.max())}",
                    bool(lp.min() >= 0.8 and lp.max() <= 1.25)))
    return out


# Figures near 0 are compared against their bar's scale, not their own size
# (0.002 against 0.003 is 50% apart and means nothing at a bar of 0.01).
AGREEMENT_FLOOR = {"spec_med": 0.01, "over_p90": 0.02, "ptrack": 0.01, "env_med": 0.05, "nov_med": 0.05,
                   "nov_p99": 0.05}
# Where ours differs from the yardstick by design (see the header printed with the table).
BY_DESIGN = {
    "jump_p90": "loops: ours is ÷ the loop pace (compared here on the raw figure, ours × pace)",
    "accel_p90": "loops: ours is ÷ pace² (compared here on the raw figure, ours × pace²)",
    "env_med": "a clip of under 3 cycles: the yardstick reads its zero-padded edges; under 2, ours compares one RMS",
    "ptrack": "a cycle longer than 1.25 s: the yardstick takes the last lag it searches; ours says n/a",
}


def print_ptrack_against_reference(cells: list[dict], refs: dict[tuple[str, float], float]) -> None:
    """One line under a method's bars: its open period-track cells beside the
    whole-cycle reference of the same clip and factor, and the cells more than
    0.01 above it (a cadence the output does not keep, or a reading to look at)."""
    pairs = [(c, refs.get((c["clip"], c["factor"]), float("nan"))) for c in cells if not c["loop"]]
    pairs = [(c, r) for c, r in pairs if math.isfinite(r)]
    # Scored in the reference, not in the output: no window of the output shows
    # a period YIN can see in 2.5 s (a cycle stretched past 1.25 s reads as none).
    unscored = [f"{c['clip'].split('_000')[0]} ×{c['factor']:g}" for c, _ in pairs if not math.isfinite(c["ptrack"])]
    pairs = [(c, r) for c, r in pairs if math.isfinite(c["ptrack"])]
    if not pairs:
        return
    excess = np.array([c["ptrack"] - r for c, r in pairs])
    above = [f"{c['clip'].split('_000')[0]} ×{c['factor']:g} {c['ptrack']:.3f} vs {r:.3f} "
             f"(on {c['coverage'][0]} of {c['coverage'][1]} coordinate-windows)"
             for c, r in pairs if c["ptrack"] - r > 0.01]
    print(f"    {'period track − reference':30s} {'(whole input cycles, same cell)':38s} "
          f"median {float(np.median(excess)):+.3f} over {len(pairs)} cells; "
          f"more than 0.01 above: {', '.join(above) if above else 'none'}"
          + (f"; not scored where the reference is: {', '.join(unscored)}" if unscored else ""))


def yardstick_figures(motion: Motion, y: np.ndarray, loop: bool) -> dict[str, float] | str:
    """The yardstick's figures of this cell (written as BVH, run as a user runs
    it), keyed as :func:`cell_summary`'s; an error text if it failed."""
    with tempfile.TemporaryDirectory() as tmp:
        write_bvh(motion, f"{tmp}/in.bvh", precision=None)
        write_bvh(motion.with_data(y), f"{tmp}/out.bvh", precision=None)
        args = [sys.executable, str(YARDSTICK), f"{tmp}/in.bvh", f"{tmp}/out.bvh"] + (["--loop"] if loop else [])
        done = subprocess.run(args, capture_output=True, text=True, cwd=str(YARDSTICK.parent))
    if done.returncode != 0:
        return done.stderr.strip()[-200:]
    ys = json.loads(done.stdout)

    def stat(key, q=0):
        v = ys.get(key)
        if isinstance(v, dict):
            return float(v["median" if q == 50 else f"p{q}"])
        return float("nan") if v is None else float(v)

    return {"nov_med": stat("novelty_rel", 50), "nov_p99": stat("novelty_rel", 99),
            "slide": stat("foot_slide_ratio"), "speed": stat("root_speed_ratio"),
            "turn": stat("turn_rate_ratio"), "jump_p90": stat("jump_ratio", 90),
            "accel_p90": stat("accel_ratio", 90), "over_p90": stat("overshoot", 90),
            "spec_med": stat("spectral_dist", 50), "env_med": stat("envelope_err", 50),
            "ptrack": stat("ptrack_skel"), "seam": stat("seam_ratio"), "loop_pace": stat("loop_pace")}


def comparable(ours: dict[str, float], pace: float, loop: bool) -> dict[str, float]:
    """Our cell figures as the yardstick states them: a loop's jump and
    acceleration ratios without our pace adjustment."""
    out = dict(ours)
    if loop:
        out["jump_p90"] = ours["jump_p90"] * pace
        out["accel_p90"] = ours["accel_p90"] * pace**2
    return out


def disagreement(key: str, mine: float, theirs: float) -> float:
    """|ours − yardstick| over the yardstick's figure (at least the figure's floor); NaN
    where either is undefined."""
    if not (math.isfinite(mine) and math.isfinite(theirs)):
        return float("nan")
    return abs(mine - theirs) / max(abs(theirs), AGREEMENT_FLOOR.get(key, 1e-9))


def yardstick_line(mine: dict[str, float], theirs: dict[str, float]) -> str:
    parts = []
    for key, _ in COLUMNS:
        a, b = mine[key], theirs[key]
        if not (math.isfinite(a) or math.isfinite(b)):
            continue
        d = disagreement(key, a, b)
        parts.append(f"{key} {_f(a, 0).strip()}|{_f(b, 0).strip()}"
                     + (f" ({100 * d:.0f}%)" if math.isfinite(d) and d > 0.03 else ""))
    return "      ours|yardstick: " + ", ".join(parts)


def print_agreement(checks: list[tuple[str, dict[str, float], dict[str, float]]], what: str = "") -> None:
    """Per figure, the worst disagreement over the checked cells, and where."""
    print(f"\n== ours against ../shared/yardstick/posemetrics.py: {len(checks)} cells"
          + (f", {what}" if what else "") + " ==")
    print("  per figure: worst |ours − yardstick| / max(|yardstick|, floor), its cell and both figures; "
          "cells where either is undefined (—) are not compared")
    for key, title in COLUMNS:
        rows = [(disagreement(key, m[key], t[key]), cell, m[key], t[key]) for cell, m, t in checks]
        undefined = sum(1 for r in rows if not math.isfinite(r[0]))
        rows = [r for r in rows if math.isfinite(r[0])]
        if not rows:
            print(f"    {title:8s} no cell where both are defined")
            continue
        d, cell, a, b = max(rows, key=lambda r: r[0])
        within = sum(1 for r in rows if r[0] <= 0.03)
        print(f"    {title:8s} worst {100 * d:5.1f}% at {cell:44s} ours {_f(a)} yardstick {_f(b)}; "
              f"{within}/{len(rows)} cells within 3%" + (f", {undefined} not compared" if undefined else "")
              + (f"  [by design: {BY_DESIGN[key]}]" if key in BY_DESIGN and d > 0.03 else ""))


# The per-cell bars a loop cell is held to (issue 12's table); the slide's
# median ≤ 1.3 and the loop pace (factor ≥ 1) are read apart.
LOOP_CELL_LIMITS = (("nov_med", 0.5), ("nov_p99", 1.5), ("slide", 2.0), ("jump_p90", 1.3),
                    ("accel_p90", 2.0), ("over_p90", 0.02), ("seam", 1.1))


def loop_cell_failures(cell: dict) -> list[str]:
    """The per-cell bars a loop cell fails, as "figure value" words."""
    out = [f"{key} {_f(cell[key]).strip()}" for key, limit in LOOP_CELL_LIMITS
           if math.isfinite(cell[key]) and cell[key] > limit]
    pace = cell["loop_pace"]
    if cell.get("pace_scored", cell["factor"] >= 1) and math.isfinite(pace) and not 0.8 <= pace <= 1.25:
        out.append(f"lpace {_f(pace).strip()}")
    return out


def _reread_cell(method: str, motion: Motion, posed: PoseClip, cell: dict, span: tuple[int, int], tag: str,
                 yardstick: bool, y: np.ndarray, checks: list) -> dict:
    """A loop cell read against the input frames ``span`` (first, last) as its
    input: the frames it played, or the labelled section holding them
    (``tag`` names which on its row), printed under its whole-clip row; with
    ``yardstick``, the yardstick run on that crop beside it (appended to
    ``checks``)."""
    whole = span[0] == 0 and span[1] == motion.n_frames - 1
    if whole:  # the whole clip: the same reading
        summary, pace, crop = {k: cell[k] for k, _ in COLUMNS}, float("nan"), motion
    else:
        summary, fig, crop = read_against_played(motion, posed, span)
        pace = float(fig["pace"])
    out = {**cell, **summary, "span": span, "whole": whole,
           "pace_scored": cell["factor"] >= 1 or posed.n_frames >= crop.n_frames}
    label = f"↳ {tag} {span[0]}…{span[1]}"
    print(f"  {label:21s} {cell['factor']:4.1f} " + " ".join(f"{_f(summary[k], 7)}" for k, _ in COLUMNS)
          + ("  (the whole clip)" if whole else ""))
    if yardstick and not whole:
        theirs = yardstick_figures(crop, y, True)
        if isinstance(theirs, str):
            print(f"      yardstick failed: {theirs}")
        else:
            mine = comparable(summary, pace, True)
            print(yardstick_line(mine, theirs))
            checks.append((f"{method} {cell['clip'].split('_000')[0]} ×{cell['factor']} loop {span[0]}…{span[1]}",
                           mine, theirs))
    return out


def reread_loop_cell(method: str, motion: Motion, posed: PoseClip, cell: dict, span: tuple[int, int],
                     sections: Sequence[Section], yardstick: bool, y: np.ndarray,
                     checks: dict[str, list]) -> dict[str, dict]:
    """A loop cell's second and third readings (keys of :data:`READINGS`):
    against the labelled section(s) holding the frames it played, then against
    those frames; each printed as a row under the cell."""
    held = section_reference(sections, span)
    out = {"section": {**_reread_cell(method, motion, posed, cell, (held[0].first, held[-1].last),
                                      "+".join(s.name for s in held), yardstick, y, checks["section"]),
                       "section": "+".join(s.name for s in held)}}
    out["played"] = _reread_cell(method, motion, posed, cell, span, "play", yardstick, y, checks["played"])
    return out


# The loop readings beside the judged one (the whole clip): their names in the
# tables, and the key each cell is kept under in ``run_pose_section``.
READINGS = (("section", "against the labelled section"), ("played", "against the frames played"))


def print_readings_table(cells: dict[str, list[dict]], readings: dict[str, dict[str, list[dict]]]) -> None:
    """Every loop cell under the three readings, whole clip → labelled section →
    frames played: slide, loop pace and novelty, then the per-cell bars each
    reading fails."""
    rows = [(m, c) for m, cs in cells.items() for c in cs if c["loop"]]
    by_cell = {key: {(m, c["clip"], c["factor"]): c for m, cs in r.items() for c in cs}
               for key, r in readings.items()}
    if not rows or not any(by_cell.values()):
        return
    print("\n== loop cells under three readings: the whole clip (as written, judged) → the labelled section "
          "holding the frames played (MANIFEST) → the frames played (report.loop_source_frames) ==")
    print("  each crop of the input is the reference; slide, loop pace, novelty median / p99; then the per-cell "
          "bars each reading fails (novelty ≤ 0.5 / 1.5, slide ≤ 2, jump ≤ 1.3, accel ≤ 2, overshoot ≤ 0.02, "
          "loop step ≤ 1.1, loop pace 0.8–1.25 at factor ≥ 1; against a crop, the factor is the loop's length "
          "over the crop's, as the yardstick run on it reads it)")
    print(f"  {'method':10s} {'clip':22s} {'×':>4s} {'section':>16s} {'played':>10s}  {'slide':>22s} "
          f"{'lpace':>22s} {'nov med':>22s} {'nov p99':>22s}  fails (whole | section | played)")
    for m, w in rows:
        key = (m, w["clip"], w["factor"])
        sec, ply = (by_cell[k].get(key, w) for k, _ in READINGS)
        spans = [f"{c['span'][0]}…{c['span'][1]}" if "span" in c else "—" for c in (sec, ply)]
        triple = " ".join("→".join(f"{_f(c[k]).strip()}" for c in (w, sec, ply)).rjust(22)
                          for k in ("slide", "loop_pace", "nov_med", "nov_p99"))
        fails = " | ".join(", ".join(loop_cell_failures(c)) or "none" for c in (w, sec, ply))
        print(f"  {m:10s} {w['clip'].split('_000')[0][:22]:22s} {w['factor']:4.1f} "
              f"{sec.get('section', '') + ' ' + spans[0]:>16s} {spans[1]:>10s}  {triple}  {fails}")


def print_bars_three_readings(cells: dict[str, list[dict]], readings: dict[str, dict[str, list[dict]]]) -> None:
    """Each method's bars as written (loop cells against the whole clip) beside
    the same bars with its loop cells read against their labelled section, and
    against the frames they played."""
    print("\n== the bars under three readings: loop cells against the whole clip (as written, judged) | "
          "against the labelled section | against the frames each loop played ==")
    for m, cs in cells.items():
        others = []
        for key, _ in READINGS:
            by_cell = {(c["clip"], c["factor"]): c for c in readings[key].get(m, [])}
            others.append([by_cell.get((c["clip"], c["factor"]), c) if c["loop"] else c for c in cs])
        n_loops = [len(readings[key].get(m, [])) for key, _ in READINGS]
        if not cs or not any(n_loops):
            continue
        print(f"  [{m}] ({len(cs)} cells; loop cells read on their section / on their frames: "
              f"{n_loops[0]} / {n_loops[1]})")
        for (bar, text, ours, ok), *alt in zip(bars(cs), *(bars(o) for o in others)):
            line = f"    {bar:30s} {text:38s} {ours:40s} {'PASS' if ok else 'FAIL'}"
            if all(a[2] == ours for a in alt):
                print(line + " (the same)")
                continue
            print(line + "".join(f" | {a[2]:40s} {'PASS' if a[3] else 'FAIL'}" for a in alt))
        failing = [sum(1 for c in cells_ if c["loop"] and loop_cell_failures(c)) for cells_ in [cs] + others]
        print(f"    {'loop cells failing':30s} {'a per-cell bar (as the loop table)':38s} "
              + " | ".join(f"{n} of {sum(1 for c in cs if c['loop'])}" for n in failing))


def clip_header(name: str, motion: Motion, x: PoseClip, notes: list[str],
                references: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """Print a clip's line (its cycle, and what its envelope scores against itself
    ½ and 1 cycle on, appended to ``references``); return its period (frames)."""
    a = detect_cycles(motion, track=False, per_channel=False)
    half, whole = envelope_self_reference(x, 0.5), envelope_self_reference(x, 1.0)
    references.append((half, whole))
    print(f"\n  {name}: {motion.n_frames} frames at {motion.fps:.0f} fps, period "
          f"{a.period_frames:.1f} ({motion.n_frames / a.period_frames:.1f} cycles, confidence {a.confidence:.2f})"
          + "".join(f"; {n}" for n in notes))
    print(f"  envelope error of the input against itself ½ / 1 cycle on (no retime): median "
          f"{_f(_p(half, 50)).strip()} / {_f(_p(whole, 50)).strip()}")
    return a.period_frames


def run_pose_section(corpus: Path, *, quick: bool = False, yardstick: bool = False,
                     clips: Sequence[str] = (), methods: Sequence[str] = (),
                     yardstick_methods: Sequence[str] = ("auto",)) -> None:
    if not (corpus / "MANIFEST.tsv").is_file():
        print(f"pose section: corpus not found at {corpus}; skipped")
        return
    warnings.simplefilter("ignore")
    names = [n for n in locomotion_names(corpus) if not quick or n in QUICK_CLIPS]
    if clips:  # a slice of the table: clips whose name holds one of these
        names = [n for n in names if any(c in n for c in clips)]
    methods = [m for m in list(OURS) + list(BASELINES) if not methods or m in methods]
    cells: dict[str, list[dict]] = {m: [] for m in methods}
    skipped: dict[str, list[str]] = {}
    seconds: dict[str, float] = {m: 0.0 for m in methods}
    checks: list[tuple[str, dict[str, float], dict[str, float]]] = []
    # the loop cells' other readings and their yardstick checks, by READINGS key
    checks_by: dict[str, list[tuple[str, dict[str, float], dict[str, float]]]] = {k: [] for k, _ in READINGS}
    readings: dict[str, dict[str, list[dict]]] = {k: {m: [] for m in methods} for k, _ in READINGS}
    types = motion_types(corpus)
    references: list[tuple[np.ndarray, np.ndarray]] = []
    ptrack_refs: dict[tuple[str, float], float] = {}
    print(f"\n== pose space (issue 12): {len(names)} walk/run/jog clips × factors {FACTORS} × open/loop ==")
    print("  cell figures: novelty (relative to the input's cycle spread) median/p99, foot slide, root "
          "speed, turn rate ratios; p90 over the 24 most-moving heading-frame coordinates of jump, accel "
          "(loops: ÷ pace, ÷ pace²), overshoot; medians of spectral distance and envelope error (window: "
          "each coordinate's YIN lag, about a local quadratic over 4 windows); skeleton period track (— under 3 "
          "cycles; a window whose lag is the last searched, a cycle ≥ 1.25 s, shows none); loop step ratio, "
          "loop pace")
    print("  loop cells are read three ways (the first judged): against the whole clip; against the MANIFEST "
          "section(s) holding at least a quarter of the frames the loop played (report.loop_source_frames), "
          "from the first such section's start to the last one's end (labels name(start)->name(start)…, the "
          "first from frame 0, each to where the next starts, or name@a[..b], each from a to b or to where "
          "the next starts, frames between in none; none: the whole clip; no section holding a "
          "quarter: every section touched); and against the frames played")
    header = f"  {'method':16s} {'×':>4s} {'mode':4s} " + " ".join(f"{t:>7s}" for _, t in COLUMNS)
    for name in names:
        original = read_bvh(corpus / f"{name}.bvh")
        motion, notes = _trimmed(original)
        sections = labelled_sections(types[name], motion.n_frames, leading_frames_dropped(original, motion))
        x: PoseClip = pose_clip(motion)
        period = clip_header(name, motion, x, notes, references)
        print("  MANIFEST sections (frames of this clip): "
              + ", ".join(f"{s.name} {s.first}…{s.last}" for s in sections))
        print(header)
        for factor in FACTORS:
            for loop in (False, True):
                for m in methods:
                    if loop and m in BASELINES:
                        continue
                    t0 = time.perf_counter()
                    try:
                        y, span = run(m, motion, factor, loop, period)
                    except (LookupError, ParameterError) as exc:
                        skipped.setdefault(m, []).append(f"{name} ×{factor}{' loop' if loop else ''}: {exc}")
                        continue
                    seconds[m] += time.perf_counter() - t0
                    posed = pose_clip(motion, y)
                    fig = pose_figures(x, posed, factor, loop=loop)
                    summary = cell_summary(fig)
                    coverage = (period_track_coverage(x, posed, factor)
                                if not loop and math.isfinite(summary["ptrack"]) else (0, 0))
                    cells[m].append({**summary, "loop": loop, "factor": factor, "clip": name, "coverage": coverage,
                                     "spectral": np.asarray(fig["spectral_dist"]),
                                     "envelope": np.asarray(fig["envelope_err"])})
                    print(f"  {m:16s} {factor:4.1f} {'loop' if loop else 'open':4s} "
                          + " ".join(f"{_f(summary[k], 7)}" for k, _ in COLUMNS))
                    if yardstick and m in yardstick_methods:
                        theirs = yardstick_figures(motion, y, loop)
                        if isinstance(theirs, str):
                            print(f"      yardstick failed: {theirs}")
                            continue
                        mine = comparable(summary, float(fig["pace"]), loop)
                        print(yardstick_line(mine, theirs))
                        checks.append((f"{m} {name} ×{factor}{' loop' if loop else ''}", mine, theirs))
                    if loop and span is not None:
                        other = reread_loop_cell(m, motion, posed, cells[m][-1], span, sections,
                                                 yardstick and m in yardstick_methods, y, checks_by)
                        for key, _ in READINGS:
                            readings[key][m].append(other[key])
        refs = period_track_references(motion, x, FACTORS)
        ptrack_refs.update({(name, f): refs[f"×{f:g}"] for f in FACTORS})
        ptrack_refs[(name, 1.0)] = refs["shift"]
        print("  period track with no cadence fault (open): whole input cycles (left-foot swing to swing, "
              "by FK) repeated or skipped " + " / ".join(f"×{f:g} {_f(refs[f'×{f:g}']).strip()}" for f in FACTORS)
              + f"; the input against itself ⅛ s on (the time matching's rounding) {_f(refs['shift']).strip()}")
    print_readings_table(cells, readings)
    print("\n== issue 12 \"Done when\" bars, pose space, every cell ==")
    for m in methods:
        if not cells[m]:
            continue
        print(f"  [{m}] ({len(cells[m])} cells)")
        for bar, text, ours, ok in bars(cells[m]):
            print(f"    {bar:30s} {text:38s} {ours:40s} {'PASS' if ok else 'FAIL'}")
        print_ptrack_against_reference(cells[m], ptrack_refs)
    print_bars_three_readings(cells, readings)
    if references:
        half = np.concatenate([h for h, _ in references])
        whole = np.concatenate([w for _, w in references])
        print("  reference for the envelope bar, the inputs against themselves (no retime), pooled over clips "
              f"and coordinates, median / p90: ½ cycle on {_f(_p(half, 50)).strip()} / {_f(_p(half, 90)).strip()}, "
              f"1 cycle on {_f(_p(whole, 50)).strip()} / {_f(_p(whole, 90)).strip()} (a cadence-keeping retime is "
              "out of step at s·t by up to ½ cycle stretching, 1 compressing)")
    if ptrack_refs:
        whole = np.array([v for (_, f), v in ptrack_refs.items() if f != 1.0], dtype=float)
        shift = np.array([v for (_, f), v in ptrack_refs.items() if f == 1.0], dtype=float)
        whole, shift = whole[np.isfinite(whole)], shift[np.isfinite(shift)]
        if whole.size:
            print("  reference for the period-track bar, no cadence fault, over its scored cells (median / p90): "
                  f"whole input cycles repeated or skipped {_f(_p(whole, 50)).strip()} / {_f(_p(whole, 90)).strip()} "
                  f"({whole.size} cells); the inputs against themselves ⅛ s on {_f(_p(shift, 50)).strip()} / "
                  f"{_f(_p(shift, 90)).strip()} ({shift.size} clips)")
    if skipped:
        print("  skipped cells:")
        for m, items in skipped.items():
            print(f"    {m}: {len(items)}: " + "; ".join(i[:110] for i in items[:4]))
    if yardstick:
        print_agreement(checks)
        for key, what in READINGS:
            if checks_by[key]:
                print_agreement(checks_by[key], f"loop cells {what}: the yardstick run on that crop of the input")
    print("  seconds per method: " + ", ".join(f"{m} {s:.1f}" for m, s in seconds.items()))
