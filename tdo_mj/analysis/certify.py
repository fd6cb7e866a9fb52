"""A certificate for a spectral radius: how far the computed radius of a matrix known only up
to an entrywise error bound can be trusted, and whether its side of the unit circle is
certain (docs/theory.md §14).

- :func:`certify`: balance J, measure the error ε in the balanced coordinates, the radius ρ,
  its first-order uncertainty from the eigenvalue condition numbers, and the distance
  ``d = min_{|z|=1} σ_min(zI − B)`` by branch-and-bound on arcs of the upper half circle.
- The verdict (the homotopy argument): let ‖E‖₂ ≤ ε < d. For t ∈ [0, 1],
  ``σ_min(zI − B − tE) ≥ σ_min(zI − B) − t‖E‖₂ ≥ d − ε > 0`` on |z| = 1, so no eigenvalue
  of B + tE ever lies on the unit circle. The eigenvalues depend continuously on t, hence
  the number of them inside the circle is the same for t = 0 (the computed B) and t = 1
  (the true matrix, up to the diagonal similarity of balancing). So ρ < 1 with d > ε
  certifies ``stable``, ρ > 1 with d > ε certifies ``unstable``; otherwise ``undecided``.
- :func:`disks`: the componentwise certificate (docs/theory.md §14.7). With V the computed
  eigenvectors and W ≈ V⁻¹, every eigenvalue of J + E (|E| ≤ e entrywise) lies in the union
  of the Gershgorin disks of W J V whose radii add ``|W| e |V|`` and every rounding and
  inverse error; a union of k disks apart from the others holds k eigenvalues. So the true
  radius lies in [``radius_lower``, ``radius_upper``]: ``stable`` when the upper bound is
  below 1, ``unstable`` when the lower is above. It sees the error where it is (a large
  error where the loop is insensitive costs nothing) and needs no search of the circle; it
  says nothing where V is ill-conditioned (a defective eigenvalue), where the distance
  still may.
- The verdict is decided when either test decides (both hold under the same bound).
"""

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
from scipy.sparse.csgraph import connected_components

U = 2.2e-16  # unit round-off
FLOOR_C = 4.0  # ε ≥ FLOOR_C · n · u · ‖B‖_F: the backward error of eig/SVD in floating point
GRID = 64  # arcs of the first level of the branch-and-bound on the upper half circle
RTOL = 0.5  # the distance is refined until its certified lower bound is within this
MAX_LEVELS = 40  # halvings of an arc at most (half-width π/128 · 2⁻⁴⁰)
MAX_EVAL = 2048  # σ_min evaluations at most; beyond, the lower bound is what is certified
VERDICTS = ("stable", "unstable", "undecided")
BIG = 100  # states beyond which the distance's budget shrinks as (BIG/n)²: one σ_min costs n³


@dataclass(frozen=True)
class Certificate:
    """The certificate of one radius (docs/theory.md §14).

    radius: ρ, the computed spectral radius; radius_error: max_i(|λ_i| + κ_i ε) − ρ (first
    order, inf when an eigenvalue is numerically defective); distance: the smallest
    ``σ_min(zI − B)`` found on |z| = 1; distance_lower: a certified lower bound of it;
    epsilon: ε, the error bound in the balanced coordinates (Frobenius, ≥ the round-off
    floor); verdict: ``stable`` | ``unstable`` | ``undecided``; evaluations: how many
    σ_min were computed; radius_lower, radius_upper: the enclosure of the true radius by
    :func:`disks` (0, inf where the disks say nothing)."""

    radius: float
    radius_error: float
    distance: float
    distance_lower: float
    epsilon: float
    verdict: str
    evaluations: int = 0
    radius_lower: float = 0.0
    radius_upper: float = np.inf

    @property
    def bound(self) -> float:
        """out: the upper bound of the true radius: the disks' where they give one (a
        bound), else the first-order ρ + radius_error (an estimate; inf where that says
        nothing)."""
        return self.radius_upper if np.isfinite(self.radius_upper) else (
            self.radius + self.radius_error)

    def as_json(self) -> dict:
        """out: the fields as plain floats and strings (inf as None)."""
        def f(x):
            return float(x) if np.isfinite(x) else None

        return {"radius": f(self.radius), "radius_error": f(self.radius_error),
                "distance": f(self.distance), "distance_lower": f(self.distance_lower),
                "epsilon": f(self.epsilon), "verdict": self.verdict,
                "evaluations": self.evaluations, "radius_lower": f(self.radius_lower),
                "radius_upper": f(self.radius_upper)}


def entrywise(J: np.ndarray, err: np.ndarray | float) -> np.ndarray:
    """in: J, its error bound as a matrix or a scalar relative bound.  out: the entrywise
    bound e (|E_ij| ≤ e_ij): |err|, or err·|J|."""
    return np.abs(J) * float(err) if np.ndim(err) == 0 else np.abs(np.asarray(err, float))


def balanced(J: np.ndarray, err: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """in: a real square J, its entrywise error bound (a matrix e, or a scalar relative
    bound: e = err·|J|).  out: (B = D⁻¹ J D, D⁻¹ e D) with D the diagonal of
    ``scipy.linalg.matrix_balance`` (no permutation): same eigenvalues, the bound carried
    along entrywise."""
    J = np.asarray(J, float)
    e = entrywise(J, err)
    if e.shape != J.shape:
        raise ValueError(f"error bound: expected shape {J.shape}, got {e.shape}")
    B, T = sl.matrix_balance(J, permute=False)
    d = np.diag(T)
    return B, e * d[None, :] / d[:, None]


def epsilon(B: np.ndarray, eB: np.ndarray) -> float:
    """in: the balanced matrix and its entrywise error bound.  out: ε = ‖eB‖_F, at least the
    round-off floor FLOOR_C·n·u·‖B‖_F (‖E‖₂ ≤ ‖E‖_F ≤ ‖eB‖_F for |E| ≤ eB)."""
    return max(float(np.linalg.norm(eB)), FLOOR_C * len(B) * U * float(np.linalg.norm(B)))


def condition_numbers(B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """in: a square matrix.  out: (its eigenvalues λ_i, their condition numbers
    κ_i = ‖y_i‖‖x_i‖/|y_iᴴ x_i| from the left and right eigenvectors; inf where y_iᴴ x_i = 0,
    a defective eigenvalue)."""
    w, vl, vr = sl.eig(B, left=True, right=True, check_finite=False)
    dots = np.abs(np.einsum("ij,ij->j", vl.conj(), vr))
    norms = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    with np.errstate(divide="ignore"):
        return w, np.where(dots > 0, norms / np.maximum(dots, 1e-300), np.inf)


def radius_error(B: np.ndarray, eps: float) -> tuple[float, float]:
    """in: a square matrix, a perturbation size.  out: (ρ, max_i(|λ_i| + κ_i ε) − ρ) with
    κ_i = ‖y_i‖‖x_i‖/|y_iᴴ x_i| from the left and right eigenvectors (first order; inf
    when some κ_i ε ≥ 1, where the first-order bound says nothing)."""
    w, kappa = condition_numbers(B)
    rho = float(np.abs(w).max())
    spread = kappa * eps
    if not np.all(spread < 1.0):  # first order says nothing once it spans the unit radius
        return rho, np.inf
    return rho, float(np.max(np.abs(w) + spread) - rho)


def _smin(B: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """out: σ_min(e^{iθ}I − B) for each θ (batched SVD, values only)."""
    n = len(B)
    M = np.exp(1j * theta)[:, None, None] * np.eye(n) - B[None]
    return np.linalg.svd(M, compute_uv=False)[:, -1]


def distance(B: np.ndarray, eps: float,
             budget: int = MAX_EVAL) -> tuple[float, float, int]:
    """in: a real square matrix, the perturbation size ε, the σ_min evaluations allowed.
    out: (the smallest σ_min(zI − B)
    found on |z| = 1, a certified lower bound of the minimum, evaluations). Branch-and-bound
    on arcs of the upper half circle (B real: σ_min at z̄ equals that at z): an arc of
    angular half-width w about θ with value s holds values ≥ s − w (σ_min is 1-Lipschitz in
    z and the chord is at most the arc). An arc is split while s − w ≤ max(ε, (1 − RTOL)·best);
    the search stops at once when a value ≤ ε is found (then the lower bound is 0), and
    after ``budget`` evaluations (the lower bound then over the arcs still open)."""
    w = np.pi / (2 * GRID)
    theta = (np.arange(GRID) + 0.5) * 2 * w
    s = _smin(B, theta)
    ends = _smin(B, np.array([0.0, np.pi]))  # real eigenvalues: the usual minima
    best, n_eval = float(min(s.min(), ends.min())), GRID + 2
    lower = np.inf
    for _ in range(MAX_LEVELS):
        if best <= eps:
            return best, 0.0, n_eval
        open_ = s - w <= max(eps, (1 - RTOL) * best)
        lower = min(lower, float((s[~open_] - w).min(initial=np.inf)))
        if not open_.any():
            return best, min(lower, best), n_eval
        if n_eval + 2 * open_.sum() > budget:
            break
        w /= 2
        theta = np.concatenate([theta[open_] - w, theta[open_] + w])
        s = _smin(B, theta)
        best, n_eval = min(best, float(s.min())), n_eval + len(theta)
    return best, max(0.0, min(lower, float((s - w).min()), best)), n_eval  # arcs left open


def _gamma(k: int) -> float:
    """out: γ_k = k·u/(1 − k·u), the bound of k rounded operations in a chain (Higham)."""
    return k * U / (1.0 - k * U)


def _rows(M: np.ndarray) -> np.ndarray:
    return M.sum(axis=1)


def _similar(J: np.ndarray, V: np.ndarray, e: np.ndarray) -> tuple | None:
    """in: J, a computed basis V, the entrywise bound e.  out: (fl(W J V), |W||J||V|,
    |W| e |V|, f = ‖WV − I‖_∞ with its own rounding) for W the computed inverse of V — the
    pieces of both disk constructions; None when V is not finite or not invertible, or
    f ≥ ½."""
    n = len(J)
    if not np.all(np.isfinite(V)):
        return None
    try:
        W = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return None
    aW, aV = np.abs(W), np.abs(V)  # complex products: √2·γ_{n+2} ≤ γ_{2n+4}
    f = float(np.max(_rows(np.abs(W @ V - np.eye(n)) + _gamma(2 * n + 4) * (aW @ aV))))
    if not np.isfinite(f) or f >= 0.5:
        return None
    return W @ J @ V, aW @ np.abs(J) @ aV, aW @ e @ aV, f


def gershgorin(J: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """in: a real square J, its entrywise error bound e (|E| ≤ e).  out: (centres c_i,
    radii r_i) such that every eigenvalue of every J + E lies in ∪ disk(c_i, r_i) and a
    union of k disks apart from the others holds k of them; None where the eigenvectors
    do not give one (not finite, or ‖WV − I‖_∞ ≥ ½).

    With V the computed eigenvectors (unit columns), W the computed inverse, F = WV − I
    (exact, |F − fl(F)| ≤ γ_{2n+4}|W||V|, a complex product): V⁻¹(J + E)V = (I + F)⁻¹K
    with K = W(J + E)V, which is K plus a matrix of ∞-norm at most f/(1 − f)·‖K‖_∞,
    f = ‖F‖_∞. K is fl(WJV) plus its rounding (≤ γ_{4n}|W||J||V|, complex products counted
    twice) plus WEV (≤ |W|e|V|).
    Each radius: the off-diagonal row sum of fl(WJV), those two row sums, the inverse's
    term; then × (1 + γ_{4n}) for the rounding of |W|e|V| and of the sums themselves."""
    n = len(J)
    _, V = sl.eig(J, check_finite=False)
    t = _similar(J, V, e)
    if t is None:
        return None
    D, WJV, WeV, f = t
    known = _gamma(4 * n) * _rows(WJV) + _rows(WeV)  # K − fl(WJV), row sums at most
    K = float(np.max(_rows(np.abs(D)) + known))  # ‖K‖_∞ at most
    off = _rows(np.abs(D)) - np.abs(np.diag(D))
    r = off + known + f / (1 - f) * K
    return np.diag(D), r * (1 + _gamma(4 * n))  # the products |W|e|V| and the row sums


def enclosure(c: np.ndarray, r: np.ndarray,
              owner: np.ndarray | None = None) -> tuple[float, float]:
    """in: Gershgorin centres and radii, and the block each disk belongs to (None: each its
    own).  out: (lower, upper) bounds of the spectral radius of any matrix whose eigenvalues
    they enclose: upper = max |c_i| + r_i; lower = the largest, over the connected unions of
    disks (whole blocks: each union holds an eigenvalue), of its smallest |c_i| − r_i (at
    least 0)."""
    slack = 1 + 8 * U  # the last roundings (|c|, the sums, the touch test) outward
    touch = np.abs(c[:, None] - c[None, :]) <= (r[:, None] + r[None, :]) * slack
    if owner is not None:
        touch |= owner[:, None] == owner[None, :]
    _, label = connected_components(touch, directed=False)
    near = (np.abs(c) - r * slack) / slack
    lower = max(float(near[label == k].min()) for k in np.unique(label))
    return max(lower, 0.0), float(np.max((np.abs(c) + r) * slack))


CLUSTER = 1e-3  # eigenvalues closer than this (× max(1, |λ|)) share one block
MAX_CLUSTERS = 12  # clusters of more than one eigenvalue at most (each one Schur form)


def clusters(w: np.ndarray) -> list[np.ndarray]:
    """in: eigenvalues.  out: index groups of eigenvalues chained by distances below
    CLUSTER·max(1, |λ|) (single linkage), in order of their first member."""
    near = np.abs(w[:, None] - w[None, :]) <= CLUSTER * np.maximum(1.0, np.abs(w))[:, None]
    _, label = connected_components(near, directed=False)
    return [np.flatnonzero(label == k) for k in dict.fromkeys(label)]


def _basis(J: np.ndarray, w: np.ndarray, V: np.ndarray, idx: np.ndarray) -> np.ndarray | None:
    """out: an n × k basis of the invariant subspace of the eigenvalues w[idx]: the
    eigenvector for one, else the leading Schur vectors with those eigenvalues sorted first
    (orthonormal: a defective cluster's eigenvectors are not a basis); None when the Schur
    form does not put exactly k there."""
    if len(idx) == 1:
        return V[:, idx]
    c, rad = w[idx], CLUSTER * max(1.0, float(np.abs(w[idx]).max())) * len(idx)
    _, Q, k = sl.schur(J.astype(complex), output="complex",
                       sort=lambda z: bool(np.min(np.abs(c - z)) <= rad))
    return Q[:, :k] if k == len(idx) else None


def _spread(r: float, nu: float, k: int) -> float:
    """out: δ with δ / Σ_{m<k} (ν/δ)^m = r (the left side grows with δ): beyond δ from every
    eigenvalue of a k × k triangular block Λ + N (‖N‖ ≤ ν), σ_min(Λ + N − z) exceeds r."""
    def g(d):
        return d / sum((nu / d) ** m for m in range(k))
    lo, hi = r, r + nu + 1.0
    for _ in range(200):
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if g(mid) < r else (lo, mid)
        if hi <= lo * (1 + 1e-12):
            break
    return hi


def block_gershgorin(J: np.ndarray, e: np.ndarray) -> tuple | None:
    """in: a real square J, its entrywise error bound.  out: (centres, radii, block of
    each disk) — every eigenvalue of every J + E (|E| ≤ e) lies in the union, and a union of
    whole blocks apart from the others holds as many eigenvalues as those blocks have
    columns; None where the bases do not give one, beyond BIG states or MAX_CLUSTERS
    clusters (each cluster costs a Schur form of J). The disks of :func:`gershgorin` with a
    cluster of close eigenvalues (a near-defective block) kept as one block of the basis:
    Feingold–Varga's theorem on W(J + E)V, block i's region {z : σ_min(D_ii − z) ≤ r_i},
    r_i = Σ_{j≠i} ‖D_ij‖_F + Σ_j ‖P_ij‖_F with P the entrywise bound of every error term
    of :func:`gershgorin`, contained in disks of radius :func:`_spread` about D_ii's
    eigenvalues (docs/theory.md §14.7)."""
    n = len(J)
    if n > BIG:  # one n³ Schur form per cluster: a 652-state loop has hundreds
        return None
    w, V = sl.eig(J, check_finite=False)
    groups = clusters(w)
    if sum(len(g) > 1 for g in groups) > MAX_CLUSTERS:
        return None
    parts = [_basis(J, w, V, g) for g in groups]
    if any(b is None for b in parts):
        return None
    t = _similar(J, np.hstack(parts), e)
    if t is None:
        return None
    D, WJV, WeV, f = t
    P = _gamma(4 * n) * WJV + WeV
    K = float(np.max(_rows(np.abs(D)) + _rows(P)))
    P = P + f / (1 - f) * K
    cuts = np.cumsum([0] + [len(g) for g in groups])
    blocks = [slice(a, b) for a, b in itertools.pairwise(cuts)]
    cs, rs, owner = [], [], []
    for i, bi in enumerate(blocks):
        r = sum(np.linalg.norm(D[bi, bj]) for j, bj in enumerate(blocks) if j != i)
        r += sum(np.linalg.norm(P[bi, bj]) for bj in blocks)
        Dii = D[bi, bi]
        k = Dii.shape[0]
        r = (r + FLOOR_C * k * U * np.linalg.norm(Dii)) * (1 + _gamma(4 * n))  # its Schur
        if k == 1:
            lam, delta = Dii[0], r
        else:
            T, _ = sl.schur(Dii, output="complex")
            lam, delta = np.diag(T), _spread(r, float(np.linalg.norm(np.triu(T, 1))), k)
        cs += list(np.atleast_1d(lam))
        rs += [delta] * k
        owner += [i] * k
    return np.array(cs), np.array(rs), np.array(owner)


def disks(J: np.ndarray, err: np.ndarray | float) -> tuple[float, float]:
    """in: a real square J, its entrywise error bound (a matrix, or a scalar relative bound).
    out: (lower, upper) bounds of the spectral radius of every J + E with |E| ≤ e — the
    tighter of :func:`gershgorin`'s and :func:`block_gershgorin`'s (:func:`enclosure`;
    docs/theory.md §14.7); (0, inf) where neither gives disks."""
    J = np.asarray(J, float)
    e = entrywise(J, err)
    lo, hi = 0.0, np.inf
    g = gershgorin(J, e)
    if g is not None:
        lo, hi = enclosure(*g)
    if lo <= 1.0 <= hi:  # undecided by the eigenvectors: try the blocks
        b = block_gershgorin(J, e)
        if b is not None:
            lo_b, hi_b = enclosure(*b)
            lo, hi = max(lo, lo_b), min(hi, hi_b)
    return lo, hi


def certify(J: np.ndarray, err: np.ndarray | float) -> Certificate:
    """in: a real square matrix J (e.g. a loop's one-tick Jacobian), an entrywise bound on
    its error |E_ij| ≤ e_ij (a matrix, or a scalar relative bound).  out: the
    :class:`Certificate` of its spectral radius — balanced first, ε measured there, the
    distance's verdict by the homotopy argument of the module docstring, the disks'
    enclosure beside it; decided when either decides, the distance searched beyond its first
    grid only where the disks do not decide (docs/theory.md §14)."""
    B, eB = balanced(J, err)
    eps = epsilon(B, eB)
    rho, drho = radius_error(B, eps)
    lo, hi = disks(B, eB)  # its own rounding counted: no floor (balancing scales by 2^k)
    by_disks = "stable" if hi < 1.0 else "unstable" if lo > 1.0 else "undecided"
    # decided by the disks: the distance on the first grid only (a 650-state loop's full
    # search is ~1700 SVDs, 200 s; its grid 66); beyond BIG states its budget shrinks as 1/n²
    budget = max(GRID + 2, int(MAX_EVAL * min(1.0, (BIG / len(B)) ** 2)))
    d, lower, n_eval = distance(B, eps, budget if by_disks == "undecided" else GRID + 2)
    by_distance = "undecided" if lower <= eps or rho == 1.0 else (
        "stable" if rho < 1.0 else "unstable")
    decided = {by_distance, by_disks} - {"undecided"}
    verdict = decided.pop() if len(decided) == 1 else "undecided"
    return Certificate(rho, drho, d, lower, eps, verdict, n_eval, lo, hi)
