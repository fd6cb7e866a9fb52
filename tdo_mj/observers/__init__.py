"""Observers behind one lane-shaped contract (:class:`tdo_mj.parts.Observer`): the time
delay observer (paper's and input-aware forms), numerical differentiation and the
true-state oracle; gain design and error analysis in :mod:`tdo_mj.observers.design`.
Each module registers its scenario kind (:mod:`tdo_mj.registry`)."""

from tdo_mj.observers.base import Observer
from tdo_mj.observers.numdiff import NumericalDifferentiator
from tdo_mj.observers.oracle import Oracle
from tdo_mj.observers.tdo import TimeDelayObserver

__all__ = ["NumericalDifferentiator", "Observer", "Oracle", "TimeDelayObserver"]
