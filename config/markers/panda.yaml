# Marker layout for robot 'panda' (30 plates): `visarm markers suggest panda --count 30 --out config/markers/panda.yaml --shell-count 32 --spread-deg 25 --seed 0`
# Predicted per-joint 1-sigma [deg], worst camera: 0.579  0.278  0.539  0.362  0.420  0.624  2.525
# (Predicted when it was made; `visarm markers check` prints the current prediction.) Plates stand off the link geometry.
markers:
- id: 0
  link: panda_link5
  size_m: 0.08
  xyz: [-0.0958, 0.1335, -0.1557]
  rpy: [-2.7798, -0.6664, 2.0846]
- id: 1
  link: panda_link6
  size_m: 0.08
  xyz: [-0.219, 0.1456, -0.1042]
  rpy: [2.0424, -0.6114, -2.3185]
- id: 2
  link: panda_link5
  size_m: 0.08
  xyz: [-0.158, 0.1681, -0.2329]
  rpy: [-2.7798, -0.6664, 2.0846]
- id: 3
  link: panda_link2
  size_m: 0.08
  xyz: [0.1111, -0.1337, -0.1269]
  rpy: [2.5008, -0.0288, 1.0978]
- id: 4
  link: panda_link3
  size_m: 0.08
  xyz: [0.155, -0.1575, -0.0115]
  rpy: [-1.4155, 0.6271, -2.464]
- id: 5
  link: panda_link1
  size_m: 0.08
  xyz: [0.1286, -0.0783, 0.0017]
  rpy: [-0.7561, -0.8165, -2.5394]
- id: 6
  link: panda_hand
  size_m: 0.08
  xyz: [0.092, -0.0923, -0.0668]
  rpy: [2.2794, 0.3765, 1.1108]
- id: 7
  link: panda_link1
  size_m: 0.08
  xyz: [-0.0036, 0.2207, 0.0584]
  rpy: [-0.0211, -1.0816, -1.5468]
- id: 8
  link: panda_link5
  size_m: 0.08
  xyz: [0.0944, 0.1374, -0.1449]
  rpy: [0.6829, -1.1676, -2.9662]
- id: 9
  link: panda_link7
  size_m: 0.08
  xyz: [0.0923, 0.0764, -0.0606]
  rpy: [3.1127, 0.6279, -2.5229]
- id: 10
  link: panda_link7
  size_m: 0.08
  xyz: [0.0169, -0.1239, 0.0735]
  rpy: [-1.5998, 0.0007, -3.117]
- id: 11
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1868, -0.1289, 0.0265]
  rpy: [-1.5968, -0.0379, 2.1732]
- id: 12
  link: panda_link5
  size_m: 0.08
  xyz: [0.2011, 0.1304, -0.4684]
  rpy: [2.8267, -0.6443, 1.011]
- id: 13
  link: panda_link6
  size_m: 0.08
  xyz: [-0.0128, -0.1515, 0.1702]
  rpy: [-0.8303, 0.1539, 2.9542]
- id: 14
  link: panda_link7
  size_m: 0.08
  xyz: [0.0326, 0.1423, 0.1752]
  rpy: [0.8533, -0.4124, -2.9533]
- id: 15
  link: panda_hand
  size_m: 0.08
  xyz: [-0.2454, -0.2275, -0.2197]
  rpy: [-2.2786, 0.3762, 2.0133]
- id: 16
  link: panda_link4
  size_m: 0.08
  xyz: [-0.1695, 0.3387, 0.1096]
  rpy: [1.0836, 1.022, 3.103]
- id: 17
  link: panda_link7
  size_m: 0.08
  xyz: [0.1204, -0.0217, 0.0765]
  rpy: [-1.5801, 0.0275, -1.8954]
- id: 18
  link: panda_hand
  size_m: 0.08
  xyz: [-0.0032, -0.1527, 0.2277]
  rpy: [0.0005, -0.6568, 1.5616]
- id: 19
  link: panda_link7
  size_m: 0.08
  xyz: [-0.3811, 0.1469, 0.0814]
  rpy: [1.5615, 0.0275, -1.8954]
- id: 20
  link: panda_link2
  size_m: 0.08
  xyz: [-0.1698, -0.2815, 0.1108]
  rpy: [-1.1789, -0.8677, 2.1506]
- id: 21
  link: panda_link3
  size_m: 0.08
  xyz: [0.2396, 0.1625, -0.1239]
  rpy: [-2.7672, 1.2213, -2.202]
- id: 22
  link: panda_hand
  size_m: 0.08
  xyz: [-0.0789, -0.0803, 0.105]
  rpy: [-0.9068, -0.4589, 2.0311]
- id: 23
  link: panda_link6
  size_m: 0.08
  xyz: [0.0466, 0.1635, 0.1722]
  rpy: [0.7155, -0.2598, -2.8755]
- id: 24
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1367, 0.1274, 0.1743]
  rpy: [-0.8622, 0.3765, 1.1108]
- id: 25
  link: panda_link6
  size_m: 0.08
  xyz: [-0.04, 0.0146, -0.2895]
  rpy: [3.0717, -0.2598, -2.8755]
- id: 26
  link: panda_link4
  size_m: 0.08
  xyz: [0.0457, 0.2777, -0.2187]
  rpy: [2.3625, 0.1945, 2.953]
- id: 27
  link: panda_link4
  size_m: 0.08
  xyz: [-0.295, 0.0286, 0.043]
  rpy: [-1.4881, 0.8069, 1.685]
- id: 28
  link: panda_link7
  size_m: 0.08
  xyz: [-0.0194, -0.2066, -0.091]
  rpy: [-2.2883, -0.4124, -2.9533]
- id: 29
  link: panda_link5
  size_m: 0.08
  xyz: [0.2877, -0.1889, 0.0653]
  rpy: [0.8436, -1.1891, 1.5081]
