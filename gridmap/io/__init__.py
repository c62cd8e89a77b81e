"""Log reading (via rosbags and mcap), message conversions, bag writing, images, PCD/PLY."""
