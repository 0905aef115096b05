# The planar arm turned into the vertical x-z plane (gravity acts in its plane).
name: planar3_vertical
urdf: planar3_vertical.urdf
ee_link: planar_ee
home_deg: [-30.0, -60.0, -30.0]
markers: ../markers/planar3.yaml
default_camera: {position: [1.0, -4.5, -0.5], up: [0.0, 0.0, 1.0], look_at: [1.0, 0.0, -0.5]}
