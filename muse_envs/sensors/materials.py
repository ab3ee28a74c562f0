"""Physical material table shared by the scene and the three sensor renderers.

Every geom in a MuseEnvs scene names one of these materials. The thermal and acoustic numbers come from
``shared/specs/sensors.md``; where the spec gives a range we take a value inside it and say why. The radar
numbers are physical properties at 60 GHz with their sources beside them; the spec's per-material
"relative levels" are figures the scattering model is checked against (tests/sensors/test_scattering.py),
not inputs.

- ``emissivity``: long-wave infrared (8-14 um) emissivity, for the thermal camera.
- ``radar``: a :class:`~muse_envs.sensors.scattering.RadarSurface`: the layer stack (complex permittivity
  eps' - j eps'' and thickness of each layer from the air side in), what backs it (metal, air for a slab,
  or a half-space) and the RMS surface height. Reflection, transmission (a wall's loss) and the coherent /
  diffuse split all follow from it (``sensors.scattering``). Opaque stacks hide what lies behind them.
- ``acoustic_layers``: insertion-loss layers a covering of this material adds over a sound source
  (0 for anything that is not a fabric covering).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from muse_envs.sensors.scattering import (Layer, RadarSurface, itu_p2040_permittivity, loss_tangent_permittivity,
                                          water_permittivity)

F_HZ = 60e9  # the radar's carrier (RadarConfig: 58-62 GHz sweep)


@dataclass(frozen=True)
class Material:
    name: str
    emissivity: float
    radar: RadarSurface
    acoustic_layers: int = 0

    @property
    def radar_opaque(self) -> bool:
        return self.radar.opaque


# ---- 60 GHz permittivities (eps' - j eps'') -------------------------------------------------------------
# ITU-R P.2040-3 (2023) Table 3, eps' = a f^b, sigma = c f^d (f in GHz), valid 1-100 GHz for these:
GLASS = itu_p2040_permittivity(6.31, 0.0, 0.0036, 1.3394, F_HZ)  # 6.31 - 0.26j
WOOD = itu_p2040_permittivity(1.99, 0.0, 0.0047, 1.0718, F_HZ)  # 1.99 - 0.11j
CHIPBOARD = itu_p2040_permittivity(2.58, 0.0, 0.0217, 0.7800, F_HZ)  # 2.58 - 0.16j (a table top's core)
# ITU-R P.2040 "marble" (7.074, sigma = 0.0055 f^0.9262): a dense fired mineral, standing in for glazed
# stoneware / porcelain (no 60 GHz datasheet found): DEFAULT.
CERAMIC = itu_p2040_permittivity(7.074, 0.0, 0.0055, 0.9262, F_HZ)
# Liquid water at 20 C, Liebe-Hufford-Manabe double-Debye model: 10.9 - 19.7j at 60 GHz.
WATER = water_permittivity(F_HZ, 20.0)
# Polypropylene: eps' 2.25, tan delta ~5e-4 at mm-wave (J. W. Lamb, "Miscellaneous data on materials for
# millimetre and submillimetre optics", Int. J. Infrared Millim. Waves 17, 1996).
POLYPROPYLENE = loss_tangent_permittivity(2.25, 5e-4)
# ABS (the hand's shells): eps' 2.5-2.6, tan delta 0.005-0.01 at 30-100 GHz in published 3D-print / moulding
# material measurements; we take 2.55 and 0.008.
ABS = loss_tangent_permittivity(2.55, 0.008)
# Duct tape wound into a roll: polyethylene-coated cloth with rubber adhesive. PE eps' 2.3 (tan delta 3e-4,
# Lamb 1996); natural-rubber adhesive eps' ~2.4-2.6, tan delta ~0.005-0.01; the roll as a half-space of
# eps' 2.4, tan delta 0.008 (its 2 cm of wound tape absorb what enters it).
TAPE = loss_tangent_permittivity(2.4, 0.008)
# ---- corrugated board (the boxes) -------------------------------------------------------------------------
# Liner and fluting medium: kraft paper, i.e. cellulose fibre and air. No 50-80 GHz measurement of linerboard
# was found; the nearest cited cellulose figure is ITU-R P.2040-3's "wood" (Table 3, valid 1-100 GHz), the
# same fibre at a similar density (kraft linerboard ~0.6-0.8 g/cm^3), 1.99 - 0.113j at 60 GHz.
LINER = WOOD
# The previous liner (kept as ``DENSE_BOARD``, the upper bound at normal incidence; see sensors.boxes): eps' 2.5,
# tan delta 0.06, chosen as "dry paper
# at 10-100 GHz measures eps' ~2-3 and tan delta ~0.05-0.1" without a 60 GHz datasheet.
DENSE_PAPER = loss_tangent_permittivity(2.5, 0.06)
DENSE_BOARD = (Layer(DENSE_PAPER, 0.3e-3), Layer(1 + 0.065 * (DENSE_PAPER - 1), 4.4e-3), Layer(DENSE_PAPER, 0.3e-3))


def flute_take_up(pitch_m: float, height_m: float, medium_m: float) -> float:
    """Take-up factor (medium length per length of board) of a sinusoidal flute of ``pitch_m`` whose
    medium's centre line swings (height - medium caliper) / 2 either side: the arc length of
    y = A sin(2 pi x / P) over one period, divided by P."""
    amp = max(height_m - medium_m, 0.0) / 2
    x = np.linspace(0.0, 2 * np.pi, 2001)
    slope = 2 * np.pi * amp / pitch_m * np.cos(x)
    return float(np.trapezoid(np.sqrt(1 + slope ** 2), x) / (2 * np.pi))


def corrugated_board(liner_m: float, caliper_m: float, medium_m: float, pitch_m: float,
                     eps: complex = LINER) -> tuple[Layer, Layer, Layer]:
    """Liner / flute / liner layers of single-wall corrugated board of combined caliper ``caliper_m``.

    The fluting layer between the liners (caliper - 2 liners thick) holds the medium (``medium_m`` thick,
    take-up factor from the flute's pitch and height, :func:`flute_take_up`), a volume fraction
    f = medium x take-up / layer of paper; its permittivity mixes paper and air by volume,
    1 + f (eps - 1): the Wiener bound for E along the sheets, the case of a field along the flutes, and
    within 0.01 of the other bound at f = 7-9 %.

    Second order for the specular level, and left out: the flute's pitch (7.3-8.5 mm) is longer than the
    5 mm wavelength, so the medium is a grating, not an effective medium: its first diffraction order
    leaves at asin(lambda / P) = 36-43 deg from the normal at normal incidence (+-42 deg at the 7.5 mm of
    39 flutes per foot's upper count). The medium scatters weakly (a 6-9 % fill, eps' 2), and what it sends
    into the grating orders leaves the specular direction; the liners' echoes, which the layer model holds,
    carry the board's reflection.
    """
    flute = caliper_m - 2 * liner_m
    if not (liner_m > 0 and medium_m > 0 and pitch_m > 0 and flute > medium_m):
        raise ValueError(f"corrugated_board: need liners > 0 and a fluting layer thicker than the medium, got "
                         f"liner {liner_m!r} m, caliper {caliper_m!r} m, medium {medium_m!r} m, pitch {pitch_m!r} m")
    fill = medium_m * flute_take_up(pitch_m, flute, medium_m) / flute
    return Layer(eps, liner_m), Layer(1 + fill * (eps - 1), flute), Layer(eps, liner_m)


# C-flute board, the usual single-wall box board (about 80 % of US boxes; Fibre Box Association via the
# PackCalc grade guide), each figure a range the per-box draws of ``sensors.boxes`` cover:
# - liner caliper 0.22-0.35 mm: "35/36# performance liners ... calipers would range from 8.5 to 13.6
#   thousandths" (AICC, R. Young, "What is the formula for determining board caliper?", 2014);
LINER_CALIPER_M = (8.5 * 25.4e-6, 13.6 * 25.4e-6)
# - medium caliper 0.17-0.25 mm: "23# medium ... has caliper ranges from 6.6 to 9.8 thousandths" (same);
MEDIUM_CALIPER_M = (6.6 * 25.4e-6, 9.8 * 25.4e-6)
# - combined board 3.6-4.8 mm (shared/specs/sensors.md: "real C-flute board is 3.6-4.8 mm thick"; the
#   Fibre Box Association's nominal C flute is 5/32 in, 4.0 mm, inside it; caliper = the liners + flute
#   height - flute wear - crush, AICC, so a board varies by its grade and its corrugator);
BOARD_CALIPER_M = (3.6e-3, 4.8e-3)
# - 39 +- 3 flutes per foot (Fibre Box Association), a pitch of 7.3-8.5 mm.
FLUTE_PITCH_M = (0.3048 / 42, 0.3048 / 36)
# The nominal board (each range's middle): the "cardboard" material where no per-box draw applies.
NOMINAL_BOARD = corrugated_board(np.mean(LINER_CALIPER_M), np.mean(BOARD_CALIPER_M), np.mean(MEDIUM_CALIPER_M),
                                 np.mean(FLUTE_PITCH_M))

# Dry cotton fabric (fibre eps' ~3, ~70 % air in a terry weave): eps' 1.7, tan delta 0.03 (mm-wave textile
# antenna substrate measurements give 1.6-1.8 and 0.02-0.05).
COTTON = loss_tangent_permittivity(1.7, 0.03)
# Polyurethane foam (open cell, ~30 kg/m^3): eps' 1.05, negligible loss.
FOAM = loss_tangent_permittivity(1.05, 0.001)

# ---- RMS surface heights ----------------------------------------------------------------------------------
# Beckmann coherent power fraction exp(-(4 pi h cos(theta) / lambda)^2): at lambda = 5 mm anything under
# ~40 um is a mirror (g < 0.01); only cloth pile and foam cells scatter diffusely.
H_LACQUERED_CAN = 0.4e-6  # drawn and lacquered aluminium, Ra 0.2-0.5 um
H_SHEET_METAL = 1.0e-6  # cold-rolled / stamped steel or aluminium sheet, Ra 0.4-1.6 um
H_GLASS = 0.01e-6  # float / moulded glass, nm-scale
H_MOULDED_PLASTIC = 1.0e-6  # injection-moulded parts, Ra ~0.1-1 um
H_KRAFT_LINER = 5.0e-6  # Parker Print-Surf roughness of kraft liner board, 4-7 um
H_SANDED_WOOD = 5.0e-6  # sanded hardwood, Rq 3-8 um
H_MELAMINE = 1.0e-6  # melamine-faced board, Ra < 1 um
H_TERRY_PILE = 1.0e-3  # terry / knit pile: loops 3-5 mm tall, RMS height ~1 mm
H_FOAM_CELLS = 0.3e-3  # open-cell foam, cells ~0.5 mm
H_TAPE = 2.0e-6  # PE film outside; the roll's sides show the wound layers' edges

PEC = RadarSurface((), "pec", H_LACQUERED_CAN)


def board_surface(layers: tuple[Layer, ...]) -> RadarSurface:
    """A box wall of corrugated board in air (a slab)."""
    return RadarSurface(tuple(layers), "air", H_KRAFT_LINER)


def floor_surface(layers: tuple[Layer, ...]) -> RadarSurface:
    """A box's floor lying on the table: the board over the table's chipboard (a half-space): what a ray
    reflects from when it reaches the table through the floor (the image paths of the items in a box)."""
    return RadarSurface(tuple(layers), CHIPBOARD, H_KRAFT_LINER)


BOX_FLOOR_ON_TABLE = floor_surface(NOMINAL_BOARD)

MATERIALS: dict[str, Material] = {
    # Printed aluminium can body: spec 0.85-0.94; we take 0.93 (a fully printed, lacquered body). The print
    # and lacquer (a few um) are electrically invisible at 60 GHz: a perfect conductor.
    "printed_can": Material("printed_can", 0.93, PEC),
    # Bare aluminium (can lid, shovel blade): spec 0.05-0.09. A perfect conductor.
    "bare_metal": Material("bare_metal", 0.07, RadarSurface((), "pec", H_SHEET_METAL)),
    # Water-filled glass bottle: glass 0.94-0.97; a 2.5 mm glass wall over water (a half-space: water
    # absorbs ~80 dB/cm at 60 GHz).
    "glass_water": Material("glass_water", 0.95, RadarSurface((Layer(GLASS, 2.5e-3),), WATER, H_GLASS)),
    # Ceramic mug with a drink in it: ceramic 0.90-0.94 -> 0.93; a 4 mm glazed wall over the drink.
    "ceramic_water": Material("ceramic_water", 0.93, RadarSurface((Layer(CERAMIC, 4e-3),), WATER, H_GLASS)),
    # Corrugated board (the boxes; each box's own board is drawn per scene for the radar, sensors.boxes).
    "cardboard": Material("cardboard", 0.92, board_surface(NOMINAL_BOARD)),
    # Cotton towels and clothes: emissivity 0.77-0.90 -> 0.85; one 4 mm layer of terry.
    "cotton": Material("cotton", 0.85, RadarSurface((Layer(COTTON, 4e-3),), "air", H_TERRY_PILE), acoustic_layers=1),
    # Folded cloth (the thick centre of a towel): two layers for the acoustic insertion loss, 8 mm of cotton.
    "cotton_folded": Material("cotton_folded", 0.85, RadarSurface((Layer(COTTON, 8e-3),), "air", H_TERRY_PILE),
                              acoustic_layers=2),
    # Moulded polypropylene (bottle caps, the woven basket): a 2 mm sheet.
    "plastic": Material("plastic", 0.94, RadarSurface((Layer(POLYPROPYLENE, 2e-3),), "air", H_MOULDED_PLASTIC)),
    # Solid wood (trowel handle, toy blocks): thick enough to be a half-space (~4 dB/cm of absorption).
    "wood": Material("wood", 0.90, RadarSurface((), WOOD, H_SANDED_WOOD)),
    "tape": Material("tape", 0.93, RadarSurface((), TAPE, H_TAPE)),
    # Phone: a 0.7 mm cover glass over the display stack, frame and board (a conductor behind it).
    "phone": Material("phone", 0.92, RadarSurface((Layer(GLASS, 0.7e-3),), "pec", H_GLASS)),
    # Robot hand covers: 2 mm ABS shells over the metal links.
    "robot": Material("robot", 0.94, RadarSurface((Layer(ABS, 2e-3),), "pec", H_MOULDED_PLASTIC)),
    # Table top: melamine-faced chipboard (a half-space at 60 GHz: ~5 dB/cm of absorption).
    "table": Material("table", 0.90, RadarSurface((), CHIPBOARD, H_MELAMINE)),
    # Sponge: 3 cm of open-cell foam.
    "foam": Material("foam", 0.90, RadarSurface((Layer(FOAM, 0.03),), "air", H_FOAM_CELLS)),
    # Unseen-task objects (issue 19) ------------------------------------------------------------------
    # Solid glazed ceramic (a mug's handle, ~8 mm thick, nothing behind it): spec ceramic 0.90-0.94 -> 0.93.
    "ceramic": Material("ceramic", 0.93, RadarSurface((Layer(CERAMIC, 8e-3),), "air", H_GLASS)),
    # Powder-coated / painted steel (a vacuum flask's outer shell): bare steel would read near room
    # temperature (polished stainless e ~0.1-0.2), but a paint or powder coat is a dielectric film with e
    # ~0.90-0.95 in 8-14 um (Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, Table A.11: paints
    # 0.90-0.98) -> 0.92. At 60 GHz the ~50-100 um coat is electrically invisible: a conductor.
    "painted_steel": Material("painted_steel", 0.92, RadarSurface((), "pec", H_SHEET_METAL)),
}


def material(name: str) -> Material:
    """Look up a material by name, with an error that lists the known ones."""
    try:
        return MATERIALS[name]
    except KeyError:
        raise KeyError(f"unknown material {name!r}; known: {sorted(MATERIALS)}") from None
