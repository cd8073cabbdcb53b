# The recorder: every topic into a rosbag2 bag (MCAP, zstd-compressed chunks).
recorder:
  ros__parameters:
    timestamps: sim           # bag timestamps: sim (from /clock) | wall
    storage: mcap             # mcap | sqlite3
    compression: zstd         # none | zstd
    topics: []                # empty: every topic discovered
