"""A real gaitdash for tests and benches to drive (like ``numpy.testing``).

The top layer, with the commands: it may import any layer, and nothing of the package
imports it. Importing it (or any of its modules) imports neither pytest nor a browser; the
modules need the ``test`` extra (httpx) when their functions run.

- :mod:`.procs`: ``gaitdash serve`` on a free port (:class:`~.procs.Server`), one-shot
  commands, a server's live session processes;
- :mod:`.sessions`: log in as an administrator, wait for a live session's state, calibrate
  it and accept its calibration;
- :mod:`.browser`: the browser tests' server and Debian's Chromium (path, flags, plotly.js);
- :mod:`.reportdata`: a migrated database with a patient, sessions and simulated walks,
  analysed (the report tests and ``bench/report.py``);
- :mod:`.cpuload`: a busy machine, more CPU-bound processes than cores (the busy-machine
  tests and ``bench/clinic.py --busy``).
"""
