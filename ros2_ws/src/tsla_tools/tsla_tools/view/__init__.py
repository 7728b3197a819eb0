"""Watch the loop: a live page (``tsla view``), RViz/Foxglove markers, offline animations.

* :mod:`~tsla_tools.view.geometry`: where the cart, hinge and pole are for a state (the
  one drawing rule of everything here);
* :mod:`~tsla_tools.view.buffer`, :mod:`~tsla_tools.view.status`,
  :mod:`~tsla_tools.view.controls`: what the page remembers, reports and sends;
* :mod:`~tsla_tools.view.page`, :mod:`~tsla_tools.view.server`: the viser page and its
  display loop (no ROS);
* :mod:`~tsla_tools.view.markers`: ``visualization_msgs/MarkerArray`` for RViz/Foxglove;
* :mod:`~tsla_tools.view.ros_side`: the service calls behind the controls;
* :mod:`~tsla_tools.view.animate`: ``animate_bag`` (GIF, or MP4 with ffmpeg).

The node is :mod:`tsla_tools.nodes.view_node`. Nothing is imported here, so that
``import tsla_tools.view.geometry`` stays light.
"""
