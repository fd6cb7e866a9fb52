"""The paper's TDO gains (section III.2): the arm's descriptor holds them
(:data:`tdo_mj.parts.robots.flexarm.TDO_K1` …, ``ROBOT.paper_gains``); these names are kept for
the tests and scripts that use them."""

from tdo_mj.parts.robots.flexarm import TDO_ALPHA as ALPHA_PAPER
from tdo_mj.parts.robots.flexarm import TDO_K1 as K1_PAPER
from tdo_mj.parts.robots.flexarm import TDO_K2 as K2_PAPER
from tdo_mj.parts.robots.flexarm import TDO_K2_AS_PRINTED as K2_AS_PRINTED
from tdo_mj.parts.robots.flexarm import TDO_L as L_PAPER

__all__ = ["ALPHA_PAPER", "K1_PAPER", "K2_AS_PRINTED", "K2_PAPER", "L_PAPER"]
