"""Pixel density (DORI) and mounting height (docs/model.md §3): closed forms for the footprint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from placement.camera import Camera
from placement.grid import Grid
from placement.objective import Evaluator
from placement.scenario import QUALITY, load
from placement.studies.cli import main
from placement.visibility import ScopeCache, footprint, scope
from tests.bad_scenarios import document

GRID = Grid.from_extent(0.0, 40.0, 0.0, 40.0, 0.5)
OPEN = np.zeros(GRID.shape, bool)
FREE = ~OPEN


def _dist(cam):
    X, Y = GRID.centres()
    return np.hypot(X - cam.x, Y - cam.y)


@pytest.mark.parametrize("pixels,aperture", [(1920, 60.0), (1280, 90.0), (1280, 30.0)])
def test_lone_camera_recognised_radius_is_the_closed_form(pixels, aperture):
    cam = Camera(20.0, 20.0, 10.0, aperture, pixels=pixels)
    radius = pixels / (2 * 125 * math.tan(math.radians(aperture) / 2))
    assert footprint(cam, QUALITY["recognise"]) == (0.0, pytest.approx(radius, rel=1e-15))
    got = scope(cam, GRID, OPEN, FREE, quality=125.0)
    d = _dist(cam)
    sector = scope(Camera(20.0, 20.0, 10.0, aperture), GRID, OPEN, FREE)
    # to the cell: exactly the sector's cells whose centre lies within the radius
    assert np.array_equal(got, sector & (d <= radius * (1 + 1e-9)))
    assert radius - GRID.h < d[got].max() <= radius
    # and density at the furthest seen centre is still >= 125 px/m
    dens = pixels / (2 * d[got].max() * math.tan(math.radians(aperture) / 2))
    assert dens >= 125.0
    # no quality: the same camera sees as far as its range
    assert np.array_equal(scope(cam, GRID, OPEN, FREE), sector)


def test_quality_classes_order_the_radii():
    cam = Camera(20.0, 20.0, 0.0, 60.0, pixels=1920)
    radii = [footprint(cam, QUALITY[q])[1] for q in ("detect", "observe", "recognise", "identify")]
    assert radii == sorted(radii, reverse=True)
    assert radii[0] / radii[3] == pytest.approx(10.0)


@pytest.mark.parametrize(
    "height,tilt,va", [(4.0, 30.0, 40.0), (6.0, 45.0, 30.0), (3.0, 10.0, 60.0)]
)
def test_blind_zone_and_far_edge_from_height_tilt_and_vertical_aperture(height, tilt, va):
    cam = Camera(20.0, 20.0, 0.0, 360.0, height=height, tilt=tilt, vertical_aperture=va)
    drop = height - 1.7
    near = drop / math.tan(math.radians(tilt + va / 2))
    far = math.inf if tilt - va / 2 <= 0 else drop / math.tan(math.radians(tilt - va / 2))
    n, f = footprint(cam)
    assert n == pytest.approx(near, rel=1e-12)
    assert f == pytest.approx(far, rel=1e-12) if math.isfinite(far) else f == math.inf
    got = scope(cam, GRID, OPEN, FREE)
    d = _dist(cam)
    want = (d >= near * (1 - 1e-9)) & (d <= min(far, 1e9) * (1 + 1e-9))
    assert np.array_equal(got, want)
    assert not got[GRID.cell_of(20.0, 20.0)]  # the cell under the camera is blind
    # the blind radius to the cell: nearest seen centre within one cell of the closed form
    assert near <= d[got].min() < near + GRID.h


def test_straight_down_camera_has_no_blind_zone_and_a_target_height_changes_it():
    down = Camera(20.0, 20.0, 0.0, 360.0, height=5.0, tilt=70.0, vertical_aperture=40.0)
    assert footprint(down)[0] == 0.0
    cam = Camera(20.0, 20.0, 0.0, 360.0, height=5.0, tilt=30.0, vertical_aperture=20.0)
    # a lower target plane moves the footprint outward, proportionally to the drop
    n1, f1 = footprint(cam, target_height=1.7)
    n2, f2 = footprint(cam, target_height=0.0)
    assert n2 / n1 == pytest.approx(5.0 / 3.3) and f2 / f1 == pytest.approx(5.0 / 3.3)


def test_quality_with_height_uses_the_slant_distance():
    cam = Camera(20.0, 20.0, 0.0, 60.0, pixels=1920, height=4.7, tilt=-10.0, vertical_aperture=30)
    r = 1920 / (2 * 125 * math.tan(math.radians(30)))
    near, far = footprint(cam, 125.0, 1.7)
    assert far == pytest.approx(math.sqrt(r * r - 9.0))
    assert near == pytest.approx(3.0 / math.tan(math.radians(5.0)))


def test_cameras_without_optics_are_bit_identical_and_keep_the_five_tuple_pose():
    cam = Camera(3.25, 7.5, 33.0, 70.0, 12.0)
    assert cam.optics is None and len(cam.pose) == 5
    cache = ScopeCache(GRID, OPEN, FREE, quality=250.0, target_height=0.5)
    assert np.array_equal(cache.get(cam), scope(cam, GRID, OPEN, FREE))
    assert cam.to_dict() == Camera.from_dict(cam.to_dict()).to_dict()
    assert "pixels" not in cam.to_dict()
    opt = cam.moved(pixels=1000.0, height=3.0, tilt=20.0, vertical_aperture=30.0)
    assert Camera.from_dict(opt.to_dict()) == opt
    assert Camera.from_pose(opt.pose).pose == opt.pose


SCENARIO = '''
[model]
quality = "recognise"
target_height = 1.5
[camera_defaults]
aperture = 60.0
pixels = 1920
height = 3.5
tilt = 20.0
vertical_aperture = 30.0
[[camera_types]]
name = "tele"
aperture = 20.0
pixels = 1920
'''


def test_loader_resolves_optics_and_quality(tmp_path):
    path = tmp_path / "optics.toml"
    path.write_text(
        document(model=None, camera_defaults=None, camera_types=None, cameras=None)
        + SCENARIO
        + '[[cameras]]\nx = 2.0\ny = 8.0\nheading = 0.0\ntype = "tele"\nheight = 2.5\n'
    )
    sc = load(path)
    assert sc.model.quality == 125.0 and sc.model.target_height == 1.5
    cam = sc.cameras[0]
    # type's aperture and pixels, the defaults' tilt and vertical aperture, its own height
    assert (cam.aperture, cam.pixels, cam.height, cam.tilt, cam.vertical_aperture) == (
        20.0, 1920.0, 2.5, 20.0, 30.0)  # fmt: skip
    made = sc.make_camera(0.5, 2.5, 20.0)
    assert made.height == 3.5 and made.pixels == 1920.0
    ev = Evaluator(sc)
    assert np.array_equal(ev.scope(made), scope(made, sc.grid, sc.opaque, sc.free,
                                                quality=125.0, target_height=1.5))  # fmt: skip
    # a quality sweep re-limits the same cameras
    wide = Evaluator(sc.with_model(quality="detect")).scope(made)
    strict = Evaluator(sc.with_model(quality="identify")).scope(made)
    assert wide.sum() > strict.sum() > 0 and np.all(wide >= strict)


@pytest.mark.parametrize(
    "extra,key",
    [
        ('[model]\nquality = "look"\n', "model.quality"),
        ("[model]\nquality = -5.0\n", "model.quality"),
        ("[model]\ntarget_height = -1.0\n", "model.target_height"),
        ("[model]\nquality = 125.0\n", "camera_defaults.pixels"),  # nobody has pixels
        ("[camera_defaults]\npixels = 0\n", "camera_defaults.pixels"),
        ("[camera_defaults]\nheight = 1.0\nvertical_aperture = 30.0\n", "camera_defaults.height"),
        ("[camera_defaults]\nheight = 3.0\n", "camera_defaults.height"),
        ("[camera_defaults]\nheight = 3.0\nvertical_aperture = 180.0\n",
         "camera_defaults.vertical_aperture"),
        ("[camera_defaults]\nheight = 3.0\ntilt = 95.0\nvertical_aperture = 30.0\n",
         "camera_defaults.tilt"),
        ('[model]\nquality = "identify"\n[camera_defaults]\npixels = 640\naperture = 360.0\n',
         "aperture"),
        # reachable by nobody: 640 px over 90 degrees identifies only within 1.3 m ...
        ('[model]\nquality = "identify"\n[camera_defaults]\npixels = 64\n', "model.quality"),
        # ... and 4 views pairwise 50 degrees apart do not fit on a 180-degree circle
        ("[model]\nmin_views = 4\nmin_angle = 50.0\n[placement]\ncount = 4\n", "model.min_views"),
    ],
)  # fmt: skip
def test_bad_optics_exit_2_naming_the_key(tmp_path, capsys, extra, key):
    path = tmp_path / "bad-optics.toml"
    path.write_text(
        document(model=None, camera_defaults=None, camera_types=None, cameras=None,
                 placement=None if "[placement]" in extra else '[placement]\ncount = 1\n')
        + extra
    )  # fmt: skip
    assert main(["evaluate", str(path), "--json"]) == 2
    out = capsys.readouterr()
    assert out.out == "" and key in out.err and path.name in out.err, out.err
