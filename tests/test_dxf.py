"""DXF floor plans: the same masks as the equivalent TOML polygons, and exit 2 on bad drawings."""

from __future__ import annotations

import math
import textwrap

import ezdxf
import numpy as np
import pytest

from placement.dxf import region_around, thick_polyline, thick_segment
from placement.scenario import load
from placement.studies.cli import main

PAIRS = """
[[pairs]]
start = [1.75, 0.25]
target = [11.25, 7.75]
"""

# The plan every equivalence test draws: a closed wall polygon, a wall drawn as a LINE with a
# 1 m thickness, a glass pane on its own layer, and a block (a 1 x 1 pillar drawn at the
# block origin) inserted rotated by 90 degrees, scaled by 2 and moved to (11, 3).
TOML_POLYGONS = """
[[obstacles]]
polygon = [[2, 2], [4, 2], [4, 3], [2, 3]]

[[obstacles]]
# LINE (6, 1)-(6, 7), thickness 1: half a metre either side and beyond each end
polygon = [[5.5, 0.5], [6.5, 0.5], [6.5, 7.5], [5.5, 7.5]]

[[obstacles]]
polygon = [[8, 2], [9, 2], [9, 6], [8, 6]]
see_through = true

[[obstacles]]
# unit square (0,0)-(1,1) scaled by 2, rotated by 90 degrees about the origin, moved to (11, 3)
polygon = [[11, 3], [11, 5], [9, 5], [9, 3]]
"""


def _drawing(path, *, scale=1.0, insunits=6, extra=None):
    doc = ezdxf.new(units=insunits)
    msp = doc.modelspace()
    for name in ("A-WALL", "A-GLAZ", "A-ANNO"):
        doc.layers.add(name)

    def s(pts):
        return [(x * scale, y * scale) for x, y in pts]

    wall, glaz = {"layer": "A-WALL"}, {"layer": "A-GLAZ"}
    msp.add_lwpolyline(s([(2, 2), (4, 2), (4, 3), (2, 3)]), close=True, dxfattribs=wall)
    msp.add_line(*s([(6, 1), (6, 7)]), dxfattribs={"layer": "A-WALL"})
    msp.add_lwpolyline(s([(8, 2), (9, 2), (9, 6), (8, 6)]), close=True, dxfattribs=glaz)
    block = doc.blocks.new("PILLAR")
    # on layer 0: takes the INSERT's layer (the DXF convention)
    block.add_lwpolyline(s([(0, 0), (1, 0), (1, 1), (0, 1)]), close=True)
    msp.add_blockref(
        "PILLAR",
        s([(11, 3)])[0],
        dxfattribs={"layer": "A-WALL", "rotation": 90, "xscale": 2, "yscale": 2},
    )
    msp.add_text("Office 1", dxfattribs={"layer": "A-ANNO"}).set_placement(s([(1, 8)])[0])
    if extra is not None:
        extra(doc, msp)
    doc.saveas(path)
    return path


def _dxf_toml(tmp_path, floorplan: str, region: str = "xmin = 0\nxmax = 12\nymin = 0\nymax = 10\n"):
    f = tmp_path / "plan.toml"
    fp = textwrap.dedent(floorplan)
    f.write_text(f"[region]\ncell = 0.5\n{region}\n[floorplan]\n{fp}\n{PAIRS}")
    return f


FLOORPLAN = """
dxf = "plan.dxf"
walls = ["a-wall"]
glass = ["A-GLAZ"]
ignore = ["A-ANNO"]
wall_thickness = 1.0
"""


def _reference(tmp_path):
    f = tmp_path / "ref.toml"
    f.write_text(
        "[region]\ncell = 0.5\nxmin = 0\nxmax = 12\nymin = 0\nymax = 10\n" + TOML_POLYGONS + PAIRS
    )
    return load(f)


def test_dxf_masks_equal_the_toml_polygons(tmp_path):
    _drawing(tmp_path / "plan.dxf")
    got = load(_dxf_toml(tmp_path, FLOORPLAN))
    ref = _reference(tmp_path)
    assert ref.blocked.sum() > 0 and (ref.blocked & ~ref.opaque).sum() == 16  # the glass pane
    np.testing.assert_array_equal(got.blocked, ref.blocked)
    np.testing.assert_array_equal(got.opaque, ref.opaque)
    # the glass pane is see-through, everything else is not
    assert sum(o.see_through for o in got.obstacles) == 1


@pytest.mark.parametrize(
    ("insunits", "scale", "units"),
    [(4, 1000.0, None), (5, 100.0, None), (0, 1000.0, '"mm"'), (6, 1 / 0.3048, '"ft"')],
)
def test_units_scale_the_drawing_to_metres(tmp_path, insunits, scale, units):
    _drawing(tmp_path / "plan.dxf", scale=scale, insunits=insunits)
    fp = FLOORPLAN + (f"units = {units}\n" if units else "")
    got = load(_dxf_toml(tmp_path, fp))
    ref = _reference(tmp_path)
    np.testing.assert_array_equal(got.blocked, ref.blocked)
    np.testing.assert_array_equal(got.opaque, ref.opaque)


def test_region_defaults_to_the_extent_plus_margin(tmp_path):
    _drawing(tmp_path / "plan.dxf")
    f = _dxf_toml(tmp_path, FLOORPLAN + "margin = 0.3\n", region="")
    sc = load(f)
    # obstacles span x 2..11 (the pillar reaches 11), y 0.5..7.5 (the line wall with its
    # caps); grown by 0.3 and snapped outwards to the 0.5 m cell
    assert (sc.grid.xmin, sc.grid.xmax, sc.grid.ymin, sc.grid.ymax) == (1.5, 11.5, 0.0, 8.0)
    assert region_around((2, 11, 0.5, 7.5), 0.5, 0.3) == (1.5, 11.5, 0.0, 8.0)
    assert region_around((0.0, 1.0, 0.0, 1.0), 1.0, 0.0) == (0.0, 1.0, 0.0, 1.0)


def test_thick_segment_is_the_square_capped_rectangle():
    r = thick_segment((0, 0), (3, 4), 2.0)
    # corners: 1 unit back along (0.6, 0.8) and 1 unit across
    expect = np.array([[-0.6 + 0.8, -0.8 - 0.6], [3.6 + 0.8, 4.8 - 0.6], [3.6 - 0.8, 4.8 + 0.6],
                       [-0.6 - 0.8, -0.8 + 0.6]])
    np.testing.assert_allclose(r, expect, atol=1e-12)
    assert thick_segment((1, 1), (1, 1), 1.0) is None


def test_arc_and_circle_rasterise_like_the_analytic_shapes(tmp_path):
    def extra(doc, msp):
        msp.add_circle((3.5, 6), 1.0, dxfattribs={"layer": "A-WALL"})
        msp.add_arc((9, 7), 1.2, 0, 180, dxfattribs={"layer": "A-WALL"})

    _drawing(tmp_path / "plan.dxf", extra=extra)
    sc = load(_dxf_toml(tmp_path, FLOORPLAN))
    ref = _reference(tmp_path)
    X, Y = np.meshgrid(sc.grid.xc, sc.grid.yc)
    new = sc.blocked & ~ref.blocked
    disk = np.hypot(X - 3.5, Y - 6)
    # the flattened circle: inside a cell centre when the distance is clearly below the radius
    margin = 0.02  # chords lie within 1 % of a cell (0.005 m) of the curve
    assert np.all(new[disk < 1.0 - margin])
    assert not np.any(new[(disk > 1.0 + margin) & (disk < 1.5)])
    # the arc as a 1 m thick wall: |r - 1.2| <= 0.5 over the upper half (away from the caps)
    r = np.hypot(X - 9, Y - 7)
    upper = (Y > 7 + 0.6) & (np.abs(X - 9) < 3)
    band = np.abs(r - 1.2)
    assert np.all(new[upper & (band < 0.5 - margin)])
    assert not np.any(new[upper & (band > 0.5 + margin)])


# ------------------------------------------------------------------ bad drawings: exit 2
def _fails(capsys, path, *needles):
    code = main(["evaluate", str(path)])
    out = capsys.readouterr()
    assert code == 2, out.err
    assert out.out == ""
    for n in needles:
        assert n in out.err, out.err
    return out.err


def test_empty_layer_exits_2_naming_file_and_layer(tmp_path, capsys):
    _drawing(tmp_path / "plan.dxf")
    two = FLOORPLAN.replace('glass = ["A-GLAZ"]', 'glass = ["A-GLAZ", "GLASS-2"]')
    f = _dxf_toml(tmp_path, two)
    _fails(capsys, f, "plan.dxf", "'GLASS-2'", "floorplan.glass")


def test_unknown_unit_exits_2(tmp_path, capsys):
    _drawing(tmp_path / "plan.dxf")
    f = _dxf_toml(tmp_path, FLOORPLAN + 'units = "furlong"\n')
    _fails(capsys, f, "plan.dxf", "furlong", "floorplan.units")


def test_unitless_drawing_without_units_exits_2(tmp_path, capsys):
    _drawing(tmp_path / "plan.dxf", insunits=0)
    f = _dxf_toml(tmp_path, FLOORPLAN)
    _fails(capsys, f, "plan.dxf", "$INSUNITS = 0", "floorplan.units")


def test_drawing_outside_the_region_exits_2(tmp_path, capsys):
    _drawing(tmp_path / "plan.dxf")
    f = _dxf_toml(tmp_path, FLOORPLAN, region="xmin = 0\nxmax = 9\nymin = 0\nymax = 10\n")
    _fails(capsys, f, "plan.dxf", "'A-WALL'", "outside the region")


def test_unlisted_layer_and_missing_thickness_exit_2(tmp_path, capsys):
    _drawing(tmp_path / "plan.dxf")
    _fails(capsys, _dxf_toml(tmp_path, FLOORPLAN.replace('ignore = ["A-ANNO"]', "")),
           "plan.dxf", "'A-ANNO'", "not listed")
    _fails(capsys, _dxf_toml(tmp_path, FLOORPLAN.replace("wall_thickness = 1.0", "")),
           "plan.dxf", "'A-WALL'", "wall_thickness")


def test_missing_and_broken_files_exit_2(tmp_path, capsys):
    _fails(capsys, _dxf_toml(tmp_path, FLOORPLAN), "plan.dxf", "no such DXF file")
    (tmp_path / "plan.dxf").write_text("this is not a drawing\n")
    _fails(capsys, _dxf_toml(tmp_path, FLOORPLAN), "plan.dxf", "floorplan.dxf")


def test_self_intersecting_closed_polyline_exits_2(tmp_path, capsys):
    def extra(doc, msp):
        msp.add_lwpolyline([(1, 8), (3, 9), (3, 8), (1, 9)], close=True,
                           dxfattribs={"layer": "A-WALL"})

    _drawing(tmp_path / "plan.dxf", extra=extra)
    _fails(capsys, _dxf_toml(tmp_path, FLOORPLAN), "plan.dxf", "'A-WALL'", "intersects itself")


def test_builtin_dxf_scenario_matches_its_generator(tmp_path):
    from placement.scenarios import builtin_path
    from placement.scenarios.make_sample_dxf import write_sample

    sc = load("dxf-office")
    assert sc.blocked.any() and (sc.blocked & ~sc.opaque).any()  # walls and glazing
    # the committed drawing is what the generator writes today
    fresh = tmp_path / "sample.dxf"
    write_sample(fresh)
    toml = builtin_path("dxf-office").read_text().replace(
        'dxf = "dxf-office.dxf"', f'dxf = "{fresh.as_posix()}"'
    )
    (tmp_path / "s.toml").write_text(toml)
    again = load(tmp_path / "s.toml")
    np.testing.assert_array_equal(again.blocked, sc.blocked)
    np.testing.assert_array_equal(again.opaque, sc.opaque)
    assert math.isclose(sc.grid.cell, again.grid.cell)


def test_thick_polyline_has_mitred_corners_and_capped_ends():
    from placement.floorplan import rasterize_polygons
    from placement.grid import Grid

    grid = Grid.from_extent(-2, 7, -2, 6, 0.25)
    got, _ = rasterize_polygons(grid, thick_polyline([(0, 0), (4, 0), (4, 3)], 1.0))
    # a right-angled L, 1 m wide: two capped rectangles (the mitre is the square corner)
    ref, _ = rasterize_polygons(
        grid,
        [[(-0.5, -0.5), (4.5, -0.5), (4.5, 0.5), (-0.5, 0.5)],
         [(3.5, -0.5), (4.5, -0.5), (4.5, 3.5), (3.5, 3.5)]],
    )
    np.testing.assert_array_equal(got, ref)
    # a hairpin (sharper than 120 degrees) is bevelled: no piece reaches past the vertex by
    # more than half the thickness
    pieces = thick_polyline([(0, 0), (4, 0), (0, 0.2)], 1.0)
    assert max(float(np.max(q[:, 0])) for q in pieces) <= 4.5 + 1e-12


def test_minsert_array_explodes_every_copy(tmp_path):
    def extra(doc, msp):
        # a 2 x 3 array (rows x columns) of 0.5 m column blocks, 1 m apart, from (1, 8)
        col = doc.blocks.new("COL")
        col.add_lwpolyline([(0, 0), (0.5, 0), (0.5, 0.5), (0, 0.5)], close=True)
        ins = msp.add_blockref("COL", (1, 8), dxfattribs={"layer": "A-WALL"})
        ins.grid(size=(2, 3), spacing=(1, 1))

    _drawing(tmp_path / "plan.dxf", extra=extra)
    sc = load(_dxf_toml(tmp_path, FLOORPLAN))
    ref = _reference(tmp_path)
    want = np.zeros_like(ref.blocked)
    for r in range(2):
        for c in range(3):
            iy, ix = sc.grid.cell_of(1 + c + 0.25, 8 + r + 0.25)
            want[iy, ix] = True  # each 0.5 m square covers exactly one cell centre
    np.testing.assert_array_equal(sc.blocked & ~ref.blocked, want)


def test_wall_thickness_below_a_cell_exits_2(tmp_path, capsys):
    # 0.3 m walls on a 0.5 m grid: a line at x = 6 would cover x 5.85..6.15, between the
    # centres 5.75 and 6.25, and block nothing
    _drawing(tmp_path / "plan.dxf")
    f = _dxf_toml(tmp_path, FLOORPLAN.replace("wall_thickness = 1.0", "wall_thickness = 0.3"))
    _fails(capsys, f, "floorplan.wall_thickness", "thinner than the cell")


def test_mirrored_entities_are_read_in_world_coordinates(tmp_path):
    # CAD programs write mirrored shapes with extrusion (0, 0, -1): their own coordinates
    # (OCS) have x reversed. This square at OCS x -5..-4 is at world x 4..5.
    def extra(doc, msp):
        msp.add_lwpolyline([(-5, 8), (-4, 8), (-4, 9), (-5, 9)], close=True,
                           dxfattribs={"layer": "A-WALL", "extrusion": (0, 0, -1)})

    _drawing(tmp_path / "plan.dxf", extra=extra)
    sc = load(_dxf_toml(tmp_path, FLOORPLAN))
    ref = _reference(tmp_path)
    want = np.zeros_like(ref.blocked)
    X, Y = np.meshgrid(sc.grid.xc, sc.grid.yc)
    want[(X > 4) & (X < 5) & (Y > 8) & (Y < 9)] = True
    np.testing.assert_array_equal(sc.blocked & ~ref.blocked, want)


def test_wide_polyline_uses_its_own_width_with_flush_ends(tmp_path, capsys):
    def extra(doc, msp):
        # a wide polyline (CAD's way to draw a thick wall), no wall_thickness needed for it
        msp.add_lwpolyline([(1, 8), (5, 8), (5, 9.5)], dxfattribs={"layer": "A-WALL",
                                                                   "const_width": 1.0})

    _drawing(tmp_path / "plan.dxf", extra=extra)
    sc = load(_dxf_toml(tmp_path, FLOORPLAN))
    ref = _reference(tmp_path)
    X, Y = np.meshgrid(sc.grid.xc, sc.grid.yc)
    # 1 m wide, ends flush at x = 1 and y = 9.5, the corner filled by the mitre
    want = ((X > 1) & (X < 5.5) & (Y > 7.5) & (Y < 8.5)) | (
        (X > 4.5) & (X < 5.5) & (Y > 7.5) & (Y < 9.5)
    )
    np.testing.assert_array_equal(sc.blocked & ~ref.blocked, want)
    # a width below the cell is refused, naming the layer
    def thin(doc, msp):
        msp.add_lwpolyline([(1, 8), (5, 8)], dxfattribs={"layer": "A-WALL", "const_width": 0.2})

    _drawing(tmp_path / "plan.dxf", extra=thin)
    _fails(capsys, _dxf_toml(tmp_path, FLOORPLAN), "plan.dxf", "'A-WALL'", "thinner than a cell")
