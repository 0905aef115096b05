# Default marker layout of the planar 3-DOF arm: one plate on top of each
# link (facing +z, the overhead camera), black square 0.2 m, DICT_4X4_50.
markers:
- {id: 0, link: planar_link_1, size_m: 0.2, xyz: [0.5, 0.0, 0.03], rpy: [0.0, 0.0, 0.0]}
- {id: 1, link: planar_link_2, size_m: 0.2, xyz: [0.5, 0.0, 0.03], rpy: [0.0, 0.0, 0.0]}
- {id: 2, link: planar_link_3, size_m: 0.2, xyz: [0.5, 0.0, 0.03], rpy: [0.0, 0.0, 0.0]}
