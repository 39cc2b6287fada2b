# rosdep keys that rosdistro does not define (checked Aug 2026), for `rosdep install`:
#   echo "yaml file://$PWD/rosdep/isoglide_ros.yaml" | \
#     sudo tee /etc/ros/rosdep/sources.list.d/50-isoglide-ros.list && rosdep update
# ruckig: the ROS package ros-$ROS_DISTRO-ruckig is the C++ library without Python bindings,
# and Debian/Ubuntu ship no python3-ruckig: the module is the PyPI wheel `ruckig`.
python3-ruckig-pip:
  debian:
    pip:
      packages: [ruckig]
  ubuntu:
    pip:
      packages: [ruckig]
  fedora:
    pip:
      packages: [ruckig]
  rhel:
    pip:
      packages: [ruckig]
  osx:
    pip:
      packages: [ruckig]
