# Marker layout for robot 'iiwa' (30 plates): `visarm markers suggest iiwa --count 30 --out config/markers/iiwa.yaml --shell-count 32 --spread-deg 25 --seed 0`
# Predicted per-joint 1-sigma [deg], worst camera: 0.492  0.467  0.587  0.584  0.613  0.414  9.356
# (Predicted when it was made; `visarm markers check` prints the current prediction.) Plates stand off the link geometry.
markers:
- id: 0
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [0.0988, 0.1307, 0.122]
  rpy: [0.8072, 0.507, 1.6156]
- id: 1
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [-0.1413, 0.0402, 0.2891]
  rpy: [0.3761, -0.6479, -1.066]
- id: 2
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [0.186, 0.3419, 0.1128]
  rpy: [1.2402, 0.8398, 2.2851]
- id: 3
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.2345, -0.1011, 0.281]
  rpy: [-0.6227, -0.834, -2.6529]
- id: 4
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.15, -0.0767, 0.2237]
  rpy: [-0.6227, -0.834, -2.6529]
- id: 5
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [-0.0013, 0.3795, 0.1873]
  rpy: [0.0435, 1.1176, 1.6442]
- id: 6
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.1182, 0.1142, 0.0176]
  rpy: [-2.3562, -1.5708, 0.0]
- id: 7
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.1909, -0.0338, 0.123]
  rpy: [-1.514, -1.1674, -1.6325]
- id: 8
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.0806, 0.0884, 0.0176]
  rpy: [-0.7854, -1.5708, 0.0]
- id: 9
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.0023, -0.1508, -0.1014]
  rpy: [-3.1416, -0.9599, -1.5708]
- id: 10
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [-0.1663, -0.1712, 0.0584]
  rpy: [-2.1775, -1.1898, 3.0488]
- id: 11
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.0059, -0.1423, 0.0176]
  rpy: [1.5708, -1.5708, 0.0]
- id: 12
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [-0.2577, -0.0011, -0.1786]
  rpy: [3.1416, -0.9599, 3.1416]
- id: 13
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.0023, -0.1623, 0.1163]
  rpy: [0.0, -0.9599, 1.5708]
- id: 14
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [0.0083, 0.2971, 0.1778]
  rpy: [0.0494, -0.9954, -1.6784]
- id: 15
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1692, 0.0019, 0.1402]
  rpy: [-0.0, -0.9599, -0.0]
- id: 16
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1615, -0.1656, 0.0176]
  rpy: [0.7854, -1.5708, 0.0]
- id: 17
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.1256, -0.1178, 0.1361]
  rpy: [0.0, -0.9599, 2.3562]
- id: 18
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [-0.1996, -0.203, 0.2033]
  rpy: [0.0, -0.9599, 0.7854]
- id: 19
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1159, 0.1237, 0.1382]
  rpy: [-0.0, -0.9599, -0.7854]
- id: 20
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.1691, -0.1613, 0.0176]
  rpy: [2.3562, -1.5708, 0.0]
- id: 21
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [-0.1273, 0.1268, -0.1289]
  rpy: [-2.4571, 0.051, 1.1878]
- id: 22
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.1497, -0.0948, -0.0469]
  rpy: [2.0577, -0.7674, -1.0691]
- id: 23
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [0.1587, 0.1954, 0.0691]
  rpy: [-2.154, 1.1624, -1.3511]
- id: 24
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.2235, 0.0019, 0.0176]
  rpy: [0.0, -1.5708, 0.0]
- id: 25
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.0059, 0.2237, 0.0176]
  rpy: [-1.5708, -1.5708, 0.0]
- id: 26
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [-0.1766, 0.1323, -0.1384]
  rpy: [2.874, 0.5963, -0.9593]
- id: 27
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.1694, 0.1481, 0.1837]
  rpy: [0.8144, -0.385, -1.6478]
- id: 28
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [-0.1482, -0.0217, 0.3289]
  rpy: [-0.3649, -0.543, 1.0308]
- id: 29
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [-0.2374, -0.0011, 0.1713]
  rpy: [-0.0, -0.9599, -0.0]
