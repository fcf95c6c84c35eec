"""Invalid scenario files, one rule each, with the dotted key their error must name.

``CASES`` is a list of ``(id, toml_text, expected_key_substring)``. Each text is the valid
``BASE`` document with one change, so a case fails for its own reason only (``BASE`` itself
must load: ``tests/test_scenario.py`` checks that). Reused by the command-line tests.
"""

from __future__ import annotations

__all__ = ["BASE", "CASES", "document"]

# Sections of a valid 10 m x 10 m scenario: a 2 m block in the middle, one pair corner to
# corner, a camera type, one installed camera, placement rules. Order matters in TOML:
# top-level keys ("head") come before any table.
BASE: dict[str, str] = {
    "head": 'name = "bad"\ndescription = "one rule broken"\n',
    "region": "[region]\nxmin = 0.0\nxmax = 10.0\nymin = 0.0\nymax = 10.0\ncell = 1.0\n",
    "obstacles": "[[obstacles]]\npolygon = [[4, 4], [6, 4], [6, 6], [4, 6]]\n",
    "model": '[model]\nkind = "exposure"\neta = 1.0\nbackend = "dijkstra8"\n',
    "pairs": "[[pairs]]\nstart = [0.5, 0.5]\ntarget = [9.5, 9.5]\n",
    "camera_defaults": "[camera_defaults]\naperture = 90.0\nrange = 8.0\nprice = 1.0\n",
    "camera_types": '[[camera_types]]\nname = "dome"\naperture = 360.0\nrange = 4.0\n',
    "cameras": "[[cameras]]\nx = 2.0\ny = 8.0\nheading = 0.0\n",
    "placement": '[placement]\ncount = 1\nstride = 2\nheadings = 8\nmount = "free"\n',
    "extra": "",
}


def document(**sections: str | None) -> str:
    """``BASE`` with some sections replaced (``None`` drops one); returns TOML text."""
    parts = dict(BASE)
    for name, text in sections.items():
        if name not in parts:
            raise KeyError(name)
        parts[name] = text
    return "\n".join(t for t in parts.values() if t)


_R = "[region]\nxmin = 0.0\nymin = 0.0\nymax = 10.0\n"  # region without xmax and cell
_M = '[model]\nkind = "exposure"\neta = 1.0\nbackend = "dijkstra8"\n'
_HW = '[model]\nkind = "headwind"\nbackend = "oum"\n'
_P = '[placement]\ncount = 1\nstride = 2\nheadings = 8\nmount = "free"\n'
_C = "[[cameras]]\nx = 2.0\ny = 8.0\nheading = 0.0\n"
_CT = '[[camera_types]]\nname = "dome"\naperture = 360.0\nrange = 4.0\n'
_PAIR = "[[pairs]]\nstart = [0.5, 0.5]\ntarget = [9.5, 9.5]\n"


def _ob(polygon: str, extra: str = "") -> str:
    return f"[[obstacles]]\npolygon = {polygon}\n{extra}"


CASES: list[tuple[str, str, str]] = [
    # ---- syntax and structure
    ("toml-syntax", document(extra="x = = 1\n"), "TOML"),
    ("unknown-top-key", document(head='name = "bad"\ncolour = "red"\n'), "colour"),
    ("name-not-string", document(head="name = 3\n"), "name"),
    ("region-not-table", document(head='name = "bad"\nregion = 5\n', region=None), "region"),
    ("missing-region", document(region=None), "region"),
    ("missing-region-cell", document(region=_R + "xmax = 10.0\n"), "region.cell"),
    ("unknown-region-key", document(region=BASE["region"] + "zmin = 0.0\n"), "region.zmin"),
    (
        "obstacles-not-array",
        document(head='name = "bad"\nobstacles = 3\n', obstacles=None),
        "obstacles",
    ),
    (
        "unknown-obstacle-key",
        document(obstacles=BASE["obstacles"] + "see_thru = true\n"),
        "obstacles[0].see_thru",
    ),
    (
        "missing-polygon",
        document(obstacles="[[obstacles]]\nsee_through = true\n"),
        "obstacles[0].polygon",
    ),
    ("unknown-model-key", document(model=_M + "etaa = 2.0\n"), "model.etaa"),
    ("missing-pairs", document(pairs=None), "pairs"),
    ("empty-pairs", document(head='name = "bad"\npairs = []\n', pairs=None), "pairs"),
    ("unknown-pair-key", document(pairs=_PAIR + "via = [5.0, 5.0]\n"), "pairs[0].via"),
    ("missing-target", document(pairs="[[pairs]]\nstart = [0.5, 0.5]\n"), "pairs[0].target"),
    ("unknown-camera-key", document(cameras=_C + "tilt = 10.0\n"), "cameras[0].tilt"),
    ("missing-heading", document(cameras="[[cameras]]\nx = 2.0\ny = 8.0\n"), "cameras[0].heading"),
    (
        "unknown-defaults-key",
        document(camera_defaults="[camera_defaults]\nfov = 90.0\n"),
        "camera_defaults.fov",
    ),
    ("unknown-type-key", document(camera_types=_CT + "zoom = 2.0\n"), "camera_types[0].zoom"),
    (
        "missing-type-name",
        document(camera_types="[[camera_types]]\naperture = 360.0\n"),
        "camera_types[0].name",
    ),
    ("unknown-placement-key", document(placement=_P + "counts = 2\n"), "placement.counts"),
    (
        "unknown-candidate-key",
        document(extra="[[placement.candidates]]\nx = 1.0\ny = 1.0\nheading = 0.0\nz = 2.0\n"),
        "placement.candidates[0].z",
    ),
    (
        "unknown-floorplan-key",
        document(extra='[floorplan]\nimage = "p.png"\nscale = 2.0\n'),
        "floorplan.scale",
    ),
    ("empty-candidates", document(placement=_P + "candidates = []\n"), "placement.candidates"),
    # ---- types
    (
        "string-for-number",
        document(region='[region]\nxmin = 0.0\nxmax = 10.0\nymin = 0.0\nymax = 10.0\ncell = "1"\n'),
        "region.cell",
    ),
    ("bool-for-number", document(model=_M.replace("eta = 1.0", "eta = true")), "model.eta"),
    (
        "bool-for-int",
        document(placement=_P.replace("count = 1", "count = true")),
        "placement.count",
    ),
    (
        "float-for-int",
        document(placement=_P.replace("count = 1", "count = 2.0")),
        "placement.count",
    ),
    (
        "point-wrong-length",
        document(pairs="[[pairs]]\nstart = [0.5]\ntarget = [9.5, 9.5]\n"),
        "pairs[0].start",
    ),
    (
        "point-not-numbers",
        document(pairs='[[pairs]]\nstart = ["a", "b"]\ntarget = [9.5, 9.5]\n'),
        "pairs[0].start",
    ),
    ("polygon-not-vertices", document(obstacles=_ob("[1, 2, 3]")), "obstacles[0].polygon"),
    (
        "see-through-not-bool",
        document(obstacles=BASE["obstacles"] + "see_through = 1\n"),
        "obstacles[0].see_through",
    ),
    ("kind-not-string", document(model="[model]\nkind = 1\n"), "model.kind"),
    (
        "type-name-not-string",
        document(camera_types="[[camera_types]]\nname = 7\n"),
        "camera_types[0].name",
    ),
    # ---- non-finite numbers
    ("nan-eta", document(model=_M.replace("eta = 1.0", "eta = nan")), "model.eta"),
    (
        "inf-region",
        document(region="[region]\nxmin = 0.0\nxmax = inf\nymin = 0.0\nymax = 10.0\ncell = 1.0\n"),
        "region.xmax",
    ),
    (
        "inf-camera-x",
        document(cameras="[[cameras]]\nx = inf\ny = 8.0\nheading = 0.0\n"),
        "cameras[0].x",
    ),
    (
        "inf-heading",
        document(cameras="[[cameras]]\nx = 2.0\ny = 8.0\nheading = -inf\n"),
        "cameras[0].heading",
    ),
    (
        "nan-range",
        document(camera_defaults="[camera_defaults]\nrange = nan\n"),
        "camera_defaults.range",
    ),
    (
        "inf-aperture",
        document(camera_defaults="[camera_defaults]\naperture = inf\n"),
        "camera_defaults.aperture",
    ),
    ("inf-vertex", document(obstacles=_ob("[[4, 4], [inf, 4], [6, 6]]")), "obstacles[0].polygon"),
    # ---- region
    (
        "region-not-whole",
        document(region="[region]\nxmin = 0.0\nxmax = 10.3\nymin = 0.0\nymax = 10.0\ncell = 1.0\n"),
        "region.cell",
    ),
    (
        "region-inverted",
        document(region="[region]\nxmin = 10.0\nxmax = 0.0\nymin = 0.0\nymax = 10.0\ncell = 1.0\n"),
        "region.xmax",
    ),
    (
        "region-cell-zero",
        document(region="[region]\nxmin = 0.0\nxmax = 10.0\nymin = 0.0\nymax = 10.0\ncell = 0.0\n"),
        "region.cell",
    ),
    # ---- polygons
    ("polygon-two-vertices", document(obstacles=_ob("[[4, 4], [6, 4]]")), "obstacles[0].polygon"),
    (
        "polygon-closed-two",
        document(obstacles=_ob("[[4, 4], [6, 4], [4, 4]]")),
        "obstacles[0].polygon",
    ),
    (
        "polygon-repeated-vertex",
        document(obstacles=_ob("[[4, 4], [6, 4], [6, 4], [6, 6]]")),
        "obstacles[0].polygon",
    ),
    (
        "polygon-bowtie",
        document(obstacles=BASE["obstacles"] + _ob("[[1, 1], [3, 3], [3, 1], [1, 3]]")),
        "obstacles[1].polygon",
    ),
    (
        "polygon-collinear-overlap",
        document(obstacles=_ob("[[2, 2], [8, 2], [5, 2], [5, 6]]")),
        "obstacles[0].polygon",
    ),
    (
        "polygon-all-collinear",
        document(obstacles=_ob("[[2, 2], [5, 2], [8, 2]]")),
        "obstacles[0].polygon",
    ),
    (
        "polygon-outside",
        document(obstacles=_ob("[[4, 4], [11, 4], [6, 6]]")),
        "obstacles[0].polygon",
    ),
    # ---- points
    (
        "start-outside",
        document(pairs="[[pairs]]\nstart = [-0.5, 0.5]\ntarget = [9.5, 9.5]\n"),
        "pairs[0].start",
    ),
    (
        "target-outside",
        document(pairs="[[pairs]]\nstart = [0.5, 0.5]\ntarget = [9.5, 10.5]\n"),
        "pairs[0].target",
    ),
    (
        "camera-outside",
        document(cameras="[[cameras]]\nx = 12.0\ny = 8.0\nheading = 0.0\n"),
        "cameras[0]",
    ),
    (
        "candidate-outside",
        document(extra="[[placement.candidates]]\nx = 1.0\ny = -1.0\nheading = 0.0\n"),
        "placement.candidates[0]",
    ),
    (
        "camera-inside-obstacle",
        document(cameras="[[cameras]]\nx = 5.2\ny = 4.7\nheading = 0.0\n"),
        "cameras[0]",
    ),
    (
        "candidate-inside-obstacle",
        document(
            extra="[[placement.candidates]]\nx = 1.0\ny = 1.0\nheading = 0.0\n"
            "[[placement.candidates]]\nx = 4.5\ny = 4.5\nheading = 0.0\n"
        ),
        "placement.candidates[1]",
    ),
    (
        "start-blocked",
        document(pairs="[[pairs]]\nstart = [5.0, 5.0]\ntarget = [9.5, 9.5]\n"),
        "pairs[0].start",
    ),
    # (4.0, 5.0) is on the block's left edge: its cell is to its right (docs/model.md §2), blocked
    (
        "target-blocked-on-edge",
        document(pairs="[[pairs]]\nstart = [0.5, 0.5]\ntarget = [4.0, 5.0]\n"),
        "pairs[0].target",
    ),
    (
        "same-cell",
        document(pairs="[[pairs]]\nstart = [0.2, 0.2]\ntarget = [0.8, 0.9]\n"),
        "pairs[0].target",
    ),
    (
        "unreachable-target",
        document(
            obstacles=_ob("[[7, 7], [10, 7], [10, 8], [7, 8]]")
            + _ob("[[7, 8], [8, 8], [8, 10], [7, 10]]"),
            pairs=_PAIR.replace("9.5, 9.5", "2.5, 2.5") + _PAIR,
        ),
        "pairs[1].target",
    ),
    # ---- camera types and values
    ("unknown-camera-type", document(cameras=_C + 'type = "ptz"\n'), "cameras[0].type"),
    (
        "unknown-candidate-type",
        document(extra='[[placement.candidates]]\nx = 1.0\ny = 1.0\nheading = 0.0\ntype = "ptz"\n'),
        "placement.candidates[0].type",
    ),
    ("duplicate-type-name", document(camera_types=_CT + _CT), "camera_types[1].name"),
    (
        "aperture-zero",
        document(camera_defaults="[camera_defaults]\naperture = 0\n"),
        "camera_defaults.aperture",
    ),
    ("aperture-too-wide", document(cameras=_C + "aperture = 400.0\n"), "cameras[0].aperture"),
    (
        "range-zero",
        document(camera_types=_CT.replace("range = 4.0", "range = 0.0")),
        "camera_types[0].range",
    ),
    ("range-negative-inf", document(cameras=_C + "range = -inf\n"), "cameras[0].range"),
    (
        "price-negative",
        document(camera_defaults="[camera_defaults]\nprice = -1.0\n"),
        "camera_defaults.price",
    ),
    (
        "candidate-aperture",
        document(
            extra="[[placement.candidates]]\nx = 1.0\ny = 1.0\nheading = 0.0\naperture = -5\n"
        ),
        "placement.candidates[0].aperture",
    ),
    # ---- model
    ("kind-unknown", document(model='[model]\nkind = "stealth"\n'), "model.kind"),
    ("backend-unknown", document(model='[model]\nbackend = "astar"\n'), "model.backend"),
    ("wind-law-unknown", document(model=_HW + 'wind_law = "cubic"\n'), "model.wind_law"),
    (
        "exposure-with-oum",
        document(model='[model]\nkind = "exposure"\nbackend = "oum"\n'),
        "model.backend",
    ),
    (
        "headwind-with-dijkstra",
        document(model='[model]\nkind = "headwind"\nbackend = "dijkstra8"\n'),
        "model.backend",
    ),
    ("eta-negative", document(model=_M.replace("eta = 1.0", "eta = -0.5")), "model.eta"),
    ("speed-zero", document(model=_HW + "speed = 0.0\n"), "model.speed"),
    ("wind-cap-one", document(model=_HW + "wind_cap = 1.0\n"), "model.wind_cap"),
    ("wind-cap-negative", document(model=_HW + "wind_cap = -0.1\n"), "model.wind_cap"),
    ("gain-negative", document(model=_HW + "gain = -1\n"), "model.gain"),
    # ---- placement
    (
        "count-negative",
        document(placement=_P.replace("count = 1", "count = -1")),
        "placement.count",
    ),
    ("stride-zero", document(placement=_P.replace("stride = 2", "stride = 0")), "placement.stride"),
    (
        "headings-zero",
        document(placement=_P.replace("headings = 8", "headings = 0")),
        "placement.headings",
    ),
    (
        "mount-unknown",
        document(placement=_P.replace('mount = "free"', 'mount = "ceiling"')),
        "placement.mount",
    ),
    # ---- floor plan
    (
        "floorplan-missing-image",
        document(extra='[floorplan]\nimage = "no-such-plan.png"\n'),
        "floorplan.image",
    ),
    ("floorplan-no-image-key", document(extra="[floorplan]\nthreshold = 0.5\n"), "floorplan.image"),
    (
        "floorplan-threshold",
        document(extra='[floorplan]\nimage = "p.png"\nthreshold = 1.5\n'),
        "floorplan.threshold",
    ),
]
