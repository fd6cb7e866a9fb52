"""tdo_mj — a MuJoCo testbed for the time delay observer of Lee & Chang.

Data flows one way: scenario → plant / sensor / observer / controller loop → trace →
recordings and metrics.
"""

__version__ = "0.1.0"
