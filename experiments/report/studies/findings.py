"""The three findings of Zhang & Yuan (2014) checked against a report's fatigue lives.

One measure throughout: the relative reduction of the fatigue life,
``r = 1 - L / L_ref`` (L: first block end with the fatigue mode's beta below the
target). A life beyond the service-life horizon H is only known to be ``>= H``,
and a life from ``block``-year blocks is only known to lie in the block ending
at it, so every reduction is an interval ``[lo, hi]`` and a verdict is given only
where the intervals decide it ('undecided' otherwise). The paper's findings
(abstract) and the criteria used here:

1. Corrosion-induced area and inertia loss change the life little, much less
   than the random effect of the road surface condition. Road effect: the
   reduction from the longest to the shortest life over the road conditions the
   report studies, ``1 - L_min / L_max``; section-loss effect: ``r`` of
   "section loss only" against "no corrosion". Agrees where the section-loss
   effect is at most half the road effect ("much less"), differs where it is more.
2. Fatigue-strength reduction dominates: agrees where ``r`` of "strength
   reduction only" exceeds ``r`` of "section loss only", differs where it does not.
3. More than 60 % reduction of the fatigue life for the corrosion levels
   considered: ``r`` of the scenario's corrosion and of every corrosion
   environment studied above 0.6. Agrees where all are, differs where any is not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from ..document import fmt

__all__ = ["Reduction", "Finding", "reduction", "road_effect", "paper_findings",
           "MUCH_LESS", "PAPER_REDUCTION"]

#: "much less": the section-loss effect at most this fraction of the road effect (ours).
MUCH_LESS = 0.5
#: The paper's "more than 60 % reduction of fatigue life".
PAPER_REDUCTION = 0.6

Verdict = Literal["agrees", "differs", "undecided"]


@dataclass(frozen=True)
class Reduction:
    """A relative reduction of the fatigue life known to lie in ``[lo, hi]`` (equal: exact)."""

    lo: float
    hi: float

    @property
    def exact(self) -> bool:
        return self.lo == self.hi

    def text(self) -> str:
        """'52.8 %', '40.8–44.0 %', 'at least 40.0 %', 'at most 10.0 %', 'none (...longer)' or
        'unknown'."""
        if self.exact:
            return f"{fmt(100 * self.lo, '.1f')} %"
        if math.isfinite(self.lo) and self.hi < 1.0:
            return f"{fmt(100 * self.lo, '.1f')}–{fmt(100 * self.hi, '.1f')} %"
        if self.lo == -math.inf and self.hi >= 1.0:
            return "unknown (both lives beyond the horizon)"
        if self.lo == -math.inf and self.hi < 0:
            return f"none (the life is at least {fmt(-100 * self.hi, '.1f')} % longer)"
        if self.lo == -math.inf:
            return f"at most {fmt(100 * self.hi, '.1f')} %"
        return f"at least {fmt(100 * self.lo, '.1f')} %"


def _span(life: float | None, horizon: float, block: float) -> tuple[float, float]:
    """Where a life reported as ``life`` can lie: the block ending at it, ``(life - block,
    life]``, or beyond the horizon, ``[horizon, inf)`` for None."""
    if life is None:
        return horizon, math.inf
    return max(life - block, 0.0), life


def _ratio(num: float, den: float) -> float:
    if den == 0.0:
        return math.inf
    return 0.0 if math.isinf(den) and math.isfinite(num) else num / den


def reduction(life: float | None, ref: float | None, horizon: float,
              block: float = 0.0) -> Reduction:
    """``1 - life / ref`` as an interval; None stands for a life beyond ``horizon``, and a
    life of L years from ``block``-year blocks for any value in ``(L - block, L]``."""
    lo_l, hi_l = _span(life, horizon, block)
    lo_r, hi_r = _span(ref, horizon, block)
    return Reduction(1.0 - _ratio(hi_l, lo_r), 1.0 - _ratio(lo_l, hi_r))


def road_effect(lives: Sequence[float | None], horizon: float,
                block: float = 0.0) -> Reduction:
    """``1 - L_min / L_max`` over road conditions (None: beyond ``horizon``), as an interval
    (see :func:`reduction` for ``block``)."""
    spans = [_span(v, horizon, block) for v in lives]
    min_lo, min_hi = min(s[0] for s in spans), min(s[1] for s in spans)
    max_lo, max_hi = max(s[0] for s in spans), max(s[1] for s in spans)
    lo = max(0.0, 1.0 - _ratio(min_hi, max_lo))
    return Reduction(lo, 1.0 - _ratio(min_lo, max_hi))


@dataclass(frozen=True)
class Finding:
    """One finding of the paper, our verdict and the numbers it rests on.

    ``values`` holds the reductions compared (name -> Reduction); ``text`` says it in one
    or two sentences with every number.
    """

    key: str
    claim: str
    verdict: Verdict
    values: dict
    text: str


def _less(a: Reduction, b: Reduction) -> bool | None:
    """a < b decided by the intervals (None: they overlap)."""
    if a.hi < b.lo:
        return True
    if a.lo >= b.hi:
        return False
    return None


def _section_loss_vs_road(sl: Reduction, road: Reduction, road_labels) -> Finding:
    half = Reduction(MUCH_LESS * road.lo, MUCH_LESS * road.hi)
    much_less = True if sl.hi <= half.lo else (False if sl.lo > half.hi else None)
    verdict: Verdict = {True: "agrees", False: "differs", None: "undecided"}[much_less]
    text = (
        f"Section loss alone reduces the fatigue life by {sl.text()}; over the road "
        f"conditions studied ({', '.join(road_labels)}) the life falls by {road.text()} from "
        f"the longest to the shortest. Our criterion for 'much less' is at most "
        f"{fmt(100 * MUCH_LESS, 'g')} % of the road effect"
    )
    if verdict == "undecided":
        text += ": the ranges (block length, horizon) leave it undecided."
    else:
        text += f": here section loss is {'' if much_less else 'not '}much less than the road."
    return Finding("section_loss_vs_road", "area and inertia loss change the life little, much "
                   "less than the road surface's random effect", verdict,
                   {"section_loss": sl, "road": road}, text)


def _strength_dominates(sr: Reduction, sl: Reduction) -> Finding:
    less = _less(sl, sr)
    verdict: Verdict = {True: "agrees", False: "differs", None: "undecided"}[less]
    text = (
        f"Fatigue-strength reduction alone reduces the fatigue life by {sr.text()}, section "
        f"loss alone by {sl.text()}"
    )
    text += {True: ": strength reduction has the larger effect.",
             False: ": section loss has the larger (or an equal) effect.",
             None: ": the ranges overlap (lives one block apart or beyond the horizon), so "
             "the order is undecided."}[less]
    return Finding("strength_dominates", "fatigue-strength reduction dominates", verdict,
                   {"strength_reduction": sr, "section_loss": sl}, text)


def _over_60(levels: Mapping[str, Reduction]) -> Finding:
    above = {k: (True if r.lo > PAPER_REDUCTION else False if r.hi <= PAPER_REDUCTION else None)
             for k, r in levels.items()}
    if all(v is True for v in above.values()):
        verdict: Verdict = "agrees"
    elif any(v is False for v in above.values()):
        verdict = "differs"
    else:
        verdict = "undecided"
    listed = "; ".join(f"{k} {r.text()}" for k, r in levels.items())
    n_above = sum(v is True for v in above.values())
    text = (
        f"Reduction of the fatigue life by corrosion level: {listed}; {n_above} of "
        f"{len(levels)} exceed{'s' if len(levels) == 1 else ''} "
        f"{fmt(100 * PAPER_REDUCTION, 'g')} %"
    )
    if verdict == "undecided":
        text += " and the ranges (block length, horizon) leave the others undecided."
    else:
        text += "."
    return Finding("over_60", f"more than {fmt(100 * PAPER_REDUCTION, 'g')} % reduction of "
                   "fatigue life for the corrosion levels considered", verdict, dict(levels), text)


def paper_findings(
    lives: Mapping[str, float | None],
    horizon: float,
    *,
    road_labels: Sequence[str],
    level_labels: Sequence[str],
    none: str = "no corrosion",
    section_loss: str = "section loss only",
    strength: str = "strength reduction only",
    block: float = 0.0,
) -> list[Finding]:
    """The paper's findings checked on fatigue lives (years; None: beyond ``horizon``).

    Parameters
    ----------
    lives : label -> fatigue life of every case the report computed.
    horizon : service life the curves cover, years.
    road_labels : the road-condition cases (finding 1's road effect; all with the
        scenario's corrosion).
    level_labels : the corrosion levels of finding 3 (the scenario's corrosion and the
        environments studied).
    block : block length of the life curves, years: a life of L years lies in
        ``(L - block, L]``, so two lives one block apart may not be told apart.

    Returns
    -------
    list of :class:`Finding`: those whose cases are all present, in the paper's order.
    """
    ref = lives.get(none, "missing")
    out = []
    if ref == "missing":
        return out
    have_sl, have_sr = section_loss in lives, strength in lives
    sl = reduction(lives[section_loss], ref, horizon, block) if have_sl else None
    roads = [r for r in road_labels if r in lives]
    if sl is not None and len(roads) >= 2:
        out.append(_section_loss_vs_road(sl, road_effect([lives[r] for r in roads], horizon, block),
                                         roads))
    if sl is not None and have_sr:
        out.append(_strength_dominates(reduction(lives[strength], ref, horizon, block), sl))
    levels = {k: reduction(lives[k], ref, horizon, block) for k in level_labels if k in lives}
    if levels:
        out.append(_over_60(levels))
    return out
