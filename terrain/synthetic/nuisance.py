"""How much the world gets in the way: two presets of the simulator's nuisances, fixed before any method ran on them.

``hard`` is the generator as it was before presets existed (scenes byte-identical, old numbers comparable).
``paper`` follows the setting the paper describes, each value with its reason; none was chosen by looking at a
method's result:

* speed: "pushed at walking pace" -> cruise 0.8-1.2 m/s (hard: 0.5-1.2, slow creeping included);
* stops: "rare short stops" -> 3 % of speed steps, 0.5-1.5 s (hard: 15 %, 1.5-4 s, a stop every ~40 s);
* speech: a super-directional microphone aimed at the wheel rejects off-axis voices by ~20 dB (shotgun patterns),
  and corridors are mostly empty -> a burst every ~60 s at a tenth of the hard level (hard: every ~15 s at
  about the level of carpet friction);
* stretches: corridors and paths -> 8-20 m per terrain segment (hard: the size's 4-12 m);
* image nuisances (feet, walls): as hard -- the paper names them as its images' noise, so they stay.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Nuisance:
    cruise_m_s: tuple[float, float]  # speed of one cruise step
    cruise_s: tuple[float, float]  # duration of one cruise step
    stop_prob: float  # chance that a speed step is a stop
    stop_s: tuple[float, float]  # duration of a stop
    chatter_first_s: float  # mean wait before the first speech burst (exponential)
    chatter_every_s: float  # mean gap between speech bursts (exponential)
    chatter_s: tuple[float, float]  # duration of a burst
    chatter_level: tuple[float, float]  # RMS of a burst (carpet friction is 0.05 at V_REF)
    people_every_s: float = 15.0  # feet and legs in view
    walls_every_s: float = 25.0  # wall edges in view
    segment_m: tuple[float, float] | None = None  # terrain stretch lengths; None: the scene size's


NUISANCES: dict[str, Nuisance] = {
    "hard": Nuisance(cruise_m_s=(0.5, 1.2), cruise_s=(3.0, 9.0), stop_prob=0.15, stop_s=(1.5, 4.0),
                     chatter_first_s=12.0, chatter_every_s=15.0, chatter_s=(1.5, 5.0), chatter_level=(0.03, 0.09)),
    "paper": Nuisance(cruise_m_s=(0.8, 1.2), cruise_s=(3.0, 9.0), stop_prob=0.03, stop_s=(0.5, 1.5),
                      chatter_first_s=60.0, chatter_every_s=60.0, chatter_s=(1.5, 5.0), chatter_level=(0.003, 0.009),
                      segment_m=(8.0, 20.0)),
}


def nuisance(name: str) -> Nuisance:
    if name not in NUISANCES:
        raise ValueError(f"unknown nuisance preset {name!r}; choose one of {sorted(NUISANCES)}")
    return NUISANCES[name]
