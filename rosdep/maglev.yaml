# rosdep keys that rosdistro has no entry for (checked against ros/rosdistro 8468e88,
# 2026-08-22, rosdep/python.yaml). Add this file to rosdep's sources (README, "On a full
# ROS 2 Jazzy install") before `rosdep install --from-paths src`.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]
