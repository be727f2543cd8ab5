"""The lab around the method: what produces and scores data with a known truth.

A layer just above :mod:`gaitdash.core`: it may import core (and numpy, scipy), core never
imports it; formats, devices, services and the commands may use it.

- :mod:`.simulate`: the gait simulator (pelvis and both legs seen through IMUs, with truth);
- :mod:`.footpath`: a synthetic foot path of known stride length and its IMU signals;
- :mod:`.rig`: the paper's two-semi-sphere joint (Section 3), its postures and holders;
- :mod:`.validation`: the paper's validation experiment (Tables 7-9) and the DFJIMU data set;
- :mod:`.markers`: segment frames from optical markers (ISB), for normal bands from optical data;
- :mod:`.swaps`: named sensor swaps applied to simulated walks (tests and ``bench/swaps.py``).
"""
