# Default marker layout of the KUKA iiwa: six markers, on links 2, 3, 4, 5, 6 and 7
# (METHOD.md: links 2, 4, 6, 7 leave q1/q3 and the wrist weakly observed; the
# extra plates on links 3 and 5 measured 2x lower errors), black square 0.08 m,
# DICT_4X4_50, placed on the link surface the default camera sees at home,
# 3 cm off the shell; the flange plate (link 7) sits on a bracket 16 cm off the
# joint axis (twice the shell offset): the wrist roll q7 is seen through the
# plate's lever arm, and the bracket halved the q7 error (bench, noisy, 1 camera:
# 1.38 -> 0.67 deg mean RMSE; the 1-sigma prediction from the corner Jacobian,
# 0.35 px corners, went 1.02 -> 0.54 deg). Longer brackets on the other links
# made the plates occlude each other in the default view. The plates on links
# 4, 5, 6 and 7 stand 1 cm further off their links than first placed: EGL's
# renders showed the link shells piercing them (markers 1 and 5 were found in
# 44 % and 60 % of bench views, now 99-100 %).
markers:
- id: 0
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [-0.0386, 0.1144, 0.1245]
  rpy: [-0.3715, -0.5918, -0.3491]
- id: 1
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.0152, 0.1335, -0.088]
  rpy: [2.9506, 0.4758, -1.7453]
- id: 2
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.034, 0.0124, 0.1005]
  rpy: [-0.1743, -0.2988, -2.2689]
- id: 3
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.0542, 0.1601, 0.0943]
  rpy: [-1.4993, 0.836, 0.38]

- id: 4
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [0.045, 0.1264, 0.1761]
  rpy: [1.142, 0.2973, 2.5715]
- id: 5
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [0.0122, -0.0749, 0.0539]
  rpy: [0.2666, 1.1583, -1.156]

