"""From a bag (or the offline simulation) to a verdict, without ROS: the streaming pipeline,
the metrics, the completeness of the record, loop stalls, plots and `maglev analyze`."""
