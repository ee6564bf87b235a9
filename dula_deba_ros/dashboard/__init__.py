"""The operator's browser dashboard: a read-only web page fed over a WebSocket; no ROS.

:mod:`~dula_deba_ros.dashboard.server` serves the page and pushes frames (plain dicts that the
``ergonomics_dashboard`` node builds from the topics it subscribes to);
:mod:`~dula_deba_ros.dashboard.frames` holds the pure helpers of those frames; ``static/`` is
the page itself (HTML, CSS and JavaScript, no external library).
"""
