"""Physics check of the surrogate at beta(t)'s design points: a biased model is corrected."""

import numpy as np
import pytest

from physics.errors import InputError
from reliability.check import physics_check
from surrogate import StressSurrogate
from surrogate.config import DoeConfig
from surrogate.design import DesignSpace
from surrogate.runner import run_doe
from surrogate.store import RunStore
from surrogate.version import physics_model_version

from ._fakes import scenario

pytestmark = pytest.mark.slow


class Biased:
    """A real surrogate whose E[D_p] is scaled by ``factor``; retraining returns a real model."""

    def __init__(self, inner, factor):
        self.inner, self.factor = inner, factor
        self.bounds_, self.m_ = inner.bounds_, inner.m_

    def predict_distribution(self, X):
        out = self.inner.predict_distribution(X).copy()
        out["damage_mean"] *= self.factor
        out["log_damage_mean"] += np.log(self.factor)
        return out

    def predict(self, X):
        return self.factor * self.inner.predict(X)

    def fit(self, df, *, warm_start=None):
        return self.inner.copy().fit(df, warm_start=self.inner)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    sc = scenario(
        det_service_life_years=30.0,
        det_block_years=5.0,
        reliability={
            "stress": {"source": "surrogate"},
            "importance_at_life": False,
            "random": {"corrosion": False},
            "check": {
                "years": [15.0],
                "at_life": False,
                "replicates": 4,
                "speed_nodes": 3,
                "runs_near": 4,
                "max_rounds": 2,
                "rel_tol": 0.1,
                "beta_tol": 0.05,
            },
        },
    )
    doe = DoeConfig(n_points=48, replicates=4, seed=5)  # the scenario's box, not [doe]'s
    space = DesignSpace.from_scenario(sc, doe)
    path = tmp_path_factory.mktemp("chk") / "runs.sqlite"
    store = RunStore(path, physics_model_version(sc))
    run_doe(sc, space.design(48, 4, seed=5), store, names=space.names, progress=False)
    model = StressSurrogate(hidden=(16,), epochs=60, random_state=3).fit(store.to_frame())
    yield sc, model, store
    store.close()


def test_a_biased_surrogate_is_corrected_by_the_physics_check(setup):
    sc, model, store = setup
    n0 = store.counts()["ok"]
    res = physics_check(sc, Biased(model, 0.5), store)
    t = res.table
    first, last = t[t["round"] == 0].iloc[0], t[t["round"] == t["round"].max()].iloc[0]
    # round 0: the halved E[D_p] is outside rel_tol + 3 s.e. of the physics estimate
    assert first["flagged"]
    assert first["ed_surrogate"] / first["ed_physics"] < 0.75
    # after retraining the model agrees with physics within the tolerance, and beta fell
    # (the biased model saw half the damage, so it was unconservative)
    assert res.rounds >= 1
    r_last = last["ed_surrogate"] / last["ed_physics"]
    assert abs(r_last - 1) < abs(first["ed_surrogate"] / first["ed_physics"] - 1)
    assert last["beta_checked"] < first["beta_surrogate"]
    assert store.counts()["ok"] > n0 and t["runs_added"].sum() > 0
    assert res.table["ed_physics_se"].gt(0).all()


def test_the_checked_model_agrees_with_physics(setup):
    sc, model, store = setup
    res = physics_check(sc, model, store)
    # a 60-epoch net on 48 points may be flagged once (it was 29 % low when this was
    # written); the last round's model must pass: within 10 % + 3 s.e. of physics
    t = res.table
    assert res.converged and not t["flagged"].iloc[-1]
    last = t.iloc[-1]
    tol = 0.1 * last["ed_physics"] + 3 * last["ed_physics_se"]
    assert abs(last["ed_surrogate"] - last["ed_physics"]) <= tol


def test_a_read_only_store_is_refused(setup, tmp_path):
    sc, model, store = setup
    ro = RunStore(store.path, readonly=True)
    with pytest.raises(InputError, match="read-only"):
        physics_check(sc, model, ro)
    ro.close()
