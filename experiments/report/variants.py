"""Scenario variants of the studies, built from the scenario's own TOML table.

Each variant changes a few keys of the base table and goes through the same
strict parser as a scenario file, so a variant is exactly what a user would
get by editing the file. Variants keep the corroding faces, so the physics
model version (and so the run store and the surrogate) is the same for all:

- *no corrosion*: a coating that outlasts the service life (penetration 0 in
  every block) and no fatigue-strength reduction;
- *section loss only*: the scenario's corrosion, no strength reduction;
- *strength reduction only*: the coating as above, the scenario's strength model;
- *section loss + strength reduction*: the scenario itself.
"""

from __future__ import annotations

import copy

__all__ = ["variant", "no_corrosion", "mechanism_variants", "environment_variant", "road_variant"]


def variant(raw: dict, changes: dict, *, name: str):
    """A scenario from ``raw`` with dotted-key ``changes`` (``None`` deletes a key).

    Parameters
    ----------
    raw : the scenario's TOML table (the file as read).
    changes : e.g. ``{"deterioration.strength.model": "none"}``.
    name : label of the variant (its source in error messages).
    """
    from physics import scenario_from_mapping

    data = copy.deepcopy(raw)
    for key, value in changes.items():
        *path, last = key.split(".")
        node = data
        for p in path:
            node = node.setdefault(p, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    return scenario_from_mapping(data, source=f"{raw.get('meta', {}).get('name', 'scenario')}:{name}")


def _never(raw: dict) -> float:
    """A coating life longer than the service life: no corrosion in any block."""
    life = float(raw.get("deterioration", {}).get("service_life_years", 75.0))
    return 2.0 * life + 1.0


def no_corrosion(raw: dict):
    return variant(
        raw,
        {
            "deterioration.corrosion.coating_life_years": _never(raw),
            "deterioration.strength.model": "none",
        },
        name="no corrosion",
    )


def mechanism_variants(raw: dict) -> dict:
    """The four corrosion mechanisms, label -> scenario."""
    return {
        "no corrosion": no_corrosion(raw),
        "section loss only": variant(
            raw, {"deterioration.strength.model": "none"}, name="section loss only"
        ),
        "strength reduction only": variant(
            raw,
            {"deterioration.corrosion.coating_life_years": _never(raw)},
            name="strength reduction only",
        ),
        "section loss + strength reduction": variant(raw, {}, name="both"),  # = BASE_LABEL
    }


def environment_variant(raw: dict, steel: str, environment: str):
    return variant(
        raw,
        {
            "deterioration.corrosion.steel": steel,
            "deterioration.corrosion.environment": environment,
        },
        name=f"{steel} {environment}",
    )


def road_variant(
    raw: dict,
    road_class: str | None,
    *,
    renovation: bool = True,
    renovation_iri_m_km: float | None = None,
):
    """A constant road of ``road_class`` (IRI held at the class centre), or the scenario's
    deteriorating road (``road_class=None``): renovated at the scenario's threshold, at
    ``renovation_iri_m_km``, or never (``renovation=False``)."""
    if road_class is None:
        changes: dict = {"deterioration.road.renovation": bool(renovation)}
        if renovation and renovation_iri_m_km is not None:
            changes["deterioration.road.renovation_iri_m_km"] = float(renovation_iri_m_km)
        return variant(
            raw,
            changes,
            name="deteriorating road" + ("" if renovation else ", no renovation"),
        )
    iri = iri_of_class(road_class)
    return variant(
        raw,
        {
            "deterioration.road.initial_iri_m_km": iri / 1.04,
            "deterioration.road.eta": 0.0,
            "deterioration.road.esal_per_truck": 0.0,
            "deterioration.road.renovation": False,
        },
        name=f"constant {road_class} road",
    )


def iri_of_class(road_class: str) -> float:
    """IRI (m/km) whose phi(n0) is the class centre, inverting
    phi(n0) = 6.1972e-9 exp(IRI / 0.42808) + 2e-6 (Zhang, Cai & Pan 2013)."""
    import numpy as np

    from physics import InputError, phi_n0_of_class

    phi = phi_n0_of_class(road_class)
    if phi <= 2e-6:
        raise InputError(
            f"road class {road_class!r} (phi(n0) = {phi:.3g} m^3/cycle) lies below the IRI "
            f"relation's floor of 2e-6 m^3/cycle; choose good or rougher"
        )
    return float(0.42808 * np.log((phi - 2e-6) / 6.1972e-9))
