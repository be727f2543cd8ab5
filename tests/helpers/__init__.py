"""Helpers shared by the tests and the benches, imported as ``tests.helpers.<module>``.

``tests`` is a package (every test folder has an ``__init__.py``), so pytest's default
``prepend`` import mode puts the repository root on ``sys.path``; the benches insert it
themselves.

* ``asynchelp``: run a coroutine on a thread of its own;
* ``browser``: a ``gaitdash serve`` subprocess and the Chromium set-up of the browser tests;
* ``devtest``: a thread-safe sink for device callbacks, waiting with a deadline;
* ``reportdata``: a migrated database with a patient, sessions and analysed trials;
* ``sessions``: accept a live session's calibration as the clinician does;
* ``storage_samples``: deterministic sample chunks for the storage tests.
"""
