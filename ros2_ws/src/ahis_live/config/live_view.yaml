# Live view (ahis_live/nodes/live_view.py). Every key is also a ROS parameter of the
# same name (-p key:=value overrides this file; `bin/ahis live --help` shows the CLI).
live_view:
  ros__parameters:
    address: 127.0.0.1          # bind address; anything else must be asked for explicitly
    port: 8765                  # page (HTTP) and Foxglove WebSocket on one port; 0 = any free port
    display_rate_hz: 100.0      # 1 kHz streams are offered at this rate (sample time); <topic>/full_rate has every sample
    topic_rates: ""             # per-topic display rates, e.g. "/sensors/pressure=50,/rig/adc=full"
    allowed_origins: "https://app.foxglove.dev"   # browser origins allowed besides the page's own (comma-separated)
    poll_rate_hz: 0.0           # readers polled this often by one thread; 0 = twice the highest display rate (10-500 Hz)
    queue_depth: 2000           # full-rate reader queue per 1 kHz stream (samples); holds many poll periods
    url_file: ""                # write the page / WebSocket / Foxglove URLs here (JSON) once listening
