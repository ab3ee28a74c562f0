"""Does an independent ray tracer see the box scenes as the radar model does? The radar scene model against
Sionna RT, on the env's own box scenes.

    python -m benchmarks.studies.radar_reference [--scenes 20] [--items can shovel tape] [--samples 300000]

Needs the optional ``[reference]`` extra (``pip install -e ".[reference]"``: Sionna RT 2.2, CPU through
Dr.Jit's LLVM backend) and Debian's ``libllvm19`` with ``DRJIT_LIBLLVM_PATH`` pointing at its
``libLLVM-19.so`` (the LLVM 14/15 on the image crash its JIT); set here when that file exists.

Per scene (RadarThenPick with the hidden item, seeds 0..N-1) the same geoms the radar model sees (placed
objects, basket, hand, the table patch) are exported as triangle meshes with their 60 GHz materials:
relative permittivity and conductivity from ``materials.py``, Lambertian scattering coefficient
S = sqrt(1 - exp(-(4 pi h / lambda)^2)) from the RMS height (Sionna takes one S per material; normal
incidence), slab walls (box walls, cloth, plastic sheets) as single mid-plane sheets with the stack's
thickness and its thickness-weighted permittivity (Sionna's slab has one layer), metal-backed stacks as
metal and layers over a half-space as the half-space (water behind the bottle's glass). Four transmitters
and four receivers stand at the radar's physical antenna positions (so the 16 TX-RX pairs are the 16
virtual channels), isotropic, polarised along the array's up axis; the path solver traces specular
reflection, diffuse reflection, refraction (transmission through the walls) and diffraction, line of
sight off (the radar does not see its own TX -> RX leakage). Each path becomes an echo with its delay
and complex gain (scaled by the radar equation to the model's sqrt(REF_RCS) units) through the radar's
own FMCW chain (beat signal, Hann range DFT, gated bins), the empty table's paths are subtracted, and
the map goes through the env's back-projection onto the RGB grid (``scene_sensors.BackProjectionImager``,
the calibrated radar pose); the fast model's clean residual profile goes through the same steps. Both are measured the way ``benchmarks.studies.scene_sensors`` does: the mean dB in each box's
mask, and the occupied box minus the best empty one.

Printed: per item, the median and 10th percentile of the contrast and the right-box count from each, the
per-box echo difference (median |fast - reference|, their correlation) and how often both pick the same
box. The two are different models of the same physics (physical optics with image paths against
geometric optics with UTD diffraction), so agreement is expected in the large (which boxes are loud,
roughly how loud), not per dB.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")
_LLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"
if os.path.exists(_LLVM):
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", _LLVM)

import argparse  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from muse_envs.scene.builder import TABLE_HALF  # noqa: E402
from muse_envs.sensors.evaluation import candidate_means  # noqa: E402
from muse_envs.sensors.materials import MATERIALS  # noqa: E402
from muse_envs.sensors.radar import C_M_S, REF_RCS_M2  # noqa: E402
from muse_envs.sensors.scattering import EPS0, RadarSurface  # noqa: E402
from muse_envs.tasks.families import HIDDEN_ITEMS  # noqa: E402

G = mujoco.mjtGeom
N_SEG = 32  # triangles around a cylinder / sphere (11 deg): facets 6.5 mm wide on the can


# ------------------------------------------------------------------------------------------ meshes
def _box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return c, np.array([t for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))])


def _revolution_mesh(profile: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed surface of revolution about z from (r, z) profile points (first and last on the axis)."""
    phi = 2 * np.pi * np.arange(N_SEG) / N_SEG
    verts, rings = [], []
    for r, z in profile:
        if r == 0:
            rings.append([len(verts)])
            verts.append([0.0, 0.0, z])
        else:
            rings.append(list(range(len(verts), len(verts) + N_SEG)))
            verts += [[r * np.cos(p), r * np.sin(p), z] for p in phi]
    faces = []
    for lo, hi in zip(rings[:-1], rings[1:]):
        for j in range(N_SEG):
            k = (j + 1) % N_SEG
            if len(lo) == 1:
                faces.append((lo[0], hi[j], hi[k]))
            elif len(hi) == 1:
                faces.append((lo[j], lo[k], hi[0]))
            else:
                faces += [(lo[j], lo[k], hi[k]), (lo[j], hi[k], hi[j])]
    return np.array(verts), np.array(faces)


def geom_mesh(geom_type: int, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a MuJoCo primitive in its frame (outward winding not needed by Sionna)."""
    if geom_type == G.mjGEOM_BOX:
        return _box_mesh(size[:3])
    if geom_type == G.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        return _revolution_mesh(np.array([[0, -h], [r, -h], [r, h], [0, h]]))
    if geom_type in (G.mjGEOM_SPHERE, G.mjGEOM_CAPSULE):
        r = size[0]
        h = size[1] if geom_type == G.mjGEOM_CAPSULE else 0.0
        th = np.linspace(0, np.pi / 2, 5)
        top = [[r * np.sin(t), h + r * np.cos(t)] for t in th]
        bottom = [[r * np.sin(t), -h - r * np.cos(t)] for t in th[::-1]]
        prof = np.array(bottom + top[::-1])
        return _revolution_mesh(prof)
    raise ValueError(f"geom_mesh: unsupported geom type {geom_type}")


def _slab_sheet(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A thin box as its mid-plane rectangle (Sionna's slab surfaces are sheets with a thickness)."""
    axis = int(np.argmin(half))
    a, b = [i for i in range(3) if i != axis]
    v = np.zeros((4, 3))
    for k, (sa, sb) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1))):
        v[k, a], v[k, b] = sa * half[a], sb * half[b]
    return v, np.array([(0, 1, 2), (0, 2, 3)])


def _write_ply(path: Path, verts: np.ndarray, faces: np.ndarray) -> None:
    with open(path, "w") as f:
        f.write(f"ply\nformat ascii 1.0\nelement vertex {len(verts)}\nproperty float x\nproperty float y\n"
                f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
        f.writelines(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts)
        f.writelines(f"3 {a} {b} {c}\n" for a, b, c in faces)


# ------------------------------------------------------------------------------------------ materials
def sionna_material_params(surface: RadarSurface, f_hz: float, lam: float) -> dict[str, float]:
    """Sionna RadioMaterial parameters for a layer stack (see the module docstring)."""
    s = float(np.sqrt(1 - np.exp(-(4 * np.pi * surface.rms_height_m / lam) ** 2)))
    if isinstance(surface.backing, str) and surface.backing == "pec":
        eps, thick = complex(1.0, -1e9), 0.01
    elif isinstance(surface.backing, str):  # a slab: thickness-weighted permittivity of its layers
        thick = sum(layer.thickness_m for layer in surface.layers)
        eps = sum(layer.eps * layer.thickness_m for layer in surface.layers) / thick
    else:
        eps, thick = complex(surface.backing), 0.05
    sigma = min(-eps.imag * 2 * np.pi * f_hz * EPS0, 1e7)
    return dict(relative_permittivity=max(float(eps.real), 1.0), conductivity=float(sigma), thickness=float(thick),
                scattering_coefficient=s)


# ------------------------------------------------------------------------------------------ one scene
class ReferenceTracer:
    """Sionna RT traces of one env's scenes, turned into the radar's range profiles."""

    def __init__(self, samples: int, max_depth: int, seed: int = 1) -> None:
        import mitsuba as mi
        mi.set_variant("llvm_ad_mono_polarized")
        import sionna.rt as rt
        self.mi, self.rt = mi, rt
        self.samples, self.max_depth, self.seed = samples, max_depth, seed
        self.tmp = Path(tempfile.mkdtemp(prefix="radar_reference_"))

    def _scene(self, parts: list[tuple], tx: np.ndarray, rx: np.ndarray, target: np.ndarray, f_hz: float):
        """``parts``: (material name, verts, faces), the name a ``materials.MATERIALS`` key, or (surface
        name, RadarSurface, verts, faces) for a scene's own surfaces (each box's board)."""
        rt, mi = self.rt, self.mi
        scene = rt.load_scene(None, merge_shapes=False)
        scene.frequency = f_hz
        lam = C_M_S / f_hz
        objs, mats = [], {}
        for i, part in enumerate(parts):
            mat, surface, verts, faces = part if len(part) == 4 else (part[0], MATERIALS[part[0]].radar, *part[1:])
            if mat not in mats:
                key = "".join(ch if ch.isalnum() else "_" for ch in mat)
                mats[mat] = rt.RadioMaterial(name=f"m_{key}", **sionna_material_params(surface, f_hz, lam))
            path = self.tmp / f"g{i}.ply"
            _write_ply(path, verts, faces)
            objs.append(rt.SceneObject(fname=str(path), name=f"g{i}", radio_material=mats[mat]))
        scene.edit(add=objs)
        scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
        scene.rx_array = scene.tx_array
        look = mi.Point3f(*[float(x) for x in target])
        for k, p in enumerate(tx):
            scene.add(rt.Transmitter(name=f"tx{k}", position=mi.Point3f(*[float(x) for x in p]), look_at=look))
        for k, p in enumerate(rx):
            scene.add(rt.Receiver(name=f"rx{k}", position=mi.Point3f(*[float(x) for x in p]), look_at=look))
        return scene

    def paths(self, parts, tx, rx, target, f_hz) -> tuple[np.ndarray, np.ndarray]:
        """(a (4 rx, 4 tx, P) complex, tau (4 rx, 4 tx, P) s) of the scene's paths."""
        scene = self._scene(parts, tx, rx, target, f_hz)
        solver = self.rt.PathSolver()
        p = solver(scene, max_depth=self.max_depth, samples_per_src=self.samples, synthetic_array=False, los=False,
                   specular_reflection=True, diffuse_reflection=True, refraction=True, diffraction=True,
                   edge_diffraction=True, seed=self.seed)
        a, tau = p.cir(out_type="numpy", normalize_delays=False)
        a = np.asarray(a)[:, 0, :, 0, :, 0]  # (rx, tx, paths)
        tau = np.asarray(tau)
        tau = tau[:, 0, :, 0, :] if tau.ndim == 5 else tau
        return a, tau


def profile_from_paths(radar, a: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(B, 16) range profile of path echoes (complex gains a, delays tau, (rx, tx, P)) through the radar's
    FMCW chain, in the model's units: sqrt(sigma / REF_RCS) ref^2 / (d_tx d_rx) per echo (radar equation
    |a| = sqrt(sigma) lambda / ((4 pi)^1.5 d_tx d_rx) for isotropic antennas)."""
    c = radar.config
    scale = (4 * np.pi) ** 1.5 * c.ref_range_m ** 2 / (c.wavelength_m * np.sqrt(REF_RCS_M2))
    n = np.arange(c.n_samples)
    t = n / c.sample_rate_hz
    w = np.hanning(c.n_samples + 1)[:-1]
    dft = np.exp(2j * np.pi * np.outer(radar.range_bins, n) / c.n_samples) * w / w.sum()
    out = np.zeros((len(radar.range_bins), 16), dtype=complex)
    for i in range(4):  # tx
        for j in range(4):  # rx
            ok = np.abs(a[j, i]) > 0
            aa, tt = a[j, i][ok] * scale, tau[j, i][ok]
            ph = (c.start_hz - c.centre_hz + c.slope_hz_s * t[None]) * tt[:, None] - c.slope_hz_s * tt[:, None] ** 2 / 2
            out[:, 4 * i + j] = dft @ (aa[:, None] * np.exp(-2j * np.pi * ph)).sum(axis=0)
    return out.astype(np.complex64)


def scene_parts(env, rm, with_objects: bool = True) -> list[tuple]:
    """(surface name, RadarSurface, world vertices, triangles) of what the radar model sees: its selected
    geoms with the scene's surfaces (each box of its own drawn board; slabs as mid-plane sheets) and the table
    patch. The boxes' flaps, glue joints, fold radii, warps and leans are not exported: flat slabs."""
    m, d = env.model, env.data
    parts = []
    tg = m.geom("table")
    hx, hy = TABLE_HALF
    tv = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]]) + tg.pos
    parts.append(("table", MATERIALS["table"].radar, tv, np.array([(0, 1, 2), (0, 2, 3)])))
    if not with_objects:
        return parts
    for g in rm._geoms:
        g = int(g)
        name = rm.scattering.names[rm._mat[g]]
        surface = rm.scattering.surfaces[rm._mat[g]]
        size = m.geom_size[g]
        if not surface.opaque and int(m.geom_type[g]) == G.mjGEOM_BOX:
            verts, faces = _slab_sheet(size[:3])
        else:
            verts, faces = geom_mesh(int(m.geom_type[g]), size)
        world = verts @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        parts.append((name, surface, world, faces))
    return parts


def rgb_map(env, profile: np.ndarray) -> np.ndarray:
    """The env's mmWave map (RGB grid) from a clean (B, 16) residual profile: its back-projection through
    the calibrated radar pose (``scene_sensors.BackProjectionImager``)."""
    tools = env.tools
    tools._radar_parts()
    return tools._radar_rgb_imager.heatmap_db(profile)


def compare_item(item: str, n_scenes: int, tracer: ReferenceTracer, progress: bool = True) -> dict[str, np.ndarray]:
    """Per scene: fast and reference box means (dB) and contrasts, for ``item`` hidden in RadarThenPick."""
    env = gym.make("MuseEnvs/RadarThenPick-v0", subtask=item)
    u = env.unwrapped
    fast_c, ref_c, fast_box, ref_box, same = [], [], [], [], []
    empty_paths = None
    for s in tqdm(range(n_scenes), desc=f"reference {item}", disable=not progress):
        u.reset(seed=s)
        radar, rm = u.tools._radar_parts()
        pose = rm.pose
        tx, rx = pose.to_world(radar.tx_positions), pose.to_world(radar.rx_positions)
        target = pose.origin + 0.6 * pose.rotation[:, 2]
        f = radar.config.centre_hz
        if empty_paths is None:  # the empty table: the radar and the table are the same in every scene
            empty_paths = profile_from_paths(radar, *tracer.paths(scene_parts(u, rm, False), tx, rx, target, f))
        ref_prof = profile_from_paths(radar, *tracer.paths(scene_parts(u, rm), tx, rx, target, f)) - empty_paths
        fm, target_box = candidate_means(u, "mmwave", rgb_map(u, rm.residual_profile(radar)))
        rmn, _ = candidate_means(u, "mmwave", rgb_map(u, ref_prof))
        boxes = list(fm)
        fv, rv = np.array([fm[b] for b in boxes]), np.array([rmn[b] for b in boxes])
        t = boxes.index(target_box)
        fast_c.append(fv[t] - np.delete(fv, t).max())
        ref_c.append(rv[t] - np.delete(rv, t).max())
        fast_box += list(fv)
        ref_box += list(rv)
        same.append(np.argmax(fv) == np.argmax(rv))
    env.close()
    return {k: np.array(v) for k, v in (("fast_contrast", fast_c), ("ref_contrast", ref_c), ("fast_box", fast_box),
                                         ("ref_box", ref_box), ("same_loudest", same))}


def _stats(c: np.ndarray) -> str:
    return f"median {np.median(c):5.1f} dB, p10 {np.percentile(c, 10):5.1f} dB, right box {(c > 0).sum()}/{len(c)}"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes", type=int, default=20, help="scenes (seeds 0..N-1) per hidden item")
    p.add_argument("--items", nargs="*", default=list(HIDDEN_ITEMS))
    p.add_argument("--samples", type=int, default=300_000, help="rays per source")
    p.add_argument("--max-depth", type=int, default=4, help="interactions per path (a refraction counts)")
    a = p.parse_args(argv)
    tracer = ReferenceTracer(a.samples, a.max_depth)
    for item in a.items:
        r = compare_item(item, a.scenes, tracer)
        diff = r["fast_box"] - r["ref_box"]
        corr = np.corrcoef(r["fast_box"], r["ref_box"])[0, 1]
        print(f"{item:6s} fast model: {_stats(r['fast_contrast'])}")
        print(f"{item:6s} Sionna RT : {_stats(r['ref_contrast'])}")
        print(f"{item:6s} per-box echo: median |fast - reference| {np.median(np.abs(diff)):.1f} dB, mean "
              f"fast - reference {diff.mean():+.1f} dB, correlation {corr:.2f}; same loudest box "
              f"{int(r['same_loudest'].sum())}/{len(r['same_loudest'])}; contrast correlation "
              f"{np.corrcoef(r['fast_contrast'], r['ref_contrast'])[0, 1]:.2f}", flush=True)


if __name__ == "__main__":
    main()
