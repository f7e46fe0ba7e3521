"""The tools' own rclpy nodes: the recorder and the load injector."""
