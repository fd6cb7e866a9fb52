"""Hostile plug-ins of the run loop's area (tests/hostile/physics-*.yaml)."""

import numpy as np


class NanDhat:
    """One lane: z_hat = [y, 0, …], d_hat NaN from the fifth update on."""

    def __init__(self, ctx):
        self.z_hat, self.d_hat, self.k = np.zeros(sum(ctx.degrees)), np.zeros(ctx.q), 0
        self._y = np.cumsum((0, *ctx.degrees[:-1]))

    def reset(self, y0, x=None):
        self.z_hat[self._y] = y0

    def update(self, y, u_prev, x=None):
        self.k += 1
        self.z_hat[self._y] = y
        if self.k >= 5:
            self.d_hat[:] = np.nan


class NanDhatLanes:
    """The same, lane-shaped, to the README's contract only (no needs_state, x_hat, …)."""

    lanes = True

    def __init__(self, ctx):
        self.z_hat = np.zeros((ctx.lanes, sum(ctx.degrees)))
        self.d_hat, self.k = np.zeros((ctx.lanes, ctx.q)), 0
        self._y = np.cumsum((0, *ctx.degrees[:-1]))

    def reset(self, y0, x=None):
        self.z_hat[:, self._y] = y0

    def update(self, y, u_prev, x=None):
        self.k += 1
        self.z_hat[:, self._y] = y
        if self.k >= 5:
            self.d_hat[:] = np.nan
