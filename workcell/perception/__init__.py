"""Environmental perception: from the head camera's depth image to boxes on the table,
and to the catalogue's parts of other shapes among them.

Steps (paper section 3), one module each, run in order by :func:`perceive`
(:mod:`workcell.perception.detect`): back-project the depth image to a world-frame point
cloud (the camera pose is known from the robot) and find the table plane by RANSAC
(scikit-learn) (:mod:`workcell.perception.table`); mask what stands above it, minus the
robot's own pixels (self-filter), and split the mask into objects (connected
components, scipy) (:mod:`workcell.perception.segmentation`); and measure each object as
a box: the height of its top face above the table, and its footprint from the boundary
of the top face (:mod:`workcell.perception.footprint`).

The boundary is found at sub-pixel accuracy as the midpoint between the last reliable
top-face pixel and the first reliable pixel of another surface (unreliable pixels: no
depth, or on a depth step, as time-of-flight sensors give there), intersected with the
top-face plane, and a rectangle is fitted to those points by least squares with its yaw
refined. A boundary where the neighbouring surface is nearer the camera than the top face
is an occlusion: that side is reported as uncertain, never silently measured short.

A fully seen box's footprint (centre, yaw, length, width) is then fitted to the depth
image itself, analysis by synthesis (:mod:`workcell.perception.depth_fit`): the box is
rendered (ray-box intersection, the table around it) with a slightly soft silhouette,
so that its far sides settle midway between the pixels either side of each depth step,
while side-face pixels locate the camera-facing sides continuously; pixels that the
sensor dropped, which lie on depth steps, say where the silhouette runs. With the colour
camera's image (1920 x 1080, beside the depth camera), the footprint is then fitted to
the outlines of the box's faces in colour, coarse to fine
(:mod:`workcell.perception.colour_fit`): a colour pixel there is about a third of a
depth pixel and free of the depth noise, so this is what measures. Where colour shows
too little (no contrast against the table, a third surface near every edge), the depth
fit stands. Identified parts are fitted the same way with their known size
(:meth:`DetectedObject.refined_in_images`).

Parts of known outline (catalogue meshes: a cylinder, an L-bracket; their outlines from
:func:`~workcell.perception.outline.known_outlines`, given to :func:`perceive`) are
recognised among the boxes by their top face's boundary, the side faces' points and the
table seen around them (:mod:`workcell.perception.outline_match`: the part whose outline
explains them as well as the free box does, or better, with a start pose). Their pose
(x, y, yaw of the part frame, the bounding box's centre) is then fitted as a box's is:
to the depth image, the extruded outline ray-cast with a soft silhouette
(:mod:`workcell.perception.outline_depth`), and to the colour image, the top face, the
silhouette and the side faces of the extrusion rendered with anti-aliased edges
(:mod:`workcell.perception.outline_colour`), by :mod:`workcell.perception.outline_fit`.
They are reported as boxes are, with their bounding box as size, the catalogue part's
name (``part``) and its ``yaw_symmetry``. Without known outlines every box is measured
exactly as before.

Yaw is canonical (see :mod:`workcell.objects`): length >= width, yaw of the length axis
in (-90, 90] degrees, for a square footprint in (-45, 45]; a recognised part's yaw is
that of its frame modulo its symmetry (360-degree-unique for an L, 0 for a cylinder).

Accuracy (bench/bench_perception.py, random scenes 0-99, 9-frame median depth and one
colour frame): identified parts within 0.43 mm (median 0.04) and 0.32 degrees (median
0.03); the free measurement of sizes 0.16 mm at the median, 0.6 at the 95th percentile
and 2.3 at worst. Depth alone (the colour image washed out): positions within 1.6 mm,
yaws within 1.6 degrees, sizes within 3.9 mm. Parts of known outline
(bench/bench_shapes.py, 50 scenes of a cylinder, an L-bracket and a box turned any
amount): all found and identified, the cylinder within 0.10 mm, the L within 0.18 mm and
0.13 degrees; depth alone 0.24 mm, 0.79 mm and 0.50 degrees.
"""

from workcell.perception._errors import PerceptionError
from workcell.perception.detect import (
    DetectedObject,
    PerceptionParams,
    PerceptionResult,
    perceive,
    perceive_frame,
)
from workcell.perception.footprint import fit_known_box
from workcell.perception.outline import KnownOutline, known_outlines

__all__ = ["PerceptionParams", "DetectedObject", "PerceptionResult", "PerceptionError",
           "perceive", "perceive_frame", "fit_known_box", "KnownOutline", "known_outlines"]
