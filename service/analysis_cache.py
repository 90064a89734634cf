"""The per-motion analysis plan cache: warm retimes for clients that ask for
many lengths of one clip (issue 14, "Warm retimes for game servers").

A retime's length-independent analysis (``motioncore.retime.prepare_retime``:
the continuous signals, the cycle and stride, the walker test, the pace track)
is kept between requests as a :class:`~motioncore.retime.RetimePlan`, so a
request for a new length only synthesises and measures its output. The answer
is bit for bit the one without the plan (the core guarantees it, and
``tests/service/test_analysis_cache.py`` checks it through HTTP).

- **Keyed by content**: a SHA-256 of the motion's data bytes and shape, channel
  names, frame time and skeleton, and the ``method`` and ``groups`` the plan depends on
  (:func:`analysis_key`). A changed motion has another key, so it can never
  get a stale plan; the same motion sent inline twice, or stored and named by
  id, has the same key and shares one plan. (The core also refuses a plan whose
  motion differs from the one it is given.)
- **Bounded** by ``CADENCE_ANALYSIS_CACHE_MB`` with least-recently-used
  eviction; a plan's size is the sum of the ``nbytes`` of the arrays it holds
  (:func:`plan_nbytes`). 0 turns the cache off. A plan grows after it is kept:
  what the core makes on first use and then keeps (the pace track, the stride
  marks, a compression's choices, and the plan of the whole clip that a clip
  with end segments falls back to: the CMU cgspeed walk's plan goes from 519 KB
  to 827 KB on its first x0.25). So every plan a request used is measured again
  when the request ends, in a worker thread after the answer is sent
  (:class:`AnalysisCacheMiddleware`; 0.3 ms for the CMU walk's 0.9 MB plan,
  2% of its warm retime: ``bench/plan_cache.py``) and the table
  re-counted: over the bound, the least recently used go; a plan now larger
  than the whole bound is dropped. (PFNN Flat09's plan grows 2.97 -> 3.45 MB
  on its first compression.) Only arrays are counted: a plan's Python objects
  (dicts of floats, names) are not (on Flat09's first compression tracemalloc
  sees 613 KB retained for 481 KB of arrays); a stored motion's decoded data is
  also its plan's ``raw``, one buffer counted in both entries (that errs on
  the safe side).
- **Thread safe**: the synchronous operations run in a thread pool; one lock
  guards the table. A plan is built outside the lock (it takes tens of
  milliseconds), once per key: a thread that misses on a key another is
  building waits for that build and shares its plan (a game server's first
  burst of lengths for one clip analyses it once). If that build raises, each
  waiter builds its own (and raises, or answers, as without a cache); nothing
  half-built is ever kept. What the core adds to a plan on first use it adds
  whole, when made (a race there computes the same thing twice).
- **Where it is used**: the API process's synchronous ``POST /v1/retime``
  (``service.operations`` asks :func:`plan_for_request`) and ``POST
  /v1/motions?analyse=true`` (built eagerly on upload). The cache reaches the
  operation through a context variable that :class:`AnalysisCacheMiddleware`
  sets for each HTTP request of the app that owns it, so two apps in one
  process never share a cache and code outside a request (the CLI, the job
  workers) runs without one. Jobs run in worker processes: a cache there would
  be one per process, and they compute without a plan (the same answer).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, fields, is_dataclass
from typing import Any, Callable, Iterator, Mapping, Sequence

import anyio
import anyio.to_thread
import numpy as np
import orjson

from motioncore import Motion, motion_from_json
from motioncore.retime import RetimePlan, prepare_retime

__all__ = [
    "AnalysisCache",
    "AnalysisCacheMiddleware",
    "analyse_upload",
    "analysis_cache_scope",
    "CacheStats",
    "analysis_key",
    "content_digest",
    "plan_nbytes",
    "plan_for_request",
    "decode_stored",
]

_CURRENT: ContextVar["AnalysisCache | None"] = ContextVar("cadence_analysis_cache", default=None)
# The (key, plan)s this request's retimes used: measured again when it ends.
_USED: ContextVar["list[tuple[str, Any]] | None"] = ContextVar("cadence_analysis_plans_used", default=None)


def content_digest(motion: Motion) -> str:
    """SHA-256 (hex) of what ``prepare_retime`` reads of ``motion``: the data
    (bytes and shape, as float64), the channel names, the frame time and the
    skeleton (its joints' names, parents, offsets, channels and end sites)."""
    data = np.ascontiguousarray(motion.data, dtype=np.float64)
    # SHA-256: twice blake2b's speed here (CPU SHA extensions: 0.25 ms for a
    # 524-frame walk's 0.4 MB), and no practical collisions (even one would be a
    # 422 from the core's own check, never another motion's answer).
    h = hashlib.sha256()
    h.update(orjson.dumps([list(data.shape), list(motion.channels), float(motion.frame_time).hex(),
                           _skeleton_facts(motion)]))
    h.update(memoryview(data).cast("B"))
    return h.hexdigest()


def _skeleton_facts(motion: Motion) -> list[Any] | None:
    # The plan depends on the skeleton: the feet stage's input side and what a
    # pace clip's compression or stretch poses by FK (hips heading, feet, the
    # joins' foot dips). The same data on a rig with longer legs once got the
    # first rig's plan: PFNN Flat09 x0.5 came out up to 355 units off.
    skeleton = motion.skeleton
    if skeleton is None:
        return None
    return [[j.name, j.parent, list(j.offset), list(j.channels), None if j.end_site is None else list(j.end_site)]
            for j in skeleton.joints]


def analysis_key(motion: Motion, *, method: str, groups: Mapping[str, Sequence[str]] | None,
                 digest: str | None = None) -> str:
    """The content key of ``motion``'s plan for ``method`` and ``groups`` (hex):
    its :func:`content_digest` (``digest``, when the caller has it), the method
    and the groups (in their given order: the report lists the groups in that
    order)."""
    content = digest if digest is not None else content_digest(motion)
    return hashlib.sha256(orjson.dumps([content, method, groups])).hexdigest()


# Leaves that hold no array: skipped by exact type before anything else (a cold
# request measures a new plan of some 650 objects, most of them names and numbers).
_ATOMS = frozenset({str, bytes, int, float, complex, bool, type(None), type, np.float64,
                    np.int64, np.bool_})


def plan_nbytes(plan: Any) -> int:
    """Bytes of the NumPy arrays ``plan`` holds (each buffer counted once: a
    view counts as the array it views). Walks dataclasses, objects' attributes,
    mappings and sequences; anything else counts 0."""
    seen: set[int] = set()
    total = 0
    stack = [plan]
    while stack:
        obj = stack.pop()
        if type(obj) in _ATOMS or id(obj) in seen:
            continue
        seen.add(id(obj))
        if isinstance(obj, np.ndarray):
            root = obj
            while isinstance(root.base, np.ndarray):
                root = root.base
            if root is not obj:
                if id(root) in seen:
                    continue
                seen.add(id(root))
            total += root.nbytes
        elif isinstance(obj, (list, tuple, set, frozenset)):
            stack.extend(obj)
        elif isinstance(obj, (dict, Mapping)):
            stack.extend(obj.keys())
            stack.extend(obj.values())
        elif isinstance(obj, (str, bytes, int, float, complex, bool, type)):  # their subclasses
            continue
        elif hasattr(obj, "__dict__"):  # a dataclass's fields, and what it keeps on first use
            stack.extend(vars(obj).values())
        elif is_dataclass(obj):  # slots
            stack.extend(getattr(obj, f.name) for f in fields(obj))
    return total


_MOTION = "motion:"  # the key prefix of decoded stored motions (plan keys are hex digests)


@dataclass(frozen=True)
class _Decoded:
    """A stored motion as the cache keeps it: decoded, with its content digest
    (so a warm request by id hashes nothing: 0.26 ms of a 524-frame walk)."""

    motion: Motion
    digest: str


class _Build:
    """A plan being built by one thread; the others missing on its key wait."""

    def __init__(self) -> None:
        self.done = threading.Event()
        self.plan: RetimePlan | None = None  # None once done: the build raised
        self.kept = False


@dataclass(frozen=True)
class CacheStats:
    """``hits``/``misses``: plan look-ups; ``motion_hits``/``motion_misses``:
    decoded stored motions; ``entries`` and ``nbytes`` count both kinds."""

    entries: int
    plans: int
    nbytes: int
    max_bytes: int
    hits: int
    misses: int
    motion_hits: int
    motion_misses: int
    evictions: int
    # Misses that waited for another thread's build of the same key (and used its plan).
    shared_builds: int = 0
    # Re-measures (after a request) that found a kept plan had grown or shrunk.
    regrown: int = 0


class AnalysisCache:
    """Least-recently-used :class:`RetimePlan`s by content key, at most
    ``max_bytes`` in all (0: off; a plan larger than the bound is used for its
    request and not kept)."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max(0, int(max_bytes))
        self._lock = threading.Lock()
        # Plans by content key, and decoded stored motions by "motion:<id>".
        self._plans: OrderedDict[str, tuple[Any, int]] = OrderedDict()
        self._nbytes = 0
        self._counts = {"hits": 0, "misses": 0, "motion_hits": 0, "motion_misses": 0, "evictions": 0,
                        "shared_builds": 0, "regrown": 0}
        # Keys being built now, each with the event its waiters wait on.
        self._building: dict[str, _Build] = {}

    @property
    def enabled(self) -> bool:
        return self.max_bytes > 0

    def get(self, key: str) -> Any:
        with self._lock:
            entry = self._plans.get(key)
            kind = "motion_" if key.startswith(_MOTION) else ""
            self._counts[kind + ("misses" if entry is None else "hits")] += 1
            if entry is None:
                return None
            self._plans.move_to_end(key)
            return entry[0]

    def put(self, key: str, plan: Any) -> bool:
        """Keep ``plan`` (or a decoded motion) under ``key``, evicting the least
        recently used; False when it is larger than the whole bound (not kept)."""
        size = plan_nbytes(plan)
        if size > self.max_bytes:
            return False
        with self._lock:
            if key in self._plans:  # another thread built it meanwhile: keep theirs
                self._plans.move_to_end(key)
                return True
            self._plans[key] = (plan, size)
            self._nbytes += size
            self._evict_over_bound()
            return True

    def _evict_over_bound(self) -> None:
        # (Under the lock.) The least recently used first.
        while self._nbytes > self.max_bytes:
            _, (_, evicted) = self._plans.popitem(last=False)
            self._nbytes -= evicted
            self._counts["evictions"] += 1

    def remeasure(self, used: Sequence[tuple[str, Any]]) -> None:
        """Count again the kept plans in ``used`` (``(key, plan)``s a request
        retimed with): a plan the core grew on first use (see the module
        docstring) is counted at its size now, and the table evicts down to
        the bound; one now larger than the whole bound is dropped."""
        for key, plan in dict(used).items():
            try:
                size = plan_nbytes(plan)
            except RuntimeError:  # another thread grew a dict as it was walked: the next request measures it
                continue
            with self._lock:
                entry = self._plans.get(key)
                if entry is None or entry[0] is not plan or entry[1] == size:
                    continue
                self._counts["regrown"] += 1
                if size > self.max_bytes:
                    del self._plans[key]
                    self._nbytes -= entry[1]
                    self._counts["evictions"] += 1
                    continue
                self._plans[key] = (plan, size)  # (an OrderedDict keeps its place)
                self._nbytes += size - entry[1]
                self._evict_over_bound()

    def prepare(self, motion: Motion, *, method: str = "auto",
                groups: Mapping[str, Sequence[str]] | None = None,
                motion_id: str | None = None) -> tuple[RetimePlan, bool]:
        """``(plan, kept)``: the cached plan of ``motion``, or one built now
        (kept when the cache is on and it fits). ``motion_id``: ``motion`` is
        that stored motion as :meth:`stored_motion` decoded it (its digest is
        then the one kept with it). Raises what ``prepare_retime`` raises."""
        return self._prepare(motion, method=method, groups=groups, motion_id=motion_id)[1:]

    def _prepare(self, motion: Motion, *, method: str, groups: Mapping[str, Sequence[str]] | None,
                 motion_id: str | None) -> tuple[str, RetimePlan, bool]:
        """:meth:`prepare`'s answer after its key ("" when the cache is off)."""
        if not self.enabled:
            return "", prepare_retime(motion, method=method, groups=groups), False
        key = analysis_key(motion, method=method, groups=groups, digest=self._digest(motion, motion_id))
        return (key, *self._keyed(key, lambda: prepare_retime(motion, method=method, groups=groups)))

    def _keyed(self, key: str, build: Callable[[], RetimePlan]) -> tuple[RetimePlan, bool]:
        """``(plan, kept)`` for ``key``: kept, or built by ``build`` once
        however many threads miss on it at once (they wait and share it)."""
        with self._lock:
            entry = self._plans.get(key)
            if entry is not None:
                self._counts["hits"] += 1
                self._plans.move_to_end(key)
                return entry[0], True
            self._counts["misses"] += 1
            pending = self._building.get(key)
            if pending is None:
                pending = self._building[key] = _Build()
                owner = True
            else:
                owner = False
        if not owner:
            pending.done.wait()
            if pending.plan is None:  # that build raised: ours raises, or is kept, as without a wait
                plan = build()
                return plan, self.put(key, plan)
            with self._lock:
                self._counts["shared_builds"] += 1
            return pending.plan, pending.kept
        try:
            plan = build()
            pending.kept = self.put(key, plan)  # before the waiters wake: no third build
            pending.plan = plan
        finally:
            with self._lock:
                del self._building[key]
            pending.done.set()
        return plan, pending.kept

    def plan(self, motion: Motion, *, method: str = "auto",
             groups: Mapping[str, Sequence[str]] | None = None,
             motion_id: str | None = None) -> RetimePlan | None:
        """The plan a request retimes ``motion`` with (cached, or built now and
        kept when it fits); None when the cache is off or the analysis raised:
        then ``retime`` runs its own and raises the error itself (or needs no
        analysis: factor 1), exactly as without a cache."""
        if not self.enabled:
            return None
        try:
            key, plan, kept = self._prepare(motion, method=method, groups=groups, motion_id=motion_id)
        except Exception:  # noqa: BLE001 - see above: the answer, or the error, is the one without a cache
            return None
        used = _USED.get()
        if kept and used is not None:  # measured again when the request ends: the retime may grow it
            used.append((key, plan))
        return plan

    def stored_motion(self, stored: Any) -> Motion:
        """The decoded Motion of ``stored`` (a ``StoredMotion``), cached by its
        id beside the plans and within the same bound: a warm request then
        skips the JSON decode and the motion's validation (about a quarter of
        its server CPU on a 524-frame walk), and the plan built from this very
        Motion is matched by identity."""
        key = _MOTION + stored.motion_id
        decoded = self.get(key)
        if decoded is None:
            motion = motion_from_json(orjson.loads(stored.payload))
            decoded = _Decoded(motion, content_digest(motion))
            self.put(key, decoded)
        return decoded.motion

    def _digest(self, motion: Motion, motion_id: str | None) -> str | None:
        """The digest kept with stored motion ``motion_id``, when ``motion`` is
        the very object decoded for it (else None: the caller hashes)."""
        if motion_id is None:
            return None
        with self._lock:  # a look, not a use: no hit counted, no reordering
            entry = self._plans.get(_MOTION + motion_id)
        decoded = entry[0] if entry is not None else None
        return decoded.digest if decoded is not None and decoded.motion is motion else None

    def clear(self) -> None:
        with self._lock:
            self._plans.clear()
            self._nbytes = 0

    def stats(self) -> CacheStats:
        with self._lock:
            plans = sum(not key.startswith(_MOTION) for key in self._plans)
            return CacheStats(entries=len(self._plans), plans=plans, nbytes=self._nbytes,
                              max_bytes=self.max_bytes, **self._counts)


def decode_stored(stored: Any) -> Motion:
    """The Motion of a stored record (``service.store.base.StoredMotion``):
    ``motion_from_json`` of its payload, kept by the request's cache under its
    id (content-addressed: an id always names the same payload; the store is
    still asked for the record each time, so a deleted motion is a 404)."""
    cache = _CURRENT.get()
    if cache is None or not cache.enabled:
        return motion_from_json(orjson.loads(stored.payload))
    return cache.stored_motion(stored)


def plan_for_request(motion: Motion, *, method: str, groups: Mapping[str, Sequence[str]] | None,
                     motion_id: str | None = None) -> RetimePlan | None:
    """The plan for ``motion`` (stored motion ``motion_id``, when it is one)
    from the cache of the HTTP request being served, or None outside one (CLI,
    job workers) or when the cache is off."""
    cache = _CURRENT.get()
    if cache is None:
        return None
    return cache.plan(motion, method=method, groups=groups, motion_id=motion_id)


def analyse_upload(cache: AnalysisCache, motion: Motion) -> dict[str, Any]:
    """``POST /v1/motions?analyse=true``: build ``motion``'s plan for the
    default retime (method ``auto``, no groups) and keep it. Returns the
    upload answer's ``analysis``: ``{"method", "kept", "plan_bytes", "reason"}``
    (``reason`` says why a plan was not kept). Raises the core's error for a
    motion it cannot analyse (a 422 before anything is stored)."""
    if not cache.enabled:
        return {"method": "auto", "kept": False, "plan_bytes": None,
                "reason": "the analysis cache is off (CADENCE_ANALYSIS_CACHE_MB=0): each retime analyses"}
    plan, kept = cache.prepare(motion, method="auto", groups=None)
    size = plan_nbytes(plan)
    reason = None if kept else (f"the plan ({size} bytes) is larger than the whole cache "
                                f"({cache.max_bytes} bytes, CADENCE_ANALYSIS_CACHE_MB)")
    return {"method": "auto", "kept": kept, "plan_bytes": size, "reason": reason}


@contextmanager
def analysis_cache_scope(cache: AnalysisCache | None) -> Iterator[AnalysisCache | None]:
    """Make ``cache`` the one :func:`plan_for_request` and :func:`decode_stored`
    use in this context, and measure again the plans used in it when it ends
    (a job worker process could do it around its jobs with a cache of its own;
    the middleware re-measures in a worker thread instead)."""
    with _plans_used_scope(cache) as used:
        yield cache
    if cache is not None and used:
        cache.remeasure(used)


@contextmanager
def _plans_used_scope(cache: AnalysisCache | None) -> Iterator[list[tuple[str, Any]]]:
    """``cache`` current in this context; yields the list of ``(key, plan)``s
    its retimes use (:meth:`AnalysisCache.plan`), to re-measure after."""
    token = _CURRENT.set(cache)
    used: list[tuple[str, Any]] = []
    used_token = _USED.set(used)
    try:
        yield used
    finally:
        _USED.reset(used_token)
        _CURRENT.reset(token)


class AnalysisCacheMiddleware:
    """Pure ASGI: makes ``cache`` the one :func:`plan_for_request` sees while
    this app serves an HTTP request (a context variable, which the thread hop
    of the synchronous operations carries along). After the answer, the plans
    the request used are measured again in a worker thread (0.4-1 ms of a
    large plan's walk; never on the event loop), and the request ends when
    that is done, so the bound holds from one request to the next."""

    def __init__(self, app: Any, cache: AnalysisCache) -> None:
        self.app = app
        self.cache = cache

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        with _plans_used_scope(self.cache) as used:
            try:
                await self.app(scope, receive, send)
            finally:
                if used:
                    # Shielded: a client that hung up still leaves the table counted right.
                    with anyio.CancelScope(shield=True):
                        await anyio.to_thread.run_sync(self.cache.remeasure, list(used))
