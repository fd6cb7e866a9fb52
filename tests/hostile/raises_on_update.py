"""Hostile plug-ins for tests/hostile."""

import numpy as np

CONSTANT = 3


class Obs:
    needs_state = False

    def __init__(self, ctx):
        self.degrees = ctx.degrees
        self.z_hat, self.d_hat = np.zeros(sum(ctx.degrees)), np.zeros(ctx.q)

    def reset(self, y0, x=None):
        pass

    def update(self, y, u_prev, x=None):
        raise RuntimeError("a hostile observer")


class NoneLaw:
    def __init__(self, ctx):
        pass

    def reset(self):
        pass

    def __call__(self, obs, yd, y):
        return None
