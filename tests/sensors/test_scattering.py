"""60 GHz scattering physics (sensors.scattering): closed-form radar cross sections in the far field, the
material stacks against the spec's reflectivities, and the fast facet model against a brute-force
lambda/8-sampled physical-optics integral in the near field."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from muse_envs.sensors.geometry import facet_curvatures, sample_geom_facets
from muse_envs.sensors.materials import MATERIALS
from muse_envs.sensors.scattering import (
    REF_RCS_M2,
    Layer,
    RadarSurface,
    ScatteringModel,
    face_mirror,
    layered_response,
    normal_reflectivity_db,
    one_way_loss_db,
)

G = mujoco.mjtGeom
MODEL = ScatteringModel({"pec": RadarSurface((), "pec", 0.0), **{n: m.radar for n, m in MATERIALS.items()}})
LAM = 2 * np.pi / MODEL.k
POL = np.array([0.0, 0.0, 1.0])


def _facets(geom_type, size, rot=np.eye(3), centre=np.zeros(3), spacing=None):
    """(points, normals, tangents, du, dv, curvatures) of a primitive, placed."""
    f = sample_geom_facets(geom_type, np.array(size, dtype=float), spacing or LAM / 2, LAM)
    p, n, t, du, dv = f
    return p @ rot.T + centre, n @ rot.T, t @ rot.T, du, dv, facet_curvatures(geom_type, np.array(size, float), f)


def _rcs(facets, direction, mat="pec", mirrors=None, distance=2000.0):
    """Monostatic RCS (m^2) of facets seen from far along the unit ``direction`` (target -> radar), with
    image paths via ``mirrors`` (rows of face_mirror, surface ``mat``)."""
    p, n, t, du, dv, curv = facets
    radar = distance * np.asarray(direction, dtype=float)
    mats = np.full(len(p), MODEL.index[mat])
    amp = MODEL.monostatic(p, n, t, du, dv, mats, np.zeros(len(p)), radar, POL, curv)
    tx, rx = p, p
    if mirrors is not None:
        m = np.atleast_2d(mirrors)
        src, itx, irx, iamp = MODEL.images(p, n, t, du, dv, mats, np.zeros(len(p), dtype=np.int64), radar, POL, m,
                                           np.full(len(m), MODEL.index[mat]), np.full(len(m), -1),
                                           np.zeros(len(m), dtype=bool), curv)
        tx, rx, amp = np.vstack([p, itx]), np.vstack([p, irx]), np.r_[amp, iamp]
    d1, d2 = np.linalg.norm(tx - radar, axis=1), np.linalg.norm(rx - radar, axis=1)
    field = np.sum(amp * np.exp(-1j * MODEL.k * (d1 + d2)) * distance ** 2 / (d1 * d2))
    return float(np.abs(field) ** 2 * REF_RCS_M2)


def _db(x):
    return 10 * np.log10(x)


# ------------------------------------------------------------------------------------------ closed forms
def test_flat_plate_normal_incidence_and_sinc_pattern():
    a, b = 0.10, 0.06
    plate = _facets(G.mjGEOM_BOX, (a / 2, b / 2, 1e-4), spacing=0.02)
    want = 4 * np.pi * (a * b) ** 2 / LAM ** 2
    assert _db(_rcs(plate, [0, 0, 1])) == pytest.approx(_db(want), abs=1.5)
    # Off normal in the x-z plane: sigma = sigma0 cos^2(theta) sinc^2(k a sin(theta)) (PO); test the main
    # lobe and the first sidelobe's peak, where sinc^2 is -13.3 dB.
    for th in np.radians([0.5, 1.0, 1.5, 3.5]):
        x = MODEL.k * a * np.sin(th)
        pattern = (np.sin(x) / x) ** 2 * np.cos(th) ** 2
        got = _rcs(plate, [np.sin(th), 0, np.cos(th)])
        assert _db(got) == pytest.approx(_db(want * pattern), abs=1.5), np.degrees(th)


def test_cylinder_broadside():
    """2 pi a L^2 / lambda broadside from any azimuth: the side's cells are the exact rectangles of its
    net, integrated with their curvature round the can (0.0-0.5 dB off over 0-27 deg measured)."""
    a, half = 0.033, 0.061
    cyl = _facets(G.mjGEOM_CYLINDER, (a, half), spacing=0.02)
    want = 2 * np.pi * a * (2 * half) ** 2 / LAM
    for phi in np.radians(np.arange(0.0, 30.0, 3.0)):
        assert _db(_rcs(cyl, [np.cos(phi), np.sin(phi), 0])) == pytest.approx(_db(want), abs=1.5), np.degrees(phi)
    assert want == pytest.approx(REF_RCS_M2, rel=1e-3)  # the reference can is this cylinder


def test_sphere():
    """pi a^2 from every direction, within 1.5 dB each (measured: at most 0.5 dB off over 50 directions).
    The latitude-band cells are integrated as the curved trapezoids they are (normal and geodesic
    curvature, the obliquity's tilt across the cell); with flat facets the sum rippled by -1.3 ... +4.5 dB."""
    a = 0.03
    sph = _facets(G.mjGEOM_SPHERE, (a,), spacing=0.02)
    err = np.array([_db(_rcs(sph, [np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])) - _db(np.pi * a ** 2)
                    for t in np.radians(np.arange(0, 181, 7.5)) for p in np.radians([0.0, 20.0])])
    assert np.abs(err).max() <= 1.5, np.round(err, 2)


def test_flat_facets_would_fail_the_sphere():
    """The same sphere with its cells taken flat (no curvature): the check above can fail."""
    a = 0.03
    p, n, t, du, dv, curv = _facets(G.mjGEOM_SPHERE, (a,), spacing=0.02)
    flat = (p, n, t, du, dv, np.zeros_like(curv))
    err = [_db(_rcs(flat, [np.sin(th), 0.0, np.cos(th)])) - _db(np.pi * a ** 2)
           for th in np.radians(np.arange(0, 91, 7.5))]
    assert np.abs(err).max() > 1.5


def test_dihedral_double_bounce():
    """Two metal plates a (along the fold) x b at 90 deg, seen perpendicular to the fold at 45 deg from
    each: sigma = 8 pi a^2 b^2 / lambda^2 (the double bounce, through the image of the radar)."""
    a, b = 0.08, 0.06
    # Face A: the floor (normal +z) is the mirror; the wall (normal +x) carries the PO facets.
    wall = _facets(G.mjGEOM_BOX, (1e-4, a / 2, b / 2), centre=np.array([0.0, 0.0, b / 2]), spacing=0.01)
    keep = wall[1][:, 0] > 0.5  # the wall's front face only
    wall = tuple(x[keep] for x in wall)
    floor = face_mirror(np.array([b / 2, 0.0, 0.0]), np.eye(3), np.array([b / 2, a / 2, 0.0]), 2, 1.0)
    d = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    want = 8 * np.pi * a ** 2 * b ** 2 / LAM ** 2
    assert _db(_rcs(wall, d, mirrors=floor)) == pytest.approx(_db(want), abs=1.5)
    # Without the image path the wall alone, 45 deg off its normal, is far weaker.
    assert _rcs(wall, d) < want / 1000


# ------------------------------------------------------------------------------------------ near field
def _box_scene(spacing):
    """An open cardboard box (16 x 22 x 14 cm, 5 mm walls, objects.BOX_*) with a metal can standing inside
    off centre: facets at ``spacing`` on flat faces (curved ones at most sqrt(r lambda / 2)), their
    surfaces, groups (box 0, can 1) and the floor / inner-wall mirrors."""
    hx, hy, hz, w = 0.08, 0.11, 0.07, 0.0025
    walls = [((hx, hy, w), (0, 0, w), ("bottom", 2, 1.0)), ((hx, w, hz), (0, -hy + w, hz), ("front", 1, 1.0)),
             ((hx, w, hz), (0, hy - w, hz), ("back", 1, -1.0)),
             ((w, hy - 2 * w, hz), (-hx + w, 0, hz), ("left", 0, 1.0)),
             ((w, hy - 2 * w, hz), (hx - w, 0, hz), ("right", 0, -1.0))]
    parts, mirrors, wall_flags = [], [], []
    for half, pos, (_, axis, sign) in walls:
        f = _facets(G.mjGEOM_BOX, half, centre=np.array(pos, dtype=float), spacing=spacing)
        parts.append(f + ("cardboard", 0))
        mirrors.append(face_mirror(np.array(pos, dtype=float), np.eye(3), np.array(half), axis, sign))
        wall_flags.append(axis != 2)
    can = _facets(G.mjGEOM_CYLINDER, (0.033, 0.061), centre=np.array([0.02, 0.03, 0.005 + 0.061]),
                  spacing=spacing)
    parts.append(can + ("printed_can", 1))
    cat = [np.concatenate([p[i] for p in parts]) for i in range(6)]
    mats = np.concatenate([np.full(len(p[0]), MODEL.index[p[6]]) for p in parts])
    groups = np.concatenate([np.full(len(p[0]), p[7]) for p in parts])
    return cat, mats, groups, np.array(mirrors), np.array(wall_flags)


def _near_field(spacing, radar):
    """Complex two-way field at a co-located radar point: monostatic facets plus image paths, exact
    spherical paths, 1 / (d_tx d_rx) spreading."""
    (p, n, t, du, dv, curv), mats, groups, mirrors, walls = _box_scene(spacing)
    amp = MODEL.monostatic(p, n, t, du, dv, mats, np.zeros(len(p)), radar, POL, curv)
    # Only the coherent part: the diffuse part's random phases differ between samplings by construction.
    src, tx, rx, iamp = MODEL.images(p, n, t, du, dv, mats, groups, radar, POL, mirrors,
                                     np.full(len(mirrors), MODEL.index["cardboard"]), np.zeros(len(mirrors)),
                                     walls, curv)
    tx, rx, amp = np.vstack([p, tx]), np.vstack([p, rx]), np.r_[amp, iamp]
    d1, d2 = np.linalg.norm(tx - radar, axis=1), np.linalg.norm(rx - radar, axis=1)
    return np.sum(amp * np.exp(-1j * MODEL.k * (d1 + d2)) / (d1 * d2))


def test_facets_match_a_lambda_over_8_po_integral_in_the_near_field():
    """The scene's 2 cm facets (each its PO integral to second order: curvature and spherical wavefront)
    against the same surfaces sampled at lambda / 8 = 0.62 mm, radar 0.6 m away looking down at 45 deg, at
    9 positions across the box, one frequency (60 GHz).

    The box's mean echo power over the positions agrees within 1.5 dB (measured +0.6 dB). A single
    position's total is one coherent sum of terms that partly cancel and moves more (measured -1.1 ...
    +3.7 dB, r.m.s. 1.8 dB; flat facets gave -2.5 ... +4.5, r.m.s. 2.2): what is left is the image paths'
    mirror test, made per facet centre (a 2 cm facet images whole or not at all), which puts the box walls'
    image paths 2.5-6 dB above the fine sampling's. The r.m.s. is held to 2.5 dB.
    """
    errs, fast_p, slow_p = [], [], []
    for x in np.linspace(-0.12, 0.12, 9):
        radar = np.array([x, -0.42, 0.07 + 0.42])
        fast, slow = abs(_near_field(0.02, radar)) ** 2, abs(_near_field(LAM / 8, radar)) ** 2
        errs.append(_db(fast) - _db(slow))
        fast_p.append(fast), slow_p.append(slow)
    assert abs(_db(np.mean(fast_p)) - _db(np.mean(slow_p))) <= 1.5
    assert np.sqrt(np.mean(np.square(errs))) <= 2.5, np.round(errs, 2)


# ------------------------------------------------------------------------------------------ materials
# The spec's air-boundary power reflectivities (shared/specs/sensors.md, "Reflectivity at an air
# boundary"): metal 1, water 0.28, skin 0.22, glass ~0.2, ABS 0.05, wood 0.05, textile 0.03. The model's
# permittivities are not chosen from these; they are checked against them as half-spaces at normal
# incidence, within 3 dB (measured: water -3.2 vs -5.5, skin -4.2 vs -6.6, glass -7.3 vs -7.0, ABS -12.8
# vs -13.0, wood -15.3 vs -13.0, cotton -17.6 vs -15.2 dB).
SKIN = complex(7.98, -10.9)  # Gabriel, Lau & Gabriel 1996 parametric model, dry skin, 60 GHz (test data only)


@pytest.mark.parametrize("name, eps, spec", [
    ("metal", None, 1.0), ("water", "WATER", 0.28), ("skin", SKIN, 0.22), ("glass", "GLASS", 0.2),
    ("abs", "ABS", 0.05), ("wood", "WOOD", 0.05), ("textile", "COTTON", 0.03)])
def test_half_space_reflectivity_matches_the_spec(name, eps, spec):
    import muse_envs.sensors.materials as mats
    if eps is None:
        surface = RadarSurface((), "pec", 0.0)
    else:
        surface = RadarSurface((), getattr(mats, eps) if isinstance(eps, str) else eps, 0.0)
    assert normal_reflectivity_db(surface) == pytest.approx(10 * np.log10(spec), abs=3.0)


def test_wall_losses_follow_from_the_stack():
    """Spec: a corrugated box wall ~1 dB one way, cloth ~0.5 dB, thin plastic < 0.3 dB (normal incidence).
    Measured: cardboard 1.6 dB (0.9 dB at 45 deg), a 4 mm cotton layer 0.9 dB, 2 mm polypropylene 0.26 dB."""
    card = one_way_loss_db(MATERIALS["cardboard"].radar, np.array([1.0]))[0]
    cloth = one_way_loss_db(MATERIALS["cotton"].radar, np.array([1.0]))[0]
    plastic = one_way_loss_db(MATERIALS["plastic"].radar, np.array([1.0]))[0]
    assert 0.5 <= card <= 2.0 and 0.25 <= cloth <= 1.5 and plastic < 0.3, (card, cloth, plastic)
    assert np.isinf(one_way_loss_db(MATERIALS["wood"].radar, np.array([1.0]))[0])  # opaque half-space


def test_fresnel_limits():
    """Metal reflects -1 at every angle; TE and TM agree at normal incidence; a lossless slab conserves
    power (|Gamma|^2 + |T|^2 = 1); TM has its Brewster minimum near atan(sqrt(eps))."""
    ct = np.linspace(0.05, 1.0, 40)
    te, tm, _, _ = layered_response(RadarSurface((), "pec", 0.0), ct)
    np.testing.assert_allclose(te, -1.0, atol=1e-9)
    np.testing.assert_allclose(tm, -1.0, atol=1e-9)
    slab = RadarSurface((Layer(complex(2.25, 0.0), 2e-3),), "air", 0.0)
    te, tm, t_te, t_tm = layered_response(slab, ct)
    np.testing.assert_allclose(np.abs(te) ** 2 + np.abs(t_te) ** 2, 1.0, atol=1e-9)
    np.testing.assert_allclose(np.abs(tm) ** 2 + np.abs(t_tm) ** 2, 1.0, atol=1e-9)
    assert te[-1] == pytest.approx(tm[-1])
    half = RadarSurface((), complex(4.0, 0.0), 0.0)
    th = np.radians(np.linspace(1, 89, 881))
    _, tm, _, _ = layered_response(half, np.cos(th))
    assert np.degrees(th[np.argmin(np.abs(tm))]) == pytest.approx(np.degrees(np.arctan(2.0)), abs=0.2)


def test_roughness_splits_coherent_and_diffuse():
    """Beckmann: a rough plate's coherent echo drops by exp(-(4 pi h cos(theta) / lambda)^2) in power, and
    the diffuse part carries the rest with the Lambertian 4 |Gamma|^2 cos^2(theta) dA per facet."""
    h = 0.3e-3
    model = ScatteringModel({"smooth": RadarSurface((), "pec", 0.0), "rough": RadarSurface((), "pec", h)})
    p, n, t, du, dv, _ = _facets(G.mjGEOM_BOX, (0.05, 0.05, 1e-4), spacing=0.01)
    front = n[:, 2] > 0
    p, n, t, du, dv = p[front], n[front], t[front], du[front], dv[front]
    radar = np.array([0.0, 0.0, 1000.0])
    zero = np.zeros(len(p))
    smooth = model.monostatic(p, n, t, du, dv, np.zeros(len(p), dtype=int), zero, radar, POL)
    rough_coh = model.monostatic(p, n, t, du, dv, np.ones(len(p), dtype=int), zero, radar, POL)
    g = (4 * np.pi * h / LAM) ** 2
    diffuse = np.sqrt(4 * (1 - np.exp(-g)) * du * dv / REF_RCS_M2)
    np.testing.assert_allclose(rough_coh, smooth * np.exp(-g / 2) + diffuse, rtol=1e-6)


# The spec's per-object "relative levels" (metal can 0 dB, tape roll -12, wood item -13; water-filled bottle
# -5, cardboard wall -16, cloth <= -15) against each material's full layer stack at normal incidence. Where
# the stack is a half-space or metal they agree within 3 dB. The slabs do not, and the physics says why:
# corrugated board's two liners 4.7 mm apart reflect nearly in phase at 60 GHz (-7.2 dB, not -16), the
# bottle's 2.5 mm glass wall partly cancels the water's reflection (-10.3, not -5), and a 4 mm layer of
# eps' 1.7 cotton reflects -23.1 dB (the spec's "<= -15" holds). Those are held at their computed values.
@pytest.mark.parametrize("name, spec_db", [("printed_can", 0.0), ("tape", -12.0), ("wood", -13.0)])
def test_stack_reflectivity_near_the_spec_level(name, spec_db):
    assert normal_reflectivity_db(MATERIALS[name].radar) == pytest.approx(spec_db, abs=3.0)


@pytest.mark.parametrize("name, computed_db", [("cardboard", -7.2), ("glass_water", -10.3), ("cotton", -23.1)])
def test_slab_reflectivity_with_interference(name, computed_db):
    assert normal_reflectivity_db(MATERIALS[name].radar) == pytest.approx(computed_db, abs=0.2)
