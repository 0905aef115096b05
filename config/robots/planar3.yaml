# Planar 3-DOF arm in the horizontal x-y plane: links 1 m, 1 kg.
name: planar3
urdf: planar3.urdf
ee_link: planar_ee
home_deg: [30.0, 60.0, 30.0]
markers: ../markers/planar3.yaml
default_camera: {position: [1.0, 0.8, 4.0], up: [0.0, 1.0, 0.0], look_at: [1.0, 0.8, 0.0]}
