"""``tdo-mj report``: the paper's five claims, run, measured, plotted and judged.

- :mod:`runs` runs the shipped paper scenarios on both backends and initial states and
  linearises their loops;
- :mod:`shadow` measures observers replayed offline on a recorded true-state trajectory
  (:mod:`tdo_mj.core.replay`): their errors and their sensitivity to the resolver and the
  noise, so the observer is judged apart from the loop;
- :mod:`verdicts` turns the measured metrics into a verdict per claim by stated criteria;
- :mod:`figures` (matplotlib, the ``report`` extra) and :mod:`document` write the page.
"""
