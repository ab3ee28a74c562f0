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

Gamma is the co-polarised reflection coefficient of the material's layer stack (``layered_response``:
Fresnel half-space, thin slab with its interference, or a slab over metal; metal is a perfect conductor
Gamma = -1) at the facet's incidence angle, for the radar's linear polarisation split into its TE and TM
parts on the plane of incidence. Transmission through slab walls comes from the same stack
(``one_way_loss_db``).

Single-bounce image paths (``image_facets``): a facet next to a large flat face (the table top, a box's
floor, a box's inner walls for the items in it) also echoes via that face. By the image method the path
radar -> facet -> face -> radar equals the facet's bistatic PO integral from the radar towards the radar's
mirror image, times the face's Gamma, when the specular point on the face lies inside it; the reverse path
(radar -> face -> facet -> radar) has the same amplitude by reciprocity and the mirrored TX / RX roles. An
item standing on a box floor thus forms the corner (dihedral) it physically is. Each pair is counted once:
the large face only mirrors (geometric optics); the facet carries the PO integral (the usual GO-PO split).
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
# usual choice. Only the TE / TM mix of each reflection depends on it.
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
def _gamma_co(tables: np.ndarray, mat: int, cos_t: float, te_frac: float) -> complex:
    """Co-polarised Gamma from a surface's tables at cos(theta), the TE share of the field te_frac."""
    x = min(max(cos_t, 0.0), 1.0) * (tables.shape[2] - 1)
    i = min(int(x), tables.shape[2] - 2)
    f = x - i
    te = tables[mat, 0, i] * (1 - f) + tables[mat, 0, i + 1] * f
    tm = tables[mat, 1, i] * (1 - f) + tables[mat, 1, i + 1] * f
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
def _po_facet(px: float, py: float, pz: float, n: np.ndarray, t: np.ndarray, du: float, dv: float,
              ax: float, ay: float, az: float, bx: float, by: float, bz: float, ra: float, rb: float,
              cu: float, cv: float, cg: float, k: float, lam: float, tables: np.ndarray, mat: int, k2h2: float,
              pol: np.ndarray) -> tuple[complex, float, complex]:
    """(coherent PO amplitude sqrt(sigma) in m, Beckmann g, the co-polarised Gamma at the bisector's
    incidence) of one facet for unit directions a (towards the transmitter, ``ra`` m away) and b (towards
    the receiver, ``rb`` m away); zeros unless the facet faces both.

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
        return 0j, 0.0, 0j
    hx, hy, hz = ax + bx, ay + by, az + bz
    hn = np.sqrt(hx * hx + hy * hy + hz * hz)
    cos_loc = (ca + cb) / max(hn, 1e-12)
    wx, wy, wz = n[1] * t[2] - n[2] * t[1], n[2] * t[0] - n[0] * t[2], n[0] * t[1] - n[1] * t[0]
    qu = k * (hx * t[0] + hy * t[1] + hz * t[2])
    qv = k * (hx * wx + hy * wy + hz * wz)
    te = _te_fraction(n[0], n[1], n[2], hx / hn, hy / hn, hz / hn, pol)
    gam = _gamma_co(tables, mat, cos_loc, te)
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
    amp = (2.0 * np.sqrt(np.pi) / lam) * gam * weighted
    return amp * np.exp(-0.5 * g), g, gam


@numba.njit(cache=True)
def facet_amplitudes(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                     dv: np.ndarray, curv: np.ndarray, mats: np.ndarray, phases: np.ndarray, origin: np.ndarray,
                     pol: np.ndarray, k: float, tables: np.ndarray, k2h2: np.ndarray,
                     ref_rcs_m2: float) -> np.ndarray:
    """(N,) complex monostatic echo amplitude of each facet (units sqrt(REF_RCS)): the coherent PO
    integral times the Beckmann factor, plus the diffuse Lambertian part with the facet's fixed phase.
    ``curv`` (N, 3): each facet's curvatures (1/m), normal along its tangent and along normal x tangent, and
    the tangent line's geodesic one (``_po_facet``)."""
    lam = 2 * np.pi / k
    n_pts = points.shape[0]
    out = np.zeros(n_pts, dtype=np.complex128)
    norm = 1.0 / np.sqrt(ref_rcs_m2)
    for i in range(n_pts):
        ax, ay, az = origin[0] - points[i, 0], origin[1] - points[i, 1], origin[2] - points[i, 2]
        r = np.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / r, ay / r, az / r
        m = mats[i]
        coh, g, gam = _po_facet(points[i, 0], points[i, 1], points[i, 2], normals[i], tangents[i], du[i], dv[i],
                                ax, ay, az, ax, ay, az, r, r, curv[i, 0], curv[i, 1], curv[i, 2], k, lam, tables, m,
                                k2h2[m], pol)
        if gam == 0j:
            continue  # faces away
        c = normals[i, 0] * ax + normals[i, 1] * ay + normals[i, 2] * az
        # Monostatic: the bisector is a itself, so the facet's Gamma is the diffuse part's too.
        rho_d = (gam.real * gam.real + gam.imag * gam.imag) * (1.0 - np.exp(-g))
        diff = np.sqrt(4.0 * rho_d * c * c * du[i] * dv[i]) * np.exp(1j * phases[i])
        out[i] = (coh + diff) * norm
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


@numba.njit(cache=True)
def image_facets(points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
                 dv: np.ndarray, curv: np.ndarray, mats: np.ndarray, groups: np.ndarray, origin: np.ndarray,
                 pol: np.ndarray,
                 k: float, tables: np.ndarray, k2h2: np.ndarray, ref_rcs_m2: float, mirrors: np.ndarray,
                 mirror_mat: np.ndarray, mirror_group: np.ndarray, mirror_walls: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Single-bounce image paths of the facets via flat mirror faces (``curv`` (N, 3): the facets'
    curvatures, as in :func:`facet_amplitudes`).

    ``mirrors`` (M, 12): centre (3), unit normal (3, the reflecting side), unit u axis (3), half sizes
    along u and along n x u, and a spare column; ``mirror_mat`` (M,) surface index; ``mirror_group`` (M,)
    the group (object) the face belongs to (-1: the table top); ``mirror_walls`` (M,) True for a box's
    inner wall, which mirrors only the facets of other groups (an item in the box), while floors and the
    table mirror every facet off their own plane. The table does not mirror where a box floor (a group's
    non-wall mirror within 2 cm of its plane) lies on it: there the floor's own stack (board on the table)
    is the reflector. Returns (source facet index (P,), TX-side point (P, 3), RX-side point
    (P, 3), amplitude (P,)) for the two orderings of every valid pair: radar -> facet -> face -> radar
    (TX side the facet, RX side its mirror image) and the reverse.
    """
    lam = 2 * np.pi / k
    norm = 1.0 / np.sqrt(ref_rcs_m2)
    n_pts, n_m = points.shape[0], mirrors.shape[0]
    cap = 2 * n_pts * max(n_m, 1)
    src = np.empty(cap, dtype=np.int64)
    txp = np.empty((cap, 3))
    rxp = np.empty((cap, 3))
    amp = np.empty(cap, dtype=np.complex128)
    cnt = 0
    for j in range(n_m):
        cx, cy, cz = mirrors[j, 0], mirrors[j, 1], mirrors[j, 2]
        mx, my, mz = mirrors[j, 3], mirrors[j, 4], mirrors[j, 5]
        ux, uy, uz = mirrors[j, 6], mirrors[j, 7], mirrors[j, 8]
        vx, vy, vz = my * uz - mz * uy, mz * ux - mx * uz, mx * uy - my * ux
        hu, hv = mirrors[j, 9], mirrors[j, 10]
        s_r = (origin[0] - cx) * mx + (origin[1] - cy) * my + (origin[2] - cz) * mz
        if s_r <= 0.0:
            continue  # the radar is behind this face
        for i in range(n_pts):
            if mirror_walls[j] and groups[i] == mirror_group[j]:
                continue
            s_p = (points[i, 0] - cx) * mx + (points[i, 1] - cy) * my + (points[i, 2] - cz) * mz
            if s_p <= 1e-4:
                continue  # on the face itself or behind it
            # Mirror image of the facet centre, and the specular point where image -> radar crosses the face.
            ix, iy, iz = points[i, 0] - 2 * s_p * mx, points[i, 1] - 2 * s_p * my, points[i, 2] - 2 * s_p * mz
            f = s_p / (s_p + s_r)
            xx, xy, xz = ix + f * (origin[0] - ix), iy + f * (origin[1] - iy), iz + f * (origin[2] - iz)
            du_ = (xx - cx) * ux + (xy - cy) * uy + (xz - cz) * uz
            dv_ = (xx - cx) * vx + (xy - cy) * vy + (xz - cz) * vz
            if abs(du_) > hu or abs(dv_) > hv:
                continue
            if mirror_group[j] < 0 and _under_a_floor(xx, xy, xz, mirrors, mirror_group, mirror_walls):
                continue  # a box floor lies on the table there: that floor's stack mirrors instead
            # a: facet -> radar; b: facet -> the radar's mirror image (= the facet's image -> radar, mirrored).
            ax, ay, az = origin[0] - points[i, 0], origin[1] - points[i, 1], origin[2] - points[i, 2]
            ra = np.sqrt(ax * ax + ay * ay + az * az)
            ax, ay, az = ax / ra, ay / ra, az / ra
            ox, oy, oz = origin[0] - 2 * s_r * mx, origin[1] - 2 * s_r * my, origin[2] - 2 * s_r * mz
            bx, by, bz = ox - points[i, 0], oy - points[i, 1], oz - points[i, 2]
            rb = np.sqrt(bx * bx + by * by + bz * bz)
            bx, by, bz = bx / rb, by / rb, bz / rb
            m = mats[i]
            coh, g, _ = _po_facet(points[i, 0], points[i, 1], points[i, 2], normals[i], tangents[i], du[i], dv[i],
                                  ax, ay, az, bx, by, bz, ra, rb, curv[i, 0], curv[i, 1], curv[i, 2], k, lam, tables, m,
                                  k2h2[m], pol)
            if coh == 0j:
                continue
            # The face's own reflection at its specular point: incidence along the image -> radar ray.
            dx, dy, dz = origin[0] - ix, origin[1] - iy, origin[2] - iz
            dn = np.sqrt(dx * dx + dy * dy + dz * dz)
            dx, dy, dz = dx / dn, dy / dn, dz / dn
            cm = dx * mx + dy * my + dz * mz
            te = _te_fraction(mx, my, mz, dx, dy, dz, pol)
            mm = mirror_mat[j]
            gm = _gamma_co(tables, mm, cm, te) * np.exp(-0.5 * k2h2[mm] * 4 * cm * cm)
            a_ = coh * gm * norm
            for order in range(2):
                src[cnt] = i
                for q in range(3):
                    p_q = points[i, q]
                    im_q = (ix, iy, iz)[q]
                    txp[cnt, q] = p_q if order == 0 else im_q
                    rxp[cnt, q] = im_q if order == 0 else p_q
                amp[cnt] = a_
                cnt += 1
    return src[:cnt], txp[:cnt], rxp[:cnt], amp[:cnt]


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
                   pol: np.ndarray, curv: np.ndarray | None = None) -> np.ndarray:
        """(N,) complex echo amplitude (units sqrt(REF_RCS_M2)) of world facets seen from ``origin``.
        ``curv`` (N, 3): each facet's normal curvatures along its tangent and normal x tangent and the
        tangent line's geodesic curvature (``geometry.facet_curvatures``); None: flat rectangles."""
        return facet_amplitudes(np.ascontiguousarray(points, dtype=np.float64),
                                np.ascontiguousarray(normals, dtype=np.float64),
                                np.ascontiguousarray(tangents, dtype=np.float64), np.ascontiguousarray(du),
                                np.ascontiguousarray(dv), _curvatures(curv, len(points)),
                                np.ascontiguousarray(mats, dtype=np.int64),
                                np.ascontiguousarray(phases, dtype=np.float64), np.asarray(origin, dtype=np.float64),
                                np.asarray(pol, dtype=np.float64), self.k, self.tables, self.k2h2, REF_RCS_M2)

    def images(self, points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, du: np.ndarray,
               dv: np.ndarray, mats: np.ndarray, groups: np.ndarray, origin: np.ndarray, pol: np.ndarray,
               mirrors: np.ndarray, mirror_mat: np.ndarray, mirror_group: np.ndarray, mirror_walls: np.ndarray,
               curv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(source facet (P,), TX-side points (P, 3), RX-side points (P, 3), amplitude (P,)) of the image
        paths via the mirror faces (:func:`image_facets`); ``curv`` as in :meth:`monostatic`."""
        if len(points) == 0 or len(mirrors) == 0:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=complex)
        return image_facets(np.ascontiguousarray(points, dtype=np.float64),
                            np.ascontiguousarray(normals, dtype=np.float64),
                            np.ascontiguousarray(tangents, dtype=np.float64), np.ascontiguousarray(du),
                            np.ascontiguousarray(dv), _curvatures(curv, len(points)),
                            np.ascontiguousarray(mats, dtype=np.int64),
                            np.ascontiguousarray(groups, dtype=np.int64), np.asarray(origin, dtype=np.float64),
                            np.asarray(pol, dtype=np.float64), self.k, self.tables, self.k2h2, REF_RCS_M2,
                            np.ascontiguousarray(mirrors, dtype=np.float64),
                            np.ascontiguousarray(mirror_mat, dtype=np.int64),
                            np.ascontiguousarray(mirror_group, dtype=np.int64),
                            np.ascontiguousarray(mirror_walls, dtype=np.bool_))

    def one_way_db(self, mats: np.ndarray, slab_normals: np.ndarray, directions: np.ndarray,
                   pol: np.ndarray) -> np.ndarray:
        """(M,) one-way loss (dB) through slabs of surfaces ``mats`` with unit normals ``slab_normals``
        (M, 3) along unit ray directions ``directions`` (M, 3); inf for opaque surfaces."""
        return slab_losses(np.ascontiguousarray(mats, dtype=np.int64),
                           np.ascontiguousarray(slab_normals, dtype=np.float64),
                           np.ascontiguousarray(directions, dtype=np.float64), np.asarray(pol, dtype=np.float64),
                           self._t2, self.opaque)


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
    """(12,) mirror row of :func:`image_facets` for face ``sign`` * ``axis`` of a box geom (world centre,
    rotation (3, 3) columns = box axes, half sizes): its centre, outward normal, u axis, half extents."""
    a, b = [i for i in range(3) if i != axis]
    n = sign * rotation[:, axis]
    return np.concatenate([centre + half[axis] * n, n, rotation[:, a], [half[a], half[b], 0.0]])
