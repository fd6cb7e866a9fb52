"""The paper's TDO gains (section III.2), named presets."""

import numpy as np

L_PAPER = 0.001  # s, section III.2
ALPHA_PAPER = 0.8  # α1 = α2, section III.2

# Subsystem 1 (link 1): K11..K14 as printed.
K1_PAPER = np.array([-380.0, -57610.0, -5456737.0, -4862789.0])
# Subsystem 2 (link 2): the paper prints K23 = +682100. With that sign the error dynamics are
# unstable (poles at +24.4 and +3.9); with −682100 they are −344, −249.5, −16.3±39.3j, −3.9
# (docs/theory.md §4). We use the minus sign: a typesetting erratum, like the others in eq. 21.
K2_PAPER = np.array([-380.0, -14423.0, -682100.0, -486278.0])
K2_AS_PRINTED = np.array([-380.0, -14423.0, +682100.0, -486278.0])

PRESETS = {
    "paper": {"K": [K1_PAPER, K2_PAPER], "alpha": [ALPHA_PAPER, ALPHA_PAPER], "L": L_PAPER},
}
