# Marker layout for robot 'iiwa' (54 plates, 64 shell camera(s), 32 poses): `visarm markers suggest iiwa --count 48 --out config/markers/iiwa_cold_start.yaml --twin-plates 10 --extend config/markers/iiwa_twins.yaml --cameras shell --shell-count 64 --poses 32 --spread-deg 180.0 --floor-plates 6 --floor-size 0.12 --size 0.08 --seed 0`
# Predicted per-joint 1-sigma [deg], worst camera: 0.735 27.993  9.691 41.230 34.211 58.823 95.408; views telling the arm from its kinematic twins: 92 % (the worst of 64 shell cameras over poses anywhere within the limits: some link is hidden from some camera)
# Plates stand off the link's collision geometry; print them with `visarm markers print`.
# For a cold start from any pose: plates 0-37 are iiwa_twins.yaml (0-29 the default iiwa.yaml), kept as mounted;
# 38-47 were added for poses anywhere within the limits, 10 of them also for the views that tell the arm from
# its kinematic twins; 48-53 are a ring on the floor around the base (each camera's extrinsic at any pose).
# Its ids need the scenario's marker_dictionary: DICT_4X4_100.
markers:
- id: 0
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.0059, 0.2242, 0.0129]
  rpy: [3.1416, -0.3491, 1.5708]
- id: 1
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1542, 0.162, 0.0129]
  rpy: [3.1416, -0.3491, 2.3562]
- id: 2
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [-0.1413, 0.0402, 0.2891]
  rpy: [0.3761, -0.6479, -1.066]
- id: 3
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.2345, -0.1011, 0.281]
  rpy: [-0.6227, -0.834, -2.6529]
- id: 4
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [-0.1837, 0.1892, -0.0166]
  rpy: [-1.863, 0.421, 0.9363]
- id: 5
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.0023, 0.2536, 0.0081]
  rpy: [0.0, -0.3491, -1.5708]
- id: 6
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [-0.0051, -0.1829, 0.0594]
  rpy: [-0.0305, -0.7516, 1.5821]
- id: 7
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.1607, 0.1566, 0.0176]
  rpy: [-2.3562, -1.5708, 0.0]
- id: 8
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.0949, -0.0871, 0.0176]
  rpy: [2.3562, -1.5708, 0.0]
- id: 9
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [0.0063, 0.1701, 0.2099]
  rpy: [0.0252, -0.7145, 1.5885]
- id: 10
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1563, -0.1603, 0.0129]
  rpy: [3.1416, -0.3491, -2.3562]
- id: 11
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.1829, 0.0222, -0.1412]
  rpy: [2.3131, 0.5294, -2.4917]
- id: 12
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [-0.2577, -0.0011, -0.1786]
  rpy: [3.1416, -0.9599, 3.1416]
- id: 13
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.0831, 0.0019, 0.0799]
  rpy: [-0.0, -0.9599, -0.0]
- id: 14
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [-0.2367, 0.0464, 0.1296]
  rpy: [-0.509, -0.2695, 0.1475]
- id: 15
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.1247, 0.1207, 0.1352]
  rpy: [0.0, -0.9599, -2.3562]
- id: 16
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.0023, -0.1255, 0.0905]
  rpy: [0.0, -0.9599, 1.5708]
- id: 17
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [-0.0012, -0.1706, 0.223]
  rpy: [3.0853, -0.8376, -1.549]
- id: 18
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.0059, -0.2473, 0.0176]
  rpy: [1.5708, -1.5708, 0.0]
- id: 19
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1159, 0.1237, 0.1382]
  rpy: [-0.0, -0.9599, -0.7854]
- id: 20
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.162, -0.1541, 0.0129]
  rpy: [3.1416, -0.3491, -0.7854]
- id: 21
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [-0.1327, 0.0335, 0.11]
  rpy: [1.773, 1.1624, -1.3511]
- id: 22
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.1256, -0.1178, 0.1361]
  rpy: [0.0, -0.9599, 2.3562]
- id: 23
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.1454, -0.1442, -0.1383]
  rpy: [3.1416, -0.9599, -0.7854]
- id: 24
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [0.2254, 0.0019, 0.0129]
  rpy: [3.1416, -0.3491, -0.0]
- id: 25
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [0.2452, 0.0368, 0.1114]
  rpy: [0.5223, -0.3438, 2.9499]
- id: 26
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [-0.1388, -0.1421, 0.1431]
  rpy: [0.0, -0.9599, 0.7854]
- id: 27
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [0.1665, 0.1489, -0.168]
  rpy: [-2.4004, 0.0573, -1.2168]
- id: 28
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [0.2388, -0.0483, 0.1155]
  rpy: [1.2786, 0.421, 0.9363]
- id: 29
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [-0.0113, 0.23, -0.2572]
  rpy: [-3.0993, -0.4702, 1.5316]
- id: 30
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [-0.0057, -0.1844, 0.214]
  rpy: [0.2022, 1.1624, -1.3511]
- id: 31
  link: lbr_iiwa_link_2
  size_m: 0.08
  xyz: [-0.0027, 0.4334, 0.2135]
  rpy: [0.0435, 1.1176, 1.6442]
- id: 32
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.1497, -0.0948, -0.0469]
  rpy: [2.0577, -0.7674, -1.0691]
- id: 33
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [0.1693, -0.1679, 0.049]
  rpy: [-2.4323, 1.2283, 3.0149]
- id: 34
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.1909, 0.1447, 0.2041]
  rpy: [-0.2646, -0.0394, -2.3092]
- id: 35
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.1774, -0.1763, 0.0081]
  rpy: [0.0, -0.3491, 2.3562]
- id: 36
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.1777, 0.1563, 0.1897]
  rpy: [1.7689, -0.8127, -3.1096]
- id: 37
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.2509, -0.0344, 0.1243]
  rpy: [-1.514, -1.1674, -1.6325]
- id: 38
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [-0.1785, 0.1903, 0.0343]
  rpy: [2.9211, 0.0024, -0.8071]
- id: 39
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [-0.0029, -0.025, -0.1983]
  rpy: [-0.6405, -1.5258, 2.1447]
- id: 40
  link: lbr_iiwa_link_6
  size_m: 0.08
  xyz: [0.156, 0.1526, -0.1488]
  rpy: [3.1416, -0.9599, 0.7854]
- id: 41
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [-0.1806, -0.1919, 0.0459]
  rpy: [2.413, -1.1674, -1.6325]
- id: 42
  link: lbr_iiwa_link_5
  size_m: 0.08
  xyz: [-0.195, 0.1211, -0.1267]
  rpy: [-2.6986, -0.5791, 2.0291]
- id: 43
  link: lbr_iiwa_link_4
  size_m: 0.08
  xyz: [0.0831, 0.0182, 0.1557]
  rpy: [-0.692, 0.0791, -2.0538]
- id: 44
  link: lbr_iiwa_link_3
  size_m: 0.08
  xyz: [-0.1766, 0.1323, -0.1384]
  rpy: [2.874, 0.5963, -0.9593]
- id: 45
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [-0.005, 0.2918, 0.2565]
  rpy: [0.0568, -1.1674, -1.6325]
- id: 46
  link: lbr_iiwa_link_7
  size_m: 0.08
  xyz: [-0.1177, -0.1217, 0.1399]
  rpy: [0.0, -0.9599, 0.7854]
- id: 47
  link: lbr_iiwa_link_1
  size_m: 0.08
  xyz: [0.1477, -0.2381, 0.2033]
  rpy: [-0.7514, -1.1274, 3.0105]
- id: 48
  link: base
  size_m: 0.12
  xyz: [0.3525, 0.2035, 0.01]
  rpy: [0.3491, 0.0, 2.0944]
- id: 49
  link: base
  size_m: 0.12
  xyz: [0.0, 0.407, 0.01]
  rpy: [0.3491, 0.0, 3.1416]
- id: 50
  link: base
  size_m: 0.12
  xyz: [-0.3525, 0.2035, 0.01]
  rpy: [0.3491, 0.0, -2.0944]
- id: 51
  link: base
  size_m: 0.12
  xyz: [-0.3525, -0.2035, 0.01]
  rpy: [0.3491, 0.0, -1.0472]
- id: 52
  link: base
  size_m: 0.12
  xyz: [-0.0, -0.407, 0.01]
  rpy: [0.3491, 0.0, -0.0]
- id: 53
  link: base
  size_m: 0.12
  xyz: [0.3525, -0.2035, 0.01]
  rpy: [0.3491, 0.0, 1.0472]
