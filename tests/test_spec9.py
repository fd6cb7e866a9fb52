"""[loop] docs/theory.md §9's table, recomputed by linearising our own sampled loop (the real
TimeDelayObserver and TDE classes) on the chain of integrators y⁽⁴⁾ = b u."""

import pytest

from tdo_mj.analysis import linearise as A
from tdo_mj.parts.observers import gains as G

THEORY_TABLE = {  # (z from true?, ŷ⁽⁴⁾ from true?): largest |eig| at λ = 1, 5, 20
    (True, True): (0.9991, 0.9959, 0.9952),
    (False, True): (0.9995, 1.0016, 1.0198),
    (True, False): (1.0209, 1.0141, 1.0141),
    (False, False): (1.0235, 1.0389, 1.0860),
}


@pytest.mark.parametrize("z_true,d_true", list(THEORY_TABLE), ids=lambda v: str(v))
def test_spec9_table_moduli(z_true, d_true):
    got = [A.spectral_radius(A.chain_ioltdc_map(lam, G.K1_PAPER, 0.8, 1e-3, z_true=z_true,
                                                d_true=d_true)) for lam in (1, 5, 20)]
    print(z_true, d_true, [f"{g:.4f}" for g in got])
    for g, want in zip(got, THEORY_TABLE[(z_true, d_true)], strict=True):
        assert g == pytest.approx(want, abs=1.5e-4)


def test_input_aware_tdo_is_stable_on_the_chain():
    got = [A.spectral_radius(A.chain_ioltdc_map(lam, G.K1_PAPER, 0.8, 1e-3, z_true=False,
                                                d_true=False, input_aware=True))
           for lam in (1, 2, 5, 10, 20)]
    print("input-aware:", [f"{g:.4f}" for g in got])
    assert max(got) < 1.0
    assert got[0] == pytest.approx(0.9991, abs=1.5e-4)


@pytest.mark.parametrize("ratio", [0.7, 1.0, 3.0, 10.0])
def test_paper_form_not_rescued_by_input_gain_mismatch(ratio):
    """docs/theory.md §9: b̄/b from 0.7 to 10 does not rescue the paper's IOLTDC + TDO."""
    J = A.chain_ioltdc_map(5, G.K1_PAPER, 0.8, 1e-3, z_true=False, d_true=False,
                           b=1.0, b_bar=ratio)
    assert A.spectral_radius(J) > 1.0
