"""The robot's sensors as on-demand tools (DESIGN.md, "One picture of the data flow").

``env.unwrapped.tools`` is a :class:`SensorTools`. A policy calls

    tools.read(sensor)                  -> (H, W) float32 heatmap on the RGB pixel grid, physical units
                                           (thermal deg C, acoustic dB SPL, mmwave dB re the reference
                                           can at the same range)
    tools.segment(text)                 -> (H, W) bool mask of the described objects
    tools.grounded_image(sensor, text)  -> (H, W, 3) uint8: colorized heatmap inside the mask, RGB elsewhere
    tools.colorize(sensor, heatmap)     -> (H, W, 3) uint8 with the sensor's fixed colormap and range

The thermal and acoustic maps reach the RGB grid through their calibrated homographies
(``calibration``); the radar's is back-projected onto it through the radar's calibrated pose
(``scene_sensors.BackProjectionImager``: the radar stands on its own bracket, where one plane's homography
would misplace echoes by their height). ``tools.counts`` says how often each sensor and the segmenter were invoked (observations assembled by
the env do not count). Rendering is lazy: nothing is rendered for a sensor nobody asks for, and every
result is cached for the current env step, so two reads in one step cost one render (``tools.renders``
counts the actual renders).

The env drives it: ``reset()`` at the end of ``env.reset`` (after settling), ``advance(dt)`` after every
``env.step`` (the thermal model evolves with the hand's contacts; the ringtone clock is the episode time,
``elapsed_steps * control_dt``), ``close()`` with the env. Noise generators are seeded from the env's
``np_random`` at reset, so the same seed gives the same heatmaps. ``get_state()`` / ``set_state()`` copy
everything a later read depends on (clock, noise generators, the thermal offset, the radar's empty-table
capture and the incremental caches of the radar and the thermal segmentation): ``MuseEnv.get_state``.

The sensor maths runs with BLAS limited to one thread (``blas_single_thread``) whatever the user imported
first: the renderers are many small matrix products, and on a busy 2-core machine OpenBLAS's thread pool
made ``sensors="all"`` 5-6x slower when numpy was imported before ``muse_envs`` (issue 11).
"""

from __future__ import annotations

import copy
from typing import Any, Callable

import mujoco
import numpy as np

from muse_envs.perception import Segmenter, SegNoise, SimSegmenter
from muse_envs.perception import grounded_image as compose_grounded
from muse_envs.sensors import calibration as calib_mod
from muse_envs.sensors import colormap as colormap_mod
from muse_envs.sensors import thermal as thermal_mod
from muse_envs.sensors.acoustic import MicArrayConfig, MicrophoneArray
from muse_envs.sensors.radar import MmWaveRadar, RadarConfig, Scatterers
from muse_envs.sensors.beamforming import SensorGrid
from muse_envs.sensors.scene_sensors import (BackProjectionImager, GatedRadarImager, RadarSceneModel,
                                             acoustic_sources, mic_pose, scene_radar_config)

SENSORS = ("thermal", "acoustic", "mmwave")


class _BlasSingleThread:
    """Context manager: the loaded BLAS libraries (numpy's and scipy's OpenBLAS, MKL, ...) use one thread
    inside, and what they had is restored on exit. Re-entrant (an inner use costs nothing).

    ``OPENBLAS_NUM_THREADS=1`` (set by ``import muse_envs``) only works when numpy is not imported yet;
    this works either way. threadpoolctl finds the libraries once; entering then costs one
    ``get_num_threads`` call per library (~1 us each) and a ``set_num_threads`` only where it is not 1.
    """

    def __init__(self) -> None:
        self._libs: list | None = None
        self._depth = 0
        self._restore: list[tuple[Any, int]] = []

    def _blas_libs(self) -> list:
        if self._libs is None:
            try:
                from threadpoolctl import ThreadpoolController
            except ImportError:  # pragma: no cover - threadpoolctl is a dependency
                self._libs = []
            else:
                self._libs = [c for c in ThreadpoolController().lib_controllers if c.user_api == "blas"]
        return self._libs

    def __enter__(self) -> None:
        if self._depth == 0:
            self._restore = []
            for lib in self._blas_libs():
                n = lib.get_num_threads()
                if n != 1:
                    lib.set_num_threads(1)
                    self._restore.append((lib, n))
        self._depth += 1

    def __exit__(self, *exc: object) -> None:
        self._depth -= 1
        if self._depth == 0:
            for lib, n in self._restore:
                lib.set_num_threads(n)
            self._restore = []


blas_single_thread = _BlasSingleThread()  # `with blas_single_thread:` around the sensor maths


def _check_sensor(sensor: str) -> str:
    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r}; choose one of {SENSORS}")
    return sensor


class SensorTools:
    """On-demand sensors of one :class:`muse_envs.env.MuseEnv` (see the module docstring).

    ``segmenter``: any :class:`muse_envs.perception.Segmenter` (default: :class:`SimSegmenter` with
    ``seg_noise``). Configs default to the physics cores' documented defaults.
    """

    def __init__(self, env, segmenter: Segmenter | None = None, seg_noise: SegNoise | None = None,
                 mic_config: MicArrayConfig | None = None, radar_config: RadarConfig | None = None,
                 thermal_config=None) -> None:
        self.env = env
        self._sim_segmenter = SimSegmenter(env, seg_noise)
        self.segmenter: Segmenter = segmenter or self._sim_segmenter
        self._mic_config = mic_config
        self._radar_config = radar_config
        self._thermal_config = thermal_config or thermal_mod.ThermalConfig()
        # The heat model always runs (it is cheap and it writes the temperatures the scorer and experts
        # read into the episode's HiddenState); only the camera is built on the first thermal read.
        self._thermal_model = thermal_mod.ThermalModel(env.scene, self._thermal_config)
        self._emissivity = thermal_mod.geom_emissivities(env.scene)  # (ngeom,)
        self._mic: MicrophoneArray | None = None
        self._mic_pose = None
        self._radar: MmWaveRadar | None = None
        self._radar_scene: RadarSceneModel | None = None
        self._radar_bg: np.ndarray | None = None
        self._thermal_cam = None
        self._calib: dict[str, object] = {}
        self._pixels: dict[str, np.ndarray] = {}
        self._warp_inverse: dict[str, np.ndarray] = {}  # RGB px -> sensor px, per sensor
        self.counts: dict[str, int] = {s: 0 for s in (*SENSORS, "segment")}
        self.renders: dict[str, int] = {s: 0 for s in SENSORS}
        self._cache: dict[str, np.ndarray] = {}
        self._cache_step: tuple | None = None
        self._rngs: dict[str, np.random.Generator] = {}
        self._seed_base: np.ndarray | None = None
        self._time_s = 0.0
        self._thermal_offset: float | None = None  # this episode's global offset, once drawn

    # -- lifecycle --------------------------------------------------------------------------------
    def reset(self) -> None:
        """New episode: reseed the noise, restart the clocks, re-select the radar's geoms."""
        env = self.env
        # One draw from the env's np_random fixes every sensor's noise stream for this episode.
        seeds = env.np_random.integers(0, 2 ** 63 - 1, size=len(SENSORS) + 1)
        self._rngs = {s: np.random.default_rng(int(k)) for s, k in zip(SENSORS, seeds)}
        self._sim_segmenter.rng = np.random.default_rng(int(seeds[-1]))
        self._time_s = 0.0
        self._cache.clear()
        self._cache_step = None
        self._radar_bg = None  # recaptured lazily (the empty table, before the objects)
        if self._radar_scene is not None:
            self._radar_scene.reset()
        self._thermal_model.reset(env.episode.hidden)
        self._thermal_offset = None
        if self._thermal_cam is not None:
            self._thermal_offset = self._thermal_cam.reset(self._rngs["thermal"])  # the episode's global offset

    def advance(self, dt: float, touching: set[str] | None = None) -> None:
        """One env step of ``dt`` seconds has passed: evolve the temperatures, advance the clock.
        ``touching``: the instances the hand touches now (``env.hand_contacts()``, computed if not given)."""
        self._time_s = self.env.elapsed_steps * self.env.cfg.control_dt
        self._thermal_model.step(dt, self.env.hand_contacts() if touching is None else touching)
        self._cache.clear()

    # -- state cloning (MuseEnv.get_state / set_state) --------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """Everything later reads depend on, as copies (the temperatures live in the episode's HiddenState,
        which MuseEnv.get_state copies)."""
        radar = None
        if self._radar_scene is not None:
            # The radar model's per-object profile caches reuse a profile while its pose moves less than a
            # tolerance, so a restored env must start from the same caches to read the same bits.
            # Its references to the env's objects (env, episode) are left out: set_state points them at
            # the restoring env's own.
            pinned = self._pinned()
            radar = copy.deepcopy({k: v for k, v in vars(self._radar_scene).items()
                                   if k != "_episode" and id(v) not in pinned}, memo=pinned)
        return {
            "time_s": self._time_s,
            "thermal_model_time_s": self._thermal_model.time_s,
            "thermal_offset": self._thermal_offset,
            "thermal_segmentation": None if self._thermal_cam is None else self._thermal_cam.cache_state(),
            "rngs": {s: g.bit_generator.state for s, g in self._rngs.items()},
            "segmenter_rng": self._sim_segmenter.rng.bit_generator.state,
            "radar_bg": None if self._radar_bg is None else self._radar_bg.copy(),
            "radar_scene": radar,
            "counts": dict(self.counts),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state`'s result; the env's episode must already be restored."""
        env = self.env
        self._time_s = float(state["time_s"])
        self._thermal_model.hidden = env.episode.hidden
        self._thermal_model.time_s = float(state["thermal_model_time_s"])
        self._thermal_offset = state["thermal_offset"]
        self._rngs = {}
        for s, st in state["rngs"].items():
            g = np.random.default_rng()
            g.bit_generator.state = st
            self._rngs[s] = g
        self._sim_segmenter.rng = np.random.default_rng()
        self._sim_segmenter.rng.bit_generator.state = state["segmenter_rng"]
        self._sim_segmenter.forget()  # its cache key holds id(episode), which a new episode may reuse
        self._radar_bg = None if state["radar_bg"] is None else state["radar_bg"].copy()
        if state["radar_scene"] is None:
            if self._radar_scene is not None:
                self._radar_scene.reset()  # as the source env would build it: fresh caches
        else:
            _, scene = self._radar_parts()
            scene.__dict__.update(copy.deepcopy(state["radar_scene"], memo=self._pinned()))
            scene._episode = env.episode
        if state["thermal_segmentation"] is not None:
            self._thermal_camera().set_cache_state(state["thermal_segmentation"])
        elif self._thermal_cam is not None:
            self._thermal_cam.set_cache_state(None)  # as a camera built later would start: no cache
        self.counts = dict(state["counts"])
        self._cache.clear()
        self._cache_step = None

    def _pinned(self) -> dict[int, Any]:
        """deepcopy memo that keeps references to the env's shared objects as they are (not copied)."""
        env = self.env
        keep = (env, env.model, env.data, env.scene, env.hand, env.cfg)
        return {id(o): o for o in keep}

    def close(self) -> None:
        self._sim_segmenter.close()
        if self._thermal_cam is not None:
            self._thermal_cam.close()
        self._thermal_cam = None

    @property
    def time_s(self) -> float:
        """Episode time (s) the sensors integrate up to."""
        return self._time_s

    # -- public API -------------------------------------------------------------------------------
    def read(self, sensor: str, count: bool = True) -> np.ndarray:
        """(H, W) float32 heatmap of ``sensor`` warped onto the RGB pixel grid, in physical units."""
        _check_sensor(sensor)
        if self.env.episode is None:
            raise RuntimeError("SensorTools.read: call env.reset() first")
        if count:
            self.counts[sensor] += 1
        self._sync_step()
        if sensor not in self._cache:
            with blas_single_thread:
                self._cache[sensor] = self._read_uncached(sensor)
        return self._cache[sensor].copy()

    def _read_uncached(self, sensor: str) -> np.ndarray:
        if sensor == "mmwave":  # back-projected onto the RGB grid through the calibrated radar pose
            self.renders[sensor] += 1
            return self._render_radar_rgb()
        native = self._render_native(sensor, full=False)
        self.renders[sensor] += 1
        size = tuple(self.env.cfg.image_size)
        if sensor not in self._warp_inverse:
            self._warp_inverse[sensor] = np.linalg.inv(self._calibration(sensor).homography_for(size))
        return calib_mod.warp_to_rgb(native, self._calibration(sensor), size, self._warp_inverse[sensor])

    def read_native(self, sensor: str) -> np.ndarray:
        """The heatmap on the sensor's own grid (thermal 192 x 256; acoustic / radar beamformer grids),
        every pixel computed. Not cached and not counted: for calibration and diagnostics."""
        _check_sensor(sensor)
        if self.env.episode is None:
            raise RuntimeError("SensorTools.read_native: call env.reset() first")
        with blas_single_thread:
            return self._render_native(sensor, full=True)

    def segment(self, text: str) -> np.ndarray:
        """(H, W) bool mask of the objects ``text`` describes (ValueError if it describes nothing)."""
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"segment: empty description {text!r}; describe the target, e.g. 'the red towel'")
        if self.env.episode is None:
            raise RuntimeError("SensorTools.segment: call env.reset() first")
        self.counts["segment"] += 1
        return np.asarray(self.segmenter(self.env.render_rgb(), text), dtype=bool)

    def segment_instances(self, text: str) -> np.ndarray:
        """(K, H, W) bool: one mask per described object (ValueError if it describes nothing), from a segmenter
        that returns instances (``instances(rgb, text)``, as :class:`SimSegmenter` and SAM3 do); from any other
        segmenter, the 8-connected regions of its mask (objects touching in the image then come as one)."""
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"segment: empty description {text!r}; describe the target, e.g. 'the red towel'")
        if self.env.episode is None:
            raise RuntimeError("SensorTools.segment_instances: call env.reset() first")
        if not hasattr(self.segmenter, "instances"):
            from scipy import ndimage

            mask = self.segment(text)
            lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
            return lab[None] == np.arange(1, n + 1)[:, None, None]
        self.counts["segment"] += 1
        return np.asarray(self.segmenter.instances(self.env.render_rgb(), text), dtype=bool)

    def colorize(self, sensor: str, heatmap: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8: the sensor's fixed colormap (inferno / plasma / viridis, fixed ranges)."""
        return colormap_mod.colorize(_check_sensor(sensor), heatmap)

    def grounded_image(self, sensor: str, text: str) -> np.ndarray:
        """(H, W, 3) uint8: m = M * colorize(read(sensor)) + (1 - M) * rgb with M = segment(text)."""
        return self.grounding(sensor, text)[0]

    def grounding(self, sensor: str, text: str) -> tuple[np.ndarray, np.ndarray]:
        """The grounded image (:meth:`grounded_image`) and the mask M it was composed with, from one
        segmentation."""
        _check_sensor(sensor)
        if not isinstance(text, str) or not text.strip():
            raise ValueError(f"grounded_image: empty description {text!r}")
        mask = self.segment(text)
        heat = self.read(sensor)
        return compose_grounded(self.env.render_rgb(), mask, self.colorize(sensor, heat)), mask

    # -- internals --------------------------------------------------------------------------------
    def _sync_step(self) -> None:
        env = self.env
        key = (id(env.episode), env.elapsed_steps)
        if key != self._cache_step:
            self._cache.clear()
            self._cache_step = key

    def _calibration(self, sensor: str):
        if sensor not in self._calib:
            self._calib[sensor] = calib_mod.load_calibration(sensor)
        return self._calib[sensor]

    def _source_pixels(self, sensor: str) -> np.ndarray:
        """Flat indices of the native pixels the RGB warp reads (calibration.warp_source_pixels)."""
        if sensor not in self._pixels:
            self._pixels[sensor] = calib_mod.warp_source_pixels(self._calibration(sensor),
                                                                tuple(self.env.cfg.image_size))
        return self._pixels[sensor]

    def _render_native(self, sensor: str, full: bool) -> np.ndarray:
        """The native heatmap; ``full=False`` computes the beamformed maps only at the pixels the RGB warp
        reads (the same values there; the rest hold the -120 dB floor). The thermal frame is always whole."""
        render: dict[str, Callable[[bool], np.ndarray]] = {
            "thermal": lambda _full: self._render_thermal(), "acoustic": self._render_acoustic,
            "mmwave": self._render_radar}
        return render[sensor](full)

    def _render_acoustic(self, full: bool) -> np.ndarray:
        if self._mic is None:
            self._mic = MicrophoneArray(self._mic_config)
        pixels = None if full else self._source_pixels("acoustic")
        if self._mic_pose is None:
            self._mic_pose = mic_pose()  # fixed on the rig
        return self._mic.read(acoustic_sources(self.env), self._mic_pose, self._time_s, self._rngs["acoustic"],
                              pixels=pixels)

    def _radar_parts(self) -> tuple[MmWaveRadar, RadarSceneModel]:
        if self._radar is None:
            self._radar = MmWaveRadar(self._radar_config or scene_radar_config())
            self._radar_scene = RadarSceneModel(self.env, self._radar.config)
            self._radar_scene.reset()
            pose = self._radar_scene.pose
            # Native reads: the radar's own beam grid, volume-gated (diagnostics, read_native). The RGB-grid
            # read back-projects through the calibrated pose (what a deployment knows), not the true one.
            self._radar_imagers = {True: GatedRadarImager(self._radar, pose)}
            model = self.env.model
            data = mujoco.MjData(model)
            mujoco.mj_kinematics(model, data)
            cam = model.camera("head_rgb").id
            h, w = (int(x) for x in self.env.cfg.image_size)
            fovy = float(model.cam_fovy[cam])
            fovx = float(np.degrees(2 * np.arctan(np.tan(np.radians(fovy) / 2) * w / h)))
            self._radar_rgb_imager = BackProjectionImager(
                self._radar, self._calibration("mmwave").sensor_pose(), calib_mod._camera_pose(data, cam),
                SensorGrid(w, h, fovx, fovy))
        return self._radar, self._radar_scene

    def _render_radar_rgb(self) -> np.ndarray:
        frame = self._radar_frame()  # builds the radar parts on first use
        return self._radar_rgb_imager.heatmap_db(frame)

    def _render_radar(self, full: bool) -> np.ndarray:
        if not full:
            return self._render_radar_rgb()
        return self._radar_imagers[True].heatmap_db(self._radar_frame())

    def _radar_frame(self) -> np.ndarray:
        """(B, 16) this read's background-subtracted range profiles (clean scene + noise - empty capture)."""
        radar, scene = self._radar_parts()
        rng = self._rngs["mmwave"]
        if self._radar_bg is None:
            # The empty-table capture (spec: "subtract an empty-scene capture"), a 16-frame mean. Its clean
            # part is the table's echo, which RadarSceneModel.residual_profile already leaves out (it sums
            # scene - empty table exactly), so what remains of it here is its noise (1/16 the power).
            self._radar_bg = radar.capture_background(Scatterers.concat(), scene.pose, rng)
        noise = radar.noise_profile(rng)  # this frame's thermal noise
        return scene.residual_profile(radar) + noise - self._radar_bg

    def _thermal_camera(self) -> thermal_mod.ThermalCamera:
        if self._thermal_cam is None:
            self._thermal_cam = thermal_mod.ThermalCamera(self.env.model, self._thermal_config)
        return self._thermal_cam

    def _render_thermal(self) -> np.ndarray:
        env = self.env
        cam = self._thermal_camera()
        if self._thermal_offset is None:
            self._thermal_offset = cam.reset(self._rngs["thermal"])
        cam.global_offset = self._thermal_offset
        hidden = env.episode.hidden
        temps = thermal_mod.geom_temperatures(env.scene, hidden, self._thermal_config.hand_temp_c)
        return cam.render(env.data, temps, self._emissivity, hidden.room_temp_c, self._rngs["thermal"])
