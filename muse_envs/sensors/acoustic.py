"""Physics core of the 6+1 microphone array (Sipeed 6+1): per-element complex pressure and its heatmap.

Facts from ``shared/specs/sensors.md`` ("Microphone array", "What the physics implies"). The received
field is the exact spherical wave of every source at every microphone's 3-D position (spec: exact
path lengths at table range, no plane-wave shortcut; the beamformer's plane-wave steering then sees the
true, slightly curved wavefront), attenuated by the fabric lying over the source, scaled by how long the ringtone sounded in the
integration window, plus the microphones' self-noise. The heatmap is the paper's delay-and-sum over the
analysed STFT bins (``beamforming.delay_and_sum_power``), in dB SPL.

Phase convention: a path of length r gives exp(-j k r) (see ``beamforming``), which makes a source to the
right peak in the right half of the map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from muse_envs.sensors.beamforming import (DB_FLOOR_POWER, PixelBeamformer, SensorGrid, SensorPose,
                                           delay_and_sum_power, power_to_db)

P_REF_PA = 20e-6  # reference sound pressure for dB SPL (rms), Pa
MIC_SNR_REF_DB_SPL = 94.0  # microphone SNR is quoted for a 94 dB SPL (1 Pa) 1 kHz tone


def _default_band_hz() -> tuple[float, ...]:
    # 16 analysed bins at 1.0, 1.2, ..., 4.0 kHz (every 5th 40 Hz STFT bin). The spec's numpy model uses
    # 16 bins in 1-4 kHz; 200 Hz spacing puts one bin on every partial of the default ringtone.
    return tuple(1000.0 + 200.0 * i for i in range(16))


@dataclass
class MicArrayConfig:
    """Geometry, noise and processing of the microphone array (defaults from shared/specs/sensors.md)."""

    ring_radius_m: float = 0.04  # spec DEFAULT 40 mm (community code uses 4 cm)
    n_ring: int = 6  # six ring microphones 60 deg apart, the first on the array's +right axis
    centre_mic: bool = True  # "+1": one microphone at the centre
    speed_of_sound_m_s: float = 343.0  # spec: 343 m/s at 20 C
    sample_rate_hz: float = 16000.0  # spec DEFAULT 16 kHz
    n_fft: int = 400  # 25 ms Hann frames at 16 kHz -> 40 Hz STFT bins
    band_hz: tuple[float, ...] = field(default_factory=_default_band_hz)  # analysed bin centres, Hz
    # Band weights w_f ~ f^p (normalised to mean 1). The spec: the main lobe is 100-115 deg wide at 2 kHz
    # but 45-50 deg at 4 kHz, so the low bins mostly blur the map; weighting the power sum toward the
    # ringtone's upper harmonics (p = 2 makes 4 kHz count 16x as much as 1 kHz) narrows the blob and raises
    # the covered-candidate contrast (spec: ~0.7 dB over 1-4 kHz vs ~1.1 dB over 2.5-4 kHz at 18 cm).
    band_weight_exponent: float = 2.0
    mic_snr_db_a: float = 57.0  # spec: mic SNR 57 dB(A) -> self-noise 94 - 57 = 37 dB(A) SPL equivalent
    # The datasheet SNR integrates A-weighted noise over 20 Hz-20 kHz; we spread it flat over that band
    # (A-weighting is within about +-1.3 dB of flat over 1-4 kHz, where we use it).
    noise_band_hz: float = 20000.0
    # Integration window: the heatmap at time t averages the STFT frames of [t - window_s, t]. Each bin's
    # estimate is the phase-referenced mean of window_s * fs / n_fft independent frames (40 at the
    # defaults), so the self-noise power on it falls by that factor.
    window_s: float = 1.0
    # Heatmap grid: 64 x 64 pinhole over 60 x 60 deg, a little wider than the RGB camera's 42.5 deg square
    # view so the homography never samples outside it; ~1 deg pixels against a >= 45 deg main lobe.
    grid: SensorGrid = field(default_factory=lambda: SensorGrid(64, 64, 60.0, 60.0))

    def __post_init__(self) -> None:
        self.band_hz = tuple(float(f) for f in self.band_hz)
        positive = ("ring_radius_m", "speed_of_sound_m_s", "sample_rate_hz", "window_s", "noise_band_hz")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"MicArrayConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.n_ring < 2:
            raise ValueError(f"MicArrayConfig.n_ring must be >= 2 for a ring, got {self.n_ring!r}")
        if self.n_fft < 16:
            raise ValueError(f"MicArrayConfig.n_fft must be >= 16, got {self.n_fft!r}")
        nyquist = self.sample_rate_hz / 2
        bad = [f for f in self.band_hz if not 0 < f < nyquist]
        if not self.band_hz or bad:
            raise ValueError(f"MicArrayConfig.band_hz must be a non-empty list of frequencies in (0, {nyquist:g}) "
                             f"Hz, got bad values {bad or self.band_hz}")
        if not isinstance(self.grid, SensorGrid):
            raise TypeError(f"MicArrayConfig.grid must be a SensorGrid, got {type(self.grid).__name__}")

    @property
    def bin_width_hz(self) -> float:
        return self.sample_rate_hz / self.n_fft

    @property
    def n_frames(self) -> float:
        """Independent STFT frames averaged in one integration window."""
        return max(1.0, self.window_s * self.sample_rate_hz / self.n_fft)

    @property
    def self_noise_bin_pa2(self) -> float:
        """Self-noise power (Pa^2) of one element in one bin of the window-averaged estimate."""
        noise_total = P_REF_PA ** 2 * 10 ** ((MIC_SNR_REF_DB_SPL - self.mic_snr_db_a) / 10)
        enbw_hz = 1.5 * self.bin_width_hz  # equivalent noise bandwidth of a Hann-windowed bin
        return noise_total / self.noise_band_hz * enbw_hz / self.n_frames


@dataclass
class Ringtone:
    """A pulsed harmonic ringtone.

    Partials ``harmonics`` x ``fundamental_hz`` at equal level (DEFAULT: 200 Hz fundamental, partials 5-20
    = 1.0-4.0 kHz; a phone's micro-speaker barely reproduces anything under ~1 kHz, so the fundamental
    and low partials are absent, and the spec puts a ringtone's energy in 1-4 kHz). ``level_db_spl_1m`` is
    the total level of all partials 1 m from the phone (DEFAULT 80 dB SPL, inside the 75-85 dB of a
    phone ringing at full volume). It rings for ``on_s`` at the start of every ``period_s`` from
    ``start_s`` (DEFAULT 2 s on every 4 s; spec "pulsed every 3-5 s"; the call arrives as the episode
    starts, so it is ringing at t = 0).
    """

    fundamental_hz: float = 200.0
    harmonics: tuple[int, ...] = tuple(range(5, 21))
    level_db_spl_1m: float = 80.0
    on_s: float = 2.0
    period_s: float = 4.0
    start_s: float = 0.0

    def __post_init__(self) -> None:
        self.harmonics = tuple(int(h) for h in self.harmonics)
        if not self.fundamental_hz > 0:
            raise ValueError(f"Ringtone.fundamental_hz must be > 0, got {self.fundamental_hz!r}")
        if not self.harmonics or min(self.harmonics) < 1:
            raise ValueError(f"Ringtone.harmonics must be positive integers, got {self.harmonics!r}")
        if not 0 < self.on_s <= self.period_s:
            raise ValueError(f"Ringtone needs 0 < on_s <= period_s, got on_s={self.on_s!r}, "
                             f"period_s={self.period_s!r}")

    @property
    def partials_hz(self) -> np.ndarray:
        return self.fundamental_hz * np.asarray(self.harmonics, dtype=np.float64)

    def bin_pressure_1m(self, bin_hz: np.ndarray, bin_width_hz: float) -> np.ndarray:
        """(F,) rms pressure (Pa) at 1 m in each analysed bin: the partials within half a bin of its centre."""
        p_partial2 = (P_REF_PA * 10 ** (self.level_db_spl_1m / 20)) ** 2 / len(self.harmonics)
        near = np.abs(np.asarray(bin_hz)[:, None] - self.partials_hz[None, :]) <= bin_width_hz / 2
        return np.sqrt(near.sum(axis=1) * p_partial2)

    def _rung_until(self, t: np.ndarray) -> np.ndarray:
        """Total ringing time (s) in [start_s, t]."""
        rel = np.maximum(np.asarray(t, dtype=np.float64) - self.start_s, 0.0)
        cycles = np.floor(rel / self.period_s)
        return cycles * self.on_s + np.minimum(rel - cycles * self.period_s, self.on_s)

    def is_ringing(self, t: float) -> bool:
        rel = t - self.start_s
        return bool(rel >= 0 and rel % self.period_s < self.on_s)

    def on_fraction(self, t: float, window_s: float) -> float:
        """Fraction of the integration window during which it rings.

        The window is [t - window_s, t] clipped to [0, t] (the episode starts at 0: before that there are
        no frames). At t = 0 the window is empty and the answer is whether it rings at that instant.
        """
        t0 = max(0.0, t - window_s)
        if t - t0 <= 1e-12:
            return float(self.is_ringing(t))
        return float((self._rung_until(t) - self._rung_until(t0)) / (t - t0))


@dataclass
class AcousticSource:
    """A ringing phone at ``position`` (3,) world metres under ``covering_layers`` fabric layers."""

    position: np.ndarray
    ringtone: Ringtone = field(default_factory=Ringtone)
    covering_layers: int = 0

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=np.float64).reshape(-1)
        if self.position.shape != (3,):
            raise ValueError(f"AcousticSource.position must have shape (3,), got {self.position.shape}")
        if self.covering_layers < 0:
            raise ValueError(f"AcousticSource.covering_layers must be >= 0, got {self.covering_layers!r}")


# Spec DEFAULT insertion loss of one fabric layer: 2 / 4 / 8 dB at 1 / 2 / 4 kHz.
_IL_FREQ_HZ = np.array([1000.0, 2000.0, 4000.0])
_IL_DB_PER_LAYER = np.array([2.0, 4.0, 8.0])


def insertion_loss_db(freq_hz: float | np.ndarray, layers: int | float) -> np.ndarray:
    """Insertion loss (dB) of ``layers`` fabric layers: spec DEFAULT 2/4/8 dB at 1/2/4 kHz per layer,
    interpolated linearly in log frequency (held at the end values outside 1-4 kHz), linear in layers."""
    f = np.asarray(freq_hz, dtype=np.float64)
    return layers * np.interp(np.log(f), np.log(_IL_FREQ_HZ), _IL_DB_PER_LAYER)


class MicrophoneArray:
    """The 6+1 array: ``measure`` gives (F, K) complex pressures, ``heatmap_db`` their beamformed map."""

    def __init__(self, config: MicArrayConfig | None = None) -> None:
        self.config = config or MicArrayConfig()
        c = self.config
        ang = 2 * np.pi * np.arange(c.n_ring) / c.n_ring
        ring = c.ring_radius_m * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        centre = np.zeros((1, 2)) if c.centre_mic else np.zeros((0, 2))
        self.element_xy = np.concatenate([ring, centre])  # (K, 2) m in (right, up)
        self.band_hz = np.asarray(c.band_hz)  # (F,) Hz
        self.wavelengths = c.speed_of_sound_m_s / self.band_hz  # (F,) m
        self.wavenumbers = 2 * np.pi / self.wavelengths  # (F,) rad/m
        w = self.band_hz ** c.band_weight_exponent
        self.band_weights = w / w.mean()  # (F,), mean 1: a flat spectrum reads its band SPL
        self._band_weights32 = self.band_weights.astype(np.float32)
        self._beamformers: dict[tuple, PixelBeamformer] = {}  # per (grid, pixel subset), see heatmap_db
        self._elements: tuple[SensorPose, np.ndarray] | None = None  # the last pose and its mic positions
        self._pressure_cache: dict[tuple, np.ndarray] = {}  # see _covered_pressure

    def _covered_pressure(self, ringtone: Ringtone, layers: int) -> np.ndarray:
        """(F,) Pa at 1 m per bin of ``ringtone`` under ``layers`` fabric layers (bin pressure x insertion
        loss; depends on nothing that changes during an episode, so kept per ringtone and layer count)."""
        key = (ringtone.fundamental_hz, ringtone.harmonics, ringtone.level_db_spl_1m, layers)
        hit = self._pressure_cache.get(key)
        if hit is None:
            hit = (ringtone.bin_pressure_1m(self.band_hz, self.config.bin_width_hz)
                   * 10 ** (-insertion_loss_db(self.band_hz, layers) / 20))
            if len(self._pressure_cache) > 256:
                self._pressure_cache.clear()
            self._pressure_cache[key] = hit
        return hit

    def element_positions(self, pose: SensorPose) -> np.ndarray:
        """(K, 3) world positions of the microphones (the array plane is the sensor's right-up plane)."""
        return pose.to_world(np.column_stack([self.element_xy, np.zeros(len(self.element_xy))]))

    def measure(self, sources: list[AcousticSource], pose: SensorPose, t: float,
                rng: np.random.Generator) -> np.ndarray:
        """(F, K) complex64 rms pressure (Pa) per analysed bin and element over the window ending at t.

        Each source adds p_1m / r * exp(-j k r) with r the exact source-to-element distance, times the
        covering's insertion loss and sqrt(on-fraction) (power scales with ringing time), and a random
        phase per bin (independent sources, arbitrary start phase). Self-noise: circular complex Gaussian
        of power ``config.self_noise_bin_pa2`` per element and bin.
        """
        c = self.config
        if self._elements is None or self._elements[0] is not pose:  # a pose is immutable: keep its mics
            self._elements = (pose, self.element_positions(pose))
        elements = self._elements[1]  # (K, 3) m
        z = np.zeros((len(self.band_hz), len(elements)), dtype=np.complex128)
        for src in sources:
            r = np.linalg.norm(elements - src.position, axis=1)  # (K,) m
            gain = (self._covered_pressure(src.ringtone, src.covering_layers)
                    * np.sqrt(src.ringtone.on_fraction(t, c.window_s)))  # (F,) Pa at 1 m
            phase0 = np.exp(2j * np.pi * rng.random(len(self.band_hz)))  # (F,)
            z += (gain * phase0)[:, None] * np.exp(-1j * np.outer(self.wavenumbers, r)) / r
        sigma = np.sqrt(c.self_noise_bin_pa2 / 2)
        z += sigma * (rng.standard_normal(z.shape) + 1j * rng.standard_normal(z.shape))
        return z.astype(np.complex64)

    def heatmap_db(self, z: np.ndarray, grid: SensorGrid | None = None,
                   pixels: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 dB SPL: band-weighted delay-and-sum power of ``z`` (F, K) over the grid.

        ``pixels`` (flat indices): compute only those pixels (the ones an RGB warp reads,
        ``calibration.warp_source_pixels``); the rest hold the -120 dB floor.
        """
        grid = grid or self.config.grid
        if pixels is None:
            p = delay_and_sum_power(z, self.element_xy, self.wavelengths, grid, self.band_weights)
            return power_to_db(p / P_REF_PA ** 2)
        key = (grid, np.asarray(pixels).tobytes())
        bf = self._beamformers.get(key)
        if bf is None:
            bf = self._beamformers[key] = PixelBeamformer(self.element_xy, self.wavelengths, grid, pixels)
        p = bf.weighted_powers(z, self._band_weights32)  # (P,) float32, the same weighted power sum
        return bf.to_grid(power_to_db(p / np.float32(P_REF_PA ** 2)), fill=10 * np.log10(DB_FLOOR_POWER))

    def read(self, sources: list[AcousticSource], pose: SensorPose, t: float,
             rng: np.random.Generator, pixels: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 dB SPL heatmap of the sources at time t (``pixels``: see ``heatmap_db``)."""
        return self.heatmap_db(self.measure(sources, pose, t, rng), pixels=pixels)
