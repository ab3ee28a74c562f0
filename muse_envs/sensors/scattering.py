"""60 GHz surface scattering from first principles: what each surface facet of a scene echoes.

The radar core (``radar.py``) sums point echoes with exact two-way paths; this module says what those
points are. Every geom surface is cut into small facets (``geometry.sample_geom_facets``: 2 cm on flat
faces, at most sqrt(r lambda / 2) round a cylinder, sqrt(r lambda / 4) on a doubly curved surface), each a
cell of its surface's coordinate net. A facet's echo has two parts:

- Coherent (physical optics). The PO surface integral of a flat facet of sides du x dv, for a wave coming
  from the radar along -a and scattered back along b (unit vectors from the facet towards the transmitter
  and the receiver), is exactly

      s = (2 sqrt(pi) / lambda) Gamma (n.a + n.b) / 2  du dv  sinc(q_u du / 2) sinc(q_v dv / 2),
      q = k (a + b),  sinc(x) = sin(x) / x,

  with its phase at the facet centre (the radar core adds the exact two-way path of that centre). In the
  far field the facets of a flat face sum to the face's own PO integral (4 pi A^2 / lambda^2 at normal
  incidence, the sinc^2 pattern off it); a flat face therefore returns energy only near its specular
  geometry, and what remains away from it is the PO edge terms. A facet is integrated to second order
  in its size where that matters (``_po_facet``): its surface's curvatures (``geometry.facet_curvatures``:
  the sag, a sphere's or a disc's cells being trapezoids, the normal's tilt across the cell) and each
  leg's spherical wavefront in the near field, in sub-cells when that phase exceeds QUAD_PHASE_MAX_RAD,
  so the cells of a curved surface join as the surface does (a sphere's pi a^2 within 0.5 dB from every
  direction; flat facets rippled by up to 4.5 dB). ``sqrt(sigma)`` is normalised by the
  reference can's broadside RCS ``REF_RCS_M2`` so a unit amplitude reads 0 dB (the map's reference).
  Roughness: the Kirchhoff / Beckmann coherent power fraction exp(-g), g = (k h (n.a + n.b))^2 (monostatic:
  (4 pi h cos(theta) / lambda)^2), for the material's RMS height h.
- Diffuse (the rest, 1 - exp(-g) of the reflected power): a Lambertian lobe, monostatic RCS per area
  4 |Gamma|^2 (1 - exp(-g)) cos^2(theta), with a fixed random phase per facet (so its power adds by area).

Gamma comes from the material's layer stack (``layered_response``: Fresnel half-space, thin slab with
its interference, or a slab over metal; metal is a perfect conductor Gamma = -1), TE and TM apart. The
radar's field is carried as a vector through every bounce of a path (``POLARISATION_CARRIED``): at each
face it is split into TE and TM on that face's own plane of incidence, from the field the previous bounce
sent, and the PO facet at the end of a path scatters it by its surface currents (``_facet_field``); the
receiving antenna takes the part along its own polarisation. For one monostatic facet this is the
familiar co-polarised Gamma_TE c^2 + Gamma_TM (1 - c^2); a metal dihedral turned 45 deg about the line of
sight returns it cross-polarised, and a dielectric corner loses the TM part near its faces' Brewster
angles (tests/sensors/test_scattering.py). Transmission through slab walls comes from the same stack
(``one_way_loss_db``), split TE / TM from the radar's own field at each wall (a 0.1-1 dB figure; the
reflections are what carry a corner's level).

Single-bounce image paths (``image_facets``): a facet next to a large flat face (the table top, a box's
floor, a box's inner walls for the items in it) also echoes via that face. By the image method the path
radar -> facet -> face -> radar equals the facet's bistatic PO integral from the radar towards the radar's
mirror image, times the face's Gamma, when the specular point on the face lies inside it; the reverse path
(radar -> face -> facet -> radar) has the same amplitude by reciprocity and the mirrored TX / RX roles. An
item standing on a box floor thus forms the corner (dihedral) it physically is. Each pair is counted once:
the large face only mirrors (geometric optics); the facet carries the PO integral (the usual GO-PO split).
A box's walls also mirror its own other faces (its vertical inner corners), each corner once: the face
that ranks later (floor first) carries the PO integral.

Triple-bounce paths (``double_image_facets``): radar -> face a -> face b -> facet -> radar through two
roughly perpendicular faces of one box (floor and a wall, or two walls) and back, and the reverse. A radar
looking down diagonally into a box faces its far inner corners (wall, wall, floor: a trihedral corner
reflector, whose axis is 35 deg above the floor and 45 deg between the walls), and an item in a corner
forms one with a wall and the floor. The facet is lit from the radar's double image (GO on both faces, PO
on the last: the shooting-and-bouncing-rays split), each leg's specular point checked inside its face; a
metal square trihedral reproduces its boresight RCS 12 pi a^4 / lambda^2 within 0.4 dB
(tests/sensors/test_boxes.py). Parallel faces (floor and lid, which return only at normal incidence) are
left out, and so are four and more bounces between lossy board faces (each -4 to -30 dB at these
incidences).

Warped faces (``_specular``): a mirror row may carry a cylindrical bow (``sensors.boxes``); the reflection
is then taken through the face's local plane at the specular point, and the bow's curvature spreads or
focuses the reflected wave by the geometrical-optics divergence factor (``_spreading``,
``MIRROR_DIVERGENCE``; checked against a bowed plate's PO integral and an exactly traced ray tube).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

C_M_S = 299_792_458.0
EPS0 = 8.8541878128e-12

# The reference can (355 ml: radius 33 mm, height 122 mm) broadside at 60 GHz, far field: the PO (and
# exact) high-frequency RCS of a metal cylinder, 2 pi a L^2 / lambda = 0.616 m^2. A point echo of this RCS
# reads 0 dB in the map (the spec's "metal can = 0 dB"); at table range the can is in its near field
# (2 L^2 / lambda = 6 m), so a real can there reads below 0 dB.
REF_CAN_RADIUS_M, REF_CAN_HEIGHT_M = 0.033, 0.122
REF_FREQ_HZ = 60e9
REF_RCS_M2 = 2 * np.pi * REF_CAN_RADIUS_M * REF_CAN_HEIGHT_M ** 2 / (C_M_S / REF_FREQ_HZ)

# Radar polarisation: linear, E along the array's "up" axis (the sensor frame's y column). DEFAULT: the
# Calterah antenna-in-package datasheet gives no polarisation; a patch array fed for vertical E is the
# usual choice. Only the TE / TM mix of each reflection depends on it, but at the diagonal view that mix
# matters: the vertical field is TM on the box floors and the items' sides it meets at 50-57 deg, near
# their Brewster angles, and a horizontal one (``benchmarks.studies.scene_sensors --polarisation horizontal``, a
# what-if, not chosen) finds the tape roll's box in 43 of 50 scenes against 21 (README "Sensors").
POLARISATION_SENSOR = np.array([0.0, 1.0, 0.0])

N_COS = 513  # reflection tables: cos(incidence) sampled at 512 steps, linear interpolation


# ------------------------------------------------------------------------------------------ permittivity
def itu_p2040_permittivity(a: float, b: float, c: float, d: float, f_hz: float) -> complex:
    """Complex relative permittivity eps' - j eps'' of an ITU-R P.2040-3 (Table 3) material at f_hz.

    eps' = a f^b, conductivity sigma = c f^d S/m (f in GHz), eps'' = sigma / (2 pi f eps0).
    """
    f_ghz = f_hz / 1e9
    sigma = c * f_ghz ** d
    return complex(a * f_ghz ** b, -sigma / (2 * np.pi * f_hz * EPS0))


def water_permittivity(f_hz: float, temp_c: float = 20.0) -> complex:
    """Liquid water, double-Debye model of Liebe, Hufford & Manabe (Int. J. Infrared Millim. Waves 12,
    659-675, 1991), valid to 1 THz: eps = eps0 - f [(eps0 - eps1) / (f + j f1) + (eps1 - eps2) / (f + j f2)]
    in the eps' - j eps'' convention (at 60 GHz, 20 C: about 11.3 - 18.9j)."""
    th = 300.0 / (273.15 + temp_c)
    e0 = 77.66 + 103.3 * (th - 1)
    e1 = 0.0671 * e0
    e2 = 3.52
    f1 = 20.20 - 146.4 * (th - 1) + 316.0 * (th - 1) ** 2
    f2 = 39.8 * f1
    f = f_hz / 1e9
    eps = e0 - f * ((e0 - e1) / (f + 1j * f1) + (e1 - e2) / (f + 1j * f2))
    return complex(eps.real, -abs(eps.imag))


def loss_tangent_permittivity(eps_real: float, tan_delta: float) -> complex:
    return complex(eps_real, -eps_real * tan_delta)


@dataclass(frozen=True)
class Layer:
    """One homogeneous layer: complex relative permittivity (eps' - j eps'') and thickness."""

    eps: complex
    thickness_m: float


@dataclass(frozen=True)
class RadarSurface:
    """What a surface is at 60 GHz: its layers from the air side in, what lies behind them, its roughness.

    ``backing``: "pec" (metal: a perfect conductor), "air" (a slab: transmits, e.g. a box wall or cloth),
    or a complex permittivity (a half-space: the layers' medium goes on, e.g. water behind glass).
    An opaque surface (anything but "air") hides what lies behind it.
    """

    layers: tuple[Layer, ...]
    backing: str | complex
    rms_height_m: float

    @property
    def opaque(self) -> bool:
        return not (isinstance(self.backing, str) and self.backing == "air")


def layered_response(surface: RadarSurface, cos_theta: np.ndarray, f_hz: float = REF_FREQ_HZ
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Gamma_TE, Gamma_TM, T_TE, T_TM) at incidence cos_theta (array) from air, by transmission-line
    (ABCD) matrices of the layers: transverse wave impedance Z = eta0 k0 / kz (TE) or eta0 kz / (k0 eps)
    (TM), Gamma = (Z_in - Z_0) / (Z_in + Z_0) for the tangential E field, so both polarisations share the
    normal-incidence value (1 - sqrt(eps)) / (1 + sqrt(eps)) and metal gives -1. T is the tangential-field
    transmission into the air behind a slab (backing "air"); 0 for opaque backings. exp(+j omega t)."""
    ct = np.clip(np.asarray(cos_theta, dtype=np.float64), 1e-6, 1.0)
    s2 = 1.0 - ct ** 2
    k0 = 2 * np.pi * f_hz / C_M_S
    out = []
    for pol in ("te", "tm"):
        def z_of(eps: complex) -> np.ndarray:
            kz = np.sqrt(np.asarray(eps, dtype=complex) - s2 + 0j)
            kz = np.where(kz.imag > 0, -kz, kz)  # decaying into the medium for eps' - j eps''
            return 1.0 / kz if pol == "te" else kz / eps
        z0 = 1.0 / ct if pol == "te" else ct + 0j  # air, in units of eta0
        a = np.ones_like(ct, dtype=complex)
        b = np.zeros_like(a)
        c = np.zeros_like(a)
        d = np.ones_like(a)
        for layer in surface.layers:
            kz = np.sqrt(np.asarray(layer.eps, dtype=complex) - s2 + 0j)
            kz = np.where(kz.imag > 0, -kz, kz)
            z = z_of(layer.eps)
            ph = k0 * kz * layer.thickness_m
            cs, sn = np.cos(ph), np.sin(ph)
            a, b, c, d = (a * cs + b * 1j * sn / z, a * 1j * z * sn + b * cs,
                          c * cs + d * 1j * sn / z, c * 1j * z * sn + d * cs)
        if isinstance(surface.backing, str) and surface.backing == "pec":
            zl = np.zeros_like(a)
        elif isinstance(surface.backing, str):  # air
            zl = z0
        else:
            zl = z_of(complex(surface.backing))
        zin = (a * zl + b) / (c * zl + d)
        gamma = (zin - z0) / (zin + z0)
        if isinstance(surface.backing, str) and surface.backing == "air":
            t = 2.0 / (a + b / z0 + c * z0 + d)
        else:
            t = np.zeros_like(a)
        out += [gamma, t]
    return out[0], out[2], out[1], out[3]


def normal_reflectivity_db(surface: RadarSurface) -> float:
    """Power reflectivity |Gamma|^2 at normal incidence (dB): the figure the spec's relative levels give."""
    g, _, _, _ = layered_response(surface, np.array([1.0]))
    return float(10 * np.log10(max(abs(g[0]) ** 2, 1e-30)))


def one_way_loss_db(surface: RadarSurface, cos_theta: np.ndarray, te_fraction: np.ndarray | float = 0.5
                    ) -> np.ndarray:
    """One-way transmission loss (dB) through a slab at incidence cos_theta; inf for an opaque surface."""
    ct = np.asarray(cos_theta, dtype=np.float64)
    if surface.opaque:
        return np.full(ct.shape, np.inf)
    _, _, t_te, t_tm = layered_response(surface, ct)
    p = te_fraction * np.abs(t_te) ** 2 + (1 - te_fraction) * np.abs(t_tm) ** 2
    return -10 * np.log10(np.maximum(p, 1e-30))


def reflection_tables(surfaces: list[RadarSurface], f_hz: float = REF_FREQ_HZ) -> np.ndarray:
    """(S, 2, N_COS) complex128: Gamma_TE and Gamma_TM of each surface at cos(theta) = linspace(0, 1)."""
    ct = np.linspace(0.0, 1.0, N_COS)
    out = np.empty((len(surfaces), 2, N_COS), dtype=np.complex128)
    for i, s in enumerate(surfaces):
        te, tm, _, _ = layered_response(s, ct, f_hz)
        out[i, 0], out[i, 1] = te, tm
    return out


def roughness_k2h2(surfaces: list[RadarSurface], f_hz: float = REF_FREQ_HZ) -> np.ndarray:
    """(S,) (k h)^2 per surface, so the Beckmann exponent is g = (k h)^2 (n.a + n.b)^2."""
    k = 2 * np.pi * f_hz / C_M_S
    return np.array([(k * s.rms_height_m) ** 2 for s in surfaces])


# ------------------------------------------------------------------------------------------ facet kernels
@numba.njit(cache=True)
def _sinc(x: float) -> float:
    return 1.0 if abs(x) < 1e-9 else np.sin(x) / x


# Largest second-order phase (rad, at a facet's corners) the plain flat-facet sinc integral is used for;
# above it the facet is split into m x m sub-cells so that each carries at most this much (``_po_facet``).
# 0.05 rad: the sphere's per-band PO amplitudes stop changing below it (0.2 left a -1.8 dB error seen
# from a pole; 0.05 and 0.02 agree within 0.1 dB in every direction). Seen from 0.6 m at 45 deg a box
# wall's 2 cm facets take 3 x 3 sub-cells, a can's cells 2-4 per side (the innermost rings of its top,
# where the geodesic curvature is largest, up to MAX_SUBCELLS).
QUAD_PHASE_MAX_RAD = 0.05
MAX_SUBCELLS = 8  # per side


@numba.njit(cache=True)
def _cis(x: float) -> complex:
    return complex(np.cos(x), np.sin(x))


@numba.njit(cache=True)
def _sinc_z(x: float, z: complex) -> float:
    """sinc(x) from z = exp(i x)."""
    return 1.0 - x * x / 6.0 if abs(x) < 1e-4 else z.imag / x


@numba.njit(cache=True)
def _dsinc_z(x: float, z: complex) -> float:
    """d sinc / dx from z = exp(i x)."""
    return -x / 3.0 if abs(x) < 1e-4 else (x * z.real - z.imag) / (x * x)


@numba.njit(cache=True)
def _po_integral(px: float, py: float, pz: float, n: np.ndarray, t: np.ndarray, du: float, dv: float,
                 ax: float, ay: float, az: float, bx: float, by: float, bz: float, ra: float, rb: float,
                 cu: float, cv: float, cg: float, k: float, lam: float, k2h2: float) -> tuple[complex, float, float]:
    """(coherent PO amplitude sqrt(sigma) in m per unit reflection, Beckmann g, the obliquity s = (n.a +
    n.b) / 2 at the facet centre) of one facet for unit directions a (towards the transmitter, ``ra`` m
    away) and b (towards the receiver, ``rb`` m away); zeros unless the facet faces both. The amplitude is
    (2 sqrt(pi) / lambda) exp(-g / 2) times the integral of the obliquity and the phase factor over the
    facet: a perfect conductor's co-polarised echo is minus it, any surface's the polarimetric factor of
    :func:`_facet_field` (divided by s) times it.

    The facet is a cell of its surface's coordinate net, u along the tangent t, w along n x t (w-lines
    geodesics: meridians, a cylinder's straight lines, a disc's radii). To second order its points are
    x = p + u t + (w + cg u^2 / 2) (n x t) - (cu u^2 + cv w^2) n / 2 with u running over du (1 - cg w):
    ``cu``, ``cv`` the normal curvatures (1/m) along t and n x t (0 on flat faces), ``cg`` the geodesic
    curvature of the u-line towards n x t (a latitude circle's cot(theta) / r, a disc ring's 1 / r), which
    makes the cells of a sphere or a disc the trapezoids they are, so neighbouring cells tile the surface.
    The integrand's phase is q.x plus each leg's spherical wavefront, (|x|^2 - (a.x)^2) / (2 r).

    While the facet's second-order phase stays under QUAD_PHASE_MAX_RAD at its corners the exact flat
    rectangle integral (two sincs) is used; above it the facet is split into m x m sub-cells, each a flat
    integral with the local phase gradient (second order in the sub-cell size), so the facets of a curved
    surface join without the spurious edge terms flat facets leave, and a near-field facet gets its
    Fresnel-zone phase.
    """
    ca = n[0] * ax + n[1] * ay + n[2] * az
    cb = n[0] * bx + n[1] * by + n[2] * bz
    if ca <= 0.0 or cb <= 0.0:
        return 0j, 0.0, 0.0
    hx, hy, hz = ax + bx, ay + by, az + bz
    wx, wy, wz = n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]
    qu = k * (hx * t[0] + hy * t[1] + hz * t[2])
    qv = k * (hx * wx + hy * wy + hz * wz)
    g = k2h2 * (ca + cb) ** 2
    # Second-order phase  qu u + qv w - (auu u^2 + 2 auv u w + avv w^2)  of the two-way path over the facet.
    at, aw = ax * t[0] + ay * t[1] + az * t[2], ax * wx + ay * wy + az * wz
    bt, bw = bx * t[0] + by * t[1] + bz * t[2], bx * wx + by * wy + bz * wz
    s = 0.5 * (ca + cb)
    auu = k * (s * cu + (1.0 - at * at) / (2.0 * ra) + (1.0 - bt * bt) / (2.0 * rb)) - 0.5 * qv * cg
    avv = k * (s * cv + (1.0 - aw * aw) / (2.0 * ra) + (1.0 - bw * bw) / (2.0 * rb))
    auv = -k * (at * aw / (2.0 * ra) + bt * bw / (2.0 * rb))
    hu, hv = 0.5 * du, 0.5 * dv
    phi = (abs(auu) * hu * hu + 2.0 * abs(auv) * hu * hv + abs(avv) * hv * hv
           + abs(qu) * hu * abs(cg) * hv)  # the last: the trapezoid's width change at the corners
    # The integral of the obliquity (n.a + n.b) / 2 times the phase factor over the facet.
    if phi <= QUAD_PHASE_MAX_RAD:
        weighted = s * du * dv * _sinc(qu * hu) * _sinc(qv * hv) + 0j
    else:
        m = min(int(np.ceil(np.sqrt(phi / QUAD_PHASE_MAX_RAD))), MAX_SUBCELLS)
        sv = dv / m
        tu0, tv0 = 0.5 * cu * qu / k, 0.5 * cv * qv / k
        acc = 0j
        for iv in range(m):
            w = -hv + (iv + 0.5) * sv
            f = 1.0 - cg * w  # the u-line's length here, relative to du
            su = du * f / m
            u0 = (-0.5 + 0.5 / m) * du * f
            # Along the row everything is a polynomial in the sub-cell index: the phase
            # ph(u) = p0 + p1 u - auu u^2 and the sincs' arguments step linearly, so their exponentials
            # go by recurrence (five per row, none per sub-cell).
            p0, p1 = qv * w - avv * w * w, qu - 2.0 * auv * w
            yu, dyu = 0.5 * su * (p1 - 2.0 * auu * u0), -auu * su * su
            yv, dyv = 0.5 * sv * (qv - 2.0 * (auv * u0 + avv * w)), -auv * su * sv
            zu, rzu = _cis(yu), _cis(dyu)
            zv, rzv = _cis(yv), _cis(dyv)
            e = _cis(p0 + p1 * u0 - auu * u0 * u0)
            d = zu * zu * rzu  # exp(i (ph(u0 + su) - ph(u0))) = exp(i (2 yu + dyu))
            dd = rzu * rzu  # exp(-2 i auu su^2): the phase's second difference
            # The obliquity (n.a + n.b) / 2 follows the normal's tilt over a curved facet, and the
            # sub-cell is a trapezoid (width su (1 - cg x / f) over x in [-sv/2, sv/2]): both are
            # linear tapers across the sub-cell, each adding the first moment of its phase ramp,
            # -i (L / 2) sinc'(g L / 2) per unit relative slope x L.
            sl = s + 0.5 * (cu * u0 * qu + cv * w * qv) / k
            dsl = 0.5 * cu * su * qu / k
            row = 0j
            for _ in range(m):
                if sl > 0.0:  # else this part of the facet is past the shadow boundary
                    tu = tu0 / sl
                    tv = tv0 / sl - cg / f
                    row += sl * e * ((_sinc_z(yu, zu) - 0.5j * tu * su * _dsinc_z(yu, zu))
                                     * (_sinc_z(yv, zv) - 0.5j * tv * sv * _dsinc_z(yv, zv)))
                e *= d
                d *= dd
                yu += dyu
                zu *= rzu
                yv += dyv
                zv *= rzv
                sl += dsl
            acc += row * su
        weighted = acc * sv
    return (2.0 * np.sqrt(np.pi) / lam) * weighted * np.exp(-0.5 * g), g, s


# ------------------------------------------------------------------------------------------ polarisation
# The field is carried as a complex 3-vector from bounce to bounce (``POLARISATION_CARRIED``): at each
# reflection it is split into TE (along d x n, tangent to the face) and TM (e_p = e_s x d) on THAT face's
# plane of incidence, each part takes its own Fresnel coefficient, and the reflected TM part leaves along the
# mirror image of e_p. Gamma_TM of ``layered_response`` is the ratio of the tangential E fields, so with e_p
# and its mirror image R e_p = e_p - 2 (e_p.n) n (whose tangential part is e_p's) the reflected field is
#     E_r = Gamma_TE (E.e_s) e_s + Gamma_TM (E.e_p) R e_p,
# which for a perfect conductor is -R E (tangential E reversed, normal E kept). The receiving antenna takes
# the component of the arriving field along its own polarisation across the ray.
POLARISATION_CARRIED = True


@numba.njit(cache=True)
def _fresnel(tables: np.ndarray, mat: int, cos_t: float) -> tuple[complex, complex]:
    """(Gamma_TE, Gamma_TM) of surface ``mat`` at cos(incidence), linearly interpolated in its tables."""
    x = min(max(cos_t, 0.0), 1.0) * (tables.shape[2] - 1)
    i = min(int(x), tables.shape[2] - 2)
    f = x - i
    return (tables[mat, 0, i] * (1 - f) + tables[mat, 0, i + 1] * f,
            tables[mat, 1, i] * (1 - f) + tables[mat, 1, i + 1] * f)


@numba.njit(cache=True)
def _across(px: float, py: float, pz: float, dx: float, dy: float, dz: float) -> tuple[float, float, float]:
    """Unit vector of p's part across the ray direction d: a linearly polarised antenna's field there."""
    pd = px * dx + py * dy + pz * dz
    ex, ey, ez = px - pd * dx, py - pd * dy, pz - pd * dz
    en = np.sqrt(ex * ex + ey * ey + ez * ez)
    if en < 1e-9:  # p along the ray: any direction across it (such a ray carries no field of this antenna)
        ex, ey, ez = (dz, 0.0, -dx) if abs(dy) < 0.9 else (0.0, dz, -dy)
        en = np.sqrt(ex * ex + ey * ey + ez * ez)
    return ex / en, ey / en, ez / en


@numba.njit(cache=True)
def _te_axes(dx: float, dy: float, dz: float, nx: float, ny: float, nz: float
             ) -> tuple[float, float, float, float, float, float]:
    """(e_s, e_p) of a ray along d meeting a face of normal n: e_s = d x n / |d x n| (TE), e_p = e_s x d;
    at normal incidence any pair across the ray (TE and TM coincide there)."""
    sx, sy, sz = dy * nz - dz * ny, dz * nx - dx * nz, dx * ny - dy * nx
    sn = np.sqrt(sx * sx + sy * sy + sz * sz)
    if sn < 1e-9:
        sx, sy, sz = _across(1.0, 0.0, 0.0, dx, dy, dz) if abs(dx) < 0.9 else _across(0.0, 1.0, 0.0, dx, dy, dz)
    else:
        sx, sy, sz = sx / sn, sy / sn, sz / sn
    return sx, sy, sz, sy * dz - sz * dy, sz * dx - sx * dz, sx * dy - sy * dx


@numba.njit(cache=True)
def _reflect_field(ex: complex, ey: complex, ez: complex, dx: float, dy: float, dz: float, nl: np.ndarray,
                   tables: np.ndarray, k2h2: np.ndarray, mat: int) -> tuple[complex, complex, complex]:
    """The field E (arriving along unit d) reflected by a mirror face of local normal ``nl`` (either side):
    its TE / TM parts on this face's plane of incidence, each times its Fresnel coefficient, times the
    face's Beckmann coherent factor exp(-2 (k h cos(theta))^2)."""
    dn = dx * nl[0] + dy * nl[1] + dz * nl[2]
    c = abs(dn)
    sx, sy, sz, px, py, pz = _te_axes(dx, dy, dz, nl[0], nl[1], nl[2])
    qx, qy, qz = px - 2 * (px * nl[0] + py * nl[1] + pz * nl[2]) * nl[0], \
        py - 2 * (px * nl[0] + py * nl[1] + pz * nl[2]) * nl[1], pz - 2 * (px * nl[0] + py * nl[1] + pz * nl[2]) * nl[2]
    te, tm = _fresnel(tables, mat, c)
    rough = np.exp(-2.0 * k2h2[mat] * c * c)
    a_s = (ex * sx + ey * sy + ez * sz) * te * rough
    a_p = (ex * px + ey * py + ez * pz) * tm * rough
    return a_s * sx + a_p * qx, a_s * sy + a_p * qy, a_s * sz + a_p * qz


@numba.njit(cache=True)
def _facet_field(ex: complex, ey: complex, ez: complex, n: np.ndarray, ax: float, ay: float, az: float,
                 bx: float, by: float, bz: float, tables: np.ndarray, mat: int) -> tuple[complex, complex, complex]:
    """The field a PO facet of normal n scatters towards unit b, per unit of :func:`_po_integral`'s
    amplitude, when lit by the field E arriving from unit direction a (propagating along -a).

    Physical optics on the facet's tangent plane: the incident field plus its local reflection (TE / TM on
    the plane of n and a, Fresnel at the obliquity s = (n.a + n.b) / 2: the incidence at a specular or a
    monostatic geometry, and symmetric in a and b) give the surface currents J = n x H and M = -n x E
    (eta0 = 1), which radiate towards b as (I - b b^T) J - b x M; scaled by -1 / (2 s) so that a perfect
    conductor at normal incidence returns -E. Monostatic (b = a) this is Gamma_TE E_s e_s + Gamma_TM E_p e_p,
    the co-polarised Gamma_TE c^2 + Gamma_TM (1 - c^2) of a field with TE share c^2; at a specular geometry
    (b the mirror image of a) it is :func:`_reflect_field`'s mirror reflection."""
    s = 0.5 * (n[0] * (ax + bx) + n[1] * (ay + by) + n[2] * (az + bz))
    dx, dy, dz = -ax, -ay, -az
    sx, sy, sz, px, py, pz = _te_axes(dx, dy, dz, n[0], n[1], n[2])
    dn = dx * n[0] + dy * n[1] + dz * n[2]
    rx, ry, rz = dx - 2 * dn * n[0], dy - 2 * dn * n[1], dz - 2 * dn * n[2]  # the specular direction
    pn = px * n[0] + py * n[1] + pz * n[2]
    qx, qy, qz = px - 2 * pn * n[0], py - 2 * pn * n[1], pz - 2 * pn * n[2]
    te, tm = _fresnel(tables, mat, s)
    a_s = (ex * sx + ey * sy + ez * sz) * te
    a_p = (ex * px + ey * py + ez * pz) * tm
    fx, fy, fz = a_s * sx + a_p * qx, a_s * sy + a_p * qy, a_s * sz + a_p * qz  # reflected E at the surface
    # Total E and H (H = d x E for each wave) at the surface.
    tx, ty, tz = ex + fx, ey + fy, ez + fz
    hx = (dy * ez - dz * ey) + (ry * fz - rz * fy)
    hy = (dz * ex - dx * ez) + (rz * fx - rx * fz)
    hz = (dx * ey - dy * ex) + (rx * fy - ry * fx)
    jx, jy, jz = n[1] * hz - n[2] * hy, n[2] * hx - n[0] * hz, n[0] * hy - n[1] * hx  # J = n x H
    mx, my, mz = -(n[1] * tz - n[2] * ty), -(n[2] * tx - n[0] * tz), -(n[0] * ty - n[1] * tx)  # M = -n x E
    jb = jx * bx + jy * by + jz * bz
    ox = (jx - jb * bx) - (by * mz - bz * my)
    oy = (jy - jb * by) - (bz * mx - bx * mz)
    oz = (jz - jb * bz) - (bx * my - by * mx)
    f = -0.5 / max(s, 1e-12)
    return ox * f, oy * f, oz * f


# The previous model's polarisation (``POLARISATION_CARRIED = False``, the ablation): every reflection
# split into TE and TM from the radar's own field direction, and a facet's Gamma taken at the angle between
# its normal and the bisector of its two directions.
@numba.njit(cache=True)
def _gamma_co(tables: np.ndarray, mat: int, cos_t: float, te_frac: float) -> complex:
    """Co-polarised Gamma from a surface's tables at cos(theta), the TE share of the field te_frac."""
    te, tm = _fresnel(tables, mat, cos_t)
    return te * te_frac + tm * (1 - te_frac)


@numba.njit(cache=True)
def _te_fraction(nx: float, ny: float, nz: float, ax: float, ay: float, az: float, pol: np.ndarray) -> float:
    """Share (power) of the radar's field that is TE on the plane spanned by normal n and direction a."""
    tx, ty, tz = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax  # n x a: the TE direction
    tn = np.sqrt(tx * tx + ty * ty + tz * tz)
    if tn < 1e-9:
        return 0.5  # normal incidence: TE and TM are the same
    pa = pol[0] * ax + pol[1] * ay + pol[2] * az
    ex, ey, ez = pol[0] - pa * ax, pol[1] - pa * ay, pol[2] - pa * az  # field across the ray
    en = np.sqrt(ex * ex + ey * ey + ez * ez)
    if en < 1e-9:
        return 0.5
    c = (ex * tx + ey * ty + ez * tz) / (en * tn)
    return c * c


@numba.njit(cache=True)
def _radar_pol_gamma(tables: np.ndarray, mat: int, n: np.ndarray, ax: float, ay: float, az: float, bx: float,
                     by: float, bz: float, pol: np.ndarray) -> complex:
    """The previous model's co-polarised Gamma of a PO facet: at the bisector's angle to the normal, TE
    share from the radar's field."""
    hx, hy, hz = ax + bx, ay + by, az + bz
    hn = max(np.sqrt(hx * hx + hy * hy + hz * hz), 1e-12)
    cos_loc = (n[0] * hx + n[1] * hy + n[2] * hz) / hn
    return _gamma_co(tables, mat, cos_loc, _te_fraction(n[0], n[1], n[2], hx / hn, hy / hn, hz / hn, pol))


@numba.njit(cache=True)
def _mirror_gain(tables: np.ndarray, k2h2: np.ndarray, mat: int, nl: np.ndarray, dx: float, dy: float, dz: float,
                 pol: np.ndarray) -> complex:
    """The previous model's mirror factor: co-polarised Gamma (TE share from the radar's field) times the
    Beckmann factor for a ray along unit (dx, dy, dz) meeting local normal ``nl``."""
    cm = abs(dx * nl[0] + dy * nl[1] + dz * nl[2])
    te = _te_fraction(nl[0], nl[1], nl[2], dx, dy, dz, pol)
    return _gamma_co(tables, mat, cm, te) * np.exp(-0.5 * k2h2[mat] * 4 * cm * cm)


@numba.njit(cache=True)
def facet_amplitudes(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                     dv: np.ndarray, curv: np.ndarray, mats: np.ndarray, phases: np.ndarray, origin: np.ndarray,
                     pol: np.ndarray, rx_pol: np.ndarray, carry: bool, k: float, tables: np.ndarray,
                     k2h2: np.ndarray, ref_rcs_m2: float) -> np.ndarray:
    """(N,) complex monostatic echo amplitude of each facet (units sqrt(REF_RCS)): the coherent PO
    integral times the Beckmann factor, plus the diffuse Lambertian part with the facet's fixed phase.
    ``curv`` (N, 3): each facet's curvatures (1/m), normal along its tangent and along normal x tangent, and
    the tangent line's geodesic one (``_po_integral``). Transmitted with polarisation ``pol``, received
    along ``rx_pol`` (``carry``: :func:`_facet_field`; else the previous co-polarised Gamma; the two agree
    for co-polarised monostatic facets)."""
    lam = 2 * np.pi / k
    n_pts = points.shape[0]
    out = np.zeros(n_pts, dtype=np.complex128)
    norm = 1.0 / np.sqrt(ref_rcs_m2)
    for i in range(n_pts):
        ax, ay, az = origin[0] - points[i, 0], origin[1] - points[i, 1], origin[2] - points[i, 2]
        r = np.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / r, ay / r, az / r
        m = mats[i]
        coh, g, s = _po_integral(points[i, 0], points[i, 1], points[i, 2], normals[i], tangents[i], du[i], dv[i],
                                 ax, ay, az, ax, ay, az, r, r, curv[i, 0], curv[i, 1], curv[i, 2], k, lam, k2h2[m])
        if s == 0.0:
            continue  # faces away
        if carry:
            ex, ey, ez = _across(pol[0], pol[1], pol[2], ax, ay, az)
            vx, vy, vz = _facet_field(ex + 0j, ey + 0j, ez + 0j, normals[i], ax, ay, az, ax, ay, az, tables, m)
            rx, ry, rz = _across(rx_pol[0], rx_pol[1], rx_pol[2], ax, ay, az)
            gam = vx * rx + vy * ry + vz * rz
        else:
            gam = _radar_pol_gamma(tables, m, normals[i], ax, ay, az, ax, ay, az, pol)
        # Monostatic: the facet's Gamma is the diffuse part's too (random phase: its power adds).
        rho_d = (gam.real * gam.real + gam.imag * gam.imag) * (1.0 - np.exp(-g))
        diff = np.sqrt(4.0 * rho_d * s * s * du[i] * dv[i]) * np.exp(1j * phases[i])
        out[i] = (coh * gam + diff) * norm
    return out


@numba.njit(cache=True)
def _under_a_floor(x: float, y: float, z: float, mirrors: np.ndarray, mirror_group: np.ndarray,
                   mirror_walls: np.ndarray) -> bool:
    """Whether a point on the table plane lies under one of the box floors (mirrors of a group, not walls)."""
    for j in range(mirrors.shape[0]):
        if mirror_group[j] < 0 or mirror_walls[j]:
            continue
        mx, my, mz = mirrors[j, 3], mirrors[j, 4], mirrors[j, 5]
        ux, uy, uz = mirrors[j, 6], mirrors[j, 7], mirrors[j, 8]
        vx, vy, vz = my * uz - mz * uy, mz * ux - mx * uz, mx * uy - my * ux
        dx, dy, dz = x - mirrors[j, 0], y - mirrors[j, 1], z - mirrors[j, 2]
        if (abs(dx * ux + dy * uy + dz * uz) <= mirrors[j, 9] and abs(dx * vx + dy * vy + dz * vz) <= mirrors[j, 10]
                and abs(dx * mx + dy * my + dz * mz) < 0.02):
            return True
    return False


# Mirror rows: centre, normal, u axis (3 each), half sizes along u and v, the face's warp (1/m, towards its
# normal), warp axis (0: u, 1: v), and where the row lies on its panel's bow: the row centre's coordinate
# along the warp axis from the panel's centre and the panel's half size there (a panel cut into several
# rows, e.g. a floor's flaps, bows as one).
MIRROR_COLS = 15


@numba.njit(cache=True)
def _plane_reflection(sx: float, sy: float, sz: float, ox: float, oy: float, oz: float, px: float, py: float,
                      pz: float, nx: float, ny: float, nz: float) -> tuple[bool, float, float, float, float, float,
                                                                         float]:
    """Reflection on the plane through p with unit normal n of the path s -> plane -> o: (both on its
    normal's side, s's mirror image (3), the specular point where image -> o crosses the plane (3))."""
    s_s = (sx - px) * nx + (sy - py) * ny + (sz - pz) * nz
    s_o = (ox - px) * nx + (oy - py) * ny + (oz - pz) * nz
    if s_s <= 1e-4 or s_o <= 1e-4:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ix, iy, iz = sx - 2 * s_s * nx, sy - 2 * s_s * ny, sz - 2 * s_s * nz
    f = s_s / (s_s + s_o)
    return True, ix, iy, iz, ix + f * (ox - ix), iy + f * (oy - iy), iz + f * (oz - iz)


@numba.njit(cache=True)
def _warp_axis(mirrors: np.ndarray, j: int) -> tuple[float, float, float]:
    """Unit in-plane axis along which mirror ``j`` bows (u, or v = n x u)."""
    if mirrors[j, 12] == 0.0:
        return mirrors[j, 6], mirrors[j, 7], mirrors[j, 8]
    mx, my, mz = mirrors[j, 3], mirrors[j, 4], mirrors[j, 5]
    ux, uy, uz = mirrors[j, 6], mirrors[j, 7], mirrors[j, 8]
    return my * uz - mz * uy, mz * ux - mx * uz, mx * uy - my * ux


@numba.njit(cache=True)
def _specular_into(mirrors: np.ndarray, j: int, sx: float, sy: float, sz: float, ox: float, oy: float, oz: float,
                   out: np.ndarray) -> bool:
    """The reflection at mirror ``j`` on the path from point s to point o (both on its reflecting side):
    whether it is valid, and into ``out`` (3, 3): the specular point x, s's image through the face's local
    plane, the local unit normal (rows 0, 1, 2; no allocation: the kernels call it per facet and row).

    The specular point is found on the face's mean plane and must lie inside its rectangle. A warped face
    (``mirrors[j, 11]`` = w != 0, 1/m) bows towards its normal by h(s) = w (S^2 - s^2) / 2 along its warp
    axis (``mirrors[j, 12]``: 0 u, 1 v; s measured from the panel's centre, the row's offset
    ``mirrors[j, 13]`` added; S = ``mirrors[j, 14]`` the panel's half size there), so at x its local plane is
    raised by h and tilted by the slope -w s: the image is taken through that local plane (to first order in
    the warp, the deflection of the reflected ray and its path length, which is what decides whether a
    corner's reflections return to the radar) and the specular point moved onto it (two passes). The
    bow's curvature also spreads (or focuses) the reflected wave: :func:`_spreading`.
    """
    cx, cy, cz = mirrors[j, 0], mirrors[j, 1], mirrors[j, 2]
    mx, my, mz = mirrors[j, 3], mirrors[j, 4], mirrors[j, 5]
    ux, uy, uz = mirrors[j, 6], mirrors[j, 7], mirrors[j, 8]
    vx, vy, vz = my * uz - mz * uy, mz * ux - mx * uz, mx * uy - my * ux
    ok, ix, iy, iz, xx, xy, xz = _plane_reflection(sx, sy, sz, ox, oy, oz, cx, cy, cz, mx, my, mz)
    if not ok:
        return False
    du_ = (xx - cx) * ux + (xy - cy) * uy + (xz - cz) * uz
    dv_ = (xx - cx) * vx + (xy - cy) * vy + (xz - cz) * vz
    if abs(du_) > mirrors[j, 9] or abs(dv_) > mirrors[j, 10]:
        return False
    nx, ny, nz = mx, my, mz
    w = mirrors[j, 11]
    if w != 0.0:
        ax, ay, az = _warp_axis(mirrors, j)
        off, big = mirrors[j, 13], mirrors[j, 14]
        # Two fixed-point passes: the local plane at the mean-plane specular point, then at the point on it.
        for _ in range(2):
            s = (xx - cx) * ax + (xy - cy) * ay + (xz - cz) * az
            sp = s + off
            h = 0.5 * w * (big * big - sp * sp)
            slope = -w * sp
            nx, ny, nz = mx - slope * ax, my - slope * ay, mz - slope * az
            nn = np.sqrt(nx * nx + ny * ny + nz * nz)
            nx, ny, nz = nx / nn, ny / nn, nz / nn
            px, py, pz = cx + s * ax + h * mx, cy + s * ay + h * my, cz + s * az + h * mz  # on the bowed surface
            ok, ix, iy, iz, xx, xy, xz = _plane_reflection(sx, sy, sz, ox, oy, oz, px, py, pz, nx, ny, nz)
            if not ok:
                return False
    out[0, 0], out[0, 1], out[0, 2] = xx, xy, xz
    out[1, 0], out[1, 1], out[1, 2] = ix, iy, iz
    out[2, 0], out[2, 1], out[2, 2] = nx, ny, nz
    return True


@numba.njit(cache=True)
def _specular(mirrors: np.ndarray, j: int, sx: float, sy: float, sz: float, ox: float, oy: float, oz: float
              ) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_specular_into` returning (valid, specular point (3), s's image (3), local normal (3))."""
    out = np.zeros((3, 3))
    ok = _specular_into(mirrors, j, sx, sy, sz, ox, oy, oz, out)
    return ok, out[0].copy(), out[1].copy(), out[2].copy()


# ------------------------------------------------------------------------------------------ divergence
# A bowed mirror face changes how the reflected wave spreads: geometrical optics carries the wavefront's
# curvature matrix Q (3 x 3 here, acting across the ray) through each reflection, Q_r = R Q R + 2 cos(theta)
# P^T C P (Deschamps, "Ray techniques in electromagnetics", Proc. IEEE 60, 1972; Lee, Chuang & Lo 1983:
# the mirrored incident curvature plus the surface's curvature C = w e e^T, e its bow axis, seen through the
# oblique projection P = I - d_r n^T / (d_r . n) of the reflected ray's cross-section onto the face), and
# along each leg of length s, Q -> Q (I + s Q)^-1 with the field amplitude times 1 / sqrt(det(I + s Q)).
# Relative to flat mirrors (whose image paths the radar core already spreads as 1 / total path) a path
# through bowed faces is multiplied by the divergence factor (rho + sum s) / rho * prod 1 / sqrt(det(I + s Q));
# a convex bow (w > 0) spreads and weakens the return, a concave one focuses it. Past a caustic det < 0 and
# the principal square root gives the +pi/2 phase of the exp(+j omega t) convention. ``MIRROR_DIVERGENCE``
# False: flat-mirror spreading on bowed faces (the previous model, an ablation).
MIRROR_DIVERGENCE = True


@numba.njit(cache=True)
def _reflect_curvature(q: np.ndarray, d: np.ndarray, nl: np.ndarray, w: float, e: np.ndarray, tmp: np.ndarray) -> None:
    """The wavefront curvature matrix q (3, 3, across the ray) after a reflection, in place (``tmp`` (3, 3)
    scratch): ray along unit d meets a face of local normal nl (reflecting side) bowed by h(s) = w (S^2 -
    s^2) / 2 (1/m, > 0 convex towards the face's normal) along its in-plane unit axis e. The bow's normal
    curvature at a point of slope h' is w / (1 + h'^2)^1.5, along e's part in the local tangent plane
    (nl . e = h' / sqrt(1 + h'^2) gives the slope). q -> R q R + 2 cos(theta) kappa (P^T e)(P^T e)^T."""
    # R q R with R = I - 2 nl nl^T, as q - 2 nl (nl^T q) - 2 (q nl) nl^T + 4 (nl^T q nl) nl nl^T.
    qn0 = q[0, 0] * nl[0] + q[0, 1] * nl[1] + q[0, 2] * nl[2]
    qn1 = q[1, 0] * nl[0] + q[1, 1] * nl[1] + q[1, 2] * nl[2]
    qn2 = q[2, 0] * nl[0] + q[2, 1] * nl[1] + q[2, 2] * nl[2]
    nqn = nl[0] * qn0 + nl[1] * qn1 + nl[2] * qn2
    qn = (qn0, qn1, qn2)
    for i in range(3):
        for j in range(3):
            tmp[i, j] = q[i, j] - 2 * nl[i] * qn[j] - 2 * qn[i] * nl[j] + 4 * nqn * nl[i] * nl[j]
    for i in range(3):
        for j in range(3):
            q[i, j] = tmp[i, j]
    if w == 0.0:
        return
    dn = d[0] * nl[0] + d[1] * nl[1] + d[2] * nl[2]
    drx, dry, drz = d[0] - 2 * dn * nl[0], d[1] - 2 * dn * nl[1], d[2] - 2 * dn * nl[2]
    c = abs(dn)
    en = e[0] * nl[0] + e[1] * nl[1] + e[2] * nl[2]
    etx, ety, etz = e[0] - en * nl[0], e[1] - en * nl[1], e[2] - en * nl[2]
    et = np.sqrt(etx * etx + ety * ety + etz * etz)
    etx, ety, etz = etx / et, ety / et, etz / et
    kappa = w * (1.0 - en * en) ** 1.5
    # P^T e with P = I - d_r nl^T / (d_r . nl): e - nl (d_r . e) / (d_r . nl), then across the reflected ray.
    drn = drx * nl[0] + dry * nl[1] + drz * nl[2]
    de = (drx * etx + dry * ety + drz * etz) / drn
    kx, ky, kz = etx - nl[0] * de, ety - nl[1] * de, etz - nl[2] * de
    kd = kx * drx + ky * dry + kz * drz
    kx, ky, kz = kx - kd * drx, ky - kd * dry, kz - kd * drz
    k = (kx, ky, kz)
    f = 2.0 * c * kappa
    for i in range(3):
        for j in range(3):
            q[i, j] += f * k[i] * k[j]


@numba.njit(cache=True)
def _propagate_curvature(q: np.ndarray, s: float, tmp: np.ndarray) -> float:
    """q -> q (I + s q)^-1 in place after a leg of length s (``tmp`` (3, 3) scratch); returns det(I + s q),
    the leg's amplitude being 1 / sqrt of it."""
    for i in range(3):
        for j in range(3):
            tmp[i, j] = s * q[i, j] + (1.0 if i == j else 0.0)
    m = tmp
    det = (m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
           + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]))
    if abs(det) < 1e-12:
        det = 1e-12 if det >= 0 else -1e-12  # on a caustic: GO's amplitude is unbounded there
    i00 = (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]) / det
    i01 = (m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]) / det
    i02 = (m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]) / det
    i10 = (m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]) / det
    i11 = (m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]) / det
    i12 = (m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]) / det
    i20 = (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]) / det
    i21 = (m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]) / det
    i22 = (m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]) / det
    for i in range(3):
        a0, a1, a2 = q[i, 0], q[i, 1], q[i, 2]
        q[i, 0] = a0 * i00 + a1 * i10 + a2 * i20
        q[i, 1] = a0 * i01 + a1 * i11 + a2 * i21
        q[i, 2] = a0 * i02 + a1 * i12 + a2 * i22
    return det


@numba.njit(cache=True)
def _spreading(origin: np.ndarray, bounce: np.ndarray, normals: np.ndarray, warps: np.ndarray, axes: np.ndarray,
               end: np.ndarray) -> complex:
    """Divergence factor of a path origin -> bounce[0] -> ... -> end through mirror faces of local normals
    ``normals`` (B, 3), bows ``warps`` (B,) along unit axes ``axes`` (B, 3), relative to flat mirrors (see
    above): 1 when no face is bowed."""
    nb = bounce.shape[0]
    flat = True
    for b in range(nb):
        if warps[b] != 0.0:
            flat = False
    if flat:
        return 1.0 + 0j
    q = np.empty((3, 3))
    tmp = np.empty((3, 3))
    d = np.empty(3)
    for k in range(3):
        d[k] = bounce[0, k] - origin[k]
    rho = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    for k in range(3):
        d[k] /= rho
    for i in range(3):
        for j in range(3):
            q[i, j] = ((1.0 if i == j else 0.0) - d[i] * d[j]) / rho
    total = rho
    factor = 1.0 + 0j
    for b in range(nb):
        _reflect_curvature(q, d, normals[b], warps[b], axes[b], tmp)
        for k in range(3):
            d[k] = (end[k] if b == nb - 1 else bounce[b + 1, k]) - bounce[b, k]
        s = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        for k in range(3):
            d[k] /= s
        det = _propagate_curvature(q, s, tmp)
        factor *= np.sqrt(complex(1.0 / det, 0.0))
        total += s
    return factor * (total / rho)


@numba.njit(cache=True)
def _reflect(px: float, py: float, pz: float, x: np.ndarray, n: np.ndarray) -> tuple[float, float, float]:
    """Point p mirrored through the plane through x with unit normal n."""
    s = (px - x[0]) * n[0] + (py - x[1]) * n[1] + (pz - x[2]) * n[2]
    return px - 2 * s * n[0], py - 2 * s * n[1], pz - 2 * s * n[2]


@numba.njit(cache=True)
def _unit(ax: float, ay: float, az: float) -> tuple[float, float, float, float]:
    r = np.sqrt(ax * ax + ay * ay + az * az)
    return ax / r, ay / r, az / r, r


@numba.njit(cache=True)
def _emits(i: int, j: int, groups: np.ndarray, facet_panel: np.ndarray, mirror_group: np.ndarray,
           mirror_walls: np.ndarray, mirror_panel: np.ndarray, own_walls: bool) -> bool:
    """Whether facet i's image path that starts at mirror j (the path's other end) is counted.

    A facet on mirror j's own panel never is (a panel cut into rows, a floor's flaps, does not mirror
    itself). Without ``own_walls`` (the facet panels unknown) a box wall mirrors only the facets of other
    groups (the items in it). With them every pair of one box's panels forms its corner once: the facet
    carries the PO integral when its panel ranks after j's (floor first), and a facet on no mirror panel
    (an edge strip, a lid) or of another group always does."""
    f = facet_panel[i]
    if f >= 0 and f == mirror_panel[j]:
        return False
    if groups[i] != mirror_group[j]:
        return True
    if not own_walls:
        return not mirror_walls[j]
    return f < 0 or f > mirror_panel[j]


@numba.njit(cache=True)
def _path_buffers(cap: int, n_bounce_cols: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Empty outputs of the image-path kernels for ``cap`` paths: source facet, TX- and RX-side points,
    amplitude, bounce columns."""
    return (np.empty(cap, dtype=np.int64), np.empty((cap, 3)), np.empty((cap, 3)), np.empty(cap, dtype=np.complex128),
            np.empty((cap, n_bounce_cols)))


@numba.njit(cache=True)
def _chain_factor(pol: np.ndarray, rx_pol: np.ndarray, origin: np.ndarray, p: np.ndarray, n: np.ndarray,
                  xs: np.ndarray, nls: np.ndarray, mats: np.ndarray, facet_first: bool, tables: np.ndarray,
                  k2h2: np.ndarray, mat: int) -> complex:
    """Polarimetric factor of one multi-bounce path, per unit of the facet's :func:`_po_integral`: the
    radar's field carried through every reflection. ``facet_first`` False: radar -> xs[0] -> ... ->
    xs[-1] -> facet p -> radar; True: the reverse, radar -> p -> xs[-1] -> ... -> xs[0] -> radar. ``nls``
    the mirrors' local normals, ``mats`` their surfaces; ``mat``, ``n`` the facet's."""
    nb = xs.shape[0]
    ax, ay, az, _ = _unit(origin[0] - p[0], origin[1] - p[1], origin[2] - p[2])  # facet -> radar
    if not facet_first:
        dx, dy, dz, _ = _unit(xs[0, 0] - origin[0], xs[0, 1] - origin[1], xs[0, 2] - origin[2])
        px, py, pz = _across(pol[0], pol[1], pol[2], dx, dy, dz)
        ex, ey, ez = px + 0j, py + 0j, pz + 0j
        for b in range(nb):
            ex, ey, ez = _reflect_field(ex, ey, ez, dx, dy, dz, nls[b], tables, k2h2, mats[b])
            nx_ = p if b == nb - 1 else xs[b + 1]
            dx, dy, dz, _ = _unit(nx_[0] - xs[b, 0], nx_[1] - xs[b, 1], nx_[2] - xs[b, 2])
        # The facet is lit from -d (the last bounce) and scatters towards the radar.
        vx, vy, vz = _facet_field(ex, ey, ez, n, -dx, -dy, -dz, ax, ay, az, tables, mat)
        rx, ry, rz = _across(rx_pol[0], rx_pol[1], rx_pol[2], ax, ay, az)
        return vx * rx + vy * ry + vz * rz
    px, py, pz = _across(pol[0], pol[1], pol[2], ax, ay, az)
    last = xs[nb - 1]
    bx, by, bz, _ = _unit(last[0] - p[0], last[1] - p[1], last[2] - p[2])
    ex, ey, ez = _facet_field(px + 0j, py + 0j, pz + 0j, n, ax, ay, az, bx, by, bz, tables, mat)
    dx, dy, dz = bx, by, bz
    for b in range(nb - 1, -1, -1):
        ex, ey, ez = _reflect_field(ex, ey, ez, dx, dy, dz, nls[b], tables, k2h2, mats[b])
        nx_ = origin if b == 0 else xs[b - 1]
        dx, dy, dz, _ = _unit(nx_[0] - xs[b, 0], nx_[1] - xs[b, 1], nx_[2] - xs[b, 2])
    rx, ry, rz = _across(rx_pol[0], rx_pol[1], rx_pol[2], -dx, -dy, -dz)
    return ex * rx + ey * ry + ez * rz


@numba.njit(cache=True)
def image_facets(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                 dv: np.ndarray, curv: np.ndarray, mats: np.ndarray, groups: np.ndarray, origin: np.ndarray,
                 pol: np.ndarray, rx_pol: np.ndarray, carry: bool, divergence: bool,
                 k: float, tables: np.ndarray, k2h2: np.ndarray, ref_rcs_m2: float, mirrors: np.ndarray,
                 mirror_mat: np.ndarray, mirror_group: np.ndarray, mirror_walls: np.ndarray,
                 mirror_panel: np.ndarray, facet_panel: np.ndarray, own_walls: bool
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Single-bounce image paths of the facets via flat (or warped, ``_specular``) mirror faces (``curv``
    (N, 3): the facets' curvatures, as in :func:`facet_amplitudes`).

    ``mirrors`` (M, MIRROR_COLS): centre (3), unit normal (3, the reflecting side), unit u axis (3), half
    sizes along u and along n x u, the face's warp (1/m), warp axis and the row's place on its panel's bow
    (``_specular``); ``mirror_mat`` (M,) surface index; ``mirror_group`` (M,) the group (object) the face
    belongs to (-1: the table top); ``mirror_walls`` (M,) True for a box's inner wall; ``mirror_panel``
    (M,) the panel each row is part of (rows of one panel share it, ranked floor first). ``facet_panel``
    (N,) the panel each facet lies on (-1: none); ``own_walls`` whether those are known, which lets a box's
    walls mirror its own other panels (its vertical inner corners, ``_emits``); without them the walls
    mirror only other groups' facets (an item in the box), while floors and the table mirror every facet off
    their own plane. The table does not mirror where a box floor (a group's non-wall mirror within 2 cm of
    its plane) lies on it: there the floor's own stack (board on the table) is the reflector. The field is
    transmitted along ``pol``, received along ``rx_pol`` and carried through the bounce
    (:func:`_chain_factor`; ``carry`` False: the previous co-polarised Gammas), the bowed faces' spreading
    with ``divergence`` (:func:`_spreading`). Returns (source facet index (P,), TX-side point (P, 3), RX-side
    point (P, 3), amplitude (P,), the bounce point and its mirror (P, 4)) for the two orderings of every
    valid pair: radar -> facet -> face -> radar (TX side the facet, RX side its mirror image) and the reverse.
    """
    lam = 2 * np.pi / k
    norm = 1.0 / np.sqrt(ref_rcs_m2)
    n_pts, n_m = points.shape[0], mirrors.shape[0]
    cap = 2 * n_pts * max(n_m, 1)
    src, txp, rxp, amp, bounce = _path_buffers(cap, 4)
    cnt = 0
    xs = np.empty((1, 3))
    nls = np.empty((1, 3))
    ws = np.empty((3, 3))
    wmat = np.empty(1, dtype=np.int64)
    warps = np.empty(1)
    axes = np.empty((1, 3))
    for j in range(n_m):
        for i in range(n_pts):
            if not _emits(i, j, groups, facet_panel, mirror_group, mirror_walls, mirror_panel, own_walls):
                continue
            if not _specular_into(mirrors, j, points[i, 0], points[i, 1], points[i, 2], origin[0], origin[1],
                                  origin[2], ws):
                continue
            x, im, nl = ws[0], ws[1], ws[2]
            if mirror_group[j] < 0 and _under_a_floor(x[0], x[1], x[2], mirrors, mirror_group, mirror_walls):
                continue  # a box floor lies on the table there: that floor's stack mirrors instead
            # a: facet -> radar; b: facet -> the radar's image through the face's local plane.
            ax, ay, az, ra = _unit(origin[0] - points[i, 0], origin[1] - points[i, 1], origin[2] - points[i, 2])
            ox, oy, oz = _reflect(origin[0], origin[1], origin[2], x, nl)
            bx, by, bz, rb = _unit(ox - points[i, 0], oy - points[i, 1], oz - points[i, 2])
            m = mats[i]
            coh, g, s = _po_integral(points[i, 0], points[i, 1], points[i, 2], normals[i], tangents[i], du[i],
                                     dv[i], ax, ay, az, bx, by, bz, ra, rb, curv[i, 0], curv[i, 1], curv[i, 2], k,
                                     lam, k2h2[m])
            if coh == 0j:
                continue
            xs[0] = x
            nls[0] = nl
            wmat[0] = mirror_mat[j]
            if carry:
                f_fwd = _chain_factor(pol, rx_pol, origin, points[i], normals[i], xs, nls, wmat, True, tables, k2h2,
                                      m)
                f_rev = _chain_factor(pol, rx_pol, origin, points[i], normals[i], xs, nls, wmat, False, tables, k2h2,
                                      m)
            else:
                # The face's own reflection at its specular point: incidence along the image -> radar ray.
                dx, dy, dz, _ = _unit(origin[0] - im[0], origin[1] - im[1], origin[2] - im[2])
                f_fwd = (_radar_pol_gamma(tables, m, normals[i], ax, ay, az, bx, by, bz, pol)
                         * _mirror_gain(tables, k2h2, mirror_mat[j], nl, dx, dy, dz, pol))
                f_rev = f_fwd
            spread = 1.0 + 0j
            if divergence and mirrors[j, 11] != 0.0:
                warps[0] = mirrors[j, 11]
                axes[0, 0], axes[0, 1], axes[0, 2] = _warp_axis(mirrors, j)
                spread = _spreading(origin, xs, nls, warps, axes, points[i])
            base = coh * spread * norm
            for order in range(2):
                src[cnt] = i
                for q in range(3):
                    txp[cnt, q] = points[i, q] if order == 0 else im[q]
                    rxp[cnt, q] = im[q] if order == 0 else points[i, q]
                    bounce[cnt, q] = x[q]
                bounce[cnt, 3] = j
                amp[cnt] = base * (f_fwd if order == 0 else f_rev)
                cnt += 1
    return src[:cnt], txp[:cnt], rxp[:cnt], amp[:cnt], bounce[:cnt]


# Two faces take part in one triple bounce only when they are roughly perpendicular (a box's corner); a
# parallel pair (floor and lid) returns to the radar only at normal incidence, which the rig never has.
CORNER_MAX_COS = 0.5


@numba.njit(cache=True)
def double_image_facets(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                        dv: np.ndarray, curv: np.ndarray, mats: np.ndarray, groups: np.ndarray, origin: np.ndarray,
                        pol: np.ndarray, rx_pol: np.ndarray, carry: bool, divergence: bool, k: float,
                        tables: np.ndarray, k2h2: np.ndarray, ref_rcs_m2: float,
                        mirrors: np.ndarray, mirror_mat: np.ndarray, mirror_group: np.ndarray,
                        mirror_walls: np.ndarray, mirror_panel: np.ndarray, facet_panel: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Triple-bounce paths radar -> face a -> face b -> facet -> radar (and the reverse) through two faces
    of one box (its floor and inner walls, ``mirror_group`` >= 0, roughly perpendicular): the inner
    corners of a box, which a radar looking down into it diagonally faces, and an item's corners with the
    floor and a wall.

    By the image method the facet is lit from the radar's image through a and then b, so it carries its
    bistatic PO integral towards that double image and the radar (GO on the two faces, PO on the last:
    the usual SBR split), times the field carried through both faces (``carry``, :func:`_chain_factor`)
    and the bowed faces' divergence (``divergence``). Each path is checked leg by leg: the specular point
    on b (from the double image to the facet) and then on a (from the radar's image to that point) must lie
    inside the faces (``_specular``, warped faces included). A chain of one box's three panels is counted
    once (the facet's panel ranks after a's, as :func:`_emits`); an item's facets take every ordered pair.
    Returns (source facet (P,), TX-side point (P, 3), RX-side point (P, 3), amplitude (P,), bounce points
    and mirrors (P, 8): x_a (3), x_b (3), a, b).
    """
    lam = 2 * np.pi / k
    norm = 1.0 / np.sqrt(ref_rcs_m2)
    n_pts, n_m = points.shape[0], mirrors.shape[0]
    cap = 64
    src, txp, rxp, amp, bounce = _path_buffers(cap, 8)
    cnt = 0
    xs = np.empty((2, 3))
    nls = np.empty((2, 3))
    ws_a, ws_b = np.empty((3, 3)), np.empty((3, 3))
    wmat = np.empty(2, dtype=np.int64)
    warps = np.empty(2)
    axes = np.empty((2, 3))
    for a in range(n_m):
        ga = mirror_group[a]
        if ga < 0:
            continue
        sa = ((origin[0] - mirrors[a, 0]) * mirrors[a, 3] + (origin[1] - mirrors[a, 1]) * mirrors[a, 4]
              + (origin[2] - mirrors[a, 2]) * mirrors[a, 5])
        if sa <= 0.0:
            continue  # the radar is behind face a
        for b in range(n_m):
            if b == a or mirror_group[b] != ga or mirror_panel[b] == mirror_panel[a]:
                continue
            if abs(mirrors[a, 3] * mirrors[b, 3] + mirrors[a, 4] * mirrors[b, 4] + mirrors[a, 5] * mirrors[b, 5]) \
                    > CORNER_MAX_COS:
                continue
            # The radar's image through a's mean plane (the specular test below uses the local planes).
            r1x = origin[0] - 2 * sa * mirrors[a, 3]
            r1y = origin[1] - 2 * sa * mirrors[a, 4]
            r1z = origin[2] - 2 * sa * mirrors[a, 5]
            for i in range(n_pts):
                f = facet_panel[i]
                if f >= 0 and (f == mirror_panel[a] or f == mirror_panel[b]):
                    continue
                if groups[i] == ga and f >= 0 and f < mirror_panel[a]:
                    continue  # this chain is counted with the PO on face a
                # Leg b: from the radar's image r1 to the facet, reflecting on b.
                if not _specular_into(mirrors, b, points[i, 0], points[i, 1], points[i, 2], r1x, r1y, r1z, ws_b):
                    continue
                xb, nb = ws_b[0], ws_b[2]
                # Leg a: from the radar to x_b, reflecting on a.
                if not _specular_into(mirrors, a, xb[0], xb[1], xb[2], origin[0], origin[1], origin[2], ws_a):
                    continue
                xa, na = ws_a[0], ws_a[2]
                # Unfold with the local planes: the radar's image through a (at x_a), then through b (at x_b).
                q1x, q1y, q1z = _reflect(origin[0], origin[1], origin[2], xa, na)
                q2x, q2y, q2z = _reflect(q1x, q1y, q1z, xb, nb)
                # The facet's image through b, then a: the RX-side point of the reverse unfolding.
                p1x, p1y, p1z = _reflect(points[i, 0], points[i, 1], points[i, 2], xb, nb)
                p2x, p2y, p2z = _reflect(p1x, p1y, p1z, xa, na)
                ax, ay, az, ra = _unit(origin[0] - points[i, 0], origin[1] - points[i, 1], origin[2] - points[i, 2])
                bx, by, bz, rb = _unit(q2x - points[i, 0], q2y - points[i, 1], q2z - points[i, 2])
                m = mats[i]
                coh, g, s = _po_integral(points[i, 0], points[i, 1], points[i, 2], normals[i], tangents[i], du[i],
                                         dv[i], ax, ay, az, bx, by, bz, ra, rb, curv[i, 0], curv[i, 1], curv[i, 2],
                                         k, lam, k2h2[m])
                if coh == 0j:
                    continue
                xs[0], xs[1] = xa, xb
                nls[0], nls[1] = na, nb
                wmat[0], wmat[1] = mirror_mat[a], mirror_mat[b]
                if carry:
                    f_fwd = _chain_factor(pol, rx_pol, origin, points[i], normals[i], xs, nls, wmat, True, tables,
                                          k2h2, m)
                    f_rev = _chain_factor(pol, rx_pol, origin, points[i], normals[i], xs, nls, wmat, False, tables,
                                          k2h2, m)
                else:
                    # Incidences: on a along radar -> x_a, on b along x_a -> x_b.
                    d1x, d1y, d1z, _ = _unit(xa[0] - origin[0], xa[1] - origin[1], xa[2] - origin[2])
                    d2x, d2y, d2z, _ = _unit(xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2])
                    f_fwd = (_radar_pol_gamma(tables, m, normals[i], ax, ay, az, bx, by, bz, pol)
                             * _mirror_gain(tables, k2h2, mirror_mat[a], na, d1x, d1y, d1z, pol)
                             * _mirror_gain(tables, k2h2, mirror_mat[b], nb, d2x, d2y, d2z, pol))
                    f_rev = f_fwd
                spread = 1.0 + 0j
                if divergence and (mirrors[a, 11] != 0.0 or mirrors[b, 11] != 0.0):
                    warps[0], warps[1] = mirrors[a, 11], mirrors[b, 11]
                    axes[0, 0], axes[0, 1], axes[0, 2] = _warp_axis(mirrors, a)
                    axes[1, 0], axes[1, 1], axes[1, 2] = _warp_axis(mirrors, b)
                    spread = _spreading(origin, xs, nls, warps, axes, points[i])
                base = coh * spread * norm
                if cnt + 2 > cap:
                    cap *= 2
                    src2, txp2, rxp2, amp2, bounce2 = _path_buffers(cap, 8)
                    src2[:cnt], txp2[:cnt], rxp2[:cnt], amp2[:cnt], bounce2[:cnt] = (
                        src[:cnt], txp[:cnt], rxp[:cnt], amp[:cnt], bounce[:cnt])
                    src, txp, rxp, amp, bounce = src2, txp2, rxp2, amp2, bounce2
                for order in range(2):
                    src[cnt] = i
                    txp[cnt, 0], txp[cnt, 1], txp[cnt, 2] = (points[i, 0], points[i, 1], points[i, 2]) if order == 0 \
                        else (p2x, p2y, p2z)
                    rxp[cnt, 0], rxp[cnt, 1], rxp[cnt, 2] = (p2x, p2y, p2z) if order == 0 \
                        else (points[i, 0], points[i, 1], points[i, 2])
                    for q in range(3):
                        bounce[cnt, q] = xa[q]
                        bounce[cnt, 3 + q] = xb[q]
                    bounce[cnt, 6], bounce[cnt, 7] = a, b
                    amp[cnt] = base * (f_fwd if order == 0 else f_rev)
                    cnt += 1
    return src[:cnt], txp[:cnt], rxp[:cnt], amp[:cnt], bounce[:cnt]


# ------------------------------------------------------------------------------------------ the model
class ScatteringModel:
    """The reflection / transmission tables of a set of named surfaces and the facet kernels over them.

    ``surfaces``: {material name: RadarSurface}. Facets name their surface by index (``index[name]``).
    """

    def __init__(self, surfaces: dict[str, RadarSurface], f_hz: float = REF_FREQ_HZ) -> None:
        self.names = list(surfaces)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.surfaces = [surfaces[n] for n in self.names]
        self.k = 2 * np.pi * f_hz / C_M_S
        self.tables = reflection_tables(self.surfaces, f_hz)
        self.k2h2 = roughness_k2h2(self.surfaces, f_hz)
        ct = np.linspace(0.0, 1.0, N_COS)
        # |T|^2 per polarisation of the slabs (0 for opaque surfaces), for the walls' one-way losses.
        self._t2 = np.zeros((len(self.surfaces), 2, N_COS))
        for i, s in enumerate(self.surfaces):
            if not s.opaque:
                _, _, t_te, t_tm = layered_response(s, ct, f_hz)
                self._t2[i] = np.abs(t_te) ** 2, np.abs(t_tm) ** 2
        self.opaque = np.array([s.opaque for s in self.surfaces])

    def monostatic(self, points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                   dv: np.ndarray, mats: np.ndarray, phases: np.ndarray, origin: np.ndarray,
                   pol: np.ndarray, curv: np.ndarray | None = None, rx_pol: np.ndarray | None = None,
                   carry: bool | None = None) -> np.ndarray:
        """(N,) complex echo amplitude (units sqrt(REF_RCS_M2)) of world facets seen from ``origin``.
        ``curv`` (N, 3): each facet's normal curvatures along its tangent and normal x tangent and the
        tangent line's geodesic curvature (``geometry.facet_curvatures``); None: flat rectangles.
        Transmitted along ``pol``, received along ``rx_pol`` (default ``pol``); ``carry``: the field's
        polarisation carried (default POLARISATION_CARRIED)."""
        tx, rx, carry = _polarisations(pol, rx_pol, carry)
        return facet_amplitudes(np.ascontiguousarray(points, dtype=np.float64),
                                np.ascontiguousarray(normals, dtype=np.float64),
                                np.ascontiguousarray(tangents, dtype=np.float64), np.ascontiguousarray(du),
                                np.ascontiguousarray(dv), _curvatures(curv, len(points)),
                                np.ascontiguousarray(mats, dtype=np.int64),
                                np.ascontiguousarray(phases, dtype=np.float64), np.asarray(origin, dtype=np.float64),
                                tx, rx, carry, self.k, self.tables, self.k2h2, REF_RCS_M2)

    def images(self, points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
               dv: np.ndarray, mats: np.ndarray, groups: np.ndarray, origin: np.ndarray, pol: np.ndarray,
               mirrors: np.ndarray, mirror_mat: np.ndarray, mirror_group: np.ndarray, mirror_walls: np.ndarray,
               curv: np.ndarray | None = None, facet_face: np.ndarray | None = None, bounces: bool = False,
               mirror_panel: np.ndarray | None = None, rx_pol: np.ndarray | None = None,
               carry: bool | None = None, divergence: bool | None = None) -> tuple[np.ndarray, ...]:
        """(source facet (P,), TX-side points (P, 3), RX-side points (P, 3), amplitude (P,)) of the image
        paths via the mirror faces (:func:`image_facets`), and with ``bounces`` their bounce points and
        mirrors (P, 4); ``curv`` as in :meth:`monostatic`. ``facet_face`` (N,): the panel each facet lies
        on (-1: none), in the ids of ``mirror_panel`` (M,: each mirror row's panel; default one panel per
        row, so a facet_face is a row index); given, a box's walls also mirror its own other panels (its
        inner corners). ``rx_pol``, ``carry`` as in :meth:`monostatic`; ``divergence``: the bowed faces'
        spreading (default MIRROR_DIVERGENCE)."""
        empty = (np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=complex))
        if len(points) == 0 or len(mirrors) == 0:
            return empty + ((np.zeros((0, 4)),) if bounces else ())
        own = facet_face is not None
        ff = np.full(len(points), -1, dtype=np.int64) if facet_face is None else np.ascontiguousarray(facet_face,
                                                                                                     dtype=np.int64)
        tx, rx, carry = _polarisations(pol, rx_pol, carry)
        out = image_facets(*self._facet_args(points, normals, tangents, du, dv, curv, mats, groups, origin),
                           tx, rx, carry, MIRROR_DIVERGENCE if divergence is None else bool(divergence),
                           self.k, self.tables, self.k2h2, REF_RCS_M2, _mirror_rows(mirrors),
                           np.ascontiguousarray(mirror_mat, dtype=np.int64),
                           np.ascontiguousarray(mirror_group, dtype=np.int64),
                           np.ascontiguousarray(mirror_walls, dtype=np.bool_), _panels(mirror_panel, len(mirrors)),
                           ff, own)
        return out if bounces else out[:4]

    def double_images(self, points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                      dv: np.ndarray, mats: np.ndarray, groups: np.ndarray, origin: np.ndarray, pol: np.ndarray,
                      mirrors: np.ndarray, mirror_mat: np.ndarray, mirror_group: np.ndarray,
                      mirror_walls: np.ndarray, facet_face: np.ndarray, curv: np.ndarray | None = None,
                      mirror_panel: np.ndarray | None = None, rx_pol: np.ndarray | None = None,
                      carry: bool | None = None, divergence: bool | None = None) -> tuple[np.ndarray, ...]:
        """The triple-bounce paths through two faces of one box (:func:`double_image_facets`): (source
        facet (P,), TX-side points (P, 3), RX-side points (P, 3), amplitude (P,), bounce points and
        mirrors (P, 8)); the other arguments as in :meth:`images`."""
        if len(points) == 0 or len(mirrors) == 0:
            return (np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=complex),
                    np.zeros((0, 8)))
        tx, rx, carry = _polarisations(pol, rx_pol, carry)
        return double_image_facets(*self._facet_args(points, normals, tangents, du, dv, curv, mats, groups, origin),
                                   tx, rx, carry, MIRROR_DIVERGENCE if divergence is None else bool(divergence),
                                   self.k, self.tables, self.k2h2, REF_RCS_M2, _mirror_rows(mirrors),
                                   np.ascontiguousarray(mirror_mat, dtype=np.int64),
                                   np.ascontiguousarray(mirror_group, dtype=np.int64),
                                   np.ascontiguousarray(mirror_walls, dtype=np.bool_),
                                   _panels(mirror_panel, len(mirrors)),
                                   np.ascontiguousarray(facet_face, dtype=np.int64))

    @staticmethod
    def _facet_args(points, normals, tangents, du, dv, curv, mats, groups, origin) -> tuple:
        return (np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(normals, dtype=np.float64),
                np.ascontiguousarray(tangents, dtype=np.float64), np.ascontiguousarray(du, dtype=np.float64),
                np.ascontiguousarray(dv, dtype=np.float64), _curvatures(curv, len(points)),
                np.ascontiguousarray(mats, dtype=np.int64), np.ascontiguousarray(groups, dtype=np.int64),
                np.asarray(origin, dtype=np.float64))

    def one_way_db(self, mats: np.ndarray, slab_normals: np.ndarray, directions: np.ndarray,
                   pol: np.ndarray) -> np.ndarray:
        """(M,) one-way loss (dB) through slabs of surfaces ``mats`` with unit normals ``slab_normals``
        (M, 3) along unit ray directions ``directions`` (M, 3); inf for opaque surfaces."""
        return slab_losses(np.ascontiguousarray(mats, dtype=np.int64),
                           np.ascontiguousarray(slab_normals, dtype=np.float64),
                           np.ascontiguousarray(directions, dtype=np.float64), np.asarray(pol, dtype=np.float64),
                           self._t2, self.opaque)


def _mirror_rows(mirrors: np.ndarray) -> np.ndarray:
    """Mirror rows padded to MIRROR_COLS: rows of 12 (the oldest flat layout) get no warp, rows of 13 (one
    row per panel) their panel's own bow (offset 0, the half size along the warp axis)."""
    m = np.atleast_2d(np.asarray(mirrors, dtype=np.float64))
    if m.shape[1] == 12:
        m = np.column_stack([m[:, :11], np.zeros((len(m), 2))])
    if m.shape[1] == 13:
        m = np.column_stack([m, np.zeros(len(m)), np.where(m[:, 12] == 0.0, m[:, 9], m[:, 10])])
    if m.shape[1] != MIRROR_COLS:
        raise ValueError(f"mirror rows must have {MIRROR_COLS} columns (centre, normal, u, half sizes, warp, warp "
                         f"axis, warp offset, warp half size), got shape {m.shape}")
    return np.ascontiguousarray(m)


def _panels(mirror_panel: np.ndarray | None, n: int) -> np.ndarray:
    if mirror_panel is None:
        return np.arange(n, dtype=np.int64)
    p = np.ascontiguousarray(mirror_panel, dtype=np.int64)
    if p.shape != (n,):
        raise ValueError(f"mirror_panel must be ({n},), one panel id per mirror row, got shape {p.shape}")
    return p


def _polarisations(pol: np.ndarray, rx_pol: np.ndarray | None, carry: bool | None) -> tuple[np.ndarray, np.ndarray,
                                                                                          bool]:
    tx = np.asarray(pol, dtype=np.float64)
    rx = tx if rx_pol is None else np.asarray(rx_pol, dtype=np.float64)
    for name, v in (("pol", tx), ("rx_pol", rx)):
        if v.shape != (3,) or not np.isfinite(v).all() or np.linalg.norm(v) == 0:
            raise ValueError(f"{name} must be a finite non-zero 3-vector (a linear polarisation), got {v!r}")
    return tx, rx, POLARISATION_CARRIED if carry is None else bool(carry)


def _curvatures(curv: np.ndarray | None, n: int) -> np.ndarray:
    if curv is None:
        return np.zeros((n, 3))
    c = np.ascontiguousarray(curv, dtype=np.float64)
    if c.shape != (n, 3):
        raise ValueError(f"curv must be (N, 3) = ({n}, 3) facet curvatures, got shape {c.shape}")
    return c


@numba.njit(cache=True)
def slab_losses(mats: np.ndarray, normals: np.ndarray, dirs: np.ndarray, pol: np.ndarray, t2: np.ndarray,
                opaque: np.ndarray) -> np.ndarray:
    """(M,) one-way loss (dB) of each slab at its ray's incidence from the |T|^2 tables t2 (S, 2, N_COS)
    (TE, TM), the radar's field split into TE / TM on each plane of incidence; inf for opaque surfaces."""
    m = mats.shape[0]
    out = np.empty(m)
    n_cos = t2.shape[2]
    for i in range(m):
        s = mats[i]
        if opaque[s]:
            out[i] = np.inf
            continue
        nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
        dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
        ct = abs(nx * dx + ny * dy + nz * dz)
        te = _te_fraction(nx, ny, nz, dx, dy, dz, pol)
        x = ct * (n_cos - 1)
        j = min(int(x), n_cos - 2)
        f = x - j
        p_te = t2[s, 0, j] * (1 - f) + t2[s, 0, j + 1] * f
        p_tm = t2[s, 1, j] * (1 - f) + t2[s, 1, j + 1] * f
        out[i] = -10.0 * np.log10(max(te * p_te + (1 - te) * p_tm, 1e-30))
    return out


def face_mirror(centre: np.ndarray, rotation: np.ndarray, half: np.ndarray, axis: int, sign: float) -> np.ndarray:
    """(MIRROR_COLS,) mirror row of :func:`image_facets` for face ``sign`` * ``axis`` of a box geom (world
    centre, rotation (3, 3) columns = box axes, half sizes): its centre, outward normal, u axis, half
    extents, no warp."""
    a, b = [i for i in range(3) if i != axis]
    n = sign * rotation[:, axis]
    return np.concatenate([centre + half[axis] * n, n, rotation[:, a], [half[a], half[b], 0.0, 0.0, 0.0, half[a]]])
