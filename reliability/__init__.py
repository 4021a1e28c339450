"""Probability of fatigue failure over the service life (FORM, importance sampling, Monte
Carlo; Miner and continuum damage; beta(t) per stress block). Next stage: not built yet."""

__all__: list[str] = []
