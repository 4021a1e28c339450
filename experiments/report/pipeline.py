"""``bridgelife report``: scenario file -> DOE -> surrogate -> studies -> physics checks -> report.

Output folder layout::

    runs.sqlite          DOE run store (reused: stored runs are never rerun)
    points.sqlite        physics points of the speed study (reused likewise)
    model.pt             the surrogate (reused while its metadata matches)
    figures/*.png        figures
    tables/*.csv         every table of the report, in full
    report.html, report.md, summary.json

Every stage reports progress (:mod:`experiments.report.stages`).
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
import time
from pathlib import Path

from .config import load_report_inputs
from .context import ReportContext, write_json
from .document import write_report
from .stages import Stages

__all__ = ["run_report", "STAGES"]

log = logging.getLogger("bridgelife.report")

STAGES = ["DOE", "surrogate", "physics points", "physics checks", "studies", "report"]

_SECTIONS = {
    "speed": ("speed_section", "Fatigue load against speed, road class, truck and lane"),
    "road": ("road_section", "Road condition over the life, with renovations"),
    "corrosion": ("corrosion_section", "Corrosion environments"),
    "mechanism": ("mechanism_section", "Section loss vs fatigue-strength reduction"),
    "damage": ("damage_section", "Miner vs continuum damage"),
    "sensitivity": ("sensitivity_section", "Sensitivity of the life"),
}


def _study(ctx, name, failed: dict):
    """One study's section; a study that fails with a BridgeLife error becomes a section
    saying so (the other studies still run, and the command exits non-zero)."""
    from physics.errors import BridgeLifeError

    from . import studies as st
    from .document import Section

    fn, title = _SECTIONS[name]
    t = time.perf_counter()
    try:
        return getattr(st, fn)(ctx)
    except BridgeLifeError as e:
        log.error("study %s failed: %s", name, e)
        failed[name] = str(e)
        return Section(name, title, (f"This study failed and has no results: {e}",))
    finally:
        log.info("study %s: %.1f s", name, time.perf_counter() - t)


def run_report(
    config: str | Path,
    out_dir: str | Path,
    *,
    retrain: bool = False,
    progress: bool | None = None,
    studies: tuple[str, ...] | None = None,
    seed: int | None = None,
) -> dict:
    """Run the whole pipeline and write the report; returns the summary (also summary.json).

    Parameters
    ----------
    config : scenario TOML file (with optional ``[doe]``, ``[surrogate]``, ``[reliability]``,
        ``[report]``).
    out_dir : output folder (created).
    retrain : train the surrogate even if the saved one still matches.
    progress : progress bars (default: when stderr is a terminal).
    studies : run only these studies (default ``[report] studies``); the shared stages,
        the lives table, the physics checks and the discussion always run.
    seed : overrides ``[report] seed`` (the physics points' and the Sobol' sample's seed).
    """
    from physics.errors import BridgeLifeError
    from surrogate import load_torch

    from . import studies as st
    from .studies.discussion import discussion_section, lives_section
    from .studies.summary import scenario_section, validation_section

    t0 = time.perf_counter()
    sc, cfg, raw = load_report_inputs(config)
    if studies is not None or seed is not None:
        import dataclasses

        over = {"studies": tuple(studies)} if studies is not None else {}
        cfg = dataclasses.replace(cfg, **over, **({"seed": int(seed)} if seed is not None else {}))
    _check_sections(sc)
    out = Path(out_dir)
    _prepare_out(out)
    load_torch()  # before the DOE's physics kernels (see surrogate.load_torch)
    stages = Stages(STAGES, progress=progress)
    failed: dict[str, str] = {}
    show = stages.progress
    try:
        with stages.stage("DOE"):
            from .stages_model import run_doe_stage

            doe_info = run_doe_stage(sc, out / "runs.sqlite", progress=show)
        with stages.stage("surrogate"):
            from .stages_model import surrogate_stage

            model, model_info = surrogate_stage(
                sc, out / "runs.sqlite", out / "model.pt", retrain=retrain, progress=show
            )
        ctx = ReportContext(sc, raw, cfg, model, out, progress=show)
        # what the model predicts, not its file: a model validated again (new metrics in
        # model.pt, the same network) keeps the life, sensitivity and check caches
        from surrogate.persist import prediction_digest

        ctx.model_digest = prediction_digest(model)
        with stages.stage("physics points"):
            ctx.physics_points = st.physics_points(
                sc, doe_info["space"], cfg, out / "points.sqlite", progress=show
            )
            ctx.point_summary = st.speed.point_summary(ctx.physics_points, model, sc.cycles.m)
        sections = [scenario_section(ctx, doe_info), validation_section(ctx)]
        with stages.stage("physics checks"):
            from .studies.checks import checks_section, run_checks

            try:
                ctx.checks = run_checks(ctx)
            except BridgeLifeError as e:
                log.error("physics checks failed: %s", e)
                failed["checks"] = str(e)
                ctx.checks = {"error": str(e), "rounds": 0, "converged": False,
                              "reused": False, "table": None}
        with stages.stage("studies"):
            for name in cfg.studies:
                sections.append(_study(ctx, name, failed))
            if not any(r.label == "no corrosion" for r in ctx.all_runs()):
                from .variants import no_corrosion

                ctx.life("no corrosion", no_corrosion(raw))
            sections.append(lives_section(ctx))
            sections.append(checks_section(ctx))
        with stages.stage("report"):
            sections.append(discussion_section(ctx))
            summary = _summary(ctx, doe_info, model_info, stages, t0)
            summary["failed"] = failed
            sections.append(_notes_section(ctx, summary))
            paths = write_report(out, _title(sc), _meta(sc, summary), sections)
            summary["files"] = {k: str(v) for k, v in paths.items()}
    finally:
        stages.close()
    summary["stage_times_s"] = dict(stages.times)
    summary["wall_s"] = time.perf_counter() - t0
    write_json(out / "summary.json", summary)
    return summary


def _check_sections(sc) -> None:
    """Parse every later stage's section before any work (errors name the bad key)."""
    from reliability.config import reliability_config
    from surrogate.config import DoeConfig
    from surrogate.design import DesignSpace
    from surrogate.surrogate_config import SurrogateConfig

    DesignSpace.from_scenario(sc, DoeConfig.from_scenario(sc))
    SurrogateConfig.from_scenario(sc)
    reliability_config(sc)


#: Files of the report that a rerun replaces, and a byte string every one of ours holds
#: (model.pt: the surrogate file's format name, ``surrogate.persist.FORMAT``, which
#: ``torch.save`` keeps uncompressed near the start of the file).
_OWN_FILES = {"report.html": b"by bridgelife report", "report.md": b"by bridgelife report",
              "summary.json": b'"generated_utc"', "model.pt": b"bridgelife-stress-surrogate/"}


#: The run stores the report keeps in its folder (each checked up front, see _prepare_out).
_STORES = ("runs.sqlite", "points.sqlite", "validation.sqlite", "checks.sqlite")


def _prepare_out(out: Path) -> None:
    """Create the output folder; refuse (before any work) a file, a folder that cannot be
    written, or a report.html / report.md / summary.json / model.pt that bridgelife did
    not write (a rerun replaces its own)."""
    import os

    from physics.errors import InputError

    if out.exists() and not out.is_dir():
        raise InputError(f"--out {str(out)!r} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"cannot create the output folder {str(out)!r}: {e.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise InputError(f"the output folder {str(out)!r} is not writable")
    from surrogate.store import RunStore

    for name in _STORES:  # a foreign SQLite file would be refused only after earlier stages
        p = out / name
        if p.exists() or p.is_symlink():
            if not p.is_file():
                raise InputError(f"{str(p)!r} is not a run store file; it was left untouched "
                                 "(move it or choose another --out)")
            if p.stat().st_size > 0:
                RunStore(p, readonly=True).close()  # refuses a foreign file, touching nothing
    for name, mark in _OWN_FILES.items():
        p = out / name
        if not (p.exists() or p.is_symlink()):
            continue
        ours = False
        if p.is_file() and not p.is_symlink():  # never open a FIFO or device: it may block
            try:
                with open(p, "rb") as f:
                    ours = mark in f.read(1 << 16)
            except OSError:
                pass
        if not ours:
            raise InputError(
                f"{str(p)!r} was not written by bridgelife; it was left untouched "
                "(move it or choose another --out)"
            )


def _title(sc) -> str:
    name = sc.extra.get("meta", {}).get("name") if isinstance(sc.extra, dict) else None
    return f"BridgeLife fatigue-life report: {Path(sc.source).stem if not name else name}"


def _meta(sc, summary) -> str:
    return (
        f"Scenario {sc.source}; generated {summary['generated_utc']} by bridgelife report; "
        f"physics model version {summary['model_version']}."
    )


def _summary(ctx, doe_info, model_info, stages, t0) -> dict:
    from .studies.discussion import design_point_switches
    from .variants import no_corrosion

    ref = ctx.life("no corrosion", no_corrosion(ctx.raw))
    lives = {}
    for r in ctx.all_runs():
        bf = "beta_fatigue" if "beta_fatigue" in r.curve else "beta"
        lives[r.label] = {
            "life_years": r.life_years,
            "change_vs_no_corrosion": (
                None if r.life_years is None or ref.life_years is None
                else r.life_years / ref.life_years - 1.0
            ),
            "section_loss_life_years": r.section_loss_life_years,
            "system_life_years": r.system_life_years,
            "governing_mode": r.governing_mode(),
            "beta_end": float(r.curve["beta"].iloc[-1]),
            "beta_fatigue_end": float(r.curve[bf].iloc[-1]),
            "beta_decreasing": bool((r.curve["beta"].diff().dropna() <= 1e-9).all()),
            "beta_fatigue_decreasing": bool((r.curve[bf].diff().dropna() <= 1e-9).all()),
            "n_outside_box": r.n_outside_box,
        }
    return {
        "scenario": str(ctx.scenario.source),
        "generated_utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "model_version": ctx.model.model_version_,
        "target_beta": ctx.target_beta,
        "method": ctx.config.method,
        "horizon_years": float(ctx.scenario.deterioration.service_life_years),
        "doe": {
            k: doe_info.get(k)
            for k in (
                "n_design_runs", "n_antithetic", "antithetic_below_phi_n0", "n_cached", "n_run",
                "n_failed", "store_ok",
            )
        },  # fmt: skip
        "surrogate": {**model_info, "n_train_runs": ctx.model.n_train_runs_},
        "physics_points": int(len(ctx.physics_points)),
        "lives": lives,
        "checks": {
            "rounds": ctx.checks["rounds"],
            "converged": ctx.checks["converged"],
            "reused": ctx.checks["reused"],
            "error": ctx.checks.get("error"),
            "table": None if ctx.checks["table"] is None else ctx.checks["table"].to_dict("records"),
        },
        "extrapolation": list(ctx.extrapolation_notes),
        "findings": [
            {"key": f.key, "verdict": f.verdict,
             "values": {k: [r.lo, r.hi] for k, r in f.values.items()}}
            for f in ctx.findings
        ],
        "design_point_switches": {
            r.label: design_point_switches(r.curve) for r in ctx.all_runs()
            if design_point_switches(r.curve)
        },
        "stage_times_s": dict(stages.times),
    }


def _notes_section(ctx, summary):
    from .document import Section

    doe = summary["doe"]
    lines = [
        f"- DOE: {doe['n_design_runs']} design runs"
        + (
            f" ({doe['n_antithetic']} of them antithetic partners on the roads with phi(n0) "
            f"below {doe['antithetic_below_phi_n0']:g} m³/cycle)"
            if doe.get("n_antithetic")
            else ""
        )
        + f", {doe['n_cached']} reused from the run store, "
        f"{doe['n_run']} run now ({doe['n_failed']} failed).",
        f"- Surrogate: {'reused' if summary['surrogate']['reused'] else 'trained'} "
        f"({summary['surrogate']['reason']}).",
        "- Stage times: " + ", ".join(f"{k} {v:.1f} s" for k, v in summary["stage_times_s"].items()) + ".",
    ]
    counts: dict[str, list] = {}
    for note in summary["extrapolation"]:
        label, _, msg = note.partition(": ")
        counts.setdefault(msg, []).append(label)
    for msg, labels in counts.items():
        lines.append(f"- Extrapolation ({len(labels)} life curve(s), e.g. {labels[0]}): {msg}")
    return Section("notes", "Run notes", ("\n".join(lines),))


def _json_safe(v):
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_safe(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, str):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "to_dict"):
        return _json_safe(v.to_dict("records"))
    return v
