# Marker layout for robot 'xarm6' (24 plates, 64 shell camera(s), 16 poses): `visarm markers suggest xarm6 --count 24 --out config/markers/xarm6.yaml --cameras shell --shell-count 64 --poses 16 --spread-deg 25.0 --size 0.08 --seed 0`
# Predicted per-joint 1-sigma [deg], worst camera: 0.364  0.563  0.617  0.419  2.551  7.252
# Plates stand off the link's collision geometry; print them with `visarm markers print`.
markers:
- id: 0
  link: link4
  size_m: 0.08
  xyz: [0.2163, 0.0382, -0.0815]
  rpy: [2.786, -0.3262, 0.1184]
- id: 1
  link: link4
  size_m: 0.08
  xyz: [0.16, -0.118, -0.0268]
  rpy: [2.8585, -0.5707, -0.6588]
- id: 2
  link: link1
  size_m: 0.08
  xyz: [-0.2225, 0.0057, -0.0253]
  rpy: [-0.382, -0.308, 0.1212]
- id: 3
  link: link3
  size_m: 0.08
  xyz: [0.174, 0.1359, 0.1733]
  rpy: [-2.6671, -1.1047, 0.2669]
- id: 4
  link: link4
  size_m: 0.08
  xyz: [0.1471, 0.075, 0.0238]
  rpy: [0.5488, -0.8865, 2.6991]
- id: 5
  link: link5
  size_m: 0.08
  xyz: [0.1124, 0.0145, 0.2131]
  rpy: [-0.0785, 0.8583, -3.0664]
- id: 6
  link: link5
  size_m: 0.08
  xyz: [0.0898, -0.0674, 0.0943]
  rpy: [-1.7397, -0.7859, -1.5561]
- id: 7
  link: link1
  size_m: 0.08
  xyz: [-0.0009, -0.1216, 0.0136]
  rpy: [0.0495, -1.2072, 1.5179]
- id: 8
  link: link3
  size_m: 0.08
  xyz: [0.0272, 0.1087, 0.1587]
  rpy: [0.3663, -0.1909, -1.9635]
- id: 9
  link: link5
  size_m: 0.08
  xyz: [-0.0243, 0.0152, -0.1571]
  rpy: [3.0867, -0.3615, -2.9876]
- id: 10
  link: link2
  size_m: 0.08
  xyz: [-0.1095, -0.2943, 0.11]
  rpy: [-0.8613, 0.4628, 0.7989]
- id: 11
  link: link4
  size_m: 0.08
  xyz: [-0.1454, -0.092, -0.03]
  rpy: [-0.7774, -1.2347, 1.5623]
- id: 12
  link: link1
  size_m: 0.08
  xyz: [0.1638, -0.1524, 0.022]
  rpy: [0.8349, -1.2072, 1.5179]
- id: 13
  link: link6
  size_m: 0.08
  xyz: [-0.1069, -0.1109, -0.0181]
  rpy: [3.1416, -0.3491, -2.3562]
- id: 14
  link: link4
  size_m: 0.08
  xyz: [-0.1108, 0.1395, -0.1109]
  rpy: [-2.3482, -1.2347, 1.5623]
- id: 15
  link: link4
  size_m: 0.08
  xyz: [-0.0055, 0.241, -0.1517]
  rpy: [-3.1389, -0.013, 1.5698]
- id: 16
  link: link6
  size_m: 0.08
  xyz: [0.1513, 0.1473, -0.0181]
  rpy: [3.1416, -0.3491, 0.7854]
- id: 17
  link: link6
  size_m: 0.08
  xyz: [0.0732, -0.0058, 0.0391]
  rpy: [0.0, -0.9599, 3.1416]
- id: 18
  link: link6
  size_m: 0.08
  xyz: [-0.0019, -0.1242, 0.0694]
  rpy: [0.0, -0.9599, 1.5708]
- id: 19
  link: link6
  size_m: 0.08
  xyz: [-0.0817, 0.074, 0.0656]
  rpy: [-0.0, -0.9599, -0.7854]
- id: 20
  link: link6
  size_m: 0.08
  xyz: [-0.0019, -0.2252, -0.0181]
  rpy: [3.1416, -0.3491, -1.5708]
- id: 21
  link: link5
  size_m: 0.08
  xyz: [0.0104, 0.2312, 0.0346]
  rpy: [1.2124, -0.0728, -1.7626]
- id: 22
  link: link5
  size_m: 0.08
  xyz: [-0.2153, -0.2427, -0.123]
  rpy: [-2.1034, -0.7605, 2.7391]
- id: 23
  link: link6
  size_m: 0.08
  xyz: [-0.1534, 0.1456, -0.0181]
  rpy: [3.1416, -0.3491, 2.3562]
