"""Reports on recordings: per-frame RULA, REBA, DULA and DEBA, streamed, and an HTML report.

:mod:`~dula_deba_ros.inputs.sources` reads MVNX files, bags and posture CSV files in chunks;
:mod:`~dula_deba_ros.report.build` scores each chunk, writes ``frames.csv`` as it goes and
keeps only bounded summaries (:mod:`~dula_deba_ros.report.series`,
:mod:`~dula_deba_ros.report.moments`, :mod:`~dula_deba_ros.report.ranking`), from which
:mod:`~dula_deba_ros.report.html` writes a self-contained ``report.html``. Nothing here imports
ROS; the package ``__init__`` imports nothing heavy, so neither does this one.
"""
