# The iiwa with a wiping tip: a 1.5 cm sphere on the flange; the end effector is the
# sphere's centre (flange face 0.046 m below the link-7 origin + the radius). A point
# contact, so a board constrains only the tip's normal translation.
name: iiwa_wiper
urdf: pybullet_data/kuka_iiwa/model.urdf
ee_link: lbr_iiwa_wiper
home_deg: [0.0, 20.0, 0.0, -60.0, 0.0, 50.0, 0.0]
velocity_limit_rad_s: [1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]
torque_limit_nm: [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]
markers: ../markers/iiwa.yaml
default_camera: {position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6]}
tool: {link: lbr_iiwa_wiper, parent: lbr_iiwa_link_7, sphere_radius_m: 0.015, offset_m: 0.061}
