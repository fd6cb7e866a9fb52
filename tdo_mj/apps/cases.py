"""The paper's cases, one catalogue: each shipped scenario that reproduces one of the
paper's figures (the claim of docs/theory.md §8 it tests, the figure, a title, and for a
case with model error the case without it that it repeats), and the benchmark cases the
comparison also closes the loop on. The report, the mechanisms, the tuned files and
``tdo-mj compare`` all read their cases from here."""

from dataclasses import dataclass


@dataclass(frozen=True)
class Case:
    stem: str  # scenario file stem (scenarios/<stem>.yaml)
    claim: int | None  # the claim of docs/theory.md §8 it tests (None: not a paper case)
    figure: str | None  # the paper's figure (None: not in the paper)
    title: str
    twin: str | None = None  # a model-error case: the case without the error it repeats


PAPER = (
    Case("flexarm-iolc-paper", 1, "Fig. 2", "arm, IOLC, no model error"),
    Case("flexarm-iolc-error30", 2, "Fig. 3", "arm, IOLC, 30 % model error",
         twin="flexarm-iolc-paper"),
    Case("flexarm-ioltdc-paper", 3, "Fig. 4", "arm, IOLTDC, no model error"),
    Case("flexarm-ioltdc-error30", 4, "Fig. 5", "arm, IOLTDC, 30 % model error",
         twin="flexarm-ioltdc-paper"),
    Case("scara-tdc-paper", 5, "Fig. 6", "SCARA, TDC, 60° steps"),
)
BENCHMARKS = (Case("flexjoint-iolc", None, None, "single flexible joint, IOLC (ours)"),)
CLOSED_LOOP = PAPER + BENCHMARKS  # the cases tdo-mj compare closes the loop on
TWINS = {c.stem: c.twin for c in PAPER if c.twin}  # model-error case -> its twin


def by_stem(stem: str) -> Case:
    """out: the case of a scenario stem; KeyError for a stem that is not a case."""
    return {c.stem: c for c in CLOSED_LOOP}[stem]
