"""Named joint configurations of the two arms (rad; pan, lift, elbow, wrist 1, 2, 3).

``REST``: raised and turned away from the table, out of the camera's view; the right
arm's is the left's TCP pose mirrored, solved by IK (a UR arm is not mirror-symmetric in
joint space). ``WORK``: elbow up, cup down over the arm's half of the table; the seed
from which IK finds the working branch.
"""

import numpy as np

REST = {
    "left": np.array([1.54, -1.549, 2.534, -2.554, -1.571, -0.031]),
    "right": np.array([-2.246, -1.55, 2.534, -2.555, -1.57, 2.466]),
}
WORK = {
    "left": np.array([-0.4, -1.11, 2.23, -2.69, -1.571, -1.98]),
    "right": np.array([-0.1, -1.11, 2.23, -2.69, -1.571, -1.67]),
}
