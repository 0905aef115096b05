# Default marker layout of the KUKA iiwa: markers on links 2, 4, 6, 7 (METHOD.md
# observability notes), black square 0.08 m, DICT_4X4_50. Placed on the link
# surface seen by the default camera at home, 3 cm off the shell.
markers:
- id: 0
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [-0.0386, 0.1144, 0.1245]
  rpy: [-0.3715, -0.5918, -0.3491]
- id: 1
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.0141, 0.1287, -0.0793]
  rpy: [2.9506, 0.4758, -1.7453]
- id: 2
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.0308, 0.0113, 0.0911]
  rpy: [-0.1743, -0.2988, -2.2689]
- id: 3
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.0255, 0.0753, 0.0938]
  rpy: [-1.4993, 0.836, 0.38]

