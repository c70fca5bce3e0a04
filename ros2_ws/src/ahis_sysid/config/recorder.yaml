# Recorder (ahis_sysid.nodes.recorder): rosbag2-compatible MCAP bags.
recorder:
  ros__parameters:
    bag_root: ""              # "" = <repo>/runs/bags ($AHIS_ROOT/runs/bags)
    chunk_size_bytes: 262144  # a chunk is written (and flushed) whole when it reaches this size
    flush_period_s: 1.0       # ...or at least this often: a killed recorder loses at most this much
    queue_depth: 5000         # per-topic subscription queue [samples] (5 s at 1 kHz)
    pace_s: 0.005             # sleep after each per-topic drain [s]: wake-ups find batches (CPU ~1/5)
    compression: none         # none | zstd | lz4 (chunk compression)
    latched_replay: /safety/status  # latched state topics whose last value opens every bag (comma-separated)
