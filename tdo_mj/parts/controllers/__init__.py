"""Controllers (docs/theory.md §6), lane-shaped (:class:`tdo_mj.parts.contracts.Controller`):
``in: observer, yd (B, q, n + 1), y (B, q)  out: u (B, q)`` motor torques. One module per
law, each registering its scenario kind (:mod:`tdo_mj.parts.registry`) with what it needs of
a robot; :mod:`~tdo_mj.parts.controllers.base` holds what they share.

* :mod:`~tdo_mj.parts.controllers.iolc` — input-output linearisation: ``u = (v − a(x̂)) /
  b(x̂)``, x̂ the observer's own state estimate if it has one (the oracle's true x), else ẑ
  through the model's inverse canonical map. It needs the robot's ``a_b``.
* :mod:`~tdo_mj.parts.controllers.tde` — time delay estimation: ``u = (v − Ĥ) / b̄`` with
  ``Ĥ = ŷ⁽ⁿ⁾(t − L) − b̄ u(t − L)`` from the observer's d_hat (or its a_hat, for an
  input-aware observer). With b̄(y) from the model it is IOLTDC (``ioltdc``); with a constant
  b̄ it is TDC (``tdc``), ``τ = M̄ (q̈_d + K_D ė + K_P e) + τ(t − L) − M̄ q̈̂(t − L)``, b̄ = N/M̄ —
  for a robot whose input gain is constant (the formula is the SCARA's, n = 2).

``v = y_d⁽ⁿ⁾ + Σ_j k_j (y_d⁽ʲ⁾ − ẑ_(j+1))`` places the tracking poles. All act on the
controller's model only (the modelling-error scale never touches the plant).
"""

from tdo_mj.parts.controllers.base import Law, tracking_gains
from tdo_mj.parts.controllers.iolc import IOLC
from tdo_mj.parts.controllers.tde import TDE

__all__ = ["IOLC", "TDE", "Law", "tracking_gains"]
