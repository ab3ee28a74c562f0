"""Random table layouts: non-overlapping placements inside the workspace, clear of the basket."""

from __future__ import annotations

import numpy as np

# Workspace for task objects on the table (world metres): inside the RGB camera's view and the hand's
# reach, behind the basket (which sits on the robot side).
WORK_X = (-0.23, 0.23)
WORK_Y = (0.015, 0.27)  # the basket's back wall reaches y = +0.007
BASKET_X = (-0.12, 0.12)
BASKET_Y = (-0.13, -0.11)


def sample_basket(rng: np.random.Generator) -> tuple[float, float]:
    return float(rng.uniform(*BASKET_X)), float(rng.uniform(*BASKET_Y))


def sample_positions(rng: np.random.Generator, radii: list[float], min_gap: float = 0.02,
                     min_centre: list[float] | None = None, x_range: tuple[float, float] = WORK_X,
                     y_range: tuple[float, float] = WORK_Y, tries: int = 2000) -> list[np.ndarray]:
    """Rejection-sample xy centres so that footprints (discs of ``radii``) are ``min_gap`` apart.

    ``min_centre`` optionally forces a minimum centre distance per object (e.g. 0.2 m between sensing
    candidates, so a wide acoustic lobe can still tell them apart: spec "keep candidates >= 20 cm apart").
    """
    n = len(radii)
    min_centre = min_centre or [0.0] * n
    for _ in range(tries):
        pts: list[np.ndarray] = []
        ok = True
        for i in range(n):
            r = radii[i]
            for _inner in range(200):
                p = np.array([rng.uniform(x_range[0] + r, x_range[1] - r), rng.uniform(y_range[0] + r,
                                                                                         y_range[1])])
                if all(np.linalg.norm(p - q) >= max(r + radii[j] + min_gap, min(min_centre[i], min_centre[j]))
                       for j, q in enumerate(pts)):
                    pts.append(p)
                    break
            else:
                ok = False
                break
        if ok:
            return pts
    raise RuntimeError(f"could not place {n} objects with radii {radii} in the workspace")


def sample_row(rng: np.random.Generator, n: int, pitch: float, jitter: float = 0.008,
               y_range: tuple[float, float] = (0.14, 0.18)) -> list[np.ndarray]:
    """n objects side by side along x, ``pitch`` apart (boxes: a row across the radar's azimuth).

    The default y range keeps a 22 cm deep box's front wall (centre - 0.11 m) behind the basket's back
    wall (y = +0.007 m), with the box yaw of up to +-0.12 rad.
    """
    x0 = -(n - 1) * pitch / 2 + rng.uniform(-0.015, 0.015)
    return [np.array([x0 + i * pitch + rng.uniform(-jitter, jitter), rng.uniform(*y_range)]) for i in range(n)]
