"""``tdo-mj sweep``: grid and Monte Carlo sweeps over a scenario — :mod:`spec` (the sweep
file), :mod:`batch` (many loops in one, ``mujoco.batch``), :mod:`execute` (shards, local
or Ray), :mod:`output` (rows, parquet, summary, heat maps), :mod:`run` (a sweep file run)."""
