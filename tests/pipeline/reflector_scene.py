"""A tiny scene for pipeline tests."""

import numpy as np

# Three metal reflectors ahead of the robot's start (it starts at (0.6, 0) heading -x).
TARGETS = np.array([[-2.5, 0.4, 0.5], [-3.0, -0.6, 0.8], [-2.0, -0.3, 0.3]])
SCENE = """
name: three-reflectors
body_height: 0.35
turn_radius: 0.6
path: [[0.0, 0.0], [0.0, 6.0], [3.0, 6.0], [3.0, 0.0]]
primitives:
""" + "".join(f"  - {{type: point, position: [{x}, {y}, {z}], rcs_m2: 1.0, material: metal}}\n"
              for x, y, z in TARGETS)


# the same reflectors plus surfaces the LiDAR sees (a wall and a box)
WALL_SCENE = SCENE.replace("name: three-reflectors", "name: reflectors-and-wall") + (
    "  - {type: rectangle, center: [-3.6, 0.0, 0.8], axis_u: [0, 1, 0], axis_v: [0, 0, 1],"
    " size: [3.0, 1.6], material: concrete, multipath: false}\n"
    "  - {type: box, center: [-2.4, 1.2, 0.3], size: [0.5, 0.5, 0.6], yaw: 0.2,"
    " material: wood}\n")
