"""[layers] One contract test over every registered observer kind, on every robot it is for
(docs/theory.md §1: the observer contract) — a new module in ``tdo_mj/parts/observers`` is checked
here by registering, with no test of its own needed for the contract:

- it builds from its shipped entry (else its defaults) and says what it is: ``degrees`` are
  the robot's, ``needs_state`` only for the oracle, ``input_aware`` a bool;
- ``z_hat`` (B, nz) and ``d_hat``, ``a_hat`` (B, q), finite along a recorded closed-loop run;
- the carried state is all it carries: ``set_state(get_state())`` mid-run, the next ticks
  repeat to the bit (what ``tdo-mj analyze`` and the sweep's lanes rest on);
- lanes are independent: two lanes with different sensor noise, batched, give each lane's
  single-lane estimates (1e-12 relative: a batch may take another BLAS kernel path).

The trajectories are compare's (:mod:`tdo_mj.apps.compare.trajectories`): each robot's first
paper case on its true states, 0.1–0.2 s of it.
"""

import numpy as np
import pytest

from tdo_mj.apps.compare import estimators as est
from tdo_mj.apps.compare import openloop as ol
from tdo_mj.apps.compare import protocol, trajectories
from tdo_mj.parts import registry
from tdo_mj.parts.contracts import observer_attr

SCALE = 0.05  # of each robot's first case (4, 2 and 3 s on the shipped robots)
TICKS, MORE = 60, 20  # ticks before the state is read, ticks repeated after it


@pytest.fixture(scope="module")
def robots() -> dict:
    """out: {robot: (Trajectories, {label: Resolved})} — every estimator compare would run,
    and the oracle."""
    out = {}
    for r, stem in protocol.bases().items():
        P = trajectories.record(stem, SCALE)
        table = protocol.resolve_all(P, protocol.config())
        table[est.REFERENCE] = est.Resolved(est.Estimator("oracle", "oracle", "fixed"),
                                            {"kind": "oracle"})
        out[r] = (P, table)
    return out


def _cases() -> list[tuple[str, str]]:
    """out: (robot, kind) for every registered kind but the user's plug-in class."""
    kinds = [k for k in registry.kinds("observer") if k != "plugin"]
    return [(r, k) for r in protocol.bases() for k in kinds]


def _entry(robots: dict, robot: str, kind: str):
    P, table = robots[robot]
    res = next((x for x in table.values() if x.est.kind == kind and x.entry is not None),
               None)
    if res is None:
        reasons = sorted({x.skipped for x in table.values() if x.est.kind == kind})
        pytest.skip(f"{kind} does not run on the {robot}: {'; '.join(reasons) or 'skipped'}")
    return P, res.entry


def _build(P, kind: str, entry: dict, conds: list):
    r = P.base.robot
    ctx = est.context(r, P.base.L, P.true_params, P.model, len(conds),
                      np.array([c.std for c in conds]), P.where.base)
    return est.build([est.params_of(entry, P.where)] * len(conds), kind, ctx)


def _drive(obs, tr, k0: int, k1: int, record: bool = False) -> list:
    """Feed ticks k0 … k1 − 1 of the recorded run (true output, recorded torque); out: the
    estimates after each tick when ``record``."""
    out = []
    for k in range(k0, k1):
        x = tr.x[k][None] if observer_attr(obs, "needs_state") else None
        obs.update(tr.y_true[k][None], tr.u[k - 1][None], x)
        if record:
            out.append([np.array(obs.z_hat, copy=True), np.array(obs.d_hat, copy=True),
                        np.array(observer_attr(obs, "a_hat"), copy=True)])
    return out


@pytest.mark.parametrize("robot, kind", _cases())
def test_builds_and_says_what_it_is(robots, robot, kind):
    P, entry = _entry(robots, robot, kind)
    r = P.base.robot
    obs = _build(P, kind, entry, [ol.grid(r.q, 2 ** 16, 0.0, 1)])
    assert tuple(obs.degrees) == tuple(r.degrees)
    assert observer_attr(obs, "needs_state") == (kind == "oracle")
    assert isinstance(observer_attr(obs, "input_aware"), bool)
    tr = P.traces["eva-step"]
    obs.reset(tr.y_true[0][None], tr.x[0][None])
    _drive(obs, tr, 1, TICKS)
    assert np.shape(obs.z_hat) == (1, r.nz) and np.shape(obs.d_hat) == (1, r.q)
    assert np.shape(observer_attr(obs, "a_hat")) == (1, r.q)
    assert np.isfinite(obs.z_hat).all() and np.isfinite(obs.d_hat).all()


@pytest.mark.parametrize("robot, kind", _cases())
def test_the_carried_state_is_all_it_carries(robots, robot, kind):
    P, entry = _entry(robots, robot, kind)
    obs = _build(P, kind, entry, [ol.grid(P.base.robot.q, 2 ** 16, 0.0, 1)])
    tr = P.traces["eva-step"]
    obs.reset(tr.y_true[0][None], tr.x[0][None])
    _drive(obs, tr, 1, TICKS)
    s = np.array(obs.get_state(), copy=True)
    first = _drive(obs, tr, TICKS, TICKS + MORE, record=True)
    obs.set_state(s)
    again = _drive(obs, tr, TICKS, TICKS + MORE, record=True)
    for a, b in zip(first, again, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("robot, kind", _cases())
def test_lanes_are_independent(robots, robot, kind):
    P, entry = _entry(robots, robot, kind)
    r, tr = P.base.robot, P.traces["eva-step"]
    conds = [ol.grid(r.q, 2 ** 14, 1e-5, 1), ol.grid(r.q, 2 ** 18, 1e-6, 2)]
    Z, D = ol.replay(_build(P, kind, entry, conds), tr, r, conds)
    for i, c in enumerate(conds):
        z1, d1 = ol.replay(_build(P, kind, entry, [c]), tr, r, [c])
        np.testing.assert_allclose(Z[i], z1[0], rtol=1e-12, atol=1e-12 * np.abs(z1).max())
        np.testing.assert_allclose(D[i], d1[0], rtol=1e-12, atol=1e-12 * np.abs(d1).max())
