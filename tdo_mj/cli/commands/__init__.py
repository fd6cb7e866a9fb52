"""The subcommands beyond ``check-model``, one module per command or family: each ``add_*``
registers its parser; :data:`REGISTRY` lists them in the order ``tdo-mj --help`` shows.

- :mod:`~tdo_mj.cli.commands.run` — ``design-gains``, ``run``;
- :mod:`~tdo_mj.cli.commands.recordings` — ``diff``, ``view``, ``golden``;
- :mod:`~tdo_mj.cli.commands.analyze` — ``analyze``;
- :mod:`~tdo_mj.cli.commands.tune` — ``tune``;
- :mod:`~tdo_mj.cli.commands.apps` — ``report``, ``sweep``, ``compare``;
- :mod:`~tdo_mj.cli.commands.tables` — the console tables they print.
"""

from tdo_mj.cli.commands.analyze import add_analyze
from tdo_mj.cli.commands.apps import add_compare, add_report, add_sweep
from tdo_mj.cli.commands.recordings import add_diff, add_golden, add_view
from tdo_mj.cli.commands.run import add_design_gains, add_run
from tdo_mj.cli.commands.tune import add_tune

REGISTRY: list = [add_design_gains, add_run, add_diff, add_view, add_golden, add_analyze,
                  add_tune, add_report, add_sweep, add_compare]
