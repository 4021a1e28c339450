"""``bridgelife deterioration``: the per-block deterioration schedule of a scenario."""

from __future__ import annotations

import logging

from .common import scenario

log = logging.getLogger("bridgelife")

__all__ = ["cmd_deterioration"]


def cmd_deterioration(args) -> int:
    import numpy as np

    sc = scenario(args)
    ab = None
    if args.random_corrosion:
        if sc.deterioration.corrosion is None:
            from physics import InputError

            raise InputError("--random-corrosion needs [deterioration.corrosion] enabled")
        a, b = sc.deterioration.corrosion.sample_ab(1, np.random.default_rng(args.seed))
        ab = (float(a[0]), float(b[0]))
        log.info("corrosion A = %.4g um, B = %.4g", *ab)
    df = sc.schedule(corrosion_ab=ab)
    if args.csv:
        df.to_csv(args.csv, index=False)
    if args.plot:
        from .plots import plot_schedule

        plot_schedule(df, args.plot)
    if args.json:
        print(df.to_json(orient="records", indent=2))
    else:
        cols = [
            "t_start_years",
            "penetration_um",
            "loss_bottom_flange_mm",
            "loss_web_mm",
            "sn_category",
            "sn_a_mpa3",
            "iri_m_km",
            "phi_n0",
            "road_class",
            "renovated",
            "trucks",
        ]
        print(df[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0
