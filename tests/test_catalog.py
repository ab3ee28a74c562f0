from __future__ import annotations

from muse_envs.objects import CATALOG, COLOURS, by_category
from muse_envs.sensors.materials import MATERIALS


def test_catalog_has_what_tasks_need():
    assert len(by_category("drink")) >= 2
    assert {s.name for s in by_category("covering")} >= {"towel", "clothes"}
    assert "phone" in CATALOG and "box" in CATALOG
    assert {"can", "shovel", "tape"} <= set(CATALOG)
    assert len(by_category("distractor")) >= 2


def test_catalog_entries_are_complete():
    for s in CATALOG.values():
        assert s.synonyms and s.colours and s.mass > 0 and len(s.size) == 3
        assert s.material in MATERIALS
        assert all(c in COLOURS for c in s.colours)
        if s.graspable:
            assert s.grasp is not None


def test_drink_mass_is_a_full_can():
    assert abs(CATALOG["can"].mass - 0.35) < 1e-9
