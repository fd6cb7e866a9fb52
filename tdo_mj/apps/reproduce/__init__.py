"""``tdo-mj report``: the paper's five claims, run, measured, plotted and judged.

- :mod:`runs` runs the shipped paper scenarios on both backends and initial states and
  linearises their loops;
- :mod:`shadow` runs observers offline on a recorded true-state trajectory (noise
  sensitivity, the Theorem 1 bound), so the observer is judged apart from the loop;
- :mod:`verdicts` turns the measured metrics into a verdict per claim by stated criteria;
- :mod:`figures` (matplotlib, the ``report`` extra) and :mod:`document` write the page.
"""
