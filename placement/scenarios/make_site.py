"""Write ``site.toml``: the site-sized built-in, a campus of 200 m x 125 m at 0.25 m.

Run ``python -m placement.scenarios.make_site`` to regenerate the TOML next to this file. The
plan is drawn here from a few building blocks (walls with door gaps, glass walls, rows of
shelves) because 800 x 500 cells need a few hundred polygons; the file it writes is the
scenario, this script only documents how it was made.

Conventions (as the other built-ins): every coordinate is a multiple of the 0.25 m cell, so
walls lie on cell corners and no cell centre sits on an edge; outer and inner walls are 0.5 m
(two cells) thick; a door is a gap of at least 1.5 m; glass walls, the site fence, hedges and
car-park barriers are ``see_through`` (they block walking, not sight); walls, racks and
shelves are opaque.
"""

from __future__ import annotations

from pathlib import Path

W, H, CELL = 200.0, 125.0, 0.25
T = 0.5  # wall thickness


class Plan:
    """Obstacle rectangles with a comment line per group."""

    def __init__(self):
        self.items: list[tuple[str, list]] = []

    def group(self, title: str):
        self.items.append((title, []))

    def rect(self, x0, y0, x1, y1, see=False):
        x0, x1 = sorted((x0, x1))
        y0, y1 = sorted((y0, y1))
        if x1 - x0 <= 0 or y1 - y0 <= 0:
            return
        for v in (x0, y0, x1, y1):
            assert abs(v / CELL - round(v / CELL)) < 1e-9, v
        self.items[-1][1].append(((x0, y0, x1, y1), see))

    def wall_h(self, y, x0, x1, doors=(), see=False, t=T):
        """A wall along x from x0 to x1 at y..y+t, with door gaps ``(a, b)``."""
        cuts = sorted(doors)
        a = x0
        for d0, d1 in cuts:
            self.rect(a, y, d0, y + t, see)
            a = d1
        self.rect(a, y, x1, y + t, see)

    def wall_v(self, x, y0, y1, doors=(), see=False, t=T):
        """A wall along y from y0 to y1 at x..x+t, with door gaps ``(a, b)``."""
        cuts = sorted(doors)
        a = y0
        for d0, d1 in cuts:
            self.rect(x, a, x + t, d0, see)
            a = d1
        self.rect(x, a, x + t, y1, see)

    def toml(self) -> str:
        out = []
        for title, rects in self.items:
            out.append(f"\n# ---- {title}")
            for (x0, y0, x1, y1), see in rects:
                out.append("[[obstacles]]")
                corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
                ring = ", ".join(f"[{x:g}, {y:g}]" for x, y in corners)
                out.append(f"polygon = [{ring}]")
                if see:
                    out.append("see_through = true")
        return "\n".join(out) + "\n"


def build() -> Plan:
    p = Plan()
    # ---------------------------------------------------------------- site fence and gates
    p.group("site fence (see-through, 0.5 m) with gates: west y 60-64, south x 95-100, "
            "east y 30-34, north x 140-145, car-park gate x 8-14 on the north side")
    p.wall_h(1.0, 1.0, 199.0, doors=[(95.0, 100.0)], see=True)
    p.wall_h(123.5, 1.0, 199.0, doors=[(8.0, 14.0), (140.0, 145.0)], see=True)
    p.wall_v(1.0, 1.5, 123.5, doors=[(60.0, 64.0)], see=True)
    p.wall_v(198.5, 1.5, 123.5, doors=[(30.0, 34.0)], see=True)

    # ---------------------------------------------------------------- building A (offices)
    # x 20-80, y 65-115; glass front on the south side; a corridor y 88-92 east-west
    p.group("building A (offices): outer walls, x 20-80, y 65-115; doors west y 89-91, "
            "east y 89-91 (to the glass bridge), north x 48-50")
    p.wall_h(114.5, 20.0, 80.0, doors=[(48.0, 50.0)])
    p.wall_v(20.0, 65.0, 115.0, doors=[(89.0, 91.0)])
    p.wall_v(79.5, 65.0, 115.0, doors=[(95.5, 99.5)])
    p.group("building A: glass south front y 65 with two entrances x 30-32 and 60-62")
    p.wall_h(65.0, 20.0, 80.0, doors=[(30.0, 32.0), (60.0, 62.0)], see=True)
    p.group("building A: corridor walls y 88 and y 92, doors into every room")
    south_doors = [(27.0, 28.5), (41.0, 42.5), (55.0, 56.5), (70.0, 71.5)]
    north_doors = [(26.0, 27.5), (38.0, 39.5), (52.0, 53.5), (66.0, 67.5), (74.0, 75.5)]
    p.wall_h(88.0, 20.5, 79.5, doors=south_doors)
    p.wall_h(92.0, 20.5, 79.5, doors=north_doors)
    p.group("building A: partitions between the rooms (south x 35, 49, 64; north x 33, 46, 60, 71)")
    for x in (35.0, 49.0, 64.0):
        p.wall_v(x, 65.5, 88.0)
    for x in (33.0, 46.0, 60.0, 71.0):
        p.wall_v(x, 92.5, 114.5)
    p.group("building A: server racks (opaque) in the north-east room x 71.5-79.5")
    for y in (96.0, 101.0, 106.0):
        p.rect(73.0, y, 78.0, y + 1.0)
    p.group("building A: desks (see-through) in the open-plan rooms")
    for x0 in (37.0, 42.0):
        for y in (70.0, 76.0, 82.0):
            p.rect(x0, y, x0 + 3.0, y + 1.0, see=True)
    # ---------------------------------------------------------------- glass bridge A-B
    p.group("glass bridge A-B: a covered walkway y 95-100, x 80-110, glass walls, door "
            "halfway x 94-96 to the courtyard")
    p.wall_h(94.5, 80.0, 110.0, doors=[(94.0, 96.0)], see=True)
    p.wall_h(100.0, 80.0, 110.0, see=True)

    # ---------------------------------------------------------------- building B (labs)
    p.group("building B (laboratories): outer walls x 110-180, y 70-115; doors south "
            "x 140-142, east y 80-82, west y 95.5-99.5 (the bridge)")
    p.wall_h(70.0, 110.0, 180.0, doors=[(140.0, 142.0)])
    p.wall_h(114.5, 110.0, 180.0)
    p.wall_v(110.0, 70.5, 114.5, doors=[(95.5, 99.5)])
    p.wall_v(179.5, 70.5, 114.5, doors=[(80.0, 82.0)])
    p.group("building B: central spine corridor x 143-147, glass lab walls (see-through)")
    p.wall_v(143.0, 70.5, 114.5, doors=[(76.0, 78.0), (90.0, 92.0), (104.0, 106.0)], see=True)
    p.wall_v(147.0, 70.5, 114.5, doors=[(84.0, 86.0), (98.0, 100.0)], see=True)
    p.group("building B: lab partitions (glass) west y 85, 100; east y 92")
    for y in (85.0, 100.0):
        p.wall_h(y, 110.5, 143.0, doors=[(120.0, 122.0)], see=True)
    p.wall_h(92.0, 147.5, 179.5, doors=[(160.0, 162.0)], see=True)
    p.group("building B: the store room (opaque walls) x 165-179.5, y 104-114.5, door x 168-170")
    p.wall_h(104.0, 165.0, 179.5, doors=[(168.0, 170.0)])
    p.wall_v(165.0, 104.5, 114.5)
    p.group("building B: lab benches (see-through)")
    for x0 in (114.0, 128.0):
        for y in (75.0, 80.0, 90.0, 95.0, 105.0, 110.0):
            p.rect(x0, y, x0 + 8.0, y + 1.0, see=True)
    for x0 in (151.0, 160.0, 169.0):
        for y in (76.0, 84.0):
            p.rect(x0, y, x0 + 6.0, y + 1.0, see=True)

    # ---------------------------------------------------------------- building C (warehouse)
    p.group("building C (warehouse): outer walls x 110-175, y 10-45; loading doors south "
            "x 120-126 and x 150-156, personnel doors west y 20-22, north x 135-137")
    p.wall_h(10.0, 110.0, 175.0, doors=[(120.0, 126.0), (150.0, 156.0)])
    p.wall_h(44.5, 110.0, 175.0, doors=[(135.0, 137.0)])
    p.wall_v(110.0, 10.5, 44.5, doors=[(20.0, 22.0)])
    p.wall_v(174.5, 10.5, 44.5)
    p.group("building C: rows of tall racks (opaque), x 114-160, aisles between")
    for y in (16.0, 22.0, 28.0, 34.0):
        p.rect(114.0, y, 134.0, y + 1.5)
        p.rect(138.0, y, 160.0, y + 1.5)
    p.group("building C: the secure cage (glass-mesh walls, see-through) x 163-174.5, "
            "y 30-44.5, gate y 33-35")
    p.wall_v(163.0, 30.0, 44.5, doors=[(33.0, 35.0)], see=True)
    p.wall_h(30.0, 163.0, 174.5, see=True)

    # ---------------------------------------------------------------- outdoor
    p.group("car park (north-west, x 5-60, y 100-120): rows of barriers (see-through)")
    for y in (104.0, 110.0, 116.0):
        p.rect(5.0, y, 17.0, y + 0.5, see=True)
    p.group("gatehouse by the south gate (opaque), x 102-108, y 3-9")
    p.rect(102.0, 3.0, 108.0, 9.0)
    p.group("hedges (see-through) along the main path, and a pond (opaque to walking only)")
    p.rect(40.0, 30.0, 85.0, 31.0, see=True)
    p.rect(40.0, 45.0, 85.0, 46.0, see=True)
    p.rect(60.0, 8.0, 80.0, 20.0, see=True)
    p.group("bike shed (opaque) and a substation (opaque)")
    p.rect(88.0, 52.0, 98.0, 58.0)
    p.rect(185.0, 50.0, 195.0, 60.0)
    return p


DESCRIPTION = (
    "Campus site, 200 m x 125 m at 0.25 m (800 x 500 cells): an office building with a server "
    "room, a laboratory building joined to it by a glass bridge, a warehouse with a secure "
    "cage, a fenced perimeter with five gates; 6 installed cameras, 6 more to place, 8 "
    "entry/exit pairs"
)

HEAD = '''name = "site"
description = "{DESCRIPTION}"

# Generated by placement/scenarios/make_site.py (python -m placement.scenarios.make_site);
# edit the script and regenerate rather than this file. Walls are 0.5 m thick on cell
# corners; glass, the fence, hedges, benches and barriers are see-through (block walking,
# not sight); doors are gaps of 1.5-6 m.
[region]
xmin = 0.0
xmax = 200.0
ymin = 0.0
ymax = 125.0
cell = 0.25
'''

TAIL = '''
[model]
kind = "exposure"
eta = 1.0
backend = "dijkstra8"

# ---- 8 entry/exit pairs: gates to the three valuable rooms, and one way out
[[pairs]]              # west gate -> server room (building A, north-east)
start = [0.5, 62.125]
target = [76.125, 110.125]

[[pairs]]              # south gate -> secure cage (building C)
start = [97.625, 0.375]
target = [169.125, 40.125]

[[pairs]]              # east gate -> lab store room (building B)
start = [199.625, 32.125]
target = [172.125, 110.125]

[[pairs]]              # north gate -> server room
start = [142.625, 124.625]
target = [76.125, 110.125]

[[pairs]]              # car-park gate -> lab store room
start = [11.125, 124.625]
target = [172.125, 110.125]

[[pairs]]              # south gate -> server room
start = [97.625, 0.375]
target = [76.125, 110.125]

[[pairs]]              # west gate -> secure cage
start = [0.5, 62.125]
target = [169.125, 40.125]

[[pairs]]              # secure cage -> east gate (the way out with the goods)
start = [169.125, 40.125]
target = [199.625, 32.125]

[camera_defaults]
aperture = 90.0
range = 30.0
price = 1.0

# ---- installed cameras: the gates, the warehouse loading yard, the bridge
[[cameras]]            # south gate, looking in
x = 100.5
y = 2.0
heading = 90.0

[[cameras]]            # west gate, looking east
x = 2.0
y = 66.0
heading = 0.0

[[cameras]]            # east gate, looking west
x = 198.0
y = 36.0
heading = 180.0

[[cameras]]            # warehouse loading yard, from the south-west corner of building C
x = 109.5
y = 9.5
heading = 0.0
range = 40.0

[[cameras]]            # building A main entrance, outside, looking south over the lawn
x = 46.0
y = 64.5
heading = -90.0

[[cameras]]            # glass bridge, west end, looking along it
x = 80.25
y = 97.5
heading = 0.0
aperture = 60.0
range = 35.0

[placement]
count = 6
stride = 16
headings = 8
mount = "free"
'''


def render() -> str:
    """The text of ``site.toml``."""
    return HEAD.replace("{DESCRIPTION}", DESCRIPTION) + build().toml() + TAIL


def main() -> None:
    text = render()
    out = Path(__file__).with_name("site.toml")
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out} ({text.count('[[obstacles]]')} obstacles)")


if __name__ == "__main__":
    main()
