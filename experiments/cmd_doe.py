"""``bridgelife doe [run|status|export]``: physics DOE into a resumable run store."""

from __future__ import annotations

import argparse
import logging
import sys

from .common import emit, scenario
from .outputs import write_atomic

log = logging.getLogger("bridgelife")

__all__ = ["add_parser", "cmd_doe", "action_parser"]


#: Options (argparse dest -> default) and the actions they apply to.
_OPTIONS = {
    "n": (None, {"run"}),
    "replicates": (None, {"run"}),
    "method": (None, {"run"}),
    "augment": (0, {"run"}),
    "scheduler": (None, {"run"}),
    "workers": (1, {"run"}),
    "chunk": (None, {"run"}),
    "no_progress": (False, {"run"}),
    "seed": (None, {"run"}),
    "config": (None, {"run", "status"}),
    "parquet": (None, {"export"}),
    "csv": (None, {"export"}),
}


def _check_action_options(args) -> None:
    """Refuse an option given to an action that would ignore it (one line naming it)."""
    from physics import InputError

    bad = [
        "--" + dest.replace("_", "-")
        for dest, (default, actions) in _OPTIONS.items()
        if args.action not in actions and getattr(args, dest, default) != default
    ]
    if bad:
        allowed = sorted(
            "--" + d.replace("_", "-") for d, (_, a) in _OPTIONS.items() if args.action in a
        )
        raise InputError(
            f"doe {args.action} does not use {', '.join(bad)} (it takes --store, --json"
            f"{', ' + ', '.join(allowed) if allowed else ''})"
        )


def cmd_doe(args) -> int:
    from physics import InputError
    from surrogate.store import RunStore

    if args.action is None:
        args.action = "run"
    _check_action_options(args)
    if args.action == "status":
        if not args.store.exists():
            raise InputError(f"run store {str(args.store)!r} does not exist")
        with RunStore(args.store, readonly=True) as st:
            out = {
                "store": str(args.store),
                "model_version": st.meta("model_version"),
                **st.counts(),
                "claimed": len(st.claims()),
                "antithetic": st.n_antithetic(),
                "size_bytes": args.store.stat().st_size,
            }
            if args.config is not None:
                from surrogate.version import physics_model_version

                out["matches_config"] = out["model_version"] == physics_model_version(
                    scenario(args)
                )
        emit(out, args.json)
        return 0
    if args.action == "export":
        if args.parquet is None and args.csv is None:
            raise InputError("doe export needs --parquet FILE and/or --csv FILE")
        if not args.store.exists():
            raise InputError(f"run store {str(args.store)!r} does not exist")
        with RunStore(args.store, readonly=True) as st:
            df = st.to_frame()
        if args.parquet is not None:
            write_atomic(args.parquet, lambda p: df.to_parquet(p, index=False))
        if args.csv is not None:
            write_atomic(args.csv, lambda p: df.to_csv(p, index=False))
        n = len(df)
        emit(
            {
                "store": str(args.store),
                "rows": n,
                "parquet": str(args.parquet or ""),
                "csv": str(args.csv or ""),
            },
            args.json,
        )
        return 0
    return _doe_run(args)


def _doe_run(args) -> int:
    import pandas as pd

    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace
    from surrogate.runner import run_doe
    from surrogate.store import RunStore
    from surrogate.version import physics_model_version

    _check_run_options(args)
    sc = scenario(args)
    doe = DoeConfig.from_scenario(
        sc,
        n_points=args.n,
        replicates=args.replicates,
        method=args.method,
        seed=args.seed,
        chunk_size=args.chunk,
    )
    space = DesignSpace.from_scenario(sc, doe)
    design = space.design_of(doe)
    with RunStore(args.store, physics_model_version(sc)) as st:
        if args.augment:
            design = pd.concat(
                [design, _augmented(space, doe, st, design, args.augment)], ignore_index=True
            )
        rep = run_doe(
            sc,
            design,
            st,
            names=space.names,
            workers=args.workers,
            scheduler=args.scheduler,
            chunk_size=doe.chunk_size,
            progress=not args.no_progress and sys.stderr.isatty(),
        )
        counts = st.counts()
        n_anti_store = st.n_antithetic()
    n_anti = int(design["antithetic"].sum()) if "antithetic" in design else 0
    # successful runs of the store outside this design; rep.n_ok counts a design row that
    # repeats another's run key (same inputs and seed: one run) once more
    cols = [*space.names, "seed", *(["antithetic"] if "antithetic" in design else [])]
    n_repeated = len(design) - len(design.drop_duplicates(cols))
    foreign = counts["ok"] - (rep.n_ok - n_repeated)
    out = {
        "store": str(args.store),
        "design_runs": rep.n_total,
        "design_antithetic": n_anti,
        "already_stored": rep.n_cached,
        "run_now": rep.n_run,
        "failed_now": rep.n_failed,
        "wall_s": rep.wall_s,
        "runs_per_s": rep.runs_per_s,
        "run_by_others": rep.n_others,
        "design_ok": rep.n_ok,
        "first_error": rep.first_error or "",
        "interrupted": rep.interrupted,
        "store_ok": counts["ok"],
        "store_failed": counts["failed"],
        "store_antithetic": n_anti_store,
        "store_ok_not_in_design": foreign,
    }
    if foreign > 0 and not rep.interrupted:
        log.warning(
            "%d successful run(s) of the store are not in this design (points of an earlier "
            "--augment, or another design's: other [doe] settings, e.g. "
            "antithetic_below_phi_n0 or n_points); training on the store uses them too",
            foreign,
        )
    if rep.interrupted:  # one line on stderr, nothing on stdout (a partial summary misleads)
        print(
            f"bridgelife: interrupted: {rep.n_run} finished runs of this call are stored; run "
            "the same command to resume",
            file=sys.stderr,
        )
        return 130
    emit(out, args.json)
    if rep.all_failed:
        why = " ".join(str(rep.first_error).split())
        print(
            f"bridgelife: error: all {rep.n_total} runs of the DOE failed; first error: {why}",
            file=sys.stderr,
        )
        return 1
    return 0


def _check_run_options(args) -> None:
    """Refuse bad ``doe run`` counts before anything is read or created (the store included)."""
    from physics import InputError

    for opt, v, least in (
        ("--workers", args.workers, 1),
        ("--n", args.n, 1),
        ("--replicates", args.replicates, 1),
        ("--chunk", args.chunk, 1),
        ("--augment", args.augment, 0),
    ):
        if v is not None and int(v) < least:
            raise InputError(f"{opt} must be >= {least}, got {v}")


def _augmented(space, doe, store, design, k: int):
    """K D-optimal new points, given the stored and designed points, with replicates (and
    their antithetic partners under ``[doe] antithetic_below_phi_n0``)."""
    from surrogate.augment import augment_design
    from surrogate.design import add_antithetic

    have = store.to_frame()
    new = augment_design(
        space,
        design if have.empty else have,
        k,
        replicates=doe.replicates,
        seed=doe.seed,
        first_point_id=int(max(design.point_id.max(), -1 if have.empty else have.point_id.max()))
        + 1,
    )
    if doe.antithetic_below_phi_n0 is None:
        return new
    return add_antithetic(new, doe.antithetic_below_phi_n0, doe.replicates, warn=False)


def add_parser(sub):
    """The ``doe`` subcommand and its options."""
    from .common import add_common

    doe = sub.add_parser(
        "doe",
        add_help=False,
        help="design of experiments: run physics into a resumable store",
        description="Run the physics on a space-filling design over speed, ln phi(n0), "
        "corrosion penetration and vehicle type (with road-phase replicates), in "
        "parallel, into a SQLite run store that an interrupted run resumes from. "
        "'doe status' summarises a store, 'doe export' writes it to parquet/CSV. "
        "Every option applies to run, except: status takes only --store, --config (then it "
        "says whether the store matches the scenario) and --json; export takes only "
        "--store, --parquet, --csv and --json. An option an action does not use is refused. "
        "'doe ACTION --help' lists the options of one action. The design itself comes from "
        "the scenario's [doe] table (n_points, replicates, ranges, edge_weight, and "
        "antithetic_below_phi_n0: a partner run on the negated road of each replicate's seed "
        "for the points smoother than that phi(n0); see README).",
    )
    doe.add_argument(
        "-h", "--help", action=_ActionHelp, help="show this help (or one action's) and exit"
    )
    doe.add_argument(
        "action",
        nargs="?",
        default=None,
        choices=["run", "status", "export"],
        help="run (default), status or export",
    )
    add_common(doe, seed_default=None)
    _add_design_options(doe)
    _add_store_options(doe)
    doe.set_defaults(func=cmd_doe)
    return doe


#: What each action does (the description of its own help).
_ACTION_HELP = {
    "run": "Run the physics on a space-filling design over speed, ln phi(n0), corrosion "
    "penetration and vehicle type (with road-phase replicates) into the run store; an "
    "interrupted run resumes from the store. 'bridgelife doe' alone is 'doe run'.",
    "status": "Summarise a run store: its physics model version, the runs by status, claims "
    "and size; with --config, whether the store matches that scenario.",
    "export": "Write the successful runs of a run store to a parquet and/or CSV file (written "
    "atomically: an existing file is replaced only by a complete one).",
}

#: Options every action takes.
_COMMON = ("store", "json", "verbose")


class _ActionHelp(argparse.Action):
    """``-h/--help`` of ``doe``: the options of the action given before it, else the whole help.

    argparse has matched the positional action by the time it reaches ``--help``
    (``doe status --help``); ``doe --help`` leaves it unset (None).
    """

    def __init__(self, option_strings, dest, help=None):
        super().__init__(
            option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, nargs=0, help=help
        )

    def __call__(self, parser, namespace, values, option_string=None):
        action = getattr(namespace, "action", None)
        if action is None:
            parser.print_help()
        else:
            action_parser(parser, action).print_help()
        parser.exit()


def action_parser(doe: argparse.ArgumentParser, action: str) -> argparse.ArgumentParser:
    """A parser (for its help text) holding only the options ``doe ACTION`` takes."""
    p = argparse.ArgumentParser(
        prog=f"{doe.prog} {action}", description=_ACTION_HELP[action], add_help=False
    )
    p._add_action(next(a for a in doe._actions if isinstance(a, _ActionHelp)))
    for a in doe._actions:
        takes = a.dest in _COMMON or action in _OPTIONS.get(a.dest, (None, ()))[1]
        if a.option_strings and takes:
            p._add_action(a)
    return p


def _add_design_options(doe) -> None:
    doe.add_argument(
        "--n", type=int, default=None, metavar="N", help="design points (default [doe] n_points)"
    )
    doe.add_argument(
        "--replicates",
        type=int,
        default=None,
        metavar="R",
        help="road-phase replicates per point (default [doe] replicates)",
    )
    doe.add_argument(
        "--method",
        choices=["sobol", "lhs"],
        default=None,
        help="space-filling design (default [doe] method)",
    )
    doe.add_argument(
        "--augment",
        type=int,
        default=0,
        metavar="K",
        help="also run K D-optimal points (cvxpy) from a Sobol candidate pool, "
        "given the points already stored",
    )


def _scheduler_arg(text: str) -> str:
    """argparse ``type`` of --scheduler: a Dask address ``[tcp://]HOST:PORT``."""
    import argparse

    from physics.errors import InputError
    from surrogate._pools import check_scheduler_address

    try:
        return check_scheduler_address(text)
    except InputError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _add_store_options(doe) -> None:
    from pathlib import Path

    from .outputs import output_path

    doe.add_argument(
        "--store",
        type=Path,
        default=Path("runs.sqlite"),
        metavar="FILE",
        help="run store (SQLite; default runs.sqlite)",
    )
    doe.add_argument(
        "--scheduler",
        type=_scheduler_arg,
        default=None,
        metavar="ADDR",
        help="Dask scheduler address, e.g. tcp://127.0.0.1:8786 (default: local)",
    )
    doe.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="local worker processes (default 1: this process, all cores)",
    )
    doe.add_argument(
        "--chunk",
        type=int,
        default=None,
        metavar="K",
        help="runs per batched physics call (default [doe] chunk_size)",
    )
    doe.add_argument(
        "--parquet",
        type=output_path("parquet"),
        default=None,
        metavar="FILE",
        help="export: parquet file to write (an existing file is replaced)",
    )
    doe.add_argument(
        "--csv",
        type=output_path("csv"),
        default=None,
        metavar="FILE",
        help="export: CSV file (an existing file is replaced)",
    )
    doe.add_argument("--no-progress", action="store_true", help="no progress bar")
