"""Scenarios of a problem: the nominal and variants of its uncertain physical parameters.

A robust plan made for several scenarios (:mod:`planner.transcription.scenarios`) needs the
problems those scenarios are: the same maneuver with other satellite masses, Sun-facing areas
and reflectivities (only where the problem's ``[model]`` has solar pressure, the only force
they enter) and initial spin rate. :func:`scenario_problems` makes them from the spreads of an
uncertainty file (:mod:`planner.problem.uncertainty`), in one of two ways.

``selection = "drawn"``: variant ``k = 1 .. count - 1`` is drawn from
``numpy.random.default_rng(SeedSequence(seed, spawn_key=(SCENARIO_STREAM, k)))``, a function of
``(seed, k)`` alone, with the Monte Carlo's law (each quantity a standard normal times its
standard deviation, or a uniform on ``[-1, 1]`` times its half-width, drawn in a fixed order
whatever its size): the spin fraction ``e_W``, then per satellite the mass fraction ``e_m``, the
area fraction ``e_A`` and the reflectivity offset ``e_C``, giving

    W = W_0 (1 + e_W),  m_i = m_i0 max(1 + e_m,i, 0.01),  A_i = A_i0 (1 + e_A,i),
    Cr_i = clip(Cr_i0 + e_C,i, 1, 2)

as a Monte Carlo sample perturbs them. The stream is not the Monte Carlo's (whose sample ``i``
is the key ``(i,)``): a Monte Carlo of a scenario plan judges it on draws it was not made for.

``selection = "worst"``: corners of the spreads, at ``+-2`` standard deviations (or the bounds
of a uniform spread), in an order of how much they matter for the tension floor. A spinning
formation's tension is about ``m W^2 l`` (the rigid triangle's ``T = m W^2 L / 3``), so the
slow spin (``W_0 (1 - 2 s_W)``) comes first and, within it, the mass patterns: all satellites
light, then one satellite heavy and the others light (each satellite in turn: the tethers
between the light ones carry least), then one light and the others heavy; then the same mass
patterns at the fast spin (the tension ceiling's side). With solar pressure a light satellite
also gets the large area and reflectivity, a heavy one the small: the extremes of the
differential pressure acceleration ``P A Cr / m``. A triangle has ``2 (2 + 3) = 16`` corners;
asking for more variants than there are is an error.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner.errors import InputError
from planner.problem.spec import Problem
from planner.problem.uncertainty import Spread, UncertaintySpec, perturbed_masses, perturbed_surfaces

SELECTIONS = ("drawn", "worst")
"""How :func:`scenario_problems` chooses the variants."""

SCENARIO_STREAM = 2**32
"""First spawn-key word of the scenario draws (Monte Carlo samples use one-word keys)."""

CORNER_SIGMAS = 2.0
"""Standard deviations of a normal spread at a ``worst`` corner (a uniform one: its bounds)."""


def scenario_problems(problem: Problem, uncertainty: UncertaintySpec, count: int, selection: str = "drawn",
                      seed: int | None = None) -> list[Problem]:
    """The nominal ``problem`` and ``count - 1`` variants of it (see the module docstring).

    Parameters
    ----------
    problem
        The nominal maneuver (returned first, unchanged).
    uncertainty
        The spreads of the spin rate, masses, areas and reflectivities.
    count
        Number of scenarios, the nominal included (at least 1).
    selection
        ``"drawn"`` (random draws) or ``"worst"`` (corners of the spreads).
    seed
        Seed of the draws (default: the uncertainty file's ``seed``); unused by ``"worst"``.
    """
    if isinstance(count, bool) or not isinstance(count, int | np.integer) or count < 1:
        raise InputError(f"the scenario count must be an integer >= 1, not {count!r}")
    if selection not in SELECTIONS:
        raise InputError(f"unknown scenario selection {selection!r}: expected one of {', '.join(SELECTIONS)}")
    S = len(problem.formation.masses_kg)
    if selection == "worst":
        corners = worst_corners(S)
        if count - 1 > len(corners):
            raise InputError(f"selection 'worst' has {len(corners)} corners for {S} satellites: "
                             f"ask for at most {len(corners) + 1} scenarios, not {count}")
        out = [problem]
        for k, (spin, mass) in enumerate(corners[:count - 1], start=1):
            fractions = _corner_fractions(uncertainty, spin, mass)
            label = f"worst corner {k}: spin {'low' if spin < 0 else 'high'}, masses {_pattern(mass)}"
            out.append(_variant(problem, k, count, *fractions, label))
        return out
    seed = uncertainty.seed if seed is None else int(seed)
    out = [problem]
    for k in range(1, count):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(SCENARIO_STREAM, k)))
        spin = float(uncertainty.spin_rate_fraction.draw(rng, 1)[0])
        mass = uncertainty.mass_fraction.draw(rng, S)
        area = uncertainty.area_fraction.draw(rng, S)
        refl = uncertainty.reflectivity.draw(rng, S)
        label = f"drawn scenario {k} (seed {seed}, key ({SCENARIO_STREAM}, {k})) from {uncertainty.source}"
        out.append(_variant(problem, k, count, spin, mass, area, refl, label))
    return out


def worst_corners(n_satellites: int) -> list[tuple[float, np.ndarray]]:
    """The ``worst`` corners in order: ``(spin sign, mass signs per satellite)`` (module docstring)."""
    S = n_satellites
    patterns = [-np.ones(S)]
    patterns += [np.where(np.arange(S) == i, 1.0, -1.0) for i in range(S)]
    patterns += [np.where(np.arange(S) == i, -1.0, 1.0) for i in range(S)]
    patterns.append(np.ones(S))
    return [(spin, p) for spin in (-1.0, 1.0) for p in patterns]


def _pattern(signs: np.ndarray) -> str:
    return "".join("+" if s > 0 else "-" for s in signs)


def _corner_size(spread: Spread) -> float:
    return spread.size * (CORNER_SIGMAS if spread.distribution == "normal" else 1.0)


def _corner_fractions(unc: UncertaintySpec, spin: float, mass: np.ndarray
                      ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Spin, mass, area and reflectivity offsets of a corner (light satellite: large ``A Cr``)."""
    return (spin * _corner_size(unc.spin_rate_fraction), mass * _corner_size(unc.mass_fraction),
            -mass * _corner_size(unc.area_fraction), -mass * _corner_size(unc.reflectivity))


def _variant(problem: Problem, k: int, count: int, spin: float, mass: np.ndarray, area: np.ndarray,
             refl: np.ndarray, label: str) -> Problem:
    """``problem`` with the offsets of one scenario applied (module docstring)."""
    f = problem.formation
    masses = perturbed_masses(f.masses_kg, mass)
    formation = replace(f, masses_kg=masses, spin_rate_radps=float(f.spin_rate_radps * (1.0 + spin)))
    model = perturbed_surfaces(problem.model, area, refl)
    return replace(problem, formation=formation, model=model, name=f"{problem.name}-scenario-{k}",
                   description=f"{problem.description} ({label})",
                   source=f"{problem.source} [scenario {k} of {count}: {label}]")
