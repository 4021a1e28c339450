"""``bridgelife predict``: evaluate a saved surrogate on a CSV of input points."""

from __future__ import annotations

import logging
from pathlib import Path

from .common import add_common, emit
from .outputs import output_path, write_atomic

log = logging.getLogger("bridgelife")

__all__ = ["cmd_predict", "add_parser"]


def add_parser(sub) -> None:
    """Add the ``predict`` subcommand to the ``bridgelife`` subparsers."""
    p = sub.add_parser(
        "predict",
        help="evaluate a trained surrogate on a CSV of input points",
        description="Read input points (one row each; columns: the model's inputs, e.g. "
        "speed_mps, log_phi_n0, penetration_um, vehicle, lane) from a CSV file and write "
        "the predicted distribution of the per-passage damage D_p (log_damage_mean, "
        "log_damage_std, damage_mean in MPa^m, s_re_mpa, n_cycles, ...) beside them. "
        "With --config, the model is refused unless it matches that scenario's physics "
        "(without it the model is not checked against any scenario). An existing --output is "
        "replaced only if it is a predictions CSV written by this command; any other file "
        "is refused and left untouched.",
    )
    add_common(p)
    p.add_argument("--model", type=Path, required=True, metavar="FILE.pt", help="model file")
    p.add_argument("--input", type=Path, required=True, metavar="FILE.csv", help="input points")
    p.add_argument(
        "--output", type=output_path("csv"), required=True, metavar="FILE.csv", help="predictions"
    )
    p.set_defaults(func=cmd_predict)


def cmd_predict(args) -> int:
    """Predict at every row of ``--input``; write inputs and predictions to ``--output``."""
    import warnings

    import pandas as pd

    from physics import InputError

    from .outputs import check_not_input, check_replaceable

    check_not_input(args.output, args.input, args.model, args.config, option="--output")
    check_replaceable(args.output, "--output", _is_prediction_csv, "a predictions CSV")
    from physics.errors import ExtrapolationWarning
    from surrogate import StressSurrogate

    sc = None
    if args.config is not None:
        from physics import load_scenario

        from .common import check_sections

        sc = load_scenario(args.config)
        check_sections(sc)  # as every command: a misplaced key is refused, not ignored
    model = StressSurrogate.load(args.model, scenario=sc)
    if args.input.is_dir():
        raise InputError(f"input {str(args.input)!r} is a directory, not a CSV file")
    if not args.input.is_file():
        raise InputError(f"input file {str(args.input)!r} does not exist")
    try:
        with warnings.catch_warnings():
            # index_col=False: a row with more fields than the header is an error, not an
            # index column that shifts every value one column to the right
            warnings.simplefilter("error", pd.errors.ParserWarning)
            X = pd.read_csv(args.input, index_col=False)
    except pd.errors.ParserWarning:
        raise InputError(
            f"cannot read {str(args.input)!r} as CSV: a row has more fields than the header"
        ) from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
        raise InputError(f"cannot read {str(args.input)!r} as CSV ({e})") from None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ExtrapolationWarning)
        pred = model.predict_distribution(X)
    for w in caught:
        if issubclass(w.category, ExtrapolationWarning):
            log.warning("%s", w.message)
    n_out = int(model.n_extrapolated_)
    res = pd.concat([X.reset_index(drop=True), pred], axis=1)
    write_atomic(args.output, lambda p: res.to_csv(p, index=False))
    emit(
        {
            "model": str(args.model),
            "rows": len(res),
            "outside_training_box": n_out,
            "output": str(args.output),
        },
        args.json,
    )
    return 0


def _is_prediction_csv(path: Path) -> bool:
    """Whether ``path`` starts with the header of a CSV this command writes."""
    try:
        with open(path, encoding="utf-8") as f:
            head = f.readline().strip().split(",")
    except (OSError, UnicodeDecodeError):
        return False
    return {"log_damage_mean", "log_damage_std", "damage_mean"} <= set(head)

