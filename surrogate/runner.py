"""Run a DOE's physics on a local process pool or a Dask cluster, into a run store.

Pending runs (those not already stored as successful) are sorted by corrosion
state and cut into chunks; each chunk is one batched physics call in a worker
(:func:`evaluate_runs`), which builds, and caches per process, the corroded
bridge of each corrosion state. Before a chunk is computed its runs are
claimed in the store (:meth:`surrogate.store.RunStore.claim`), so two DOEs on
one store share the work instead of both computing every run; runs another
DOE holds are waited for, and taken over if that DOE dies. Results come back
to this process, which writes each run to the store in its own transaction as
soon as its chunk finishes. Ctrl-C stops the DOE cleanly: what finished is
kept, and the same command resumes. Local worker processes die with this
process, even when it is killed with SIGKILL. The same chunks go to a Dask
``distributed`` cluster when a scheduler address or a client is given, and
give the same numbers.

What a run's result depends on besides its own inputs and seed is gathered
in one place, :func:`run_settings`; the physics model version
(:mod:`surrogate.version`) hashes exactly that, so every input that changes a
result is either in the run's key or in the store's model version.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass

from physics.errors import InputError

from ._pools import make_pool
from .evaluate import RUN_INPUTS, RunSettings, evaluate_runs, run_settings

__all__ = [
    "DoeReport",
    "RunSettings",
    "run_doe",
    "run_settings",
    "evaluate_runs",
    "pending_runs",
    "run_validation_doe",
    "RUN_INPUTS",
]

log = logging.getLogger(__name__)

_REQUIRED = ("speed_mps", "log_phi_n0", "penetration_um", "vehicle")


@dataclass(frozen=True)
class DoeReport:
    """What a DOE call did.

    ``n_cached``: design rows already stored as successful (or repeated in the design);
    ``n_run``/``n_failed``: runs this call computed / of which failed; ``n_others``: runs
    of the design another process on the same store computed while this call waited;
    ``n_ok``: successful runs of the design in the store at the end; ``first_error``:
    the first error of a failed run of the design.
    """

    n_total: int
    n_cached: int
    n_run: int
    n_failed: int
    wall_s: float
    interrupted: bool = False
    n_others: int = 0
    n_ok: int | None = None
    first_error: str | None = None

    @property
    def runs_per_s(self) -> float:
        return self.n_run / self.wall_s if self.wall_s > 0 else math.nan

    @property
    def all_failed(self) -> bool:
        """The DOE finished and not one run of its design succeeded."""
        return self.n_total > 0 and self.n_ok == 0 and not self.interrupted

    def raise_if_interrupted(self) -> None:
        """KeyboardInterrupt if Ctrl-C stopped the call: for a caller that goes on to use
        the store, whose runs are then only those that happened to finish."""
        if self.interrupted:
            raise KeyboardInterrupt


def _design_inputs(row: dict, names: list[str], lane: int) -> dict:
    def conv(k, v):
        if k == "vehicle":
            return str(v)
        if k == "lane":
            return int(v)
        return float(v)

    out = {k: conv(k, row[k]) for k in names}
    out.setdefault("lane", int(lane))
    if row.get("antithetic", 0) == 1:  # only partner runs carry it: other keys unchanged
        out["antithetic"] = 1
    return out


def _check_antithetic(design) -> None:
    """A design's ``antithetic`` column, when it has one, holds only 0 and 1."""
    if "antithetic" in design:
        from .design import antithetic_flags

        antithetic_flags(design["antithetic"], "design column antithetic")


def pending_runs(design, names: list[str], store, *, lane: int = 0) -> list[dict]:
    """Rows of ``design`` whose run is not yet stored as successful, with their keys.

    A run's inputs are the design variables ``names`` plus ``lane`` (the design's, else
    ``lane``), so the run key always holds the lane, and ``"antithetic": 1`` for a row
    whose ``antithetic`` column is 1 (a partner run on the negated road of its seed; other
    runs' inputs and keys do not mention it). Rows repeating a key appear once.
    """
    from .store import run_key

    unknown = [n for n in names if n not in RUN_INPUTS]
    missing = [n for n in _REQUIRED if n not in names]
    if unknown or missing:
        raise InputError(
            f"design variables {list(names)}: "
            + (f"unknown {unknown} " if unknown else "")
            + (f"missing {missing} " if missing else "")
            + f"(a run takes {list(RUN_INPUTS)})"
        )
    absent = [n for n in (*names, "seed", "point_id", "replicate") if n not in design]
    if absent:
        raise InputError(f"design has no column(s) {absent}")
    _check_antithetic(design)
    done = store.done_keys()
    out, seen = [], set()
    for row in design.to_dict("records"):
        inputs = _design_inputs(row, names, lane)
        key = run_key(inputs, int(row["seed"]), store.model_version)
        if key not in done and key not in seen:
            seen.add(key)
            out.append(
                {
                    "key": key,
                    "inputs": inputs,
                    "seed": int(row["seed"]),
                    "point_id": int(row["point_id"]),
                    "replicate": int(row["replicate"]),
                }
            )
    return out


def _chunks(runs: list[dict], size: int) -> list[list[dict]]:
    runs = sorted(
        runs, key=lambda r: (r["inputs"]["penetration_um"], r["point_id"], r["replicate"])
    )
    return [runs[i : i + size] for i in range(0, len(runs), size)]


class _Scheduler:
    """Claims chunks, keeps the pool busy, writes results, waits for other DOEs' runs."""

    def __init__(self, store, pool, settings, lane, chunk_size, lease_s, poll_s, bar):
        from .store import new_owner

        self.store, self.pool, self.settings, self.lane = store, pool, settings, lane
        self.chunk_size, self.lease_s, self.poll_s, self.bar = chunk_size, lease_s, poll_s, bar
        self.owner = new_owner()
        self.in_flight: dict = {}
        self.waiting: dict[str, dict] = {}
        self.n_run = self.n_failed = self.n_others = 0
        self.first_error: str | None = None
        self._renewed = self._polled = time.monotonic()

    def run(self, chunks: deque) -> None:
        while chunks or self.in_flight or self.waiting:
            while chunks and len(self.in_flight) < self.pool.capacity:
                self._start(chunks.popleft())
            if self.in_flight:
                timeout = min(self.poll_s, self.lease_s / 4)
                for f in self.pool.wait(list(self.in_flight), timeout):
                    self._record(self.in_flight.pop(f), f.result())
            elif self.waiting and not chunks:
                time.sleep(self.poll_s)
            now = time.monotonic()
            if self.waiting and (not self.in_flight or now - self._polled > self.poll_s):
                self._polled = now
                chunks.extend(self._recheck_waiting())
            if now - self._renewed > self.lease_s / 4:
                self._renewed = now
                self.store.renew(self.owner, self.lease_s)

    def _start(self, chunk: list[dict]) -> None:
        state = self.store.claim([r["key"] for r in chunk], self.owner, self.lease_s)
        mine = [r for r in chunk if state[r["key"]] == "mine"]
        for r in chunk:
            if state[r["key"]] == "busy":
                self.waiting[r["key"]] = r
            elif state[r["key"]] == "ok":  # stored by another DOE since this one started
                self._others(1)
        if mine:
            fut = self.pool.submit(evaluate_runs, self.settings, mine, self.lane)
            self.in_flight[fut] = mine

    def _recheck_waiting(self) -> list[list[dict]]:
        state = self.store.claim(list(self.waiting), self.owner, self.lease_s, retry_failed=False)
        taken = []
        for k, s in state.items():
            if s == "busy":
                continue
            r = self.waiting.pop(k)
            if s == "mine":  # its owner died or let the claim expire
                taken.append(r)
            else:
                self._others(1)
        return [taken[i : i + self.chunk_size] for i in range(0, len(taken), self.chunk_size)]

    def _others(self, n: int) -> None:
        self.n_others += n
        if self.bar is not None:
            self.bar.update(n)

    def _record(self, chunk, results) -> None:
        for run, res in zip(chunk, results, strict=True):
            self.store.put(
                run["key"],
                inputs=run["inputs"],
                seed=run["seed"],
                outputs=res["outputs"],
                status=res["status"],
                error=res["error"],
                wall_time_s=res["wall_time_s"],
                point_id=run["point_id"],
                replicate=run["replicate"],
                owner=self.owner,
            )
            self.n_run += 1
            if res["status"] != "ok":
                self.n_failed += 1
                self.first_error = self.first_error or res["error"]
        if self.bar is not None:
            self.bar.update(len(chunk))


def run_doe(
    scenario,
    design,
    store,
    *,
    names: list[str],
    workers: int = 1,
    scheduler: str | None = None,
    client=None,
    chunk_size: int = 64,
    lane: int = 0,
    progress: bool = True,
    lease_s: float = 600.0,
    poll_s: float = 0.5,
) -> DoeReport:
    """Run every design row not yet in ``store``; write each result as it arrives.

    Parameters
    ----------
    scenario : the scenario (bridge, vehicles, solver, ...).
    design : DataFrame from :meth:`surrogate.design.DesignSpace.design`.
    store : an open :class:`surrogate.store.RunStore`.
    names : the design variables (the store key's inputs, with ``lane``).
    workers : local processes (1: in this process, using all cores in the kernel).
    scheduler, client : a Dask scheduler address (``tcp://host:port``) or a
        ``distributed.Client``; then the chunks run on that cluster.
    chunk_size : runs per batched physics call.
    lane : the lane of every run when the design does not vary it.
    lease_s : how long a claim on a chunk lasts without renewal (s); renewed every
        ``lease_s / 4`` while this call works, so it must exceed one chunk's compute
        time. Claims of a dead process on this host lapse at once.
    poll_s : how often runs claimed by another DOE are checked (s).

    Returns
    -------
    DoeReport
        ``all_failed`` is true when not one run of the design succeeded; then
        ``first_error`` says why (a partial failure is logged as a warning).
    """
    if int(workers) < 1:
        raise InputError(f"workers must be >= 1, got {workers}")
    if int(chunk_size) < 1:
        raise InputError(f"chunk_size must be >= 1, got {chunk_size}")
    if not (lease_s > 0 and poll_s > 0):
        raise InputError(f"lease_s and poll_s must be > 0, got {lease_s}, {poll_s}")
    t_start = time.perf_counter()
    settings = run_settings(scenario)
    todo = pending_runs(design, names, store, lane=lane)
    n_total = len(design)
    n_cached = n_total - len(todo)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="run", desc="physics runs", smoothing=0.1)
    pool = None
    sched = None
    interrupted = False
    try:
        pool = make_pool(int(workers), scheduler, client)
        sched = _Scheduler(store, pool, settings, lane, int(chunk_size), lease_s, poll_s, bar)
        sched.run(deque(_chunks(todo, int(chunk_size))))
    except KeyboardInterrupt:
        interrupted = True
        n = 0 if sched is None else sched.n_run
        # the caller reports it (RunReport.interrupted); a log line here would be a second one
        log.info("interrupted: %d runs of this call were stored; run again to resume", n)
    finally:
        if pool is not None:
            pool.close(interrupted)
        if sched is not None:
            store.release(sched.owner)
        if bar is not None:
            bar.close()
    n_ok, first_error = _outcome(store, todo, n_cached, sched)
    if sched is not None and 0 < sched.n_failed and n_ok > 0:  # all failed: see all_failed
        log.warning(
            "%d of %d runs failed; first error: %s", sched.n_failed, sched.n_run, first_error
        )
    return DoeReport(
        n_total,
        n_cached,
        0 if sched is None else sched.n_run,
        0 if sched is None else sched.n_failed,
        time.perf_counter() - t_start,
        interrupted,
        n_others=0 if sched is None else sched.n_others,
        n_ok=n_ok,
        first_error=first_error,
    )


def _outcome(store, todo, n_cached, sched) -> tuple[int, str | None]:
    """Successful runs of the design now stored, and the first error of a failed one."""
    status = store.status_of(r["key"] for r in todo)
    n_ok = n_cached + sum(s == "ok" for s, _ in status.values())
    first = None if sched is None else sched.first_error
    if first is None:
        first = next((e for s, e in status.values() if s == "failed"), None)
    return n_ok, first


def run_validation_doe(scenario, path, *, config=None, progress: bool = False):
    """The fresh validation DOE of ``[surrogate] validation_points`` x
    ``validation_replicates`` (Sobol' points, ``validation_seed``) run into its own store
    at ``path``; its runs (only this design's, whatever else the store holds) as a
    DataFrame, or None when it has no points.

    ``config``: a :class:`surrogate.surrogate_config.SurrogateConfig` (default: the
    scenario's). ``bridgelife train`` and the report both validate on it.
    """
    from .config import DoeConfig
    from .design import DesignSpace
    from .store import RunStore
    from .surrogate_config import SurrogateConfig
    from .version import physics_model_version

    cfg = config or SurrogateConfig.from_scenario(scenario)
    if cfg.validation_points == 0:
        return None
    doe = DoeConfig.from_scenario(scenario)
    space = DesignSpace.from_scenario(scenario, doe)
    # uniform over the box and without antithetic partners (its point metrics would leave
    # them out), whatever [doe] edge_weight and antithetic_below_phi_n0 make of training
    design = space.design(
        cfg.validation_points, cfg.validation_replicates, method="sobol", seed=cfg.validation_seed
    )
    from .store import run_key

    with RunStore(path, physics_model_version(scenario)) as st:
        run_doe(scenario, design, st, names=space.names, chunk_size=doe.chunk_size,
                progress=progress).raise_if_interrupted()  # fmt: skip
        df = st.to_frame()
        # only this design's runs: a store kept from a larger DOE or another seed holds more
        keys = {
            run_key(_design_inputs(row, space.names, 0), int(row["seed"]), st.model_version)
            for row in design.to_dict("records")
        }
        return df[df["key"].isin(keys)].reset_index(drop=True)
