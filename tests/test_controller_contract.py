"""[layers] One contract test over every registered controller kind, on every robot it is for
(docs/theory.md §6, the controller contract of tdo_mj/parts/contracts.py) — a new module in
``tdo_mj/parts/controllers`` is checked here by registering:

- it builds from the robot's first paper case (its tracking poles) and returns u (B, q),
  finite, along a recorded true-state run fed to it open loop;
- the carried state is all it carries: ``set_state(get_state())`` mid-run, the next ticks
  repeat to the bit (what ``tdo-mj analyze`` rests on);
- lanes are independent: two lanes with different poles, batched, give each lane's
  single-lane torques (1e-12 relative: a batch may take another BLAS kernel path);
- the clamp holds: with a torque limit, |u| never exceeds it.

The run is each robot's first case on true states, 0.1 s of it (the loop's own recording);
the controller sees the recorded state through a stand-in for the oracle.
"""

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ROOT

from tdo_mj.apps.compare import protocol
from tdo_mj.core import runner, scenario
from tdo_mj.parts import registry
from tdo_mj.parts.robots import ROBOTS

TICKS, MORE = 40, 20
USER = ("plugin", "callback")  # a user's class or function: no built-in to check


def _cases() -> list[tuple[str, str]]:
    return [(r, k) for r, stem in protocol.bases().items()
            for k, kind in registry.kinds("controller").items()
            if k not in USER and kind.for_robot(ROBOTS[r])]


def _scenario(robot: str, kind: str | None = None, poles: list | None = None, limit=None):
    """out: the robot's first case, 0.1 s, true states only, under controller ``kind``
    (None: the case's own) with ``poles`` (None: the case's) and torque ``limit`` (None:
    none)."""
    path = ROOT / "scenarios" / f"{protocol.bases()[robot]}.yaml"

    def edit(d: dict) -> dict:
        d["duration"] = 0.1
        d["controller"] = {"kind": kind or d["controller"]["kind"],
                           "poles": poles or d["controller"]["poles"]}
        d["variants"] = [{"name": "oracle", "observer": {"kind": "oracle"}}]
        d.pop("hardware", None)
        control = d.setdefault("control", {})
        control.pop("torque_limit", None)
        if limit is not None:
            control["torque_limit"] = limit
        return d
    return scenario.derived(path, edit=edit)


@pytest.fixture(scope="module")
def recorded() -> dict:
    """out: {robot: the true-state trace of its first case under its own law}."""
    return {r: runner.run(_scenario(r))["oracle"] for r in protocol.bases()}


def _controller(sc, lanes: int = 1):
    return runner.build([(sc, sc.variants[0])] * lanes).controller


def _obs(tr, k: int, lanes: int = 1) -> SimpleNamespace:
    """The oracle's estimates at tick k, from the recording, on ``lanes`` lanes."""
    rep = lambda a: np.repeat(a[k][None], lanes, axis=0)  # noqa: E731
    return SimpleNamespace(z_hat=rep(tr.z_true), d_hat=rep(tr.d_true), a_hat=rep(tr.d_true),
                           x_hat=rep(tr.x), input_aware=False, needs_state=True)


def _drive(ctl, tr, k0: int, k1: int, lanes: int = 1) -> list[np.ndarray]:
    out = []
    for k in range(k0, k1):
        yd = np.repeat(tr.y_d[k][None], lanes, axis=0)
        y = np.repeat(tr.y_true[k][None], lanes, axis=0)
        out.append(np.array(ctl(_obs(tr, k, lanes), yd, y), copy=True))
    return out


@pytest.mark.parametrize("robot, kind", _cases())
def test_builds_and_gives_finite_torques_of_its_shape(recorded, robot, kind):
    tr, ctl = recorded[robot], _controller(_scenario(robot, kind))
    ctl.reset()
    us = _drive(ctl, tr, 1, TICKS)
    assert all(u.shape == (1, ROBOTS[robot].q) and np.isfinite(u).all() for u in us)
    assert max(np.abs(u).max() for u in us) > 0  # it acts


@pytest.mark.parametrize("robot, kind", _cases())
def test_the_carried_state_is_all_it_carries(recorded, robot, kind):
    tr, ctl = recorded[robot], _controller(_scenario(robot, kind))
    ctl.reset()
    _drive(ctl, tr, 1, TICKS)
    s = np.array(ctl.get_state(), copy=True)
    first = _drive(ctl, tr, TICKS, TICKS + MORE)
    ctl.set_state(s)
    again = _drive(ctl, tr, TICKS, TICKS + MORE)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("robot, kind", _cases())
def test_lanes_are_independent(recorded, robot, kind):
    tr = recorded[robot]
    base = _scenario(robot, kind)
    poles = [list(base.controller.params["poles"]),
             [1.5 * p for p in base.controller.params["poles"]]]
    scs = [_scenario(robot, kind, p) for p in poles]
    both = runner.build([(sc, sc.variants[0]) for sc in scs]).controller
    both.reset()
    U = _drive(both, tr, 1, TICKS, lanes=2)
    for i, sc in enumerate(scs):
        one = _controller(sc)
        one.reset()
        u1 = _drive(one, tr, 1, TICKS)
        for u2, u in zip(U, u1, strict=True):
            np.testing.assert_allclose(u2[i], u[0], rtol=1e-12, atol=1e-12 * np.abs(u).max())


@pytest.mark.parametrize("robot, kind", _cases())
def test_the_clamp_holds(recorded, robot, kind):
    tr, q = recorded[robot], ROBOTS[robot].q
    free = _controller(_scenario(robot, kind))
    free.reset()
    peak = max(np.abs(u).max() for u in _drive(free, tr, 1, TICKS))
    limit = [float(0.25 * peak)] * q
    ctl = _controller(_scenario(robot, kind, limit=limit))
    ctl.reset()
    us = _drive(ctl, tr, 1, TICKS)
    assert max(np.abs(u).max() for u in us) <= 0.25 * peak
    assert any(np.isclose(np.abs(u), 0.25 * peak).any() for u in us)  # it bit
