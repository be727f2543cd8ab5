"""Helpers shared by the tests, imported as ``tests.helpers.<module>``; the benches never
import them. What tests and benches share is in the package: the real-server harness in
:mod:`gaitdash.testing` (server process, logging in, accepting a calibration, Chromium, the
report tests' database) and the science-side helpers in :mod:`gaitdash.lab` (the simulator,
named sensor swaps).

``tests`` is a package (every test folder has an ``__init__.py``), so pytest's default
``prepend`` import mode puts the repository root on ``sys.path``.

* ``api``: the in-process API tests' administrators, simulator session, calibration, refusals;
* ``asynchelp``: run a coroutine on a thread of its own, a live WebSocket's messages;
* ``browser``: the browser tests' administrator, a page's errors, logging in through the
  page's form, screenshots;
* ``devtest``: a thread-safe sink for device callbacks, waiting with a deadline;
* ``engine``: a session engine's database, calibration and spy;
* ``opensense``: OpenSense's example walk converted, ``gaitdash`` run to success;
* ``pdf``: a PDF's text and pages (poppler);
* ``reanalysis``: a server's recording CSV export run through ``gaitdash analyze``;
* ``storage_samples``: deterministic sample chunks for the storage tests;
* ``table6``: Table 6 from true events by plain loops (an independent implementation).
"""
