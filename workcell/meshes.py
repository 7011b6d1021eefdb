"""Catalogue parts given as meshes (OBJ or STL): load, check and measure them with trimesh.

A part mesh is one closed, outward-facing body in metres. :func:`load_part_mesh` refuses
anything else with a :class:`~workcell._checks.ScenarioError` that names the file and the
fix, and recentres the mesh on its axis-aligned bounding box: that centre is the part's
frame (z up, the part lying on its bottom face at z = -height / 2). :func:`measure_mesh`
gives what the cell needs of it: the bounding box, mass properties scaled to the
catalogue's mass, the convex hull, the collision shape (the hull, or for a part whose
outline has a notch, convex pieces that leave the notch free), the top-view outline, the
flat upward faces a suction cup can seal on, and the symmetry about z.

Top-view geometry is done with shapely (trimesh's own polygon tools use it): an outline is
the union of the mesh's upward triangles seen from above, so an L-bracket keeps its notch.
"""

from __future__ import annotations

import functools
import io
import math
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
import trimesh
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient
from shapely.ops import polylabel, unary_union

from workcell._checks import ScenarioError, existing_file
from workcell.assembly import MAX_PART_SIDE, MIN_PART_SIDE
from workcell.errors import UserError, clip, cut
from workcell.polygons import convex_pieces
from workcell.reading import name_inside, read_bounded, regular_file

__all__ = ["MeshPart", "named_mesh_file", "load_part_mesh", "measure_mesh", "mass_properties", "top_outline", "grasp_faces",
           "yaw_symmetry", "collision_hulls", "support_points", "obj_text", "render_obj", "MAX_MESH_BYTES", "MAX_MESH_FACES",
           "MAX_PART_EXTENT", "MIN_PART_EXTENT", "CONTINUOUS"]

MAX_MESH_BYTES = 20 << 20  # a part mesh of the size below is a few MB at most
MAX_MESH_FACES = 200_000
MAX_PART_EXTENT = MAX_PART_SIDE  # m: a box part's bound; a mesh in millimetres measures 1000x
MIN_PART_EXTENT = MIN_PART_SIDE  # m: smaller than a cup can pick
MAX_COORDINATE = 1e4  # m from the file's origin: farther is no part of this cell (nor of any in millimetres)
_MAX_MATERIAL_BYTES = 1 << 20  # a material library is a few lines
_FORMATS = (".obj", ".stl")
_ARCHIVES = {b"PK\x03\x04": "a zip archive", b"\x1f\x8b": "a gzip archive", b"7z\xbc\xaf": "a 7-Zip archive",
             b"Rar!": "a RAR archive", b"\x89PNG": "a PNG image", b"%PDF": "a PDF document",
             b"\x7fELF": "a program (ELF)", b"glTF": "a binary glTF", b"ply": "a PLY mesh"}
_FLAT_DEG = 1.0  # a face within this of +z counts as upward
_SYMMETRY_TOLERANCE = 0.01  # of the outline's area: what a turn may leave uncovered
_MAX_ORDER = 12  # highest discrete order of yaw symmetry looked for
CONTINUOUS = 0  # yaw_symmetry of a part that looks the same turned by any angle


@dataclass(frozen=True)
class MeshPart:
    """What the cell needs of a checked part mesh, in the part's frame (metres, kg).

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The mesh, recentred on its bounding box.
    size : array, shape (3,)
        The bounding box [x, y, z].
    center_of_mass : array, shape (3,)
    inertia : array, shape (3, 3)
        Rotational inertia about the centre of mass (kg m^2), for the catalogue's mass.
    hull : array, shape (n, 3)
        Vertices of the convex hull.
    collision_hulls : tuple of array shape (m, 3)
        The collision shape as convex pieces (:func:`collision_hulls`).
    outline : array, shape (k, 2)
        Top-view outline, counter-clockwise.
    grasp_faces : tuple of (array shape (3,), float)
        Centre and area (m^2) of each flat upward face a cup can seal on, largest first.
    grasp_outlines : tuple of array shape (m, 2)
        Each grasp face's polygon in xy (counter-clockwise), in the order of ``grasp_faces``.
    yaw_symmetry : int
        Order of rotational symmetry about the frame's z axis (1: none; 0: continuous).
    """

    mesh: trimesh.Trimesh
    size: np.ndarray
    center_of_mass: np.ndarray
    inertia: np.ndarray
    hull: np.ndarray
    collision_hulls: tuple
    outline: np.ndarray
    grasp_faces: tuple
    grasp_outlines: tuple
    yaw_symmetry: int


def named_mesh_file(at: str, name, folder: Path, *, what: str, named_in: str, missing: str = "") -> Path:
    """The mesh file a file names: a package://lfd_models/ URL, or a name inside
    ``folder`` (the naming file's; ``named_in`` says whose, "catalogue" or "scenario").

    Raises
    ------
    ScenarioError
        A name that leads to a named pipe, a device or a folder (said as what it is, even
        through a link out of the folder: its kind is the better reason), a name outside
        the folder, a file that does not exist (``missing`` says what to do then). ``what``
        is what to give instead.
    """
    if not (isinstance(name, str) and name.startswith("package://")):
        _refuse_special(at, folder, name, what=what)
        try:
            name = str(name_inside(folder, name, what="mesh", error=ScenarioError))
        except ScenarioError as err:
            raise ScenarioError(f"{at}: {err}; name a mesh relative to the {named_in}'s folder (inside it) or "
                                f"as a package://lfd_models/ URL") from None
    return existing_file(at, name, what=what, missing=missing)


def _refuse_special(at: str, folder: Path, name, *, what: str) -> None:
    """Refuse a mesh name that leads to a named pipe, a device or a folder as what it is."""
    if not isinstance(name, str) or not name or "\0" in name:
        return
    candidate = folder / name
    try:
        present = candidate.exists()
    except OSError:
        return
    if present:
        existing_file(at, str(candidate), what=what)


def load_part_mesh(path, where: str, *, thing: str = "part") -> trimesh.Trimesh:
    """The checked mesh of a part (or of an obstacle), recentred on its bounding box.

    Parameters
    ----------
    path : path-like
        An OBJ or STL file.
    where : str
        Where the file was named (catalogue or scenario file and field), to start each
        message.
    thing : str
        What the mesh is of, as the messages name it: ``"part"`` or ``"obstacle"``.

    Raises
    ------
    ScenarioError
        A path that is no regular file (a named pipe, a device, a folder: named as such),
        a file that is not OBJ or STL or whose bytes are not the format its suffix says
        (an archive, an image, a binary OBJ, an STL of the wrong size), too large, an OBJ
        whose material library is no regular file or lies outside its folder, a vertex
        that is not finite or farther than :data:`MAX_COORDINATE`, not in metres (a
        bounding box over 1 m: in millimetres, it says so; under 5 mm), thinner than
        5 mm, not closed (watertight), of more than one body, enclosing no volume, or
        with its faces wound inside out.

    Nothing but the file itself (and its material library, through
    :mod:`workcell.reading`) is opened: trimesh reads the bytes read here.
    """
    path = Path(path)
    at = f"{where}: {path}"
    try:
        regular_file(path, what="mesh file (OBJ or STL)", error=ScenarioError)
    except ScenarioError as err:  # a folder, a named pipe, a device: named as what it is
        raise ScenarioError(f"{where}: {err}") from None
    if path.suffix.lower() not in _FORMATS:
        raise ScenarioError(f"{at}: {_a(thing)} mesh is an OBJ or STL file, not {path.suffix or 'a file without a suffix'}; "
                            f"export it as .obj or .stl")
    data = read_bounded(path, what="mesh", limit=MAX_MESH_BYTES, error=ScenarioError,
                        too_large=f"more than {_a(thing)} mesh needs ({MAX_MESH_BYTES >> 20} MB at most); simplify it")
    _check_format(data, path.suffix.lower(), at, thing=thing)
    if path.suffix.lower() == ".obj":
        _check_material_libraries(data, path.parent, at)
    mesh = _read(data, path, at, thing=thing)
    with np.errstate(divide="ignore", invalid="ignore"):  # trimesh divides by a degenerate mesh's volume
        _check(mesh, at, thing=thing)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def _check(mesh: trimesh.Trimesh, at: str, *, thing: str) -> None:
    """Refuse a mesh that is no single closed outward-facing body in metres."""
    if len(mesh.faces) > MAX_MESH_FACES:
        raise ScenarioError(f"{at}: {len(mesh.faces)} faces, more than {_a(thing)} needs ({MAX_MESH_FACES} at most); "
                            f"simplify it (e.g. trimesh's simplify_quadric_decimation)")
    _check_extents(mesh.extents, at, thing=thing)
    bodies = mesh.body_count  # connected pieces, as mesh.split() would cut it into
    if bodies > 1:
        raise ScenarioError(f"{at}: {bodies} separate bodies; {_a(thing)} is one piece: give each body its own {thing} "
                            f"(or join them into one closed mesh)")
    if not mesh.is_watertight:
        raise ScenarioError(f"{at}: not watertight (the surface has holes or open edges); close it "
                            f"(e.g. trimesh's fill_holes, or re-export the solid) so that it encloses a volume")
    extents = mesh.extents
    if not mesh.is_winding_consistent:
        raise ScenarioError(f"{at}: its faces are wound inconsistently (some face in, some out); orient them "
                            f"(trimesh's fix_normals) and export it again")
    if abs(mesh.volume) < 1e-3 * float(np.prod(extents)) or abs(mesh.volume) < 1e-12:
        raise ScenarioError(f"{at}: encloses (almost) no volume ({abs(mesh.volume):.3g} m^3): degenerate, "
                            f"a flat or collapsed surface; give the {thing}'s solid")
    if extents.min() < MIN_PART_EXTENT:
        raise ScenarioError(f"{at}: measures {_dimensions(extents)} m, thinner than {1000 * MIN_PART_EXTENT:g} mm "
                            f"on a side: no {thing} this cell can hold (a foil?); give the {thing}'s solid in metres")
    if mesh.volume < 0:
        raise ScenarioError(f"{at}: its faces are wound inside out (negative volume {mesh.volume:.3g} m^3); "
                            f"flip them (trimesh's fix_normals, or invert the normals in the modeller) and "
                            f"export it again")


def _check_extents(extents, at: str, *, thing: str) -> None:
    """Refuse a bounding box no part of this cell has: in millimetres, too large, too small
    or too thin on a side."""
    high = float(extents.max())
    if high > MAX_PART_EXTENT:
        if MIN_PART_EXTENT <= high / 1000 <= MAX_PART_EXTENT:
            raise ScenarioError(f"{at}: looks like millimetres: its bounding box is {_dimensions(extents)} m, "
                                f"larger than {MAX_PART_EXTENT:g} m; scale it by 0.001 (export it in metres)")
        raise ScenarioError(f"{at}: measures {_dimensions(extents)} m, larger than {MAX_PART_EXTENT:g} m on a "
                            f"side: no {thing} of this cell; give it in metres")
    if high < MIN_PART_EXTENT:
        raise ScenarioError(f"{at}: measures {_dimensions(extents)} m, smaller than {1000 * MIN_PART_EXTENT:g} mm: "
                            f"give it in metres (a mesh in kilometres or scaled down measures this small)")


def _check_format(data: bytes, suffix: str, at: str, *, thing: str) -> None:
    """Refuse bytes that are not the format the suffix says: an OBJ is text, an STL a
    binary one of the size its header says or an ASCII one that starts with ``solid``."""
    for magic, kind in _ARCHIVES.items():
        if data.startswith(magic) and not (suffix == ".stl" and _binary_stl_size(data) == len(data)):
            raise ScenarioError(f"{at}: not a readable mesh: the file is {kind}, not {_FORMAT_NAMES[suffix]}; "
                                f"give an OBJ or STL file of the {thing}")
    if suffix == ".obj":
        if b"\0" in data:
            raise ScenarioError(f"{at}: not a readable mesh: a binary file (it holds NUL bytes), but an OBJ file "
                                f"is text; give an OBJ or STL file of the {thing}")
        return
    if _binary_stl_size(data) == len(data):
        if (len(data) - 84) // 50 > MAX_MESH_FACES:
            raise ScenarioError(f"{at}: {(len(data) - 84) // 50} faces, more than {_a(thing)} needs "
                                f"({MAX_MESH_FACES} at most); simplify it")
        return
    if data.lstrip()[:5].lower() == b"solid" and b"\0" not in data:
        return
    expected = _binary_stl_size(data)
    header = (f"its header counts {(expected - 84) // 50} triangles ({expected} bytes), the file has {len(data)}"
              if expected else f"it is {len(data)} bytes, shorter than an STL header")
    raise ScenarioError(f"{at}: not a readable mesh: neither a binary STL ({header}) nor an ASCII STL (text "
                        f"that starts with 'solid'); give an OBJ or STL file of the {thing}")


_FORMAT_NAMES = {".obj": "an OBJ mesh (text)", ".stl": "an STL mesh"}


def _binary_stl_size(data: bytes) -> int:
    """The size a binary STL of this header would have (80 bytes, a triangle count, 50
    bytes a triangle), 0 when it is too short for one."""
    if len(data) < 84:
        return 0
    return 84 + 50 * struct.unpack_from("<I", data, 80)[0]


def _check_material_libraries(data: bytes, folder: Path, at: str) -> None:
    """Refuse an OBJ whose material library (``mtllib``) lies outside its folder or is no
    regular file: trimesh would open it. A missing one is left out (colours are the
    catalogue's)."""
    text = data.decode("utf-8", errors="replace")
    for line in text.splitlines():
        if not line.lstrip().startswith("mtllib"):
            continue
        name = line.lstrip()[6:].strip()
        if not name:
            continue
        try:
            if "\0" not in name and (folder / name).exists():  # its kind first: a pipe linked from outside is a pipe
                regular_file(folder / name, what="material library (mtllib) of the mesh", error=ScenarioError)
            name_inside(folder, name, what="material library (mtllib)", error=ScenarioError)
        except ScenarioError as err:
            raise ScenarioError(f"{at}: mtllib {cut(name)}: {err}") from None
        except (OSError, ValueError) as err:
            raise ScenarioError(f"{at}: mtllib {cut(name)}: not a usable file name ({err})") from None


class _FolderResolver(trimesh.resolvers.Resolver):
    """What trimesh may open beside a mesh: its material library (``.mtl``), inside the
    mesh's folder, read through :func:`workcell.reading.read_bounded` (never a pipe).
    Nothing else: a texture image is never decoded (the part's colour is the catalogue's;
    a small image file can unpack to gigabytes)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    def get(self, key):
        if not isinstance(key, str) or not key.strip().lower().endswith(".mtl"):
            raise OSError("lfd reads no texture of a part mesh")  # trimesh leaves it out
        try:
            path = name_inside(self.folder, key, what="file", error=ScenarioError)
            return read_bounded(path, what="material file", limit=_MAX_MATERIAL_BYTES, error=ScenarioError)
        except UserError as err:
            raise OSError(str(err)) from None  # trimesh leaves a material it cannot read out

    def write(self, name, data):
        raise OSError("lfd writes no file beside a mesh")

    def namespaced(self, namespace):
        return _FolderResolver(self.folder / namespace)

    def keys(self):
        return iter(())


def _check_vertices(vertices: np.ndarray, at: str, *, thing: str) -> None:
    """Refuse a vertex that is not finite or lies farther than any part of the cell."""
    finite = np.isfinite(vertices).all(axis=1)
    if not finite.all():
        index = int(np.flatnonzero(~finite)[0])
        raise ScenarioError(f"{at}: vertex {index + 1} is not finite ({', '.join(f'{v:g}' for v in vertices[index])}); "
                            f"give the {thing}'s mesh with numbers for every coordinate")
    reach = float(np.abs(vertices).max()) if len(vertices) else 0.0
    if reach > MAX_COORDINATE:
        raise ScenarioError(f"{at}: coordinates up to {reach:.3g} m: not {_a(thing)} of this cell ({_a(thing)} is at most "
                            f"{MAX_PART_EXTENT:g} m on a side, within {MAX_COORDINATE:g} m of its file's origin); "
                            f"give it in metres")


def _read(data: bytes, path: Path, at: str, *, thing: str) -> trimesh.Trimesh:
    """The file's bytes as one triangle mesh with coincident vertices merged, or a refusal."""
    try:
        with np.errstate(all="ignore"):
            loaded = trimesh.load(io.BytesIO(data), file_type=path.suffix.lower()[1:], force="mesh", process=False,
                                  resolver=_FolderResolver(path.parent))
    except Exception as err:  # trimesh raises whatever its readers raise on bad bytes
        raise ScenarioError(f"{at}: not a readable mesh ({type(err).__name__}: {clip(err, 120)}); "
                            f"give an OBJ or STL file of the {thing}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ScenarioError(f"{at}: not a readable mesh (no triangles found in it); give an OBJ or STL file "
                            f"of the {thing}")
    _check_vertices(np.asarray(loaded.vertices, float), at, thing=thing)
    loaded.process()
    # Seams of texture coordinates or normals split vertices; merged, the surface closes.
    loaded.merge_vertices(merge_tex=True, merge_norm=True)
    loaded.remove_unreferenced_vertices()
    return loaded


def _a(noun: str) -> str:
    """``noun`` with its indefinite article: "a part", "an obstacle"."""
    return f"{'an' if noun[:1] in 'aeiou' else 'a'} {noun}"


def _dimensions(extents) -> str:
    return " x ".join(f"{v:.4g}" for v in extents)


def mass_properties(mesh: trimesh.Trimesh, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass, array shape (3,); inertia about it, array shape (3, 3), kg m^2) of a
    solid of uniform density and total ``mass`` (kg) filling ``mesh``."""
    properties = trimesh.triangles.mass_properties(mesh.triangles, density=mass / mesh.volume)
    return np.asarray(properties.center_mass, float), np.asarray(properties.inertia, float)


def _upward(mesh: trimesh.Trimesh) -> np.ndarray:
    """Indices of the faces whose normal is within a degree of +z."""
    return np.flatnonzero(mesh.face_normals[:, 2] > math.cos(math.radians(_FLAT_DEG)))


def _xy_polygon(mesh: trimesh.Trimesh, faces) -> Polygon | None:
    """Union of ``faces`` seen from above (shapely), or None when it is not one polygon."""
    triangles = [Polygon(t) for t in mesh.triangles[faces][:, :, :2]]
    union = unary_union([t for t in triangles if t.area > 0]).buffer(0)
    if union.geom_type == "MultiPolygon":
        return None
    return union if not union.is_empty else None


def _ring(polygon: Polygon, scale: float) -> np.ndarray:
    """The polygon's exterior without its closing point, collinear points dropped,
    counter-clockwise, shape (k, 2)."""
    simple = orient(polygon.simplify(1e-6 * scale, preserve_topology=True), 1.0)
    return np.asarray(simple.exterior.coords)[:-1]


def top_outline(mesh: trimesh.Trimesh) -> np.ndarray:
    """The part's top-view outline: everything of it seen from above, array shape (k, 2),
    counter-clockwise (an L-bracket's six corners; a hole through the part is ignored).

    The union of the triangles that face up covers the projection of a closed mesh;
    should it fall apart (a part with an overhang on stalks), the convex hull of the
    projection stands in."""
    up = np.flatnonzero(mesh.face_normals[:, 2] > 1e-9)
    polygon = _xy_polygon(mesh, up)
    if polygon is None:
        polygon = shapely.MultiPoint(mesh.vertices[:, :2]).convex_hull
    return _ring(Polygon(polygon.exterior), float(mesh.scale))


def grasp_faces(mesh: trimesh.Trimesh, cup_radius: float) -> tuple[tuple, tuple]:
    """The flat upward faces that a cup of ``cup_radius`` (m) can seal on: a disc of that
    radius fits inside the face.

    Returns
    -------
    faces : tuple of (array shape (3,), float)
        Each face's centre (where the cup goes: the face's centroid when the disc fits
        there, else the point farthest inside the face) and its area (m^2), largest first.
    outlines : tuple of array shape (m, 2)
        Each face's polygon in xy, counter-clockwise, in the same order.
    """
    up = set(_upward(mesh).tolist())
    groups = [list(f) for f in mesh.facets if int(f[0]) in up]
    grouped = {int(i) for g in groups for i in g}
    groups += [[i] for i in sorted(up - grouped)]  # single triangles are no facet
    found = []
    for group in groups:
        polygon = _xy_polygon(mesh, group)
        if polygon is None or polygon.buffer(-cup_radius).is_empty:
            continue
        centre = polygon.centroid
        if not polygon.contains(centre.buffer(cup_radius)):
            centre = polylabel(polygon, tolerance=1e-5)
        z = float(mesh.vertices[mesh.faces[group]][:, :, 2].mean())
        found.append((polygon.area, np.array([centre.x, centre.y, z]), _ring(polygon, float(mesh.scale))))
    found.sort(key=lambda item: -item[0])
    return (tuple((centre, float(area)) for area, centre, _ in found),
            tuple(outline for _, _, outline in found))


def yaw_symmetry(outline: np.ndarray) -> int:
    """Order of the rotational symmetry of ``outline`` (array shape (k, 2)) about the
    origin: the largest n <= 12 such that turned by 360/n degrees it covers itself (to 1 %
    of its area); :data:`CONTINUOUS` (0) when any turn does (a cylinder); 1 for none."""
    polygon = Polygon(outline)

    def covers(angle: float) -> bool:
        c, s = math.cos(angle), math.sin(angle)
        turned = Polygon(np.asarray(outline) @ np.array([[c, s], [-s, c]]))
        return polygon.symmetric_difference(turned).area < _SYMMETRY_TOLERANCE * polygon.area

    # Turns no discrete symmetry of order <= 12 allows (none is a multiple of 30 degrees).
    if all(covers(math.radians(a)) for a in (17.0, 41.0, 113.0)):
        return CONTINUOUS
    for order in range(_MAX_ORDER, 1, -1):
        if covers(2 * math.pi / order):
            return order
    return 1


def collision_hulls(mesh: trimesh.Trimesh, hull: np.ndarray, outline: np.ndarray) -> tuple:
    """The part's collision shape as convex pieces, each the vertices of one, array shape
    (m, 3): the convex hull ``hull`` (n, 3) when the top-view ``outline`` (k, 2) is convex;
    else each convex piece of the outline (:func:`workcell.polygons.convex_pieces`)
    extruded from the mesh's bottom to its top. A hull would fill an L-bracket's notch,
    where another part may stand; the extruded pieces are exact for a part of one
    thickness (a plate, a bracket) and cover any other part whole."""
    pieces = convex_pieces(np.asarray(outline, float))
    if len(pieces) == 1:
        return (np.asarray(hull, float),)
    low, high = (float(v) for v in mesh.bounds[:, 2])
    return tuple(np.vstack([np.column_stack([outline[piece], np.full(len(piece), z)]) for z in (low, high)])
                 for piece in pieces)


def support_points(hull: np.ndarray, count: int = 8) -> np.ndarray:
    """Up to ``count`` hull vertices in each of the bottom and the top plane, spread out
    (farthest-point order from the first), array shape (m, 3): where small spheres give
    point contact a support polygon to rest on."""
    hull = np.asarray(hull, float)
    low, high = hull[:, 2].min(), hull[:, 2].max()
    tolerance = 1e-6 + 1e-4 * (high - low)
    chosen = []
    for plane in (low, high):
        candidates = hull[np.abs(hull[:, 2] - plane) < tolerance]
        picked = [candidates[np.argmax(np.linalg.norm(candidates[:, :2], axis=1))]]
        distance = np.linalg.norm(candidates - picked[0], axis=1)
        while len(picked) < min(count, len(candidates)):
            picked.append(candidates[int(np.argmax(distance))])
            distance = np.minimum(distance, np.linalg.norm(candidates - picked[-1], axis=1))
        chosen += picked
    return np.array(chosen)


def obj_text(mesh: trimesh.Trimesh) -> str:
    """The mesh as the text of an OBJ file for a renderer: vertices, normals (renderers
    need them) and faces, split at sharp edges (trimesh's ``smooth_shaded``) so that a
    flat face shades flat and a round one smooth."""
    shaded = mesh.smooth_shaded
    lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in shaded.vertices]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in shaded.vertex_normals]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in shaded.faces + 1]
    return "\n".join(lines) + "\n"


def render_obj(path) -> str:
    """The checked, recentred mesh of ``path`` as OBJ text for a renderer (:func:`obj_text`),
    kept while the file stays the same (every simulator built draws it)."""
    path = Path(path)
    stat = path.stat()
    return _render_obj(str(path), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=64)
def _render_obj(path: str, mtime_ns: int, size: int) -> str:
    del mtime_ns, size  # the cache key
    return obj_text(load_part_mesh(path, path))


def measure_mesh(path, where: str, mass: float, cup_radius: float) -> MeshPart:
    """Load and check ``path`` (:func:`load_part_mesh`) and measure it (see :class:`MeshPart`).

    Measured once per file version: the result is kept while the file's size and
    modification time stay the same."""
    path = Path(path)
    stat = path.stat()
    return _measured(str(path), mtime_ns=stat.st_mtime_ns, size=stat.st_size, where=where, mass=float(mass),
                     cup_radius=float(cup_radius))


@functools.lru_cache(maxsize=64)
def _measured(path: str, *, mtime_ns: int, size: int, where: str, mass: float, cup_radius: float) -> MeshPart:
    del mtime_ns, size  # the cache key: a changed file is measured anew
    mesh = load_part_mesh(path, where)
    center_of_mass, inertia = mass_properties(mesh, mass)
    outline = top_outline(mesh)
    faces, outlines = grasp_faces(mesh, cup_radius)
    hull = np.asarray(mesh.convex_hull.vertices, float)
    return MeshPart(mesh=mesh, size=np.asarray(mesh.extents, float), center_of_mass=center_of_mass,
                    inertia=inertia, hull=hull, collision_hulls=collision_hulls(mesh, hull, outline), outline=outline,
                    grasp_faces=faces, grasp_outlines=outlines, yaw_symmetry=yaw_symmetry(outline))
