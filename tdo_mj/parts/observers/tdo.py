"""The time delay observer for MIMO plants (paper eqs. 13-14, docs/theory.md §4 and §9).

One update per sample ``update(y(k), u(k−1))``, per subsystem i (degree n, gains K, α):

    e(k−1) = ẑ1(k−1) − y(k−1)
    d_j    = ẑ_(j+1)(k−1) + K_j e(k−1)                       j = 1 .. n−1
    d_n    = α â(k−2) + b̄_i u_i(k−1) + K_n e(k−1)
    ẑ(k)   = ẑ(k−1) + L d,     â(k−1) = d_n − b̄_i u_i(k−1)

With ``b̄ = 0`` this is the paper's TDO as printed (``d_n = α d_n(k−1) + K_n e``, no plant
model); with b̄ from the controller's model it is the input-aware form (docs/theory.md §9).
The update is linear, so it is one matrix-vector product per lane: :func:`tdo_matrix`.
"""

from collections.abc import Callable

import numpy as np

from tdo_mj.base.errors import UserError
from tdo_mj.base.schema import POLE_LIMIT, nums, tname, unknown_key
from tdo_mj.parts.observers import design
from tdo_mj.parts.observers.base import lane_gains, offsets
from tdo_mj.parts.registry import Kind, Param, Tune, register


def tdo_matrix(Ks: list[np.ndarray], alphas: list[float], L: float,
               B: np.ndarray) -> np.ndarray:
    """in: per-subsystem gains K_i (n_i,), α_i, L, input matrix B̄ (q × p).
    out: M with ``[o_1 … o_q] = M @ [s_1 … s_q, y(k−1), u(k−1)]`` where
    ``s_i = [ẑ_i(k−1), â_i(k−2)]`` and ``o_i = [ẑ_i(k), â_i(k−1), d_i]``."""
    q = len(Ks)
    p = B.shape[1]
    ns = sum(len(K) + 1 for K in Ks)
    M = np.zeros((ns + q, ns + q + p))
    r = c = 0
    for i, (K, alpha) in enumerate(zip(Ks, alphas, strict=True)):
        n = len(K)
        ycol, ucol = ns + i, slice(ns + q, ns + q + p)
        for j in range(n):  # ẑ_j(k) = ẑ_j + L (ẑ_(j+1) + K_j e)  (top: α â + B̄u + K_n e)
            M[r + j, c + j] += 1.0
            M[r + j, c + j + 1] += L * (alpha if j == n - 1 else 1.0)
            M[r + j, c] += L * K[j]
            M[r + j, ycol] -= L * K[j]
        M[r + n - 1, ucol] = L * B[i]
        for row in (r + n, r + n + 1):  # â(k−1) = α â + K_n e;  d = â(k−1) + B̄u
            M[row, c + n] = alpha
            M[row, c] += K[-1]
            M[row, ycol] -= K[-1]
        M[r + n + 1, ucol] = B[i]
        r += n + 2
        c += n + 1
    return M


class TimeDelayObserver:
    """in: y(k) (B, q), u(k−1) (B, q)  out: z_hat (B, nz) = ẑ(k), d_hat (B, q) = d_n (the
    estimate of y⁽ⁿ⁾ at t − L), a_hat (B, q) = â(k−1) (:mod:`tdo_mj.parts.contracts`).

    ``Ks``: per subsystem, gains (n_i,) shared by the lanes or (B, n_i) one row per lane;
    ``alphas``: per subsystem, α shared or (B,). ``input_gain`` (optional) maps y (B, q) to
    the diagonal b̄ (B, q); given, the observer is the input-aware TDO, b̄ evaluated at
    y(k−1), the output u(k−1) was computed from. Without it, the paper's form: no plant
    model enters, and an update allocates nothing.
    """

    needs_state = False
    x_hat = None

    def __init__(self, Ks: list[np.ndarray], alphas: list, L: float, n_inputs: int | None = None,
                 input_gain: Callable[[np.ndarray], np.ndarray] | None = None,
                 lanes: int | None = None):
        Kl, al = lane_gains(Ks, alphas, lanes)
        self.lanes = B = len(al)
        for lane in al:
            for i, a in enumerate(lane):
                if not 0.0 < a < 1.0:
                    raise ValueError(f"alpha[{i}]: must be in (0, 1), got {a}")
        self.L = float(L)
        self.degrees = tuple(len(K) for K in Kl[0])
        self.q = q = len(self.degrees)
        self.p = p = q if n_inputs is None else int(n_inputs)
        self.input_gain = input_gain
        self.input_aware = input_gain is not None
        self._ns = ns = sum(n + 1 for n in self.degrees)
        blocks = np.concatenate([[0], np.cumsum([n + 2 for n in self.degrees])])
        i_state = np.concatenate([np.arange(b, b + n + 1)
                                  for b, n in zip(blocks, self.degrees, strict=False)])
        i_d = blocks[:-1] + np.array(self.degrees) + 1
        # rows reordered so that O = M S is [the next state (S's own order), d]: one copy
        # moves the state, d_hat is a view; each row's product is unchanged
        rows = np.concatenate([i_state, i_d])
        self._M = np.stack([tdo_matrix(Kl[b], al[b], self.L, np.zeros((q, p)))[rows]
                            for b in range(B)])
        if p != q and input_gain is not None:
            raise ValueError(f"the input-aware TDO needs one input per output (q = p), got "
                             f"q = {q}, p = {p}")
        self._S = np.zeros((B, ns + q + p))
        self._O = np.zeros((B, ns + q))
        s0 = np.concatenate([[0], np.cumsum([n + 1 for n in self.degrees])[:-1]])
        self._i_szs = np.concatenate([np.arange(b, b + n)  # ẑ in S (and in O)
                                      for b, n in zip(s0, self.degrees, strict=False)])
        self._i_sa = s0 + np.array(self.degrees)  # â in S (and in O)
        self._i_d = ns + np.arange(q)  # d in O
        self._z0 = offsets(self.degrees)
        self._rows_top = self._i_sa - 1
        self._ucols = np.arange(ns + q, ns + q + p)  # b̄ is diagonal: input i on subsystem i
        self._ys = slice(ns, ns + q)
        self._Sv = self._S[:, :, None]
        self._Ov = self._O[:, :, None]
        self._LB = np.zeros((B, q))
        shape = self._M.shape  # flat indices of b̄'s entries, lane-major like b (B, q)
        lane = np.arange(B)[:, None]
        self._flat_top = np.ravel_multi_index((lane, self._rows_top, self._ucols), shape).ravel()
        self._flat_d = np.ravel_multi_index((lane, self._i_d, self._ucols), shape).ravel()
        self.z_hat = np.zeros((B, sum(self.degrees)))
        self.d_hat = self._O[:, ns:]  # a view: written by the product itself
        self.a_hat = np.zeros((B, q))
        # one lane: 1-D views of the same buffers (a scalar loop's cost, the same numbers)
        self._1 = (self._M[0], S0 := self._S[0], self._O[0], S0[:ns], S0[ns:ns + q],
                   S0[ns + q:], self._O[0, :ns], self.z_hat[0], self.a_hat[0]) \
            if B == 1 else None

    def reset(self, y0: np.ndarray, x: np.ndarray | None = None, *,
              z0: np.ndarray | None = None) -> None:
        """ẑ(0) = [y(0), 0, …] (or a known ``z0`` (B, nz)), â = 0, e(0) = 0. ``x`` (the true
        state) is part of the contract and not used."""
        self._S[:] = 0.0
        self._S[:, self._ys] = y0
        if z0 is None:
            self.z_hat[:] = 0.0
            self.z_hat[:, self._z0] = y0
        else:
            self.z_hat[:] = z0
        self._S[:, self._i_szs] = self.z_hat
        self.d_hat[:] = 0.0
        self.a_hat[:] = 0.0

    def get_state(self) -> np.ndarray:
        """out: (B, m) the state carried from tick to tick ([ẑ, â] per subsystem, y(k−1)),
        for linearising the loop (:mod:`tdo_mj.analysis.linearise`)."""
        return self._S[:, :self._ns + self.q].copy()

    def set_state(self, s: np.ndarray) -> None:
        self._S[:, :self._ns + self.q] = s

    def update(self, y: np.ndarray, u_prev: np.ndarray, x: np.ndarray | None = None) -> None:
        S, O = self._S, self._O
        if self.input_gain is not None:
            b = self.input_gain(S[:, self._ys])  # at y(k−1), (B, q)
            np.multiply(b, self.L, out=self._LB)
            self._M.put(self._flat_top, self._LB)
            self._M.put(self._flat_d, b)
        if self._1 is not None:  # one lane
            M0, S0, O0, s_state, s_y, s_u, o_state, z, a = self._1
            s_u[:] = u_prev[0]
            np.dot(M0, S0, out=O0)
            s_state[:] = o_state
            s_y[:] = y[0]
            s_state.take(self._i_szs, out=z)
            s_state.take(self._i_sa, out=a)
            return
        S[:, self._ns + self.q:] = u_prev
        np.matmul(self._M, self._Sv, out=self._Ov)
        S[:, :self._ns] = O[:, :self._ns]
        S[:, self._ys] = y
        S.take(self._i_szs, axis=1, out=self.z_hat)
        S.take(self._i_sa, axis=1, out=self.a_hat)


# --- The scenario kinds 'tdo' (the paper's form) and 'tdo-ia' (input-aware) ----------------

def parse_gains(v, path: str, where) -> dict:
    """in: a ``gains`` entry — ``paper``, ``{K, alpha}`` or ``{poles, pick}`` (through the
    gain design, docs/theory.md §4.3).  out: ``{"K": [[…] per output], "alpha": [… per
    output], "label": …}``."""
    q, n = where.q, where.n
    if v == "paper":
        pg = where.robot.paper_gains
        if pg is None:
            raise UserError(f"{path}: the {where.robot.name} has no printed gains; give poles "
                            f"or K and alpha")
        return {"K": [list(map(float, K)) for K in pg["K"]], "alpha": list(pg["alpha"]),
                "label": "paper"}
    if not isinstance(v, dict):
        raise UserError(f"{path}: expected paper, {{K, alpha}} or {{poles}}, got {tname(v)}")
    allowed = ("poles", "pick") if "poles" in v else ("K", "alpha")
    for key in v:
        if key not in allowed:
            raise UserError(unknown_key(path, key, list(allowed)))
    if "poles" in v:
        P = v["poles"]
        if not isinstance(P, list) or len(P) != q:
            raise UserError(f"{path}.poles: expected {q} lists of {n + 1} poles")
        pick = v.get("pick", 0)
        if isinstance(pick, bool) or not isinstance(pick, int) or pick < 0:
            raise UserError(f"{path}.pick: expected an integer ≥ 0, got {pick!r}")
        checked = [nums(pp, f"{path}.poles[{i}]", length=n + 1, lo=-POLE_LIMIT, hi=0,
                        hi_open=True)
                   for i, pp in enumerate(P)]
        return {**_designed(checked, pick, where.L, path), "label": f"designed from poles {P}"}
    for key in ("K", "alpha"):
        if key not in v:
            raise UserError(f"{path}.{key}: required")
    K = v["K"]
    if not isinstance(K, list) or len(K) != q:
        raise UserError(f"{path}.K: expected {q} lists of {n} gains")
    return {"K": [nums(k, f"{path}.K[{i}]", length=n) for i, k in enumerate(K)],
            "alpha": nums(v["alpha"], f"{path}.alpha", length=q, lo=0, lo_open=True, hi=1,
                          hi_open=True),
            "label": "explicit"}


def _designed(poles: list, pick: int, L: float, path: str) -> dict:
    """in: n + 1 error poles per output, the solution index, L, the entry's path for
    errors.  out: ``{"K": [[…] per output], "alpha": [… per output]}`` of solution ``pick``
    of each output's gain design (docs/theory.md §4.3); UserError naming the output's poles
    or the pick when there is none."""
    K, alpha = [], []
    for i, pp in enumerate(poles):
        try:
            sols = design.design(list(pp), L)
        except UserError as e:
            raise UserError(f"{path}.poles[{i}]: {e}") from None
        if pick >= len(sols):
            raise UserError(f"{path}.pick: {pick} but only {len(sols)} solutions")
        K.append([float(x) for x in sols[pick].K])
        alpha.append(float(sols[pick].alpha))
    return {"K": K, "alpha": alpha}


def _alpha_axis(entry: dict, value, where) -> dict:
    """``observer.alpha``: the gains K kept, α set (a number for every output, or a list)."""
    g = parse_gains(entry.get("gains"), "observer.gains", where)
    a = [float(value)] * where.q if isinstance(value, int | float) else list(value)
    return {**entry, "gains": {"K": g["K"], "alpha": a}}


def _pole_scale_axis(entry: dict, value, where) -> dict:
    """``observer.pole_scale``: every error pole × s, gains redesigned; of several
    solutions, the one whose α is nearest the current."""
    g = parse_gains(entry.get("gains"), "observer.gains", where)
    K2, A2 = [], []
    for k, al in zip(g["K"], g["alpha"], strict=True):
        ps = design.error_poles(np.array(k), al, where.L) * float(value)
        try:
            sols = design.design(list(ps), where.L)
        except UserError as e:
            raise UserError(f"observer.pole_scale = {value!r}: {e}") from None
        best = min(sols, key=lambda s_: abs(s_.alpha - al))
        K2.append([float(x) for x in best.K])
        A2.append(float(best.alpha))
    return {**entry, "gains": {"K": K2, "alpha": A2}}


def _poles_of(entry: dict, where) -> tuple[list, int]:
    """out: (the error poles per output — as given, or recomputed from K and α — and the
    solution index ``pick``) of a TDO entry."""
    v = entry.get("gains")
    if isinstance(v, dict) and "poles" in v:
        return [[complex(p) for p in pp] for pp in v["poles"]], int(v.get("pick", 0))
    g = parse_gains(v, "observer.gains", where)
    poles = [list(design.error_poles(np.array(k), al, where.L))
             for k, al in zip(g["K"], g["alpha"], strict=True)]
    # the entry's own solution: the design's whose α is nearest (the first output's)
    sols = design.design(poles[0], where.L)
    pick = min(range(len(sols)), key=lambda i: abs(sols[i].alpha - g["alpha"][0]))
    return poles, pick


def _with_poles(entry: dict, poles: list, pick: int, where) -> dict:
    """out: the entry with ``gains: {poles, pick}`` when every pole is real, else with the
    designed ``{K, alpha}`` of solution ``pick`` (UserError when there is none)."""
    if all(complex(p).imag == 0 for pp in poles for p in pp):
        return {**entry, "gains": {"poles": [[float(complex(p).real) for p in pp]
                                             for pp in poles], "pick": int(pick)}}
    return {**entry, "gains": _designed(poles, int(pick), where.L, "observer.gains")}


def _ratio_axis(entry: dict, value, where) -> dict:
    """``observer.pole_ratio`` r: every output's error poles made the geometric set
    −ω·rʲ, j = 0 … n, ω the magnitude of its slowest pole now (docs/theory.md §13.2)."""
    poles, pick = _poles_of(entry, where)
    r = float(value)
    return _with_poles(entry, [[-min(abs(p) for p in pp) * r**j for j in range(len(pp))]
                               for pp in poles], pick, where)


def _base_axis(entry: dict, value, where) -> dict:
    """``observer.pole_base`` ω: every output's error poles scaled so that the slowest has
    magnitude ω (their ratios kept; gains redesigned)."""
    poles, pick = _poles_of(entry, where)
    w = float(value)
    return _with_poles(entry, [[p * w / min(abs(x) for x in pp) for p in pp]
                               for pp in poles], pick, where)


def _pick_axis(entry: dict, value, where) -> dict:
    """``observer.pick`` i: solution i of the gain design for the entry's poles (each real
    root c > 0 of the design's constraint is one α = 1/(1 + cL); docs/theory.md §4.3)."""
    poles, _ = _poles_of(entry, where)
    return _with_poles(entry, poles, int(value), where)


def _build(input_aware: bool):
    def build(params: list[dict], ctx) -> TimeDelayObserver:
        q = ctx.q
        Ks = [np.array([p["gains"]["K"][i] for p in params]) for i in range(q)]
        alphas = [np.array([p["gains"]["alpha"][i] for p in params]) for i in range(q)]
        ig = ctx.robot.input_gain(ctx.model) if input_aware else None
        return TimeDelayObserver(Ks, alphas, ctx.L, q, input_gain=ig)

    return build


def _register() -> None:
    gains = Param("gains", "`paper` (the two-link arm's printed gains), `{K: [[…] per output], "
                  "alpha: [… per output]}`, or `{poles: [[n + 1 poles] per output], pick: i}` "
                  "(each pole a number in [−1e9, 0)) "
                  "designed by docs/theory.md §4.3 (solution i, default 0)", type="custom",
                  parse=parse_gains, type_doc="paper \\| {K, alpha} \\| {poles, pick}")
    axes = {"observer.alpha": _alpha_axis, "observer.pole_scale": _pole_scale_axis,
            "observer.pole_ratio": _ratio_axis, "observer.pole_base": _base_axis,
            "observer.pick": _pick_axis}
    # tdo-mj compare tunes the error poles' scale s (gains redesigned, docs/theory.md §12.7)
    tune = Tune("observer.pole_scale", 0.1, 10.0)
    for name, ia, doc in (
            ("tdo", False, "the time delay observer as printed (paper eqs. 13-14, no model)"),
            ("tdo-ia", True, "the input-aware TDO: b̄u from the controller's model enters the "
                             "top estimate (docs/theory.md §9)")):
        register(Kind("observer", name, doc, (gains,), _build(ia), axes=axes,
                      label=lambda p: p["gains"]["label"], tune=tune))


_register()
