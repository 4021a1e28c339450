"""The torch backend integrates the same equations as the compiled kernel."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import physics


def _case(quick_scenario):
    b = quick_scenario.build_bridge()
    vehs = [physics.HS20Truck(), physics.TwoAxleTruck(), physics.HS20Truck()]
    roads = [
        physics.RoadProfile.from_class("poor", seed=1),
        physics.RoadProfile.from_class("good", seed=2, bumps=(physics.Bump(0.0, 0.06, 0.4),)),
        physics.RoadProfile.from_class("average", seed=3),
    ]
    return b, vehs, roads, [30.0, 26.0, 22.0]


@pytest.fixture(scope="module")
def quick_scenario():
    from pathlib import Path

    return physics.load_scenario(
        Path(__file__).resolve().parents[2] / "experiments" / "configs" / "quick.toml"
    )


def check_backend_matches_numba(quick_scenario, device):
    b, vehs, roads, speeds = _case(quick_scenario)
    opts = quick_scenario.simulation.solver
    ref = physics.simulate_batch(b, vehs, roads, speeds, options=opts, backend="numba")
    got = physics.simulate_batch(
        b, vehs, roads, speeds, options=opts, backend="torch", device=device
    )
    for r, g in zip(ref, got, strict=True):
        # same equations, different summation order: round-off only
        assert_allclose(g.stress, r.stress, rtol=0, atol=1e-10 * np.abs(r.stress).max())
        assert_allclose(g.tyre_force, r.tyre_force, rtol=0, atol=1e-9 * r.tyre_force.max())
        assert g.min_tyre_force_n == pytest.approx(r.min_tyre_force_n, abs=1e-6)
        assert g.s_re == pytest.approx(r.s_re, rel=1e-9)
    assert min(r.min_tyre_force_n for r in ref) == 0.0  # the bump case lifts a tyre off


def test_torch_cpu_equals_numba(quick_scenario):
    check_backend_matches_numba(quick_scenario, "cpu")


def test_torch_cuda_equals_numba(quick_scenario):
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("no CUDA device")
    check_backend_matches_numba(quick_scenario, "cuda")


def test_bad_backend():
    with pytest.raises(physics.InputError, match="backend"):
        physics.SolverOptions(backend="fortran")
