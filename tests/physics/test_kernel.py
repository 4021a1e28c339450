"""The lane-group RK4 kernel against the kernel it replaced, and its reproducibility.

``data/kernel_reference.npz`` holds crossings integrated by the pre-issue-12 kernel (one
crossing per thread, shape functions at every stage, dense vehicle matrices; its source is
``benchmarks/_baseline_kernel.py``, the file is written by ``tools/kernel_reference.py``):
HS20 and two-axle trucks and a moving force, both lanes, lateral offsets, a bump that
lifts tyres off. The current kernel sums in the same order, but evaluates the line
functions by Horner's scheme, the road cell and element coordinate by multiplication with
the inverse spacing, stage 4 at ``(n + 1) dt`` instead of ``n dt + dt``, and fuses products
and sums (``llvm.fma``): measured differences on this set are 5.9e-15 (stress), 1.1e-14
(tyre force) and 3.3e-15 (modal) of each history's peak (before the fused multiply-adds:
4.7e-15, 1.1e-14, 3.6e-15), and up to 3.5e-14 / 1.6e-13 where tyres lift off (a review's
batch of 256 varied crossings, before them). The tolerance, 1e-12 of the peak, leaves room for another CPU or libm while
any change to a term of the equations moves the histories by 1e-6 or more.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import physics

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import kernel_reference  # noqa: E402

REL = 1e-12


@pytest.fixture(scope="module")
def crossings():
    return kernel_reference.run()


def test_equals_the_replaced_kernel_to_round_off(crossings):
    ref = np.load(ROOT / "tests" / "physics" / "data" / "kernel_reference.npz")
    assert int(ref["n"]) == len(crossings)
    for k, c in enumerate(crossings):
        for name, got in (("stress", c.stress), ("force", c.tyre_force), ("modal", c.modal)):
            want = ref[f"{name}_{k}"]
            assert got.shape == want.shape, (k, name)
            assert_allclose(got, want, rtol=0, atol=REL * np.abs(want).max(), err_msg=f"{k} {name}")
        f_min = float(ref[f"min_force_{k}"])
        assert c.min_tyre_force_n == pytest.approx(f_min, abs=REL * c.tyre_force.max())
    assert crossings[1].min_tyre_force_n == 0.0  # the bump case lifts a tyre off


def test_a_crossing_alone_equals_it_in_any_lane_group(paper_bridge, hs20):
    from physics.dynamics._kernel import LANES

    # LANES + 3 crossings: one full lane group, one group padded with copies of its last
    n = LANES + 3
    rng = np.random.default_rng(7)
    speeds = rng.uniform(10, 30, n)
    roads = [physics.RoadProfile.from_class("good", seed=s) for s in range(n)]
    lanes = [k % 2 for k in range(n)]
    batch = physics.simulate_batch(paper_bridge, hs20, roads, speeds, lane=lanes)
    for i in (0, LANES - 1, n - 1):
        one = physics.simulate(paper_bridge, hs20, roads[i], speeds[i], lane=i % 2)
        assert_array_equal(batch[i].stress, one.stress)  # bitwise
        assert_array_equal(batch[i].tyre_force, one.tyre_force)
        assert batch[i].min_tyre_force_n == one.min_tyre_force_n
    # three crossings: one group, integrated in the calling thread (no prange)
    small = physics.simulate_batch(paper_bridge, hs20, roads[:3], speeds[:3], lane=[0, 1, 0])
    for i in range(3):
        assert_array_equal(small[i].stress, batch[i].stress)
        assert_array_equal(small[i].tyre_force, batch[i].tyre_force)


def test_a_group_of_mixed_vehicles_equals_each_alone(paper_bridge, hs20):
    """One vehicle in every lane takes its coefficients as scalars, a mixed group a row of
    them per lane: both give each crossing's own numbers, bit for bit."""
    from physics.dynamics._kernel import LANES

    heavy = physics.HS20Truck(trailer_mass=30000.0, tractor_mass=3000.0)  # same 11 DOF
    n = LANES + 3
    vehicles = [hs20 if k % 2 else heavy for k in range(n)]
    rng = np.random.default_rng(11)
    speeds = rng.uniform(12, 28, n)
    roads = [physics.RoadProfile.from_class("good", seed=100 + s) for s in range(n)]
    batch = physics.simulate_batch(paper_bridge, vehicles, roads, speeds)
    for i in (0, 1, LANES, n - 1):
        one = physics.simulate(paper_bridge, vehicles[i], roads[i], speeds[i])
        assert_array_equal(batch[i].stress, one.stress)  # bitwise
        assert_array_equal(batch[i].tyre_force, one.tyre_force)
        assert batch[i].min_tyre_force_n == one.min_tyre_force_n
    # the two trucks really differ (else the mixed path would not be taken)
    assert not np.array_equal(batch[0].tyre_force, batch[1].tyre_force)


def test_schedule_deals_every_group_once_and_balances_the_threads():
    from physics.dynamics._kernel import LANES, _schedule

    rng = np.random.default_rng(5)
    for nb, nt in ((256, 2), (256, 3), (37, 4), (9, 8), (16, 1)):
        n_steps = rng.integers(1500, 5200, nb)
        order = np.argsort(n_steps, kind="mergesort")
        n_groups = -(-nb // LANES)
        sched, n_of = _schedule(n_steps, order, nb, n_groups, nt)
        assert sched.shape[0] == min(nt, n_groups)
        dealt = np.sort(np.concatenate([sched[t, : n_of[t]] for t in range(sched.shape[0])]))
        assert_array_equal(dealt, np.arange(n_groups))
        work = np.array([n_steps[order[min(nb, (g + 1) * LANES) - 1]] + 1.0 for g in range(n_groups)])
        loads = np.array([work[sched[t, : n_of[t]]].sum() for t in range(sched.shape[0])])
        # longest-processing-time rule: no thread ends more than one group after another
        assert loads.max() - loads.min() <= work.max()
        if (nb, nt) == (256, 2):
            assert loads.max() / loads.mean() < 1.01


_CHILD = """
import hashlib, sys, numpy as np, physics
c = physics.simulate(physics.GirderBridge(), physics.HS20Truck(),
                     physics.RoadProfile.from_class("good", seed=3), 17.0)
print(hashlib.sha256(np.ascontiguousarray(c.stress).tobytes()).hexdigest())
"""


def test_reproducible_across_processes():
    import hashlib

    c = physics.simulate(
        physics.GirderBridge(), physics.HS20Truck(), physics.RoadProfile.from_class("good", seed=3),
        17.0,
    )  # fmt: skip
    here = hashlib.sha256(np.ascontiguousarray(c.stress).tobytes()).hexdigest()
    out = subprocess.run(
        [sys.executable, "-c", _CHILD], capture_output=True, text=True, check=True, cwd=ROOT,
        env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert out.stdout.strip() == here


def test_interrupt_flag_stops_the_kernel_and_the_solver_raises(paper_bridge, hs20):
    """Ctrl-C reaches a kernel running without the GIL through the abort flag."""
    from physics.dynamics import _kernel, solver

    road = physics.RoadProfile.from_class("good", seed=3)
    seen = {}

    def flagged(*a):  # the product kernel with the abort flag up from the start
        *args, abort = a
        _kernel.integrate(*args, np.ones(1, np.int64))
        seen["stress"] = args[-4].copy()  # out_stress: nothing recorded, not one step

    orig = solver._integrator
    solver._integrator = lambda opts: flagged
    try:
        physics.simulate(paper_bridge, hs20, road, 20.0)
    finally:
        solver._integrator = orig
    assert seen["stress"].size > 0 and not seen["stress"].any()

    physics.dynamics.interrupt_kernels()
    try:
        with pytest.raises(KeyboardInterrupt):
            physics.simulate(paper_bridge, hs20, road, 20.0)
    finally:
        physics.dynamics.clear_kernel_interrupt()
    c = physics.simulate(paper_bridge, hs20, road, 20.0)
    assert np.abs(c.stress).max() > 1.0  # runs again once cleared


@pytest.mark.parametrize("start", ["displacement", "velocity"])
def test_a_bridge_moving_before_the_truck_arrives_vibrates_freely(paper_bridge, hs20, start):
    """The kernel skips the bridge's equations while it is at rest with no wheel on the
    span; a bridge already moving at the start (displaced, or only with a velocity) must not
    be skipped, in whichever lane of a group it sits: over the approach its first mode follows
    the closed-form damped free vibration (RK4's phase error, about (omega dt)^5 / 120 a step,
    reaches 1.6e-6 of the amplitude over the approach; 5e-6 leaves room, while a skipped
    bridge would stay at zero), and the crossings at rest beside it stay at zero."""
    from physics.dynamics import _kernel, solver

    w, z = paper_bridge.modal.omega[0], paper_bridge.modal.zeta[0]
    wd = w * np.sqrt(1 - z * z)
    amp = 0.1  # m (mass-normalised mode): about 1.3 MPa at the detail
    row = 0 if start == "displacement" else paper_bridge.modal.n_modes  # y0 row of mode 1
    seen = {}

    def moving(*a):
        a = list(a)
        a[21] = a[21].copy()
        a[21][1, row] = amp if start == "displacement" else amp * wd  # crossing 1 of 3 only
        _kernel.integrate(*a)
        seen.update(dt=a[0], rec=int(a[2]), smodal=a[9], stress=a[26][:, :, 0].copy())

    speeds = [25.0, 20.0, 15.0]  # crossing 1 neither sorts first nor last
    orig = solver._integrator
    solver._integrator = lambda opts: moving
    try:
        physics.simulate_batch(paper_bridge, hs20, [physics.RoadProfile.flat()] * 3, speeds)
    finally:
        solver._integrator = orig
    t = np.arange(seen["stress"].shape[1]) * seen["rec"] * seen["dt"][1]
    before = t < 2.4  # the front axle reaches the span at 50 m / 20 m/s = 2.5 s
    decay = np.exp(-z * w * t)
    if start == "displacement":
        q = amp * decay * (np.cos(wd * t) + z / np.sqrt(1 - z * z) * np.sin(wd * t))
    else:
        q = amp * decay * np.sin(wd * t)
    want = seen["smodal"][0, 0] * q[before]
    assert np.abs(want).max() > 1.0
    assert_allclose(seen["stress"][1, before], want, rtol=0, atol=5e-6 * np.abs(want).max())
    for k, v in ((0, 25.0), (2, 15.0)):  # at rest until their own front axle arrives
        assert not seen["stress"][k, t < 50.0 / v - 0.1].any()
