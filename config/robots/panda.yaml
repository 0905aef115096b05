# Franka Emika Panda (pybullet_data/franka_panda). The fingers are off the base -> flange
# chain: frozen closed. Limits from the URDF; home is Franka's "ready" pose.
name: panda
urdf: pybullet_data/franka_panda/panda.urdf
base_link: panda_link0
ee_link: panda_link8
home_deg: [0.0, -30.0, 0.0, -120.0, 0.0, 90.0, 45.0]
default_camera: {position: [1.3, 1.1, 1.0], look_at: [0.3, 0.0, 0.4]}
markers: ../markers/panda.yaml
