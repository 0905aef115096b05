# Marker layout for robot 'xarm6' (24 plates, 32 shell camera(s), 16 poses): `visarm markers suggest xarm6 --count 24 --out config/markers/xarm6.yaml --cameras shell --shell-count 32 --poses 16 --spread-deg 25.0 --size 0.08 --seed 0`
# Predicted per-joint 1-sigma [deg], worst camera: 0.229  0.279  0.492  0.437  2.523 10.000
# Plates stand off the link's collision geometry; print them with `visarm markers print`.
markers:
- id: 0
  link: link5
  size_m: 0.08
  xyz: [-0.0544, -0.1941, 0.0594]
  rpy: [-1.4003, -0.3248, 2.6467]
- id: 1
  link: link2
  size_m: 0.08
  xyz: [0.001, -0.2212, 0.1844]
  rpy: [-0.0806, -1.016, 1.7376]
- id: 2
  link: link5
  size_m: 0.08
  xyz: [-0.0103, -0.1003, 0.0425]
  rpy: [-1.4003, -0.3248, 2.6467]
- id: 3
  link: link4
  size_m: 0.08
  xyz: [-0.0057, -0.1137, -0.1198]
  rpy: [3.1319, -1.296, -1.5623]
- id: 4
  link: link4
  size_m: 0.08
  xyz: [-0.0059, -0.2147, -0.1483]
  rpy: [3.1319, -1.296, -1.5623]
- id: 5
  link: link4
  size_m: 0.08
  xyz: [0.1471, 0.075, 0.0238]
  rpy: [0.5488, -0.8865, 2.6991]
- id: 6
  link: link2
  size_m: 0.08
  xyz: [0.1758, -0.1254, -0.1327]
  rpy: [2.3949, 0.0313, 1.2494]
- id: 7
  link: link1
  size_m: 0.08
  xyz: [0.1638, -0.1524, 0.022]
  rpy: [0.8349, -1.2072, 1.5179]
- id: 8
  link: link1
  size_m: 0.08
  xyz: [-0.2009, 0.0543, 0.1026]
  rpy: [-0.5731, -0.8564, 0.4536]
- id: 9
  link: link1
  size_m: 0.08
  xyz: [0.1549, 0.0015, -0.0364]
  rpy: [1.6203, -1.2072, 1.5179]
- id: 10
  link: link2
  size_m: 0.08
  xyz: [-0.1294, -0.1366, -0.0978]
  rpy: [-2.4726, 0.0658, 2.085]
- id: 11
  link: link2
  size_m: 0.08
  xyz: [-0.1663, -0.1335, 0.2191]
  rpy: [-0.8316, -0.4062, 1.6873]
- id: 12
  link: link6
  size_m: 0.08
  xyz: [0.0507, -0.0584, 0.0386]
  rpy: [0.0, -0.9599, 2.3562]
- id: 13
  link: link6
  size_m: 0.08
  xyz: [-0.0787, -0.0827, 0.0626]
  rpy: [0.0, -0.9599, 0.7854]
- id: 14
  link: link6
  size_m: 0.08
  xyz: [-0.0019, 0.0732, 0.0419]
  rpy: [0.0, -0.9599, -1.5708]
- id: 15
  link: link5
  size_m: 0.08
  xyz: [0.1607, -0.1175, -0.0229]
  rpy: [-1.8272, -0.2633, -2.3526]
- id: 16
  link: link6
  size_m: 0.08
  xyz: [-0.1165, 0.1088, 0.1001]
  rpy: [-0.0, -0.9599, -0.7854]
- id: 17
  link: link5
  size_m: 0.08
  xyz: [-0.2153, -0.2427, -0.123]
  rpy: [-2.1034, -0.7605, 2.7391]
- id: 18
  link: link6
  size_m: 0.08
  xyz: [0.1148, 0.1109, 0.1021]
  rpy: [0.0, -0.9599, -2.3562]
- id: 19
  link: link4
  size_m: 0.08
  xyz: [-0.1533, 0.1796, -0.1248]
  rpy: [-2.3482, -1.2347, 1.5623]
- id: 20
  link: link5
  size_m: 0.08
  xyz: [-0.0427, 0.1215, 0.1891]
  rpy: [0.6789, 0.1101, -2.5923]
- id: 21
  link: link5
  size_m: 0.08
  xyz: [0.2265, 0.0335, 0.1463]
  rpy: [-0.091, -0.9709, -2.9318]
- id: 22
  link: link5
  size_m: 0.08
  xyz: [-0.0022, -0.1898, -0.1824]
  rpy: [-2.411, -0.3615, -2.9876]
- id: 23
  link: link5
  size_m: 0.08
  xyz: [-0.0978, 0.1767, 0.076]
  rpy: [1.3144, -0.2633, -2.3526]
