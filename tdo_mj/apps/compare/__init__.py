"""``tdo-mj compare``: every estimator under one protocol (docs/theory.md §12.7).

:data:`PROTOCOL` states it (``tdo-mj compare --help`` and COMPARE.md print it; this module
imports nothing, so the command line's help stays light). :func:`.protocol.build` runs it
and writes ``compare.json``, ``COMPARE.md`` and the figures into one folder, atomically.
The steps live in :mod:`.trajectories` (1), :mod:`.tuning` and :mod:`.accuracy` (2, 3),
:mod:`.closedloop` (4) and :mod:`.cost` (5); :mod:`.document` and :mod:`.figures` write
them up.
"""

PROTOCOL = """\
1. Trajectories: each robot's shipped scenario (flexarm-iolc-paper, scara-tdc-paper,
   flexjoint-iolc) run in closed loop on its true states (oracle), from rest, along a smooth
   (sine) and a step reference. Calibration: the shipped step and a sine of 0.5×its size at
   0.5 Hz, noise seed 0. Evaluation: a step of -0.6×, a sine of 0.8× at 1 Hz, seeds 1 and 2.
2. Tuning: each kind that declares a tune key is searched on a log grid between its bounds
   (whole numbers if integer), then on finer grids around the best; criterion: the mean
   over outputs and derivatives j = 1..n of log(RMS error of y^(j) / RMS of the true
   y^(j)), over the calibration runs at the shipped sensor; divergent or non-finite = +inf.
   A kind a shipped scenario names also runs with that entry untuned (the TDO's gains).
3. Open loop: every estimator fed the evaluation runs' outputs (recorded torques replayed)
   through a resolver of 2^10 .. 2^20 counts/rev x Gaussian noise 0 .. 1e-3 rad, and the
   shipped sensor: RMS error of each derivative and of y^(n), and the score of step 2.
4. Closed loop: each paper case (flexarm-iolc-paper, -iolc-error30, -ioltdc-paper,
   -ioltdc-error30, scara-tdc-paper, flexjoint-iolc) with each estimator (tuned values)
   feeding its controller: status, tracking RMS, overshoot, peak torque.
5. Cost: microseconds per update, one lane and per lane of a 256-lane batch, beside the
   robot's mj_step, timed in the same process."""
