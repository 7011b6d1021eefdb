"""The live 3-D view's look at the station: one name per object, one colour per part, a
camera that frames the whole cell.

Meshcat draws what the simulator holds (:mod:`workcell.station`): identical parts in
one colour (the two side parts are the same part, and the cameras must see them so) and
no names. :class:`CellView` adds, in the view only, a name over each part and obstacle
(a textured card that follows its object) and gives a part that shares its colour with
an earlier one a colour of its own; :func:`shown_colours` is the same colours for the
page's table, so that the table, the legend and the view say the same.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from pydrake.geometry import Mesh, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from lfd.execution_watch import PartPlace

__all__ = ["CellView", "shown_colours", "obstacle_names", "CELL_EYE", "CELL_TARGET", "OBSTACLE_RGBA"]

# Where the live view looks from and at (world frame, m): from the front and above, both
# arms at rest (their cups at y = +-0.75 m) and the whole table in the picture.
CELL_EYE = (2.45, 0.0, 2.05)
CELL_TARGET = (0.5, 0.0, 0.85)
OBSTACLE_RGBA = (0.62, 0.18, 0.78, 1.0)  # as the simulator's meshcat draws obstacles
# Colours for a part whose catalogue colour an earlier part has (a teal, an orange, ...):
# none is a catalogue part's, the obstacles' or the grippers'.
_SPARE_RGBA = ((0.1, 0.68, 0.62, 1.0), (0.95, 0.55, 0.1, 1.0), (0.55, 0.75, 0.2, 1.0), (0.85, 0.45, 0.7, 1.0))
_ROW_PX = 64  # an atlas row: one card's picture
_ATLAS = "lfd_labels"
_CARD = ((255, 255, 255, 230), 0.045)  # a name: its background, its height in the view (m)
_NEXT_RGBA = (1.0, 0.84, 0.04, 0.45)  # the next subtask's marks: a see-through yellow
_LABEL_LIFT_M = 0.09  # above the object's centre
_SEND_AGAIN_AFTER_S = (0.5, 2.0)  # new cards' poses sent again this long after: their pictures loaded by then
_FONT = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf"
_LABELS = "/lfd_labels"
_NEXT = "/lfd_next"


def shown_colours(catalogue_colours: Mapping[str, tuple]) -> dict[str, tuple]:
    """Part name -> the RGBA the station shows it in: its catalogue colour, or a spare one
    when an earlier part has that colour already."""
    shown: dict[str, tuple] = {}
    spares = iter(_SPARE_RGBA)
    for name, rgba in catalogue_colours.items():
        rgba = tuple(float(v) for v in rgba)
        shown[name] = next(spares, rgba) if rgba in shown.values() else rgba
    return shown


def obstacle_names(perceived: list, scenario_obstacles, *, within_m: float = 0.1) -> list[str]:
    """A name for each perceived obstacle: the scenario's obstacle whose centre lies within
    ``within_m`` of it (the name the legend of the preview gives it), else ``obstacle k``."""
    names = []
    for k, obj in enumerate(perceived):
        xy = np.asarray(obj.position[:2], float)
        near = [(float(np.linalg.norm(xy - np.asarray(o.pose.xy, float))), o.name) for o in scenario_obstacles]
        near = [n for n in near if n[0] <= within_m]
        names.append(min(near)[1] if near else f"obstacle {k + 1}")
    return names


class CellView:
    """The names, colours and camera of the live view in ``meshcat``.

    Parameters
    ----------
    meshcat : pydrake.geometry.Meshcat
    part_colours : dict
        Part name -> RGBA shown (:func:`shown_colours`).
    obstacles : dict
        Obstacle name as shown -> PartPlace (obstacles do not move).
    """

    def __init__(self, meshcat, part_colours: Mapping[str, tuple], obstacles: Mapping[str, PartPlace]):
        self.meshcat = meshcat
        self.part_colours = dict(part_colours)
        self.obstacles = dict(obstacles)
        words = [*self.part_colours, *(f"{n} (obstacle)" for n in self.obstacles)]
        # Meshcat reads a card's files whenever it is sent again; they go with the view.
        self._card_folder = tempfile.TemporaryDirectory(prefix="lfd_labels_")
        self._cards = _cards(Path(self._card_folder.name), [(w, _CARD) for w in words])
        self._shown: set[str] = set()  # names whose card is in meshcat now
        self._poses: dict[str, RigidTransform] = {}  # meshcat path -> the card's pose there
        self._drawn = "/drake/visualizer"  # where meshcat has the cell's geometry
        self._bodies: dict[str, str] = {}  # part -> the body meshcat draws it as, where not its own name
        self._send_again_at: list[float] = []  # monotonic s: when the cards are sent again (send_again_if_due)

    def decorate(self, places: Mapping[str, PartPlace] | None = None, *, drawn: str = "/drake/visualizer") -> None:
        """After meshcat drew the cell afresh: the parts recoloured where they share a
        colour, every object named, the camera framing the cell. ``drawn`` is where the
        cell's geometry is in meshcat's tree."""
        self.meshcat.SetProperty("/Axes", "visible", False)
        self.meshcat.SetCameraPose(np.array(CELL_EYE), np.array(CELL_TARGET))
        self._drawn = drawn
        self.recolour()
        self.meshcat.Delete(_LABELS)
        self._shown.clear()
        self._poses.clear()
        for name, place in self.obstacles.items():
            self._label(f"{name} (obstacle)", place)
        if places is not None:
            self.follow(places)
        self._render_again()

    def drawn_as(self, bodies: Mapping[str, str]) -> None:
        """From now on meshcat draws each part as the simulator's body perceived as it
        (``bodies``: part -> body): the part's colour goes to that body."""
        self._bodies = dict(bodies)

    def recolour(self) -> None:
        """The parts in their shown colours (again: a visualizer that draws the cell anew
        draws them in their own)."""
        for name, rgba in self.part_colours.items():
            self.meshcat.SetProperty(f"{self._drawn}/{self._bodies.get(name, name)}", "color", list(rgba))

    def follow(self, places: Mapping[str, PartPlace]) -> None:
        """The parts' names moved over the parts where they are now."""
        for name, place in places.items():
            self._label(name, place)

    def highlight(self, *, part_place: PartPlace | None = None, cup: PartPlace | None = None) -> None:
        """The next subtask marked before the go-ahead: a yellow glow round its part and
        round its arm's cup; with neither, the marks taken away."""
        self.meshcat.Delete(_NEXT)
        for what, place, radius in (("part", part_place, 0.075), ("cup", cup, 0.11)):
            if place is None:
                continue
            path = f"{_NEXT}/{what}"
            self.meshcat.SetObject(path, Sphere(radius), Rgba(*_NEXT_RGBA))
            self.meshcat.SetTransform(path, RigidTransform(np.array([place.x_m, place.y_m, place.z_m])))  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64, ...] fits no array

    def _label(self, name: str, place: PartPlace) -> None:
        if name not in self._cards:  # a part perception did not find has no name to show
            return
        path = f"{_LABELS}/{_path_name(name)}"
        if name not in self._shown:
            self.meshcat.SetObject(path, Mesh(self._cards[name]), Rgba(1, 1, 1, 1))
            self._shown.add(name)
        at = np.array([place.x_m, place.y_m, place.z_m + _LABEL_LIFT_M])
        self._place(path, at)

    def _place(self, path: str, at: np.ndarray) -> None:
        self._poses[path] = RigidTransform(_facing(np.array(CELL_EYE) - at), at)  # type: ignore[arg-type]  # pydrake's stub: ndarray[float64, ...] fits no array
        self.meshcat.SetTransform(path, self._poses[path])

    def _render_again(self) -> None:
        """Every card's pose to be sent again a moment after new cards were sent
        (:meth:`send_again_if_due`): the browser draws a card black until its picture has
        loaded, and meshcat draws the scene again only when something in it changes (a
        view at rest would keep the black cards)."""
        now = time.monotonic()
        self._send_again_at = [now + delay for delay in _SEND_AGAIN_AFTER_S]

    def send_again_if_due(self) -> None:
        """The cards' poses and the parts' colours sent again, if it is time to
        (:meth:`_render_again`). Called from the thread that made the meshcat (Drake's
        meshcat takes calls from that thread only), while it waits or simulates."""
        now = time.monotonic()
        if not self._send_again_at or now < self._send_again_at[0]:
            return
        self._send_again_at = [t for t in self._send_again_at if t > now]
        self.recolour()
        for path, pose in list(self._poses.items()):
            self.meshcat.SetTransform(path, pose)


def _path_name(name: str) -> str:
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def _facing(towards: np.ndarray) -> RotationMatrix:
    """A card's orientation: its face (+z) towards ``towards`` turned about the world's z
    only and tilted back, its text (+x) level."""
    forward = towards / np.linalg.norm(towards)
    right = np.cross([0.0, 0.0, 1.0], forward)
    right /= np.linalg.norm(right)
    up = np.cross(forward, right)
    return RotationMatrix(np.column_stack([right, up, forward]))


def _cards(folder: Path, cards: list) -> dict[str, Path]:
    """Name -> an OBJ card (a quad in its x-y plane, facing +z) with the name written on
    it, for each (name, (background RGBA, height in the view m)) of ``cards``.

    Every card takes its picture from one atlas, the same file for all: the browser's
    meshcat loads the pictures of the meshes sent close together through one lookup, so
    that a card with a picture of its own may be drawn with none (black)."""
    font = ImageFont.truetype(_FONT, _ROW_PX - 20) if Path(_FONT).is_file() else ImageFont.load_default(_ROW_PX - 20)
    boxes = [tuple(int(v) for v in font.getbbox(name)) for name, _ in cards]
    widths = [right - left + 28 for left, _, right, _ in boxes]
    atlas = Image.new("RGBA", (max(widths), _ROW_PX * len(cards)), (0, 0, 0, 0))
    draw = ImageDraw.Draw(atlas)
    out = {}
    for k, ((name, (background, height_m)), (left, top, _, _), width) in enumerate(zip(cards, boxes, widths)):
        y0 = k * _ROW_PX
        draw.rectangle((0, y0, width - 1, y0 + _ROW_PX - 1), fill=background)
        draw.text((14 - left, y0 + 10 - top), name, font=font, fill=(20, 20, 20, 255))
        # The card's corners and where they lie in the atlas (v up from its bottom edge).
        h, w = height_m / 2, height_m / 2 * width / _ROW_PX
        u1, v0, v1 = width / atlas.width, 1 - (y0 + _ROW_PX) / atlas.height, 1 - y0 / atlas.height
        stem = f"card_{k}"
        (folder / f"{stem}.obj").write_text(
            f"mtllib {_ATLAS}.mtl\nusemtl card\n"
            f"v {-w} {-h} 0\nv {w} {-h} 0\nv {w} {h} 0\nv {-w} {h} 0\n"
            f"vt 0 {v0}\nvt {u1} {v0}\nvt {u1} {v1}\nvt 0 {v1}\nvn 0 0 1\n"
            "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n")
        out[name] = folder / f"{stem}.obj"
    atlas.save(folder / f"{_ATLAS}.png")
    (folder / f"{_ATLAS}.mtl").write_text(f"newmtl card\nKa 1 1 1\nKd 1 1 1\nd 1\nmap_Kd {_ATLAS}.png\n")
    return out
