# Marker layout for robot 'panda' (30 plates, 64 shell camera(s), 16 poses): `visarm markers suggest panda --count 30 --out config/markers/panda.yaml --cameras shell --shell-count 64 --poses 16 --spread-deg 25.0 --size 0.08 --seed 0`
# Predicted per-joint 1-sigma [deg], worst camera: 0.354  0.277  0.322  0.322  0.288  0.486  2.659
# Plates stand off the link's collision geometry; print them with `visarm markers print`.
markers:
- id: 0
  link: panda_link5
  size_m: 0.08
  xyz: [-0.0958, 0.1335, -0.1557]
  rpy: [-2.7798, -0.6664, 2.0846]
- id: 1
  link: panda_link5
  size_m: 0.08
  xyz: [-0.1083, 0.0742, -0.3259]
  rpy: [-2.7798, -0.6664, 2.0846]
- id: 2
  link: panda_link5
  size_m: 0.08
  xyz: [-0.1676, 0.1682, -0.2569]
  rpy: [-2.8586, -0.0848, 2.2899]
- id: 3
  link: panda_link3
  size_m: 0.08
  xyz: [0.0306, 0.1717, -0.1545]
  rpy: [0.969, 0.9536, 1.9528]
- id: 4
  link: panda_link5
  size_m: 0.08
  xyz: [-0.2279, 0.0191, -0.1855]
  rpy: [-0.4, -0.3016, 0.1249]
- id: 5
  link: panda_link1
  size_m: 0.08
  xyz: [0.1254, -0.1512, -0.1358]
  rpy: [-0.4277, -0.6696, 2.5727]
- id: 6
  link: panda_link1
  size_m: 0.08
  xyz: [0.1286, -0.0783, 0.0017]
  rpy: [-0.7561, -0.8165, -2.5394]
- id: 7
  link: panda_link6
  size_m: 0.08
  xyz: [0.0415, 0.129, 0.1379]
  rpy: [0.912, 0.6405, -1.9985]
- id: 8
  link: panda_link3
  size_m: 0.08
  xyz: [0.1198, 0.0753, -0.1751]
  rpy: [-2.9863, 0.6271, -2.464]
- id: 9
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1442, 0.0039, 0.0326]
  rpy: [-1.5275, -0.0153, 0.3398]
- id: 10
  link: panda_link5
  size_m: 0.08
  xyz: [0.121, 0.171, -0.1312]
  rpy: [0.6829, -1.1676, -2.9662]
- id: 11
  link: panda_link6
  size_m: 0.08
  xyz: [-0.0202, 0.0134, -0.2006]
  rpy: [2.4895, -1.4594, -2.2445]
- id: 12
  link: panda_link1
  size_m: 0.08
  xyz: [-0.0036, 0.181, 0.0373]
  rpy: [-0.0211, -1.0816, -1.5468]
- id: 13
  link: panda_rightfinger
  size_m: 0.08
  xyz: [0.184, -0.0154, 0.0241]
  rpy: [2.9713, -0.3541, 0.0595]
- id: 14
  link: panda_leftfinger
  size_m: 0.08
  xyz: [0.1343, -0.1204, 0.02]
  rpy: [-0.1222, -0.4069, 2.3991]
- id: 15
  link: panda_hand
  size_m: 0.08
  xyz: [-0.2454, -0.2275, -0.2197]
  rpy: [-2.2786, 0.3762, 2.0133]
- id: 16
  link: panda_link7
  size_m: 0.08
  xyz: [0.1204, -0.0217, 0.0765]
  rpy: [-1.5801, 0.0275, -1.8954]
- id: 17
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1545, 0.1586, -0.1143]
  rpy: [-2.234, -0.4585, 1.0923]
- id: 18
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1068, -0.0106, 0.1368]
  rpy: [-1.2967, -0.7474, 2.6946]
- id: 19
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1868, -0.1289, 0.0265]
  rpy: [-1.5968, -0.0379, 2.1732]
- id: 20
  link: panda_link7
  size_m: 0.08
  xyz: [0.0463, 0.2432, -0.0771]
  rpy: [2.2257, 0.4225, -2.9786]
- id: 21
  link: panda_link7
  size_m: 0.08
  xyz: [0.0135, 0.0205, -0.1362]
  rpy: [3.1182, 0.0172, -2.5063]
- id: 22
  link: panda_link3
  size_m: 0.08
  xyz: [-0.0722, -0.0108, 0.0978]
  rpy: [2.718, 1.2611, 0.1804]
- id: 23
  link: panda_hand
  size_m: 0.08
  xyz: [0.1577, -0.0108, 0.1918]
  rpy: [0.7858, -0.046, 1.5619]
- id: 24
  link: panda_link7
  size_m: 0.08
  xyz: [0.045, 0.2252, 0.2385]
  rpy: [0.8533, -0.4124, -2.9533]
- id: 25
  link: panda_link2
  size_m: 0.08
  xyz: [-0.1698, -0.2815, 0.1108]
  rpy: [-1.1789, -0.8677, 2.1506]
- id: 26
  link: panda_link7
  size_m: 0.08
  xyz: [0.1411, -0.1665, 0.0723]
  rpy: [-1.595, -0.0161, 2.5555]
- id: 27
  link: panda_hand
  size_m: 0.08
  xyz: [-0.1402, -0.1427, 0.1631]
  rpy: [-0.9068, -0.4589, 2.0311]
- id: 28
  link: panda_link5
  size_m: 0.08
  xyz: [0.0024, -0.1878, 0.1159]
  rpy: [0.0259, -0.5787, 1.548]
- id: 29
  link: panda_link2
  size_m: 0.08
  xyz: [0.1524, -0.0314, 0.241]
  rpy: [0.6955, -0.0531, 1.9335]
