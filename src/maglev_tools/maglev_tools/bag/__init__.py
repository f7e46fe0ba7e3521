"""Bags without ROS: reading (the recorder's own layout directly, anything else through
rosbags), decoding into columns, writing in the recorder's layout, repair, and `maglev bag`."""
