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
    Measured: the nominal board 0.6 dB, a 4 mm cotton layer 0.9 dB, 2 mm polypropylene 0.26 dB."""
    card = one_way_loss_db(MATERIALS["cardboard"].radar, np.array([1.0]))[0]
    cloth = one_way_loss_db(MATERIALS["cotton"].radar, np.array([1.0]))[0]
    plastic = one_way_loss_db(MATERIALS["plastic"].radar, np.array([1.0]))[0]
    assert 0.3 <= card <= 2.0 and 0.25 <= cloth <= 1.5 and plastic < 0.3, (card, cloth, plastic)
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
# the bottle's 2.5 mm glass wall partly cancels the water's reflection (-10.3, not -5), and a 4 mm layer of
# eps' 1.7 cotton reflects -23.1 dB (the spec's "<= -15" holds). Those are held at their computed values.
# Corrugated board is a slab whose echo swings with its thickness: see the band- and thickness-averaged
# test below (the nominal board, every range's middle, reflects -17.5 dB at 60 GHz).
@pytest.mark.parametrize("name, spec_db", [("printed_can", 0.0), ("tape", -12.0), ("wood", -13.0)])
def test_stack_reflectivity_near_the_spec_level(name, spec_db):
    assert normal_reflectivity_db(MATERIALS[name].radar) == pytest.approx(spec_db, abs=3.0)


@pytest.mark.parametrize("name, computed_db", [("cardboard", -17.5), ("glass_water", -10.3), ("cotton", -23.1)])
def test_slab_reflectivity_with_interference(name, computed_db):
    assert normal_reflectivity_db(MATERIALS[name].radar) == pytest.approx(computed_db, abs=0.2)


def _board_draws():
    """C-flute boards over their cited ranges (materials.*_CALIPER_M, FLUTE_PITCH_M): a grid of liner and
    combined calipers, the medium and pitch at their middles and ends."""
    from muse_envs.sensors import materials as mt
    for liner in np.linspace(*mt.LINER_CALIPER_M, 5):
        for caliper in np.linspace(*mt.BOARD_CALIPER_M, 25):
            for medium, pitch in zip(mt.MEDIUM_CALIPER_M, mt.FLUTE_PITCH_M[::-1]):
                yield mt.corrugated_board(liner, caliper, medium, pitch)


def test_board_reflection_band_and_thickness_averaged_is_the_spec_level():
    """The spec's relative level for a cardboard wall, -16 dB: the C-flute stack with ITU-R P.2040-3's
    cellulose liners (1.99 - 0.113j at 60 GHz, recomputed at each frequency), its power reflection at normal
    incidence averaged over the radar's 58-62 GHz sweep and the boards' cited calipers, within 3 dB
    (measured -15.5 dB). One board is anywhere from -43 to -9 dB (the liners' two echoes in or out of
    phase): the average, not a single board, is the material's level. The previous fixed 5.0 mm stack of
    2.5 - 0.15j liners (materials.DENSE_BOARD, still reachable: the upper bound at normal incidence) sat on a
    resonance at -7.2 dB."""
    from muse_envs.sensors import materials as mt
    from muse_envs.sensors.scattering import itu_p2040_permittivity
    powers = []
    for layers in _board_draws():
        for f in np.linspace(58e9, 62e9, 9):
            eps = itu_p2040_permittivity(1.99, 0.0, 0.0047, 1.0718, f)
            stack = tuple(Layer(eps if lay.eps == mt.LINER else 1 + (lay.eps - 1) * (eps - 1) / (mt.LINER - 1),
                                lay.thickness_m) for lay in layers)
            g, _, _, _ = layered_response(RadarSurface(stack, "air", 0.0), np.array([1.0]), f)
            powers.append(abs(g[0]) ** 2)
    powers = np.array(powers)
    assert 10 * np.log10(powers.mean()) == pytest.approx(-16.0, abs=3.0)
    assert 10 * np.log10(powers.min()) < -30 and 10 * np.log10(powers.max()) > -10  # the thickness resonance
    assert mt.LINER == pytest.approx(complex(1.99, -0.113), abs=1e-3)
    assert normal_reflectivity_db(RadarSurface(mt.DENSE_BOARD, "air", 0.0)) == pytest.approx(-7.2, abs=0.2)


def test_board_wall_loss_is_in_its_cited_range():
    """The spec: "paperboard loses about 0.6 dB/mm; DEFAULT a corrugated box wall 1 dB one way". A C-flute
    wall holds 0.6-1.0 mm of paper (two liners, the medium times its take-up), so 0.35-0.6 dB of absorption
    plus its reflection: one-way loss at normal incidence, averaged over the cited calipers at 60 GHz, in
    0.3-1.0 dB (measured 0.64 dB; 0.4-1.1 dB per board), every board under 1.5 dB."""
    losses = np.array([one_way_loss_db(RadarSurface(layers, "air", 0.0), np.array([1.0]))[0]
                       for layers in _board_draws()])
    mean = -10 * np.log10(np.mean(10 ** (-losses / 10)))
    assert 0.3 <= mean <= 1.0 and losses.max() < 1.5, (mean, losses.max())


def test_flute_take_up_of_a_sine():
    """The medium's take-up factor is the arc length of its sine over one pitch: 1 for a flat medium,
    (the complete elliptic integral) 1.2160 for a slope amplitude of 1 (2 pi A = P)."""
    from muse_envs.sensors.materials import flute_take_up
    assert flute_take_up(7.8e-3, 0.2e-3, 0.2e-3) == pytest.approx(1.0)
    p = 7.8e-3
    assert flute_take_up(p, 2 * p / (2 * np.pi) + 0.2e-3, 0.2e-3) == pytest.approx(1.2160, abs=1e-3)
    with pytest.raises(ValueError, match="fluting layer"):
        from muse_envs.sensors.materials import corrugated_board
        corrugated_board(2e-3, 3.6e-3, 0.2e-3, 7.8e-3)


# ------------------------------------------------------------------------------------------ polarisation
# The field is carried from bounce to bounce (scattering.POLARISATION_CARRIED): each reflection splits it
# into TE / TM on its own plane of incidence. Checked here against closed forms and a per-bounce Fresnel
# calculation written out below, independently of layered_response's transmission-line matrices.
EPS_DIEL = complex(4.0, -0.4)  # a lossy dielectric half-space (test data): Brewster near 63 deg
POL_MODEL = ScatteringModel({"pec": RadarSurface((), "pec", 0.0), "diel": RadarSurface((), EPS_DIEL, 0.0)})


def _fresnel_half_space(eps, theta):
    """Textbook Fresnel coefficients of a half-space for the tangential E field (a conductor gives -1 for
    both): r_TE = (cos - kz) / (cos + kz), r_TM = (kz - eps cos) / (kz + eps cos), kz = sqrt(eps - sin^2)."""
    c = np.cos(theta)
    kz = np.sqrt(eps - np.sin(theta) ** 2 + 0j)
    kz = -kz if kz.imag > 0 else kz
    return (c - kz) / (c + kz), (kz - eps * c) / (kz + eps * c)


def _dihedral_field(direction, mat, pol, rx_pol=None, carry=True, distance=2000.0):
    """Far-field complex amplitude (sqrt(m^2)) of a dihedral: a wall x = 0 (normal +x, PO facets, 8 x 6
    cm) standing on a floor z = 0 (the mirror), both of surface ``mat``, the fold along y."""
    a, b = 0.08, 0.06
    p, n, t, du, dv, curv = _facets(G.mjGEOM_BOX, (1e-4, a / 2, b / 2), centre=np.array([0.0, 0.0, b / 2]),
                                    spacing=0.01)
    keep = n[:, 0] > 0.5
    p, n, t, du, dv, curv = p[keep], n[keep], t[keep], du[keep], dv[keep], curv[keep]
    floor = face_mirror(np.array([b / 2, 0.0, 0.0]), np.eye(3), np.array([b / 2, a / 2, 0.0]), 2, 1.0)[None]
    radar = distance * np.asarray(direction, dtype=float)
    mats = np.full(len(p), POL_MODEL.index[mat])
    amp = POL_MODEL.monostatic(p, n, t, du, dv, mats, np.zeros(len(p)), radar, pol, curv, rx_pol=rx_pol, carry=carry)
    _, itx, irx, iamp = POL_MODEL.images(p, n, t, du, dv, mats, np.zeros(len(p), dtype=np.int64), radar, pol, floor,
                                         mats[:1], np.full(1, -1), np.zeros(1, dtype=bool), curv, rx_pol=rx_pol,
                                         carry=carry)
    tx, rx, amp = np.vstack([p, itx]), np.vstack([p, irx]), np.r_[amp, iamp]
    d1, d2 = np.linalg.norm(tx - radar, axis=1), np.linalg.norm(rx - radar, axis=1)
    return np.sum(amp * np.exp(-1j * POL_MODEL.k * (d1 + d2)) * distance ** 2 / (d1 * d2)) * np.sqrt(REF_RCS_M2)


def test_monostatic_facets_are_the_same_with_the_field_carried():
    """A single monostatic facet's co-polarised echo is Gamma_TE c^2 + Gamma_TM (1 - c^2) either way (the
    vector PO currents reduce to it): random dielectric facets agree to rounding."""
    rng = np.random.default_rng(5)
    p = rng.uniform(-0.1, 0.1, (200, 3))
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = np.cross(n, rng.normal(size=(200, 3)))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n[:, 2] = np.abs(n[:, 2]) + 0.3  # facing the radar above
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t -= np.sum(t * n, axis=1, keepdims=True) * n
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    side = np.full(200, 0.01)
    mats = np.full(200, POL_MODEL.index["diel"])
    radar = np.array([0.1, -0.2, 0.8])
    pol = np.array([0.3, 0.8, 0.2])
    new = POL_MODEL.monostatic(p, n, t, side, side, mats, np.zeros(200), radar, pol, carry=True)
    old = POL_MODEL.monostatic(p, n, t, side, side, mats, np.zeros(200), radar, pol, carry=False)
    assert np.abs(new).min() > 0
    np.testing.assert_allclose(new, old, rtol=1e-9, atol=1e-15)


def test_metal_dihedral_keeps_its_closed_form_in_both_polarisations():
    """8 pi a^2 b^2 / lambda^2 for E along the fold and across it (a conductor's dihedral does not care)."""
    d = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    want = 8 * np.pi * 0.08 ** 2 * 0.06 ** 2 / LAM ** 2
    for pol in (np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 1.0]) / np.sqrt(2)):
        assert _db(abs(_dihedral_field(d, "pec", pol)) ** 2) == pytest.approx(_db(want), abs=1.0)


def test_dihedral_rotated_45_deg_turns_the_polarisation():
    """A metal dihedral rotated 45 deg about the line of sight (here: the radar's E field at 45 deg to the
    fold) returns the field turned by 90 deg: two reflections reverse the component across the fold and
    keep the one along it, so the co-polarised return vanishes and the cross-polarised one carries the
    whole 8 pi a^2 b^2 / lambda^2 (measured -66 dB and 0.0 dB). Re-using the radar's field at each bounce
    (the previous model) cannot see it: its co-polarised return stays whole."""
    d = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    along, across = np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 1.0]) / np.sqrt(2)
    co, cross = (along + across) / np.sqrt(2), (along - across) / np.sqrt(2)
    want = 8 * np.pi * 0.08 ** 2 * 0.06 ** 2 / LAM ** 2
    assert abs(_dihedral_field(d, "pec", co)) ** 2 < want / 1000
    assert _db(abs(_dihedral_field(d, "pec", co, rx_pol=cross)) ** 2) == pytest.approx(_db(want), abs=1.0)
    assert _db(abs(_dihedral_field(d, "pec", co, carry=False)) ** 2) == pytest.approx(_db(want), abs=1.0)


def test_dielectric_dihedral_matches_a_per_bounce_fresnel_calculation():
    """A dielectric dihedral seen 30 deg above its floor (perpendicular to the fold): the floor is met at
    60 deg (near the eps = 4 - 0.4j Brewster angle, TM almost gone), the wall at 30 deg. Against the same
    dihedral in metal, E along the fold (TE on both faces) returns r_TE(60) r_TE(30), E across it r_TM(60)
    r_TM(30) (the textbook half-space formulas above), and E at 45 deg the half-sum of the two channels
    (no cross terms: each bounce's own TE / TM split). Measured within 1 % (the reflection tables'
    interpolation); the previous model (radar's field and the bisector's angle at every bounce) was 13 %
    low in TE and 22 % high in TM."""
    phi = np.radians(30.0)
    d = np.array([np.cos(phi), 0.0, np.sin(phi)])
    along, across = np.array([0.0, 1.0, 0.0]), np.array([-np.sin(phi), 0.0, np.cos(phi)])
    te_f, tm_f = _fresnel_half_space(EPS_DIEL, np.pi / 2 - phi)
    te_w, tm_w = _fresnel_half_space(EPS_DIEL, phi)
    metal_te, metal_tm = _dihedral_field(d, "pec", along), _dihedral_field(d, "pec", across)
    diel_te, diel_tm = _dihedral_field(d, "diel", along), _dihedral_field(d, "diel", across)
    assert diel_te / metal_te == pytest.approx(te_f * te_w, rel=0.02)
    assert diel_tm / metal_tm == pytest.approx(tm_f * tm_w, rel=0.03)
    mixed = _dihedral_field(d, "diel", (along + across) / np.sqrt(2))
    assert mixed == pytest.approx(0.5 * (metal_te * te_f * te_w + metal_tm * tm_f * tm_w), rel=0.02)
    old = _dihedral_field(d, "diel", along, carry=False)
    assert abs(old / metal_te - te_f * te_w) > 0.05 * abs(te_f * te_w)


# ------------------------------------------------------------------------------------------ divergence
def _bowed_mirror_po(w, axis_deg, source, observer, half=0.25):
    """(PO field, GO field with the divergence factor, the factor) of a point source reflected by a bowed
    metal plate z = w (S^2 - s^2) / 2, s along the in-plane axis at axis_deg from x, S = half.

    PO: the Kirchhoff integral of the plate's currents, U = -(j k / 2 pi) int (n.a_s + n.a_o) / 2
    exp(-j k (R_s + R_o)) / (R_s R_o) dA, sampled at lambda / 8 over the plate (a smooth taper beyond 55 %
    of the half size removes the edge diffraction; the specular point's Fresnel zone is ~4 cm). GO: the
    kernel's specular point (scattering._specular) and -DF exp(-j k L) / L."""
    from muse_envs.sensors.scattering import _specular, _spreading
    e = np.array([np.cos(np.radians(axis_deg)), np.sin(np.radians(axis_deg)), 0.0])
    row = np.zeros(15)
    row[3:6], row[6:9], row[9], row[10], row[11], row[14] = (0, 0, 1), e, half, half, w, half
    ok, x, _, nl = _specular(row[None], 0, *source, *observer)
    assert ok
    df = _spreading(source, x[None].copy(), nl[None].copy(), np.array([w]), e[None].copy(), observer)
    length = np.linalg.norm(source - x) + np.linalg.norm(observer - x)
    go = -df * np.exp(-1j * MODEL.k * length) / length
    h = LAM / 8
    g = np.arange(-half, half, h) + h / 2
    po = 0j
    for xs in np.array_split(g, 20):
        gx, gy = np.meshgrid(xs, g, indexing="ij")
        s = gx * e[0] + gy * e[1]
        pts = np.stack([gx, gy, 0.5 * w * (half ** 2 - s ** 2)], axis=-1)
        nrm = np.stack([w * s * e[0], w * s * e[1], np.ones_like(gx)], axis=-1)
        jac = np.linalg.norm(nrm, axis=-1)
        nrm /= jac[..., None]
        r1v, r2v = source - pts, observer - pts
        r1, r2 = np.linalg.norm(r1v, axis=-1), np.linalg.norm(r2v, axis=-1)
        obl = 0.5 * ((nrm * r1v).sum(-1) / r1 + (nrm * r2v).sum(-1) / r2)
        rr = np.hypot(gx - x[0], gy - x[1])
        win = np.clip((0.95 * half - rr) / (0.4 * half), 0.0, 1.0)
        win = np.sin(0.5 * np.pi * win) ** 2
        po += np.sum(win * obl * np.exp(-1j * MODEL.k * (r1 + r2)) / (r1 * r2) * jac) * h * h
    return -(1j * MODEL.k / (2 * np.pi)) * po, go, df


@pytest.mark.parametrize("w, axis_deg", [(1.0, 0.0), (-1.0, 0.0), (0.55, 30.0), (-0.55, 40.0), (-0.55, 90.0)])
def test_bowed_mirror_divergence_factor_matches_physical_optics(w, axis_deg):
    """A bowed metal mirror's reflection of a point source (0.5 m and 0.4 m away, 40-55 deg incidence):
    geometrical optics with the divergence factor (scattering._spreading) against the plate's PO integral,
    within 0.2 dB (measured 0.00-0.04 dB) for bows up to twice TAPPI's 0.55 1/m, convex (w > 0: the wave
    spreads, -0.9 to -1.4 dB here) and concave (it focuses, +1.2 to +3.4 dB), the bow's axis along, across
    and oblique to the plane of incidence."""
    po, go, df = _bowed_mirror_po(w, axis_deg, np.array([-0.25, 0.05, 0.45]), np.array([0.2, -0.1, 0.35]))
    assert 20 * np.log10(abs(po) / abs(go)) == pytest.approx(0.0, abs=0.2)
    assert abs(20 * np.log10(abs(df))) > 0.8  # the factor matters at these bows
