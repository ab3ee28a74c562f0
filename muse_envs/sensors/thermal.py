"""Thermal camera (infiRay T2S+ class): heat exchange of the scene's objects and a radiometric renderer.

Facts from ``shared/specs/sensors.md`` ("Thermal camera"). Two parts:

- :class:`ThermalModel` evolves the surface temperature of every active instance: Newton cooling toward
  the room with the object's catalog time constant ``tau_s`` (spec: T(t) = T_room + (T0 - T_room)
  exp(-t / tau)), plus slow conduction with the hand while the hand touches it. It writes the values back
  into ``HiddenState.temperature_c`` (and ``liquid_temp_c``), so the scorer, the experts and the renderer
  all read one truth.
- :class:`ThermalCamera` renders what the camera reads, in deg C on its own 256 x 192 pixel grid. Per
  pixel the camera sees the in-band radiance ``e L(T_obj) + (1 - e) L(T_room)`` (reflected temperature =
  room), where ``L`` is Planck's law integrated over 8-14 um (a lookup table, no T^4 shortcut). The
  camera converts radiance back to a temperature assuming its emissivity setting (0.95) and a reflected
  temperature equal to the room, so bare aluminium (e 0.07) at 55 C reads near room and a printed can
  (e 0.93) reads about right. Then: optics blur, vignetting, fixed pattern, temporal noise and the
  per-episode global offset (all in deg C, as the spec states them).

Which geom a pixel sees comes from a MuJoCo segmentation render of the ``thermal_cam`` camera; pixels
that see no geom read the room (walls and floor at room temperature).
"""

from __future__ import annotations

from dataclasses import dataclass

from functools import lru_cache

import cv2
import mujoco
import numpy as np
from scipy.special import ndtri

from muse_envs.rendering import offscreen_size
from muse_envs.sensors.beamforming import SensorGrid
from muse_envs.sensors.kernels import add_sensor_noise, sphere_pixel_window, spheres_meeting_window
from muse_envs.sensors.materials import material

# Physical constants (CODATA 2018), SI.
H_PLANCK = 6.62607015e-34  # J s
C_LIGHT = 299_792_458.0  # m / s
K_BOLTZMANN = 1.380649e-23  # J / K
ZERO_C_K = 273.15

# Defaults mirrored from muse_envs.scene.builder (THERMAL_FOVY, THERMAL_RES); repeated here so the physics
# module does not import the scene builder. tests/sensors/test_thermal.py checks they agree.
_THERMAL_FOVY_DEG = 38.0
_THERMAL_RES = (256, 192)  # (width, height)


# --------------------------------------------------------------------------------------------------
# Band radiance lookup table
# --------------------------------------------------------------------------------------------------

def planck_band_radiance(temp_c: np.ndarray, band_um: tuple[float, float] = (8.0, 14.0),
                         n_wavelengths: int = 601) -> np.ndarray:
    """In-band blackbody radiance (W m^-2 sr^-1) of ``temp_c`` (any shape, deg C) over ``band_um``.

    Planck's spectral radiance 2 h c^2 / lambda^5 / (exp(h c / (lambda k T)) - 1) integrated over the band
    by Simpson's rule on ``n_wavelengths`` (odd) points; 601 points make the integral exact to ~1e-12
    relative, far below anything a 0.01 C LUT step resolves.
    """
    if n_wavelengths < 3 or n_wavelengths % 2 == 0:
        raise ValueError(f"n_wavelengths must be odd and >= 3 for Simpson's rule, got {n_wavelengths}")
    lo, hi = band_um
    if not 0 < lo < hi:
        raise ValueError(f"band_um must be (lo, hi) micrometres with 0 < lo < hi, got {band_um}")
    t_k = np.asarray(temp_c, dtype=np.float64) + ZERO_C_K
    if np.any(t_k <= 0):
        raise ValueError(f"temperatures must be above absolute zero, got min {np.min(temp_c)} C")
    lam = np.linspace(lo, hi, n_wavelengths) * 1e-6  # (L,) m
    x = H_PLANCK * C_LIGHT / (lam * K_BOLTZMANN * t_k[..., None])  # (..., L)
    spectral = 2 * H_PLANCK * C_LIGHT ** 2 / lam ** 5 / np.expm1(x)  # (..., L) W m^-2 sr^-1 m^-1
    w = np.ones(n_wavelengths)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    return spectral @ w * (lam[1] - lam[0]) / 3


class RadianceLUT:
    """Monotonic T <-> in-band radiance table over ``range_c`` (deg C), linear interpolation both ways.

    Values outside the range saturate at its ends (a real camera clips at its measurement range; the
    T2S+ measures -20..120 C, inside the default -30..150 C table).
    """

    def __init__(self, band_um: tuple[float, float] = (8.0, 14.0), range_c: tuple[float, float] = (-30.0, 150.0),
                 step_c: float = 0.01) -> None:
        lo, hi = range_c
        if not lo < hi or not step_c > 0:
            raise ValueError(f"RadianceLUT needs range_c lo < hi and step_c > 0, got {range_c}, {step_c}")
        self.temp_c = np.arange(lo, hi + step_c / 2, step_c)  # (N,) deg C
        self.radiance = planck_band_radiance(self.temp_c, band_um)  # (N,) W m^-2 sr^-1, increasing
        if not np.all(np.diff(self.radiance) > 0):
            raise ValueError("band radiance is not strictly increasing over the LUT range; narrow range_c")
        self._temp32 = self.temp_c.astype(np.float32)
        self._rad32 = self.radiance.astype(np.float32)

    def to_radiance(self, temp_c: np.ndarray) -> np.ndarray:
        """deg C (any shape) -> radiance, float64."""
        return np.interp(temp_c, self.temp_c, self.radiance)

    def to_temperature(self, radiance: np.ndarray) -> np.ndarray:
        """radiance (any shape) -> deg C; float32 in gives float32 out (the per-pixel path)."""
        r = np.asarray(radiance)
        if r.dtype == np.float32:
            return np.interp(r, self._rad32, self._temp32).astype(np.float32, copy=False)
        return np.interp(r, self.radiance, self.temp_c)


# --------------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------------

@dataclass
class ThermalConfig:
    """Thermal camera and heat-exchange settings (defaults from shared/specs/sensors.md).

    The field of view follows the MuJoCo camera: ``fovy_deg`` is the scene's ``thermal_cam`` fovy
    (38 deg) and the horizontal FOV comes from the 4:3 aspect, 2 atan(tan(19 deg) 4/3) = 49.3 deg
    (spec DEFAULT 50 x 38 deg).
    """

    width: int = _THERMAL_RES[0]  # infiRay T2S+: 256 x 192 pixels
    height: int = _THERMAL_RES[1]
    fovy_deg: float = _THERMAL_FOVY_DEG
    camera: str = "thermal_cam"  # MuJoCo camera the segmentation is rendered from
    band_um: tuple[float, float] = (8.0, 14.0)  # spec: 8-14 um
    lut_range_c: tuple[float, float] = (-30.0, 150.0)  # covers the T2S+ -20..120 C range with margin
    emissivity_setting: float = 0.95  # spec: the camera's emissivity set to 0.95
    temporal_noise_c: float = 0.3  # spec: temporal sigma about 0.3 C (iid per pixel and frame)
    fixed_pattern_c: float = 0.2  # spec: fixed-pattern sigma 0.2 C (per pixel, fixed per camera)
    fixed_pattern_seed: int = 7  # the camera's pattern: fixed for the env's lifetime
    vignetting_c: float = 0.7  # spec: edges read warm, +0.7 C at the corners; quadratic in the radius
    global_offset_c: float = 2.0  # spec: per-episode global offset up to +-2 C, drawn uniform in [-2, 2]
    blur_sigma_px: float = 0.7  # spec: Gaussian optics blur, sigma about 0.7 px
    # Robot hand surface temperature. DEFAULT 30 C: the XHand's finger motors sit inside its plastic shells,
    # which run several degrees above a 20-25 C room after a few minutes of work (skin is ~33 C; the
    # shells are cooler than skin but clearly warmer than the room). A hot drink (50-60 C) stays far warmer
    # and a cold one (4-8 C) far colder, so the hand never looks like a target.
    hand_temp_c: float = 30.0
    # Conduction between hand and object while they touch. DEFAULT 20 min time constant toward the hand
    # temperature: a fingertip contact patch of a few cm^2 through plastic shells moves a 355 ml drink
    # (heat capacity ~1.5 kJ/K) by a fraction of a degree over the few seconds of a grasp (spec: "contact
    # with the hand conducts slowly"); 20 min is ~5x faster than room cooling per unit difference.
    contact_tau_s: float = 20 * 60.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            v = getattr(self, name)
            if int(v) != v or not 8 <= v <= 2048:
                raise ValueError(f"ThermalConfig.{name} must be an integer in 8..2048 px, got {v!r}")
        if not 1.0 < self.fovy_deg < 170.0:
            raise ValueError(f"ThermalConfig.fovy_deg must be in (1, 170) deg, got {self.fovy_deg!r}")
        if not 0.0 < self.emissivity_setting <= 1.0:
            raise ValueError(f"ThermalConfig.emissivity_setting must be in (0, 1], got {self.emissivity_setting!r}")
        lo, hi = self.band_um
        if not 0 < lo < hi:
            raise ValueError(f"ThermalConfig.band_um must be (lo, hi) with 0 < lo < hi um, got {self.band_um!r}")
        lo, hi = self.lut_range_c
        if not -273.0 < lo < hi:
            raise ValueError(f"ThermalConfig.lut_range_c must be (lo, hi) deg C with -273 < lo < hi, "
                             f"got {self.lut_range_c!r}")
        for name in ("temporal_noise_c", "fixed_pattern_c", "vignetting_c", "global_offset_c", "blur_sigma_px"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"ThermalConfig.{name} must be a finite value >= 0, got {v!r}")
        if not self.lut_range_c[0] < self.hand_temp_c < self.lut_range_c[1]:
            raise ValueError(f"ThermalConfig.hand_temp_c must lie inside lut_range_c {self.lut_range_c}, "
                             f"got {self.hand_temp_c!r}")
        if not self.contact_tau_s > 0:
            raise ValueError(f"ThermalConfig.contact_tau_s must be > 0 s, got {self.contact_tau_s!r}")

    @property
    def fovx_deg(self) -> float:
        """Horizontal FOV of the MuJoCo camera at this aspect (square pixels)."""
        return float(np.degrees(2 * np.arctan(np.tan(np.radians(self.fovy_deg) / 2) * self.width / self.height)))

    @property
    def grid(self) -> SensorGrid:
        """The camera's pixel grid as a pinhole SensorGrid (same convention as the other heatmaps)."""
        return SensorGrid(int(self.width), int(self.height), self.fovx_deg, self.fovy_deg)

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of a frame."""
        return int(self.height), int(self.width)


# --------------------------------------------------------------------------------------------------
# Heat exchange
# --------------------------------------------------------------------------------------------------

class ThermalModel:
    """Surface temperatures of the active instances over an episode.

    Per instance with temperature T (lumped: the drink and its container change together)::

        dT/dt = -(T - T_room) / tau  -  [touching] (T - T_hand) / tau_contact

    ``tau`` is the catalog's ``ObjectSpec.tau_s`` (can 97 min, bottle 85 min); ``None`` means the object
    is in equilibrium with the room and does not relax (only hand contact changes it). Each step solves
    the linear ODE exactly over ``dt`` (constant coefficients within a step), so the result does not
    depend on the step size. The liquid temperature of a drink follows the same equation, so the
    wall-to-liquid offset decays with the difference to room, as it should.
    """

    def __init__(self, scene, config: ThermalConfig | None = None) -> None:
        self.config = config or ThermalConfig()
        self._tau: dict[str, float | None] = {name: spec.tau_s for name, spec in scene.slots.items()}
        self.hidden = None
        self.time_s = 0.0

    def reset(self, hidden) -> None:
        """Start an episode from ``hidden`` (HiddenState); its temperature dicts are updated in place."""
        if not np.isfinite(hidden.room_temp_c):
            raise ValueError(f"hidden.room_temp_c must be finite, got {hidden.room_temp_c!r}")
        bad = {k: v for k, v in hidden.temperature_c.items() if not np.isfinite(v)}
        if bad:
            raise ValueError(f"hidden.temperature_c has non-finite values: {bad}")
        self.hidden = hidden
        self.time_s = 0.0

    def _relax(self, temp: float, room: float, tau: float | None, touching: bool, dt: float) -> float:
        rate, target = 0.0, 0.0  # rate 1/s; target * rate = sum of (T_k / tau_k)
        if tau is not None:
            rate += 1.0 / tau
            target += room / tau
        if touching:
            rate += 1.0 / self.config.contact_tau_s
            target += self.config.hand_temp_c / self.config.contact_tau_s
        if rate == 0.0:
            return temp
        t_eq = target / rate
        return t_eq + (temp - t_eq) * float(np.exp(-rate * dt))

    def step(self, dt: float, touching: set[str] | frozenset[str] = frozenset()) -> None:
        """Advance ``dt`` seconds; ``touching`` are the instances the hand touches (env.hand_contacts())."""
        if self.hidden is None:
            raise RuntimeError("ThermalModel.step() before reset(hidden)")
        if not (np.isfinite(dt) and dt >= 0):
            raise ValueError(f"dt must be a finite number of seconds >= 0, got {dt!r}")
        h = self.hidden
        room = h.room_temp_c
        for table in (h.temperature_c, h.liquid_temp_c):
            for name, temp in table.items():
                table[name] = self._relax(temp, room, self._tau.get(name), name in touching, dt)
        self.time_s += dt

    def temperature_of(self, instance: str) -> float:
        """Current surface temperature (deg C) of ``instance``; room temperature for one without an entry."""
        if self.hidden is None:
            raise RuntimeError("ThermalModel.temperature_of() before reset(hidden)")
        return float(self.hidden.temperature_c.get(instance, self.hidden.room_temp_c))


# --------------------------------------------------------------------------------------------------
# Per-geom inputs of the renderer
# --------------------------------------------------------------------------------------------------

def geom_temperatures(scene, hidden, hand_temp_c: float) -> np.ndarray:
    """(ngeom,) float64 deg C: instance geoms take their instance's temperature, hand geoms (material
    "robot") ``hand_temp_c``, everything else (table, basket, floor) the room."""
    out = np.full(scene.model.ngeom, float(hidden.room_temp_c))
    for inst, geoms in scene.instance_geoms.items():
        if inst in hidden.temperature_c:
            out[geoms] = hidden.temperature_c[inst]
    out[scene.geom_material == "robot"] = hand_temp_c
    return out


def geom_emissivities(scene) -> np.ndarray:
    """(ngeom,) float64 long-wave emissivity of each geom's material (muse_envs.sensors.materials)."""
    cache: dict[str, float] = {}
    out = np.empty(len(scene.geom_material))
    for g, name in enumerate(scene.geom_material):
        if name not in cache:
            cache[name] = material(name).emissivity
        out[g] = cache[name]
    return out


# --------------------------------------------------------------------------------------------------
# Segmentation render
# --------------------------------------------------------------------------------------------------

def _under_table_geoms(model: mujoco.MjModel, table_z: float = 0.0) -> np.ndarray:
    """World-body geoms lying entirely at or below the table top (table plane, its slab, floor, shelf).

    From a camera above the table these can only be seen where nothing above the table is, and at room
    temperature they read exactly like the background (e L + (1 - e) L = L at T = T_room), so the renderer
    leaves them out of the segmentation pass: on the CPU rasteriser (llvmpipe) their large, finely
    subdivided quads cost more than half of a 256 x 192 segmentation frame.
    """
    out = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0:
            continue
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        rot = rot.reshape(3, 3)
        size = model.geom_size[g]
        gtype = model.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_PLANE:
            if np.allclose(rot[:, 2], [0.0, 0.0, 1.0]):  # horizontal plane facing up
                top = model.geom_pos[g][2]
            else:
                continue
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            top = model.geom_pos[g][2] + np.abs(rot[2]) @ size
        else:
            continue
        if top <= table_z + 1e-6:
            out.append(g)
    return np.asarray(out, dtype=int)


# Incremental segmentation (``_SegmentationRenderer.geom_ids``): an object counts as moved when its
# position, rotation-matrix entries or size changed by more than MOVE_TOL_M (1 um at 0.4-1 m is 1e-3 px
# on this grid, far below any edge a rasteriser could flip); the window round the moved objects grows by
# DIRTY_MARGIN_PX against rounding at its edge, and a window over MAX_DIRTY_FRACTION of the frame is drawn
# as the whole frame (a sub-window costs the fixed part of a frame anyway).
MOVE_TOL_M = 1e-6
DIRTY_MARGIN_PX = 2
MAX_DIRTY_FRACTION = 0.6


class _SegmentationRenderer:
    """Geom-id images from a fixed camera, with its own GL context and a framebuffer of exactly its size.

    ``mujoco.Renderer``'s segmentation mode decodes ids with per-geom Python and float copies (~1.5 ms at
    256 x 192 here); this one turns the raw colour codes (segid + 1, 0 = nothing) into model geom ids by
    one byte lookup, and redraws only what moved (``geom_ids``).
    """

    def __init__(self, model: mujoco.MjModel, width: int, height: int, camera: str) -> None:
        from mujoco import gl_context  # imported late: picks the backend from MUJOCO_GL

        self._gl = None
        self._ctx = None
        try:
            cam_id = model.camera(camera).id
        except KeyError:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"thermal camera {camera!r} not in the model; cameras: {names}") from None
        self.width, self.height = int(width), int(height)
        self._model = model
        self._gl = gl_context.GLContext(self.width, self.height)
        self._gl.make_current()
        # A buffer of exactly the frame size renders faster than the scene's 640 x 480 one (rendering.py).
        with offscreen_size(model, self.width, self.height):
            self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        self._option = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = cam_id
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._buf = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._ids: np.ndarray | None = None  # the last geom-id image (geom_ids)
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # its scene signature and object states
        self._cull_scene: mujoco.MjvScene | None = None  # a window's scene without the geoms it cannot show

    def geom_ids(self, data: mujoco.MjData, hidden_geoms: np.ndarray) -> np.ndarray:
        """(H, W) image of model geom id + 1 (0 = no geom), row 0 = top; uint8 below 255 model geoms.

        Incremental: the camera is fixed, so a pixel can only change where a drawn object moved (or
        changed size). The frame keeps the last image and re-rasterises only the window covering every
        object that moved, at its previous and its new pose (bounding spheres projected conservatively,
        plus DIRTY_MARGIN_PX); nothing moved, nothing is drawn. The window is drawn with the camera's
        own frustum cut to those pixels, which rasterises the same pixel centres with the same geometry
        (tests/sensors/test_thermal.py compares it with full frames). A change in what is drawn at all (a
        geom hidden or shown, a new object) or a window over MAX_DIRTY_FRACTION of the frame redraws the
        whole frame.
        """
        if self._ctx is None:
            raise RuntimeError("geom_ids() after close()")
        m = self._model
        alpha = m.geom_rgba[hidden_geoms, 3].copy()
        m.geom_rgba[hidden_geoms, 3] = 0.0
        try:
            mujoco.mjv_updateScene(m, data, self._option, self._pert, self._cam,
                                   mujoco.mjtCatBit.mjCAT_ALL.value, self._scene)
        finally:
            m.geom_rgba[hidden_geoms, 3] = alpha
        n = self._scene.ngeom
        geoms = self._scene.geoms[:n]
        # What is drawn: (object type, object id, segmentation id) per scene entry; and where: the pose and
        # size of each (model geoms straight from data / model, anything else from its scene entry).
        sig = np.array([(g.objtype, g.objid, g.segid) for g in geoms], dtype=np.int64).reshape(n, 3)
        is_geom = sig[:, 0] == int(mujoco.mjtObj.mjOBJ_GEOM)
        ids = sig[:, 1]
        if is_geom.all():
            state = np.concatenate([data.geom_xpos[ids], data.geom_xmat[ids], m.geom_size[ids]], axis=1)
        else:
            state = np.array([(*g.pos, *g.mat.reshape(-1), *g.size) for g in geoms], dtype=np.float64).reshape(n, 15)
        last = self._last
        if last is not None and np.array_equal(last[0], sig):
            moved = np.abs(state - last[1]).max(axis=1) > MOVE_TOL_M
            if not moved.any():
                return self._ids
            window = self._dirty_window(sig[moved], state[moved], last[1][moved])
        else:
            window = None
        if window is None:
            window = (0, self.width, 0, self.height)
        x0, x1, y0, y1 = window
        if x1 <= x0 and self._ids is not None:
            self._last = (sig, state)
            return self._ids
        if (x1 - x0, y1 - y0) == (self.width, self.height):
            lut, codes = self._id_lut(sig), self._draw(window)
        else:
            lut, codes = self._draw_window(data, hidden_geoms, sig, window)
        ids = cv2.LUT(codes, lut) if codes.dtype == np.uint8 and lut.dtype == np.uint8 and len(lut) == 256 \
            else lut[codes]
        if self._ids is None or (x1 - x0, y1 - y0) == (self.width, self.height):
            self._ids = ids.copy()
        else:
            self._ids[y0:y1, x0:x1] = ids
        self._last = (sig, state)
        return self._ids

    def cache_state(self) -> tuple | None:
        if self._ids is None or self._last is None:
            return None
        return self._ids.copy(), self._last[0].copy(), self._last[1].copy()

    def set_cache_state(self, state: tuple | None) -> None:
        """Restore :meth:`cache_state` (None: forget, the next frame is drawn whole)."""
        if state is None:
            self._ids, self._last = None, None
        else:
            ids, sig, pose = state
            self._ids, self._last = ids.copy(), (sig.copy(), pose.copy())

    def _id_lut(self, sig: np.ndarray) -> np.ndarray:
        """Colour code (segid + 1) -> model geom id + 1 for this scene (0: nothing or not a geom)."""
        small = self._model.ngeom < 255  # ids fit a byte: the image stays uint8 for cv2.LUT
        lut = np.zeros(max(256, len(sig) + 1), dtype=np.uint8 if small else np.int32)
        is_geom = (sig[:, 0] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (sig[:, 2] >= 0)
        lut[sig[is_geom, 2] + 1] = sig[is_geom, 1] + 1
        return lut

    def _draw_window(self, data: mujoco.MjData, hidden_geoms: np.ndarray, sig: np.ndarray,
                     window: tuple[int, int, int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(colour-code -> geom id lut, colour codes) of a sub-window, drawn with only the scene's geoms that
        can cover one of its pixels.

        Every geom handed to the rasteriser costs its vertex work whether or not it lands in the window
        (~11 us a geom here: a 1 x 1 window of the 35-geom scene cost 0.50 ms, of an empty one 0.09 ms),
        and a moving hand's window is a small part of the frame. A geom whose bounding sphere's
        conservative pixel window (the dirty window's own bound, ``kernels.spheres_meeting_window``)
        misses this window has no fragment in it, so leaving it out (drawn in a second scene without it,
        like the hidden background) changes no pixel of the window: the other geoms' fragments and depth
        tests are the same, in the same order. Their colour codes are that scene's segmentation ids, so
        the lut is that scene's (tests/sensors/test_thermal.py compares windows with full frames).
        """
        m = self._model
        is_geom = sig[:, 0] == int(mujoco.mjtObj.mjOBJ_GEOM)
        radius = np.zeros(len(sig))
        radius[is_geom] = m.geom_rbound[sig[is_geom, 1]]
        test = np.flatnonzero(is_geom & np.isfinite(radius) & (radius > 0))  # planes and non-geoms stay in
        eye, fwd, right, up, near, left, top, s = self._view()
        x0, x1, y0, y1 = window
        meets = spheres_meeting_window(np.ascontiguousarray(data.geom_xpos[sig[test, 1]]), radius[test], eye, fwd,
                                       right, up, near, left, top, s, DIRTY_MARGIN_PX, self.width, self.height,
                                       x0, x1, y0, y1)
        far = sig[test[~meets], 1]
        if len(far) == 0:
            return self._id_lut(sig), self._draw(window)
        if self._cull_scene is None:
            self._cull_scene = mujoco.MjvScene(m, maxgeom=self._scene.maxgeom)
            self._cull_scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
            self._cull_scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        hide = np.concatenate([np.asarray(hidden_geoms, dtype=np.int64), far])
        alpha = m.geom_rgba[hide, 3].copy()
        m.geom_rgba[hide, 3] = 0.0
        try:
            mujoco.mjv_updateScene(m, data, self._option, self._pert, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value,
                                   self._cull_scene)
        finally:
            m.geom_rgba[hide, 3] = alpha
        n = self._cull_scene.ngeom
        kept = np.array([(g.objtype, g.objid, g.segid) for g in self._cull_scene.geoms[:n]],
                        dtype=np.int64).reshape(n, 3)
        return self._id_lut(kept), self._draw(window, self._cull_scene)

    def _view(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float, float, float]:
        """The camera as :func:`kernels.sphere_pixel_window` takes it: eye, forward, right, up, the near
        plane's distance, its left and top edge, and a pixel's size on it."""
        c, c1 = self._scene.camera[0], self._scene.camera[1]
        fwd, up = np.asarray(c.forward, dtype=np.float64), np.asarray(c.up, dtype=np.float64)
        right = np.array([fwd[1] * up[2] - fwd[2] * up[1], fwd[2] * up[0] - fwd[0] * up[2],
                          fwd[0] * up[1] - fwd[1] * up[0]])  # fwd x up (np.cross costs ~0.1 ms here)
        # The two eye cameras sit +-ipd/2 either side; a mono frame is drawn from their mean position.
        eye = (np.asarray(c.pos, dtype=np.float64) + np.asarray(c1.pos, dtype=np.float64)) / 2
        s = (c.frustum_top - c.frustum_bottom) / self.height
        half = c.frustum_width if c.frustum_width else 0.5 * self.width * s
        return eye, fwd, right, up, c.frustum_near, c.frustum_center - half, c.frustum_top, s

    def _draw(self, window: tuple[int, int, int, int], scene: mujoco.MjvScene | None = None) -> np.ndarray:
        """Colour codes (h, w) of the pixel window (x0, x1, y0, y1) (row 0 = top), uint8 below 255 scene
        geoms; ``scene``: what to draw (default: the whole scene of the last update)."""
        scene = self._scene if scene is None else scene
        x0, x1, y0, y1 = window
        w, h = x1 - x0, y1 - y0
        cams = scene.camera
        saved = [(c.frustum_center, c.frustum_width, c.frustum_bottom, c.frustum_top) for c in cams]
        if (w, h) != (self.width, self.height):
            for c in cams:
                # Frustum in near-plane units: pixel size s; the window's edges are pixel edges.
                s = (c.frustum_top - c.frustum_bottom) / self.height
                half = c.frustum_width if c.frustum_width else 0.5 * self.width * s
                left = c.frustum_center - half
                c.frustum_center = left + (x0 + x1) / 2 * s
                c.frustum_width = 0.5 * w * s if c.frustum_width else 0.0
                c.frustum_top, c.frustum_bottom = c.frustum_top - y0 * s, c.frustum_top - y1 * s
        rect = mujoco.MjrRect(0, 0, w, h)
        buf = self._buf[:h, :w] if (w, h) == (self.width, self.height) else np.empty((h, w, 3), dtype=np.uint8)
        try:
            self._gl.make_current()
            mujoco.mjr_render(rect, scene, self._ctx)
            mujoco.mjr_readPixels(buf, None, rect, self._ctx)
        finally:
            for c, sv in zip(cams, saved):
                c.frustum_center, c.frustum_width, c.frustum_bottom, c.frustum_top = sv
        if scene.ngeom < 255:
            return cv2.flip(cv2.extractChannel(buf, 0), 0)
        flipped = buf[::-1].astype(np.int32)
        return flipped[..., 0] | (flipped[..., 1] << 8) | (flipped[..., 2] << 16)

    def _dirty_window(self, sig: np.ndarray, new: np.ndarray, old: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel window (x0, x1, y0, y1) covering the moved objects at both poses (empty when they stay
        outside the frame), or None for a full frame."""
        m = self._model
        if not np.all(sig[:, 0] == int(mujoco.mjtObj.mjOBJ_GEOM)):
            return None  # a site, tendon or decoration moved: no bounding radius at hand, redraw it all
        radius = m.geom_rbound[sig[:, 1]]
        if not np.all(np.isfinite(radius) & (radius > 0)):
            return None  # planes (rbound 0 = infinite)
        eye, fwd, right, up, near, left, top, s = self._view()
        # Sphere bounds on the near plane over both depths, in one compiled pass (kernels.sphere_pixel_window).
        x0, x1, y0, y1, bounded = sphere_pixel_window(
            np.ascontiguousarray(np.concatenate([new[:, :3], old[:, :3]])), np.concatenate([radius, radius]),
            eye, fwd, right, up, near, left, top, s, DIRTY_MARGIN_PX, self.width, self.height)
        if not bounded:
            return None  # touches the near plane: the projection is unbounded
        if x1 <= x0 or y1 <= y0:
            return (0, 0, 0, 0)  # moved entirely outside the frame, before and after: no pixel changes
        if (x1 - x0) * (y1 - y0) > MAX_DIRTY_FRACTION * self.width * self.height:
            return None
        return x0, x1, y0, y1

    def close(self) -> None:
        if self._ctx is not None:
            with self._gl.as_current():
                self._ctx.free()
            self._ctx = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None


# --------------------------------------------------------------------------------------------------
# The camera
# --------------------------------------------------------------------------------------------------

def _vignetting_map(height: int, width: int, corner_c: float) -> np.ndarray:
    """(H, W) float32 deg C added at each pixel: corner_c (r / r_corner)^2, 0 at the centre (radial)."""
    v = np.arange(height) - (height - 1) / 2
    u = np.arange(width) - (width - 1) / 2
    r2 = u[None, :] ** 2 + v[:, None] ** 2
    return (corner_c * r2 / r2.max()).astype(np.float32)


@lru_cache(maxsize=1)
def _gaussian_quantiles() -> np.ndarray:
    """(65536,) float32 standard-normal quantiles at (k + 1/2) / 65536, rescaled to unit variance."""
    q = ndtri((np.arange(65536) + 0.5) / 65536)
    return (q / q.std()).astype(np.float32)


class ThermalCamera:
    """Radiometric thermal frames of a MuJoCo scene from its ``thermal_cam`` camera.

    ``reset(rng)`` draws the episode's global offset; ``render(...)`` returns one frame (H, W) float32
    deg C on the camera's own grid (``config.grid``). The fixed pattern is drawn once from
    ``config.fixed_pattern_seed``. ``background_geoms``: geoms skipped in the segmentation pass because
    they read as the room background (default: world geoms at or below the table top; see
    ``_under_table_geoms``); if one of them is given a non-room reading the frame includes them after all.
    """

    def __init__(self, model: mujoco.MjModel, config: ThermalConfig | None = None,
                 background_geoms: np.ndarray | None = None) -> None:
        self.config = c = config or ThermalConfig()
        self.model = model
        self.lut = RadianceLUT(c.band_um, c.lut_range_c)
        self.background_geoms = (_under_table_geoms(model) if background_geoms is None
                                 else np.asarray(background_geoms, dtype=int))
        self._none = np.zeros(0, dtype=int)
        # Static per-pixel terms (deg C): vignetting + the camera's fixed pattern.
        fpn = np.random.default_rng(c.fixed_pattern_seed).standard_normal(c.shape) * c.fixed_pattern_c
        self.fixed_pattern = fpn.astype(np.float32)  # (H, W) deg C
        self.static_c = _vignetting_map(*c.shape, c.vignetting_c) + self.fixed_pattern  # (H, W) deg C
        self.global_offset = 0.0  # deg C; drawn per episode by reset(rng)
        self._noise_table = (_gaussian_quantiles() * np.float32(c.temporal_noise_c)).astype(np.float32)
        self._seg = _SegmentationRenderer(model, c.width, c.height, c.camera)

    @property
    def grid(self) -> SensorGrid:
        return self.config.grid

    def reset(self, rng: np.random.Generator) -> float:
        """New episode: draw the global offset uniform in +-config.global_offset_c (deg C); returns it."""
        a = self.config.global_offset_c
        self.global_offset = float(rng.uniform(-a, a)) if a > 0 else 0.0
        return self.global_offset

    def apparent_radiance(self, temp_c: np.ndarray, emissivity: np.ndarray, room_c: float) -> np.ndarray:
        """In-band radiance reaching the camera from a surface: e L(T) + (1 - e) L(T_room)."""
        e = np.asarray(emissivity, dtype=np.float64)
        return e * self.lut.to_radiance(temp_c) + (1 - e) * self.lut.to_radiance(room_c)

    def radiance_to_reading(self, radiance: np.ndarray, room_c: float) -> np.ndarray:
        """The camera's conversion: T with e_set L(T) + (1 - e_set) L(T_room) = radiance (deg C)."""
        e = self.config.emissivity_setting
        l_obj = (radiance - (1 - e) * self.lut.to_radiance(room_c)) / e
        return self.lut.to_temperature(l_obj.astype(np.asarray(radiance).dtype, copy=False))

    def render(self, data: mujoco.MjData, geom_temp_c: np.ndarray, geom_emissivity: np.ndarray,
               room_c: float, rng: np.random.Generator | None, noise: bool = True) -> np.ndarray:
        """One frame (H, W) = (192, 256) float32 deg C.

        ``geom_temp_c`` (ngeom,) deg C and ``geom_emissivity`` (ngeom,) per geom (see
        ``geom_temperatures`` / ``geom_emissivities``); ``room_c`` the room (= reflected) temperature;
        ``rng`` draws the temporal noise (may be None when ``noise`` is False). ``noise=False`` gives the
        ideal reading: blur only, no vignetting, fixed pattern, temporal noise or global offset.
        """
        ngeom = self.model.ngeom
        temp = np.asarray(geom_temp_c, dtype=np.float64)
        emis = np.asarray(geom_emissivity, dtype=np.float64)
        if temp.shape != (ngeom,) or emis.shape != (ngeom,):
            raise ValueError(f"geom_temp_c and geom_emissivity must have shape ({ngeom},), got "
                             f"{temp.shape} and {emis.shape}")
        if not (np.all(np.isfinite(temp)) and np.all((emis >= 0) & (emis <= 1))):
            raise ValueError("geom_temp_c must be finite and geom_emissivity within [0, 1]")
        if noise and rng is None:
            raise ValueError("render(noise=True) needs an rng for the temporal noise; pass noise=False for "
                             "an ideal frame")
        seen = self.apparent_radiance(temp, emis, room_c)  # (ngeom,) in-band radiance at the camera
        reading = self.radiance_to_reading(seen, room_c)  # (ngeom,) deg C the camera infers per surface
        skip = self.background_geoms
        if len(skip) and not np.abs(reading[skip] - room_c).max() <= 1e-6:
            skip = self._none  # a background geom reads warmer or cooler than the room: render it
        ids = self._seg.geom_ids(data, skip)
        # Per pixel value: 0 = no geom (room background: walls and floor at room temperature read room),
        # k = model geom k - 1.
        id_temp = np.full(max(256, ngeom + 1), room_c, dtype=np.float32)
        id_temp[1:ngeom + 1] = reading
        if ids.dtype == np.uint8:
            frame = cv2.LUT(ids, id_temp)  # (H, W) float32 deg C
        else:
            frame = id_temp[ids]
        sigma = self.config.blur_sigma_px
        if sigma > 0:
            # Blur of the reading (spec order: radiometry, then optics blur). Blurring the radiance instead
            # differs only on edge pixels, by < 0.3 C at a 55 / 22 C edge (the 8-14 um radiance is
            # nearly linear in T over 0-60 C), and costs a per-pixel inversion (~0.5 ms).
            frame = cv2.GaussianBlur(frame, (0, 0), sigma, borderType=cv2.BORDER_REPLICATE)
        if not noise:
            return frame
        if self.config.temporal_noise_c > 0:
            # static terms, the episode's offset and the temporal noise in one pass (kernels.add_sensor_noise)
            add_sensor_noise(frame, self.static_c, np.float32(self.global_offset), self._noise_draws(rng),
                             self._noise_table)
        else:
            frame += self.static_c
            frame += np.float32(self.global_offset)
        return frame

    def _noise_draws(self, rng: np.random.Generator) -> np.ndarray:
        """(H, W) uint16 uniform draws; the temporal noise is ``self._noise_table[draws]``: iid
        N(0, sigma^2) deg C by inverse-CDF lookup.

        numpy's float32 ziggurat costs ~0.6-0.8 ms for 49k samples on this CPU, a quarter of the frame
        budget; 65536 equiprobable Gaussian quantiles indexed by random bytes cost a fraction of that. The
        draw is an exact discretisation of the normal distribution (quantile spacing <= 4e-5 sigma near the
        centre), truncated at +-4.3 sigma (probability 2e-5 per pixel), rescaled to the exact sigma.

        The draws are ``rng.bytes(2 H W)``. That call takes 32-bit words from the generator's 64-bit outputs
        (low half first, the high half kept for the next word) and copies them three times; when no half
        word is pending and H W is a multiple of 4 it is, bit for bit and in what it leaves of the
        generator's state (all but the stale half word rng.bytes leaves behind, which no later draw reads),
        the raw 64-bit outputs read as little-endian 16-bit words, which is what is taken then (93 -> 59 us
        at 256 x 192 here; tests/sensors/test_thermal.py compares the two streams and what follows them).
        """
        n = self.static_c.size
        bg = rng.bit_generator
        if np.little_endian and n % 4 == 0 and bg.state.get("has_uint32", 1) == 0:
            return bg.random_raw(n // 4).view(np.uint16).reshape(self.config.shape)
        return np.frombuffer(rng.bytes(2 * n), dtype=np.uint16).reshape(self.config.shape)

    def cache_state(self) -> tuple | None:
        """A copy of the incremental segmentation's memory (the last geom-id image and what it showed);
        a frame restored with :meth:`set_cache_state` redraws exactly what this one would."""
        return self._seg.cache_state()

    def set_cache_state(self, state: tuple | None) -> None:
        self._seg.set_cache_state(state)

    def close(self) -> None:
        self._seg.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may have torn down GL already
            pass
