"""Vehicle models: rigid bodies on linear springs and dashpots (Zhang & Yuan 2014, section 2.1).

Every vehicle is reduced to one linear form that the coupled solver integrates,
``M x'' + C x' + K x = T^T (P - P_s)``, with ``x`` the DOFs measured from static
equilibrium, ``T`` mapping DOFs to the vertical displacement of each wheel's
tyre point, and ``P`` the tyre contact forces (compression positive), which
the solver computes from the tyre spring and dashpot and clips at zero when a
tyre would pull on the road (lift-off). Suspensions are inside K and C; tyres
are the contact. Models are assembled from a small rigid-body description:
a point's vertical displacement is a row vector over the DOFs, a spring adds
``k a a^T`` for the relative-displacement row ``a``.

Sign conventions: vertical up positive, pitch positive nose-up (a point a metres
ahead of the centre of gravity rises ``a theta``), roll positive raising the
right side (y > 0). Wheel x offsets are measured rearward from the front axle.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import numpy as np

from .errors import InputError
from .validation import non_negative, positive

__all__ = [
    "GRAVITY",
    "VehicleModel",
    "MovingForce",
    "SprungMass",
    "HS20Truck",
    "TwoAxleTruck",
    "hs20_geometry",
    "vehicle_from_name",
    "VEHICLES",
]

GRAVITY = 9.81


@cache
def _data() -> dict:
    return tomllib.loads(resources.files("physics").joinpath("data/vehicles.toml").read_text())


@dataclass(frozen=True, eq=False)
class VehicleModel:
    """Linear vehicle model in the form the coupled solver integrates.

    Attributes
    ----------
    name : label.
    mass, damping, stiffness : arrays (n_dof, n_dof) of the suspended system
        (tyres excluded).
    wheel_map : array (n_wheels, n_dof), T: tyre-point vertical displacement per DOF.
    tyre_stiffness, tyre_damping : arrays (n_wheels,), N/m and N·s/m.
    static_load : array (n_wheels,) static contact forces on a flat rigid road, N.
    wheel_x_m : array (n_wheels,) distance behind the front axle, m.
    wheel_y_m : array (n_wheels,) lateral offset from the vehicle centreline, m.
    wheel_track : array (n_wheels,) road track of each wheel (0 left, 1 right).
    dof_names : names of the DOFs.
    """

    name: str
    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    wheel_map: np.ndarray
    tyre_stiffness: np.ndarray
    tyre_damping: np.ndarray
    static_load: np.ndarray
    wheel_x_m: np.ndarray
    wheel_y_m: np.ndarray
    wheel_track: np.ndarray
    dof_names: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        # the solver indexes the road grids by track without bounds checks
        track = np.asarray(self.wheel_track)
        if track.shape != np.shape(self.static_load):
            raise InputError(
                f"vehicle {self.name!r}: wheel_track has shape {track.shape}, expected one "
                f"track per wheel ({np.size(self.static_load)})"
            )
        bad = track[~np.isin(track, (0, 1))]
        if bad.size:
            raise InputError(
                f"vehicle {self.name!r}: wheel_track {bad.flat[0].item()!r} must be 0 (left) "
                "or 1 (right)"
            )

    @property
    def n_dof(self) -> int:
        return self.mass.shape[0]

    @property
    def n_wheels(self) -> int:
        return len(self.static_load)

    @property
    def length_m(self) -> float:
        return float(np.max(self.wheel_x_m))

    @property
    def total_load_n(self) -> float:
        return float(np.sum(self.static_load))

    def rigid_ground_stiffness(self) -> np.ndarray:
        t = self.wheel_map
        return self.stiffness + t.T @ (self.tyre_stiffness[:, None] * t)

    def rigid_ground_damping(self) -> np.ndarray:
        t = self.wheel_map
        return self.damping + t.T @ (self.tyre_damping[:, None] * t)

    def frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies on rigid ground, Hz (empty for a moving force)."""
        if self.n_dof == 0:
            return np.zeros(0)
        import scipy.linalg as sla

        lam = sla.eigh(self.rigid_ground_stiffness(), self.mass, eigvals_only=True)
        return np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)

    def equilibrium_on(self, road_elevation_m: np.ndarray) -> np.ndarray:
        """DOFs at static equilibrium when the wheels stand on the given elevations (n_wheels,)."""
        if self.n_dof == 0:
            return np.zeros(0)
        return np.linalg.solve(
            self.rigid_ground_stiffness(), self.equilibrium_rhs(road_elevation_m)
        )

    def equilibrium_rhs(self, road_elevation_m: np.ndarray) -> np.ndarray:
        """Right-hand side of :meth:`equilibrium_on`: the tyre forces of wheels lifted by the
        given elevations (n_wheels,) on the DOFs, ``T^T (k_t r)``."""
        return self.wheel_map.T @ (self.tyre_stiffness * np.asarray(road_elevation_m, float))


class _Builder:
    """Assemble M, C, K, T from bodies, springs and tyres (rows over the DOFs)."""

    def __init__(self, n: int):
        self.n = n
        self.m = np.zeros((n, n))
        self.k = np.zeros((n, n))
        self.c = np.zeros((n, n))
        self.grav = np.zeros(n)
        self.tyres: list[tuple[np.ndarray, float, float, float, float, int]] = []

    def e(self, *pairs: tuple[int, float]) -> np.ndarray:
        row = np.zeros(self.n)
        for i, v in pairs:
            row[i] += v
        return row

    def body(
        self, mass: float, z_row: np.ndarray, inertias: list[tuple[float, np.ndarray]]
    ) -> None:
        self.m += mass * np.outer(z_row, z_row)
        self.grav -= mass * GRAVITY * z_row
        for inertia, row in inertias:
            self.m += inertia * np.outer(row, row)

    def spring(self, a: np.ndarray, b: np.ndarray, k: float, c: float) -> None:
        d = a - b
        self.k += k * np.outer(d, d)
        self.c += c * np.outer(d, d)

    def axle(self, d: dict, i: int, x_m: float, z_dof: int, roll_dof: int, body_point) -> None:
        """Axle ``i`` of parameter table ``d`` at ``x_m``: its mass and roll inertia (two
        wheel masses at half the gauge), and on each side a suspension to the body point
        ``body_point(x, y)`` and a tyre."""
        half = d["gauge"] / 2
        ma = d["axle_mass"][i]
        self.body(ma, self.e((z_dof, 1.0)), [(ma * half**2, self.e((roll_dof, 1.0)))])
        for side in (-1.0, 1.0):
            y = side * half
            axle_pt = self.e((z_dof, 1.0), (roll_dof, y))
            self.spring(
                axle_pt,
                body_point(x_m, y),
                d["suspension_stiffness"][i],
                d["suspension_damping"][i],
            )
            self.tyre(axle_pt, d["tyre_stiffness"][i], d["tyre_damping"][i], x_m, y)

    def tyre(self, row: np.ndarray, k: float, c: float, x_m: float, y_m: float) -> None:
        self.tyres.append((row, k, c, x_m, y_m, 0 if y_m < 0 else 1))

    def build(self, name: str, dof_names: tuple[str, ...]) -> VehicleModel:
        t = np.array([r for r, *_ in self.tyres])
        kt = np.array([k for _, k, *_ in self.tyres])
        ct = np.array([c for _, _, c, *_ in self.tyres])
        ktot = self.k + t.T @ (kt[:, None] * t)
        x_static = np.linalg.solve(ktot, self.grav)
        load = -kt * (t @ x_static)  # tyre compression under gravity
        if np.any(load <= 0):
            raise InputError(f"{name}: a wheel carries no static load ({load}); check geometry")
        return VehicleModel(
            name=name,
            mass=self.m,
            damping=self.c,
            stiffness=self.k,
            wheel_map=t,
            tyre_stiffness=kt,
            tyre_damping=ct,
            static_load=load,
            wheel_x_m=np.array([x for *_, x, _, _ in self.tyres]),
            wheel_y_m=np.array([y for *_, y, _ in self.tyres]),
            wheel_track=np.array([tr for *_, tr in self.tyres], dtype=np.int64),
            dof_names=dof_names,
        )


def hs20_geometry(d: dict | None = None) -> dict[str, float]:
    """Body positions (m behind the front axle) that give the HS20 axle-load ratio.

    The tractor rests on axles 1 and 2 and carries the trailer's kingpin; the
    trailer rests on the kingpin and axle 3, so the loads are statically
    determinate. With total weight W = g * sum(masses) split as the nominal
    axle loads, the trailer centre of gravity follows from moments about the
    kingpin and the tractor's from moments about axle 1.
    """
    d = d or _data()["hs20"]
    g = GRAVITY
    m_ax = np.array(d["axle_mass"])
    total = g * (np.sum(m_ax) + d["tractor_mass"] + d["trailer_mass"])
    share = np.array(d["nominal_axle_load"]) / np.sum(d["nominal_axle_load"])
    p = share * total
    s1, s2 = d["axle_spacing"]
    x5 = s1 - d["fifth_wheel_ahead_of_drive_axle"]
    x3 = s1 + s2
    w_r = d["trailer_mass"] * g
    b3 = p[2] - m_ax[2] * g
    x_r = x5 + b3 * (x3 - x5) / w_r
    king = w_r - b3
    b2 = p[1] - m_ax[1] * g
    w_t = d["tractor_mass"] * g
    x_t = (b2 * s1 - king * x5) / w_t
    return {
        "x_axle1": 0.0,
        "x_axle2": s1,
        "x_axle3": x3,
        "x_fifth_wheel": x5,
        "x_tractor_cg": x_t,
        "x_trailer_cg": x_r,
        "axle_loads": p,
    }


def HS20Truck(**overrides) -> VehicleModel:
    """AASHTO HS20-44 tractor–semitrailer, 3-D, 11 DOF (Wang & Huang 1992).

    DOFs: tractor bounce, pitch, roll; trailer pitch, roll (its bounce follows
    the fifth wheel); axles 1–3 bounce and roll. Keyword ``overrides`` replace
    entries of the ``[hs20]`` table of ``physics/data/vehicles.toml``
    (e.g. ``axle_spacing=[4.27, 4.27]`` for the shortest HS20).
    """
    d = dict(_data()["hs20"])
    for k, v in overrides.items():
        if k not in d:
            raise InputError(f"unknown HS20 parameter {k!r}; expected one of {sorted(d)}")
        d[k] = v
    geo = hs20_geometry(d)
    b = _Builder(11)
    zt, tht, pht, thr, phr = 0, 1, 2, 3, 4
    axz, axr = [5, 7, 9], [6, 8, 10]

    def tractor_point(x: float, y: float) -> np.ndarray:
        return b.e((zt, 1.0), (tht, -(x - geo["x_tractor_cg"])), (pht, y))

    z5 = tractor_point(geo["x_fifth_wheel"], 0.0)

    def trailer_point(x: float, y: float) -> np.ndarray:
        return z5 + b.e((thr, -(x - geo["x_fifth_wheel"])), (phr, y))

    b.body(
        d["tractor_mass"],
        tractor_point(geo["x_tractor_cg"], 0.0),
        [
            (d["tractor_pitch_inertia"], b.e((tht, 1.0))),
            (d["tractor_roll_inertia"], b.e((pht, 1.0))),
        ],
    )
    b.body(
        d["trailer_mass"],
        trailer_point(geo["x_trailer_cg"], 0.0),
        [
            (d["trailer_pitch_inertia"], b.e((thr, 1.0))),
            (d["trailer_roll_inertia"], b.e((phr, 1.0))),
        ],
    )
    xs = [geo["x_axle1"], geo["x_axle2"], geo["x_axle3"]]
    for i in range(3):
        b.axle(d, i, xs[i], axz[i], axr[i], tractor_point if i < 2 else trailer_point)
    names = (
        "tractor_bounce",
        "tractor_pitch",
        "tractor_roll",
        "trailer_pitch",
        "trailer_roll",
        "axle1_bounce",
        "axle1_roll",
        "axle2_bounce",
        "axle2_roll",
        "axle3_bounce",
        "axle3_roll",
    )
    return b.build("hs20", names)


def TwoAxleTruck(**overrides) -> VehicleModel:
    """Two-axle truck, 3-D, 7 DOF: body bounce, pitch, roll; two axles bounce and roll.

    Parameters are the ``[two_axle]`` table of ``physics/data/vehicles.toml`` (ours,
    documented there); keyword ``overrides`` replace its entries.
    """
    d = dict(_data()["two_axle"])
    for k, v in overrides.items():
        if k not in d:
            raise InputError(f"unknown two-axle parameter {k!r}; expected one of {sorted(d)}")
        d[k] = v
    g = GRAVITY
    body_load = np.array(d["axle_load"]) - g * np.array(d["axle_mass"])
    m_body = float(np.sum(body_load) / g)
    x_cg = body_load[1] * d["wheelbase"] / np.sum(body_load)
    b = _Builder(7)
    xs = [0.0, d["wheelbase"]]

    def body_point(x: float, y: float) -> np.ndarray:
        return b.e((0, 1.0), (1, -(x - x_cg)), (2, y))

    b.body(
        m_body,
        body_point(x_cg, 0.0),
        [
            (m_body * d["pitch_radius_of_gyration"] ** 2, b.e((1, 1.0))),
            (m_body * d["roll_radius_of_gyration"] ** 2, b.e((2, 1.0))),
        ],
    )
    for i in range(2):
        b.axle(d, i, xs[i], 3 + 2 * i, 4 + 2 * i, body_point)
    names = (
        "body_bounce",
        "body_pitch",
        "body_roll",
        "axle1_bounce",
        "axle1_roll",
        "axle2_bounce",
        "axle2_roll",
    )
    return b.build("two_axle", names)


def MovingForce(load: float, *, y_m: float = 0.0) -> VehicleModel:
    """A constant vertical force ``load`` (N, downward) moving across the bridge."""
    positive("load", load, "N")
    z = np.zeros((0, 0))
    return VehicleModel(
        name="moving_force",
        mass=z,
        damping=z,
        stiffness=z,
        wheel_map=np.zeros((1, 0)),
        tyre_stiffness=np.zeros(1),
        tyre_damping=np.zeros(1),
        static_load=np.array([float(load)]),
        wheel_x_m=np.zeros(1),
        wheel_y_m=np.array([float(y_m)]),
        wheel_track=np.array([0 if y_m < 0 else 1], dtype=np.int64),
    )


def SprungMass(
    mass: float,
    stiffness: float,
    damping: float = 0.0,
    *,
    axle_mass: float = 0.0,
    tyre_stiffness: float | None = None,
    tyre_damping: float = 0.0,
    y_m: float = 0.0,
) -> VehicleModel:
    """A moving sprung mass (``axle_mass = 0``) or a quarter car (``axle_mass > 0``).

    Without an axle the spring ``stiffness`` and dashpot ``damping`` connect the
    mass to the deck directly (the classic moving-oscillator problem). With one,
    the suspension connects body and axle and ``tyre_stiffness`` the axle to the deck.
    """
    positive("mass", mass, "kg")
    positive("stiffness", stiffness, "N/m")
    non_negative("damping", damping, "N·s/m")
    non_negative("axle_mass", axle_mass, "kg")
    track = 0 if y_m < 0 else 1
    if axle_mass == 0.0:
        b = _Builder(1)
        b.body(mass, b.e((0, 1.0)), [])
        b.tyre(b.e((0, 1.0)), stiffness, damping, 0.0, y_m)
        v = b.build("sprung_mass", ("bounce",))
    else:
        if tyre_stiffness is None:
            raise InputError("a quarter car (axle_mass > 0) needs tyre_stiffness")
        positive("tyre_stiffness", tyre_stiffness, "N/m")
        b = _Builder(2)
        b.body(mass, b.e((0, 1.0)), [])
        b.body(axle_mass, b.e((1, 1.0)), [])
        b.spring(b.e((0, 1.0)), b.e((1, 1.0)), stiffness, damping)
        b.tyre(b.e((1, 1.0)), tyre_stiffness, tyre_damping, 0.0, y_m)
        v = b.build("quarter_car", ("body_bounce", "axle_bounce"))
    object.__setattr__(v, "wheel_track", np.array([track], dtype=np.int64))
    return v


#: Vehicles selectable by name in scenario files and on the command line.
VEHICLES = {"hs20": HS20Truck, "two_axle": TwoAxleTruck}


def vehicle_from_name(name: str, **overrides) -> VehicleModel:
    key = str(name).strip().lower().replace("-", "_")
    if key not in VEHICLES:
        raise InputError(f"unknown vehicle {name!r}; expected one of {sorted(VEHICLES)}")
    return VEHICLES[key](**overrides)
