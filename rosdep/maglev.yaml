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
python3-pyarrow-pip:          # maglev sweep: the Parquet results (not in rosdistro 8468e88)
  debian:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
python3-distributed-pip:      # maglev sweep --scheduler: dask.distributed (not in rosdistro)
  debian:
    pip:
      packages: [dask, distributed]
  ubuntu:
    pip:
      packages: [dask, distributed]
python3-foxglove-sdk-pip:     # the live viewer: Foxglove's WebSocket server (not in rosdistro)
  debian:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
python3-websockets-pip:       # a Foxglove WebSocket client (tests, make bench)
  debian:
    pip:
      packages: [websockets]
  ubuntu:
    pip:
      packages: [websockets]
