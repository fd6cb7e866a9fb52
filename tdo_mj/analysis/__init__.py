"""Analysis on the core: a loop linearised about a pose (``linearise``: the exact one-tick
map and its Jacobian with Ridders' error), the noise it passes through (``noise``), the
certificate that decides stable / unstable / undecided (``certify``), and the one search
core every tuner runs on (``search``). Imports the core, the parts and the base; nothing
below imports it."""
