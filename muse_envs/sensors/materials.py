"""Physical material table shared by the scene and the three sensor renderers.

Every geom in a MuseEnvs scene names one of these materials. The numbers come from
``shared/specs/sensors.md``; where the spec gives a range we take a value inside it and say why.

- ``emissivity``: long-wave infrared (8-14 um) emissivity, for the thermal camera.
- ``radar_rel_db``: echo level of a surface of this material relative to a metal can (0 dB) at 60 GHz
  (spec "DEFAULT relative levels"). Converted to a field amplitude per unit surface area by the radar.
- ``radar_one_way_loss_db``: one-way transmission loss of a wall of this material, or ``None`` when the
  material is opaque at 60 GHz (metal, water behind a thin wall): an opaque surface hides what lies behind it.
- ``acoustic_layers``: insertion-loss layers a covering of this material adds over a sound source
  (0 for anything that is not a fabric covering).
- ``time_constant_s``: Newton-cooling time constant of an object made of it (drinks only; ``None`` means the
  object is assumed in equilibrium with the room).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    name: str
    emissivity: float
    radar_rel_db: float
    radar_one_way_loss_db: float | None
    acoustic_layers: int = 0


MATERIALS: dict[str, Material] = {
    # Printed aluminium can body: spec 0.85-0.94; we take 0.93 (a fully printed, lacquered body).
    "printed_can": Material("printed_can", 0.93, 0.0, None),
    # Bare aluminium (can lid, shovel blade): spec 0.05-0.09. A metal reflector at 60 GHz.
    "bare_metal": Material("bare_metal", 0.07, 0.0, None),
    # Water-filled glass bottle: glass 0.94-0.97; radar -5 dB (water behind a thin wall reflects and blocks).
    "glass_water": Material("glass_water", 0.95, -5.0, None),
    # Ceramic mug with a drink in it: ceramic 0.90-0.94 -> 0.93; radar behaves like water behind a wall.
    "ceramic_water": Material("ceramic_water", 0.93, -5.0, None),
    "cardboard": Material("cardboard", 0.92, -16.0, 1.0),
    # Cotton towels and clothes: emissivity 0.77-0.90 -> 0.85; cloth <= -15 dB, 0.5 dB one way.
    "cotton": Material("cotton", 0.85, -18.0, 0.5, acoustic_layers=1),
    # Folded cloth (the thick centre of a towel): two layers for the acoustic insertion loss.
    "cotton_folded": Material("cotton_folded", 0.85, -18.0, 1.0, acoustic_layers=2),
    "plastic": Material("plastic", 0.94, -13.0, 0.3),
    "wood": Material("wood", 0.90, -13.0, None),
    "tape": Material("tape", 0.93, -12.0, None),
    # Phone: glass front and a metal frame; a strong reflector, emissivity of its glass.
    "phone": Material("phone", 0.92, -3.0, None),
    # Robot hand covers (plastic shells over metal): radar -6 dB per spec ("hand").
    "robot": Material("robot", 0.94, -6.0, None),
    # Table top (laminated wood) and the basket (woven plastic).
    "table": Material("table", 0.90, -13.0, None),
    "foam": Material("foam", 0.90, -20.0, 0.2),
}


def material(name: str) -> Material:
    """Look up a material by name, with an error that lists the known ones."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise KeyError(f"unknown material {name!r}; known: {sorted(MATERIALS)}") from None
