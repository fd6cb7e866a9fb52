"""``tdo-mj tune``: search one variant's observer parameters together with the controller's
tracking poles for the smallest worst spectral radius of the linearised sampled loop over
operating points and modelling errors, verify the best by batched simulation, and write a
tuned scenario (docs/theory.md §11, §13); ``--goals``: the goal-based design (§17.4).

One module per job:

- :mod:`tdo_mj.apps.tune.core` — the setup (poses, axes, model scales), candidates, their
  scores by linearisation (branch and bound over poses × scales) and the grid search,
  the batched simulation of the best;
- :mod:`tdo_mj.apps.tune.run` — :func:`tune` / :func:`tune_many`: search, simulate, verify;
- :mod:`tdo_mj.apps.tune.files` — the tuned scenario written with its comments;
- :mod:`tdo_mj.apps.tune.table` — the console table;
- :mod:`tdo_mj.apps.tune.goals` — ``--goals``: differential evolution on hard and soft goals, the
  front, the certified and verified choice (imported on its own: it loads scipy and
  matplotlib).

This package re-exports the first four modules' public names, so ``from tdo_mj.apps import tune``
reads as one module.
"""

from tdo_mj.apps.tune.core import (
    BASE_RANGE,
    CTL_RANGE,
    CTL_SCALE,
    EULER_LIMIT,
    OBS_BASE,
    OBS_PICK,
    OBS_RATIO,
    PATH_FRACTIONS,
    PICKS,
    RATIOS,
    Budget,
    Candidate,
    Setup,
    axes_of,
    candidate,
    controller_section,
    distinct_poles,
    evaluate,
    pick_variant,
    poses,
    scenario_of,
    search,
    setup,
    simulate,
)
from tdo_mj.apps.tune.files import (
    RADII_HEAD,
    at_edge,
    cell,
    check_out,
    command,
    model_path_for,
    plain,
    radius_rows,
    tuned_name,
    write,
)
from tdo_mj.apps.tune.run import as_json, cand_json, chosen, tune, tune_many, verified
from tdo_mj.apps.tune.table import print_table

__all__ = [
    "BASE_RANGE", "CTL_RANGE", "CTL_SCALE", "EULER_LIMIT",
    "OBS_BASE", "OBS_PICK", "OBS_RATIO", "PATH_FRACTIONS", "PICKS",
    "RADII_HEAD", "RATIOS", "Budget", "Candidate", "Setup", "as_json", "at_edge", "axes_of",
    "cand_json", "candidate", "cell", "check_out", "chosen", "command", "controller_section",
    "distinct_poles", "evaluate", "model_path_for", "pick_variant", "plain", "poses",
    "print_table", "radius_rows", "scenario_of", "search", "setup", "simulate", "tune",
    "tune_many", "tuned_name", "verified", "write",
]
