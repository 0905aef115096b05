# KUKA LBR iiwa 7 (pybullet_data). Velocity limits are the real arm's (the URDF allows
# 10 rad/s on every joint); torque limits the LBR iiwa 7 R800's.
name: iiwa
urdf: pybullet_data/kuka_iiwa/model.urdf
ee_link: lbr_iiwa_link_7
home_deg: [0.0, 20.0, 0.0, -60.0, 0.0, 50.0, 0.0]
velocity_limit_rad_s: [1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]
torque_limit_nm: [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0]
markers: ../markers/iiwa.yaml
default_camera: {position: [1.0, 1.5, 1.1], look_at: [0.25, 0.0, 0.6]}
