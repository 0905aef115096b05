# UFACTORY xArm6 (pybullet_data/xarm): its meshes are package://xarm_description/... URIs.
name: xarm6
urdf: pybullet_data/xarm/xarm6_robot.urdf
package_paths: {xarm_description: pybullet_data/xarm/xarm_description}
base_link: world
ee_link: link6
home_deg: [0.0, -20.0, -40.0, 0.0, 60.0, 0.0]
default_camera: {position: [1.2, 1.0, 0.9], look_at: [0.25, 0.0, 0.3]}
markers: ../markers/xarm6.yaml
