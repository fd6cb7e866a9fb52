"""The core on the parts: a scenario read and checked (``scenario``), the step loop that
runs parts that keep the contracts (``loop``), the runner that builds and runs a scenario's
variants (``runner``), an observer replayed on a recorded run (``replay``), the trace, its
metrics and checks, and the recordings (``record/``: Rerun, MCAP, golden traces, their
diff). Imports :mod:`tdo_mj.parts` and :mod:`tdo_mj.base`."""
