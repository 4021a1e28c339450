"""The ``[surrogate]`` section of a scenario: architecture, training and validation sizes.

Parsed strictly: an unknown key or a value of the wrong type is a ``ConfigError``
naming it. Every key is optional; the defaults are those of :class:`SurrogateConfig`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

from physics.errors import ConfigError, InputError
from physics.validation import NUMBER, check_memory, check_table

from .config import DESIGN_RUN_BYTES

__all__ = ["SurrogateConfig", "MAX_HARMONICS", "first_consumed_plate"]

#: Harmonics of the crossing phase beyond this resolve nothing the physics has (the paper
#: bridge's response shows about six first-mode periods over the speed range; 12 are used).
MAX_HARMONICS = 64


#: The keys of ``[surrogate]`` and their types (:meth:`SurrogateConfig.from_scenario`).
_KEYS = {
    "form": (str,),
    "hidden": (list,),
    "n_components": (int,),
    "n_members": (int,),
    "epochs": (int,),
    "patience": (int,),
    "batch_size": (int,),
    "learning_rate": NUMBER,
    "weight_decay": NUMBER,
    "validation_fraction": NUMBER,
    "refit": (bool,),
    "seed": (int,),
    "speed_harmonics": (int,),
    "frequency_ratio": (list, str),
    "plate_thickness_input": (bool,),
    "epoch_selection": (str,),
    "calibrate_spread": (bool,),
    "validation_points": (int,),
    "validation_replicates": (int,),
    "validation_seed": (int,),
    "baselines": (bool,),
    "gp_max_runs": (int,),
}


@dataclass(frozen=True)
class SurrogateConfig:
    """Surrogate settings.

    Attributes
    ----------
    form : output distribution: ``"gaussian"``, ``"mixture"`` or ``"ensemble"``.
    hidden : hidden-layer widths.
    n_components, n_members : mixture components; ensemble members.
    epochs, batch_size, learning_rate, weight_decay : training (Adam, cosine decay).
    patience : epochs without a better held-out likelihood after which the run on the
        split stops (0: run every epoch).
    validation_fraction : share of design points held out for early stopping and metrics.
    refit : retrain on every point for the selected epoch count.
    seed : ``random_state`` of the model.
    validation_points, validation_replicates : the fresh validation DOE of ``bridgelife
        train`` (points x road-phase replicates; 0 points: none).
    validation_seed : design seed of that DOE (distinct from ``[doe] seed``: fresh points).
    speed_harmonics, frequency_ratio : speed features of the network (see
        :class:`surrogate.StressSurrogate`): harmonics of the crossing phase r(C) / v and the
        coefficients of r(C), the first-mode frequency of the corroded bridge over the
        pristine one (C in mm).
    plate_thickness : (t_0 mm, corroding faces) of the plate the corrosion consumes
        first; the network then also sees the log of its remaining thickness (empty: not).
        In the scenario: ``plate_thickness_input = true`` (taken from the bridge and the
        corroding faces, :func:`surrogate.surrogate_config.first_consumed_plate`).
    epoch_selection : ``"held_out"`` (the epoch of best held-out likelihood, with
        ``patience``) or ``"fixed"`` (``epochs`` for every network; see
        :class:`surrogate.StressSurrogate`).
    calibrate_spread : fit one factor on the predicted spread of ln D_p to the held-out
        points inside fit (see :class:`surrogate.StressSurrogate`).
    baselines : also fit the quadratic response surface and the GP and report them.
    gp_max_runs : runs the GP baseline uses at most (its cost grows as n^3).
    """

    form: Literal["gaussian", "mixture", "ensemble"] = "gaussian"
    hidden: tuple[int, ...] = (64, 64)
    n_components: int = 3
    n_members: int = 5
    epochs: int = 400
    patience: int = 60
    batch_size: int = 256
    learning_rate: float = 3e-3
    weight_decay: float = 1e-5
    validation_fraction: float = 0.2
    refit: bool = True
    seed: int = 0
    speed_harmonics: int = 0
    frequency_ratio: tuple[float, ...] = ()
    plate_thickness: tuple[float, ...] = ()
    epoch_selection: Literal["held_out", "fixed"] = "held_out"
    calibrate_spread: bool = False
    validation_points: int = 32
    validation_replicates: int = 32
    validation_seed: int = 9021
    baselines: bool = True
    gp_max_runs: int = 1500

    def __post_init__(self) -> None:
        if self.form not in ("gaussian", "mixture", "ensemble"):
            raise ConfigError(f"form must be gaussian, mixture or ensemble, got {self.form!r}")
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise ConfigError(f"hidden must be a non-empty list of widths >= 1, got {self.hidden}")
        for k in ("n_components", "n_members", "epochs", "batch_size", "gp_max_runs"):
            if int(getattr(self, k)) < 1:
                raise ConfigError(f"{k} must be >= 1, got {getattr(self, k)}")
        if int(self.patience) < 0:
            raise ConfigError(f"patience must be >= 0 (0: off), got {self.patience}")
        for k in ("seed", "validation_seed"):
            if not 0 <= int(getattr(self, k)) <= 2**63 - 1:
                raise ConfigError(f"{k} must be an integer in [0, 2**63 - 1], got {getattr(self, k)}")
        if int(self.validation_points) < 0 or int(self.validation_replicates) < 2:
            raise ConfigError(
                f"need validation_points >= 0 and validation_replicates >= 2, got "
                f"{self.validation_points}, {self.validation_replicates}"
            )
        from .model import check_network_memory

        # as StressSurrogate.fit checks it, but before the report's DOE
        check_network_memory("[surrogate]", self.form, self.n_members, self.hidden, self.batch_size)
        runs = int(self.validation_points) * int(self.validation_replicates)
        check_memory(  # before training, as [doe] is checked before its DOE
            f"[surrogate] a validation DOE of validation_points={self.validation_points} x "
            f"validation_replicates={self.validation_replicates} ({runs:.3g} runs)",
            runs * DESIGN_RUN_BYTES,
            "lower validation_points or validation_replicates",
        )
        if not 0 <= int(self.speed_harmonics) <= MAX_HARMONICS:
            raise ConfigError(
                f"speed_harmonics must be in [0, {MAX_HARMONICS}], got {self.speed_harmonics}"
            )
        if self.frequency_ratio and not int(self.speed_harmonics):
            raise ConfigError("frequency_ratio needs speed_harmonics > 0 (it sets their phase)")
        if not all(math.isfinite(b) for b in self.frequency_ratio):
            raise ConfigError(f"frequency_ratio must be finite, got {list(self.frequency_ratio)}")
        if self.epoch_selection not in ("held_out", "fixed"):
            raise ConfigError(
                f'epoch_selection must be "held_out" or "fixed", got {self.epoch_selection!r}'
            )
        if self.plate_thickness and not (
            len(self.plate_thickness) == 2 and all(v > 0 for v in self.plate_thickness)
        ):
            raise ConfigError(
                f"plate_thickness must be (t_0 mm, faces) > 0, got {self.plate_thickness}"
            )
        if not 0.0 <= self.validation_fraction < 1.0:
            raise ConfigError(
                f"validation_fraction must be in [0, 1), got {self.validation_fraction}"
            )
        if not (0 < self.learning_rate <= 1 and 0 <= self.weight_decay < 1):  # NaN fails too
            raise ConfigError(
                f"need 0 < learning_rate <= 1 and 0 <= weight_decay < 1, got "
                f"{self.learning_rate}, {self.weight_decay}"
            )

    def estimator_params(self, m: float) -> dict:
        """Keyword arguments of :class:`surrogate.StressSurrogate` (``m`` from ``[cycles]``)."""
        d = asdict(self)
        for k in (
            "seed",
            "validation_points",
            "validation_replicates",
            "validation_seed",
            "baselines",
            "gp_max_runs",
        ):
            d.pop(k)
        d["patience"] = int(self.patience) or None
        return {**d, "random_state": self.seed, "m": float(m)}

    def validation_settings(self) -> dict:
        """What the validation metrics depend on besides the model and its training runs: the
        validation DOE's size and seed and the baselines. Recorded beside the metrics
        (``metrics_["validation_settings"]``), so that a reused model whose metrics came from
        other settings is validated again."""
        if int(self.validation_points) == 0:  # no DOE: nothing else matters
            return {"validation_points": 0}
        out = {
            "validation_points": int(self.validation_points),
            "validation_replicates": int(self.validation_replicates),
            "validation_seed": int(self.validation_seed),
            "baselines": bool(self.baselines),
        }
        if self.baselines:
            out["gp_max_runs"] = int(self.gp_max_runs)
        return out

    @staticmethod
    def check_keys(scenario) -> None:
        """Refuse an unknown key or a value of the wrong type in ``[surrogate]`` (one line),
        without the work of :meth:`from_scenario` (``frequency_ratio = "auto"`` fits the
        bridge's modes): for commands that do not read the table."""
        check_table(dict(scenario.extra.get("surrogate", {})), "surrogate", _KEYS)

    @classmethod
    def from_scenario(cls, scenario, **overrides) -> SurrogateConfig:
        """The ``[surrogate]`` table of a scenario, parsed strictly.

        Parameters
        ----------
        scenario : a Scenario; its ``extra["surrogate"]`` table is read (may be absent).
        **overrides : values that replace the table's (None: keep it), e.g. CLI options.

        Returns
        -------
        SurrogateConfig

        Raises
        ------
        ConfigError
            An unknown key, a value of the wrong type, or a value out of range, each
            named with its ``[surrogate]`` key.
        """
        table = dict(scenario.extra.get("surrogate", {}))
        num = NUMBER
        allowed = _KEYS
        check_table(table, "surrogate", allowed)
        for k, v in table.items():
            if k == "hidden":
                if not all(isinstance(x, int) and not isinstance(x, bool) for x in v):
                    raise ConfigError(f"[surrogate] hidden must be a list of integers, got {v!r}")
                table[k] = tuple(v)
            elif k == "frequency_ratio" and isinstance(v, str):
                if v != "auto":
                    raise ConfigError(
                        f'[surrogate] frequency_ratio must be a list of numbers or "auto", '
                        f"got {v!r}"
                    )
                table[k] = _auto_ratio(scenario)
            elif k == "frequency_ratio":
                if not all(isinstance(x, num) and not isinstance(x, bool) for x in v):
                    raise ConfigError(
                        f"[surrogate] frequency_ratio must be a list of numbers, got {v!r}"
                    )
                table[k] = tuple(float(x) for x in v)
            elif allowed[k] is num:
                table[k] = float(v)
        if table.pop("plate_thickness_input", False):
            table["plate_thickness"] = _plate_thickness(scenario)
        table.update({k: v for k, v in overrides.items() if v is not None})
        try:
            return cls(**table)
        except ConfigError as e:
            raise ConfigError(f"[surrogate] {e}") from None


def first_consumed_plate(scenario) -> tuple[str, float, int]:
    """The corroding plate that reaches the minimum thickness first: ``(name, t_0 mm, faces)``.

    The plate with the least allowance per face, ``(t_0 - t_min) / faces``, of the
    scenario's girder (the paper bridge: the 12 mm web, two faces, consumed at 5.5 mm per
    face), with the corroding faces and minimum thickness the DOE runs use
    (:func:`surrogate.evaluate.run_settings`). What ``plate_thickness_input`` feeds the
    network: ln(t_0 - faces C), the log of that plate's remaining thickness. (Here, not in
    :mod:`surrogate.evaluate`, whose source is part of the physics model version.)

    Raises
    ------
    InputError
        No plate corrodes (no ``[deterioration.corrosion]`` or no corroding faces).
    """
    from physics.structure.bridge import GirderBridge

    from .evaluate import run_settings

    s = run_settings(scenario)
    faces = {p: int(n) for p, n in (s.corrosion_faces or ()) if n}
    if not faces:
        raise InputError("no plate corrodes in this scenario (no corroding faces)")
    girder = scenario.bridge.values.get("girder") or GirderBridge().girder  # its default
    t = {p: float(getattr(girder, p).thickness_m) for p in faces}
    name = min(faces, key=lambda p: (t[p] - s.min_thickness_m) / faces[p])
    return name, t[name] * 1e3, faces[name]


def _plate_thickness(scenario) -> tuple[float, float]:
    """``plate_thickness_input = true``: (t_0 mm, faces) of the scenario's first consumed
    plate (:func:`surrogate.surrogate_config.first_consumed_plate`)."""
    try:
        _, t0, faces = first_consumed_plate(scenario)
    except InputError as e:
        raise ConfigError(f"[surrogate] plate_thickness_input = true: {e}") from None
    return (float(t0), float(faces))


def _auto_ratio(scenario) -> tuple[float, ...]:
    """``frequency_ratio = "auto"``: r(C) fitted to the scenario bridge's modal model over
    the ``[doe]`` penetration range (:func:`surrogate.evaluate.frequency_ratio_fit`)."""
    from .config import DoeConfig
    from .design import DesignSpace
    from .evaluate import frequency_ratio_fit

    space = DesignSpace.from_scenario(scenario, DoeConfig.from_scenario(scenario))
    pen = next(v for v in space.variables if v.name == "penetration_um")
    return frequency_ratio_fit(scenario, (pen.low, pen.high))
