"""BVH read/write throughput and memory, beside their baselines from the same run.

Run:  .venv/bin/python bench/bvh_io.py [--files 3] [--repeat 5] [--corpus DIR]

For the largest corpus files it prints, per file:

- parse MB/s of ``parse_bvh(text)`` and ``read_bvh(path)`` (file bytes / s),
- the floor: ``np.loadtxt`` of the same MOTION block (block bytes / s), read
  from an in-memory bytes buffer (its fastest input), and our ratio to it,
- bvhio (``readAsBvh``) and the ``bvh`` package (``Bvh(text)`` then its
  frames as a float array) when importable,
- write MB/s of ``format_bvh`` (output bytes / s) beside ``np.savetxt`` of
  the same (n_frames, n_channels) array with the same ``%.6f`` format, and
  bvhio's ``writeBvh``,
- peak traced memory (tracemalloc) of read_bvh / parse_bvh / format_bvh as
  a multiple of the motion's float64 array (``data.nbytes``).

Goals (issue 2): parse ≥ 80 % of the loadtxt floor, write ≥ 30 MB/s, peak
memory ≤ 3× the array. Ratios hold on a shared noisy machine; absolute MB/s
do not, so each figure is the best of ``--repeat`` runs, timed in process
CPU seconds (``time.process_time``), and the parse goal is judged on the
median of paired ratios (ours and the floor run back to back, repeatedly).
"""

from __future__ import annotations

import argparse
import gc
import io
import os
import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from motioncore import format_bvh, parse_bvh, read_bvh, write_bvh  # noqa: E402


def _clock() -> float:
    # CPU seconds of this process: on a machine shared with other jobs the
    # wall clock mostly measures their load; these single-threaded calls'
    # CPU time does not (file reads are from the page cache).
    return time.process_time()


def best_seconds(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        gc.collect()
        start = _clock()
        fn()
        best = min(best, _clock() - start)
    return best


def best_interleaved(fns: dict, repeat: int) -> dict:
    """Best time of each callable, running them in turn (A B C A B C ...).

    On a shared machine the load drifts; alternating keeps a ratio between
    two figures honest where back-to-back blocks of runs would not.
    """
    runs: dict = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            gc.collect()
            start = _clock()
            fn()
            runs[name].append(_clock() - start)
    return {name: np.array(times) for name, times in runs.items()}


def peak_bytes(fn) -> int:
    gc.collect()
    tracemalloc.start()
    try:
        fn()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak


def motion_block(raw: bytes) -> bytes:
    """The bytes after the 'Frame Time:' line: exactly what loadtxt must read."""
    at = raw.upper().index(b"FRAME TIME")
    return raw[raw.index(b"\n", at) + 1 :]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--corpus", type=Path, default=Path(os.environ.get("CADENCE_CORPUS", ROOT.parent / "shared" / "corpus")))
    parser.add_argument("--files", type=int, default=3, help="how many of the largest files")
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args()
    files = sorted(args.corpus.glob("*.bvh"), key=lambda p: p.stat().st_size, reverse=True)[: args.files]
    if not files:
        print(f"no BVH files in {args.corpus}")
        return 1
    try:
        import bvhio  # type: ignore[import-not-found]
    except ImportError:
        bvhio = None
    try:
        from bvh import Bvh  # type: ignore[import-not-found]
    except ImportError:
        Bvh = None
    slow_repeat = max(1, min(2, args.repeat))
    print(
        f"numpy {np.__version__}; best of {args.repeat} (peers: best of {slow_repeat}); "
        "process CPU time; MB = 1e6 bytes\n"
    )
    summary = []
    for path in files:
        raw = path.read_bytes()
        text = raw.decode("utf-8-sig")
        block = motion_block(raw)
        mb_file = len(raw) / 1e6
        mb_block = len(block) / 1e6
        m = read_bvh(path)
        array_bytes = m.data.nbytes
        print(f"== {path.name}: {mb_file:.2f} MB file, {mb_block:.2f} MB MOTION block, data {m.data.shape}")

        times = best_interleaved(
            {
                "parse": lambda: parse_bvh(text),
                "read": lambda: read_bvh(path),
                "floor": lambda: np.loadtxt(io.BytesIO(block), dtype=np.float64, comments=None, ndmin=2),
            },
            args.repeat,
        )
        t_parse, t_read, t_floor = times["parse"].min(), times["read"].min(), times["floor"].min()
        floor = mb_block / t_floor
        ours = mb_file / t_parse
        # each repeat ran ours and the floor back to back: the median of those
        # paired ratios is what the goal is judged on (robust to load drift)
        paired = float(np.median((mb_file / times["parse"]) / (mb_block / times["floor"])))
        paired_read = float(np.median((mb_file / times["read"]) / (mb_block / times["floor"])))
        print(f"  parse   parse_bvh(text)      {ours:7.1f} MB/s")
        print(f"  parse   read_bvh(path)       {mb_file / t_read:7.1f} MB/s")
        print(f"  floor   np.loadtxt(block)    {floor:7.1f} MB/s")
        print(
            f"  ratio   parse_bvh / floor {100 * paired:5.1f} %, read_bvh / floor {100 * paired_read:5.1f} % "
            f"(median of {args.repeat} paired runs; best/best {100 * ours / floor:5.1f} %; goal ≥ 80 %)"
        )
        if bvhio is not None:
            t = best_seconds(lambda: bvhio.readAsBvh(str(path)), slow_repeat)
            print(f"  peer    bvhio.readAsBvh      {mb_file / t:7.1f} MB/s")
        else:
            print("  peer    bvhio                (not installed)")
        if Bvh is not None:
            def bvh_pkg():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    parsed = Bvh(text)
                    return np.array(parsed.frames, dtype=np.float64)

            t = best_seconds(bvh_pkg, slow_repeat)
            print(f"  peer    bvh.Bvh + frames     {mb_file / t:7.1f} MB/s")
        else:
            print("  peer    bvh                  (not installed)")

        out_text = format_bvh(m)
        mb_out = len(out_text) / 1e6
        t_format = best_seconds(lambda: format_bvh(m), args.repeat)
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(tmp) / "out.bvh"
            t_write = best_seconds(lambda: write_bvh(m, target), args.repeat)
            frames = np.ascontiguousarray(m.data.T)

            def savetxt():
                buffer = io.StringIO()
                np.savetxt(buffer, frames, fmt="%.6f")
                return buffer.getvalue()

            t_savetxt = best_seconds(savetxt, args.repeat)
            mb_savetxt = len(savetxt()) / 1e6
            write_rate = mb_out / t_format
            print(f"  write   format_bvh           {write_rate:7.1f} MB/s   (goal ≥ 30 MB/s)")
            print(f"  write   write_bvh(path)      {mb_out / t_write:7.1f} MB/s")
            print(f"  base    np.savetxt(%.6f)     {mb_savetxt / t_savetxt:7.1f} MB/s")
            if bvhio is not None:
                container = bvhio.readAsBvh(str(path))
                t = best_seconds(lambda: bvhio.writeBvh(str(Path(tmp) / "bvhio.bvh"), container, percision=6), slow_repeat)
                size = (Path(tmp) / "bvhio.bvh").stat().st_size / 1e6
                print(f"  peer    bvhio.writeBvh       {size / t:7.1f} MB/s")

        peak_read = peak_bytes(lambda: read_bvh(path)) / array_bytes
        peak_parse = peak_bytes(lambda: parse_bvh(text)) / array_bytes
        peak_format = peak_bytes(lambda: format_bvh(m)) / array_bytes
        peak_floor = peak_bytes(lambda: np.loadtxt(io.BytesIO(block), comments=None, ndmin=2)) / array_bytes
        print(
            f"  memory  peak/array: read_bvh {peak_read:.2f}x (includes the file's bytes and text), "
            f"parse_bvh {peak_parse:.2f}x, format_bvh {peak_format:.2f}x (the text it returns is "
            f"{len(out_text) / array_bytes:.2f}x); loadtxt alone {peak_floor:.2f}x   (goal ≤ 3x)\n"
        )
        summary.append((path.name, paired, write_rate, max(peak_read, peak_parse)))
    print("summary: file, parse_bvh/floor (median paired), format_bvh MB/s, peak memory / array")
    for name, ratio, rate, peak in summary:
        print(f"  {name:45s} {100 * ratio:5.1f} %   {rate:6.1f} MB/s   {peak:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
