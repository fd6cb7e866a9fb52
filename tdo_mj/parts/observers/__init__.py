"""Observers behind one lane-shaped contract (:class:`tdo_mj.parts.contracts.Observer`), one
module per kind, each registering it (:mod:`tdo_mj.parts.registry`, which loads every module
here by name): the time delay observer in the paper's and the input-aware form (``tdo``),
numerical differentiation (``numdiff``), the true-state oracle (``oracle``), and the family
of docs/theory.md §12 — ``red``, ``linear`` (the ESO), ``hgo``, ``kalman``, ``algebraic``,
``ekf``. ``design`` holds the TDO's gain design and error analysis, ``base`` and ``gains``
what several share. This face imports none of them: import a kind from its module."""
