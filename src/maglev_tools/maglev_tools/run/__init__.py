"""The run: its options, the graph description, the run folder, the processes' environment
and scheduling, the graph check, the supervisor of `maglev run`, and the launch file's
side of the same (no rclpy except the lifecycle helper and the container)."""
