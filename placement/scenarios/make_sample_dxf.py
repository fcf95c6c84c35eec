"""Writes ``dxf-office.dxf``, the sample CAD floor plan behind the ``dxf-office`` scenario.

Run ``python -m placement.scenarios.make_sample_dxf`` to regenerate the committed file (a test
checks that it still matches). The drawing is laid out the way an architect's DXF usually is:
millimetres (``$INSUNITS = 4``), the AIA-style layers ``A-WALL`` (outer walls as closed
300 mm polylines, partitions as single lines), ``A-GLAZ`` (300 mm closed polylines: the
meeting room's glass front and a glazed lobby screen), ``S-COLS`` (round columns), ``A-DOOR``
(door blocks: leaf and swing arc, inserted rotated), ``A-FURN`` (desk blocks) and ``A-ANNO``
(room names). The scenario lists
``A-DOOR``, ``A-FURN`` and ``A-ANNO`` as ignored: doors are openings, desks are low.

The building is 20 m x 12 m: offices south of an east-west corridor, a glass meeting room, an
open-plan area and a server room north of it, a main entrance in the south wall, a side door in
the west wall and an emergency exit in the east wall.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["write_sample"]

MM = 1000.0  # drawing units per metre


def _mm(pts):
    return [(x * MM, y * MM) for x, y in pts]


def write_sample(path) -> Path:
    """Write the sample plan to ``path`` and return it (the same geometry on every run)."""
    import ezdxf

    doc = ezdxf.new("R2010", units=4)  # 4 = millimetres
    for name, colour in (
        ("A-WALL", 7),
        ("A-GLAZ", 4),
        ("S-COLS", 8),
        ("A-DOOR", 3),
        ("A-FURN", 9),
        ("A-ANNO", 2),
    ):
        doc.layers.add(name, color=colour)
    msp = doc.modelspace()

    def wall_box(x0, y0, x1, y1):
        msp.add_lwpolyline(
            _mm([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]),
            close=True,
            dxfattribs={"layer": "A-WALL"},
        )

    # ---- outer walls, 0.3 m, closed polylines; openings: south x 9-11, west y 5-6.2, east y 8-9.2
    wall_box(0, 0, 9, 0.3)
    wall_box(11, 0, 20, 0.3)
    wall_box(0, 11.7, 20, 12)
    wall_box(0, 0.3, 0.3, 5)
    wall_box(0, 6.2, 0.3, 11.7)
    wall_box(19.7, 0.3, 20, 8)
    wall_box(19.7, 9.2, 20, 11.7)

    def partition(*pts):
        if len(pts) == 2:
            msp.add_line(*_mm(pts), dxfattribs={"layer": "A-WALL"})
        else:
            msp.add_lwpolyline(_mm(pts), dxfattribs={"layer": "A-WALL"})

    # ---- south corridor wall y = 5 with doors into the offices (x 2-3, 13-14, 17-18) and a
    # glazed lobby screen x 6-12 (the lobby x 6-12 opens onto the corridor at x 8-10)
    partition((0.3, 5), (2, 5))
    partition((3, 5), (6, 5))
    partition((12, 5), (13, 5))
    partition((14, 5), (17, 5))
    partition((18, 5), (19.7, 5))
    msp.add_lwpolyline(_mm([(6, 4.85), (8, 4.85), (8, 5.15), (6, 5.15)]), close=True,
                       dxfattribs={"layer": "A-GLAZ"})
    msp.add_lwpolyline(_mm([(10, 4.85), (12, 4.85), (12, 5.15), (10, 5.15)]), close=True,
                       dxfattribs={"layer": "A-GLAZ"})
    # partitions between the south rooms (office W, lobby, office E1, office E2)
    partition((6, 0.3), (6, 5))
    partition((12, 0.3), (12, 5))
    partition((16, 0.3), (16, 5))

    # ---- north corridor wall y = 7: glass meeting-room front x 0.3-7 with a door at 3-4,
    # open plan x 7-14 open to the corridor between x 8.5 and 12.5, server room door x 15-16
    msp.add_lwpolyline(_mm([(0.3, 6.85), (3, 6.85), (3, 7.15), (0.3, 7.15)]), close=True,
                       dxfattribs={"layer": "A-GLAZ"})
    msp.add_lwpolyline(_mm([(4, 6.85), (7, 6.85), (7, 7.15), (4, 7.15)]), close=True,
                       dxfattribs={"layer": "A-GLAZ"})
    partition((7, 11.7), (7, 7), (8.5, 7))
    partition((12.5, 7), (14, 7), (14, 11.7))
    partition((14, 7), (15, 7))
    partition((16, 7), (19.7, 7))
    # a curved reception desk wall in the open plan (an arc drawn as a single line)
    msp.add_arc(_mm([(10.5, 9.5)])[0], 1.2 * MM, 200, 340, dxfattribs={"layer": "A-WALL"})

    # ---- columns
    for x, y in ((6, 9.5), (10.5, 11), (17, 3)):
        msp.add_circle(_mm([(x, y)])[0], 0.25 * MM, dxfattribs={"layer": "S-COLS"})

    # ---- door blocks (ignored layer): leaf and swing, inserted at each opening
    door = doc.blocks.new("DOOR-900")
    door.add_line((0, 0), (0, 900))
    door.add_arc((0, 0), 900, 0, 90)
    for x, y, rot in ((2, 5, 0), (13, 5, 0), (17, 5, 0), (3, 7, 0), (15, 7, 0), (9, 0.3, 0),
                      (0.3, 5, 90), (19.7, 8, 90)):
        msp.add_blockref("DOOR-900", _mm([(x, y)])[0], dxfattribs={"layer": "A-DOOR",
                                                                   "rotation": rot})

    # ---- desk blocks on an ignored layer (low furniture: the scenario leaves it out)
    desk = doc.blocks.new("DESK-1600")
    desk.add_lwpolyline([(0, 0), (1600, 0), (1600, 800), (0, 800)], close=True)
    for x, y, rot in ((1, 1.5, 0), (3.5, 1.5, 0), (13, 1.5, 90), (17.5, 1.0, 0), (8.5, 10, 0)):
        msp.add_blockref("DESK-1600", _mm([(x, y)])[0], dxfattribs={"layer": "A-FURN",
                                                                    "rotation": rot})

    # ---- room names
    for text, x, y in (("OFFICE W", 1.5, 3.5), ("LOBBY", 8.3, 2.5), ("OFFICE E1", 13.2, 3.5),
                       ("OFFICE E2", 17.2, 4.2), ("MEETING", 2.5, 9.5), ("OPEN PLAN", 9.5, 8),
                       ("SERVERS", 16.2, 10), ("CORRIDOR", 9, 5.8)):
        msp.add_text(text, height=250, dxfattribs={"layer": "A-ANNO"}).set_placement(
            _mm([(x, y)])[0]
        )

    out = Path(path)
    doc.saveas(out)
    return out


if __name__ == "__main__":  # pragma: no cover - the regeneration entry point
    target = Path(__file__).with_name("dxf-office.dxf")
    print(f"wrote {write_sample(target)}")
