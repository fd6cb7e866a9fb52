"""Observers behind one lane-shaped contract (:class:`tdo_mj.parts.contracts.Observer`): the time
delay observer (paper's and input-aware forms), numerical differentiation and the
true-state oracle; gain design and error analysis in :mod:`tdo_mj.parts.observers.design`.
Each module registers its scenario kind (:mod:`tdo_mj.parts.registry`)."""

from tdo_mj.parts.observers.base import Observer
from tdo_mj.parts.observers.numdiff import NumericalDifferentiator
from tdo_mj.parts.observers.oracle import Oracle
from tdo_mj.parts.observers.tdo import TimeDelayObserver

__all__ = ["NumericalDifferentiator", "Observer", "Oracle", "TimeDelayObserver"]
