"""Demo data for the report tests and bench/report.py: a database built by the migrations,
with a patient, a session, a calibration and trials made from the simulator
(:mod:`gaitdash.lab.simulate`), analysed by SessionStore. Times in seconds, 100 Hz."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass

import numpy as np

from gaitdash.lab.simulate import simulate_walk
from gaitdash.services.store import SessionStore
from gaitdash.storage import migrate
from gaitdash.storage.db import make_engine, session_factory, sqlite_url, unit_of_work
from gaitdash.storage.repositories import (
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
    UserRepo,
)


def sample_rows(rec, mask):
    """Quaternions, gyroscope and accelerometer of the rows ``mask``, as stored chunks take
    them (the simulator's walk has all three for every sensor)."""
    return tuple({k: v[mask] for k, v in d.items()} for d in (rec.quaternions, rec.gyro, rec.acc))


@dataclass
class Built:
    """What :func:`build` made: session factories (read-write, read-only), the database URL
    and the ids of the patient, the user, the sessions and their trials."""

    factory: object
    read_factory: object
    url: str
    patient_id: int
    user_id: int
    session_ids: list
    trial_ids: list  #: per session, a list of trial ids


def store_calibration(s, session_id, rec) -> int:
    """The first 5 s of a simulated recording stored as the session's accepted calibration
    (quaternions, gyroscope and accelerometer)."""
    t = rec.time_s
    cal_mask = t <= 5.0
    cal = CalibrationRepo(s).create(
        session_id,
        window_start_s=float(t[0]),
        window_end_s=float(t[cal_mask][-1]),
        offsets={},
        spread_deg={k: 0.2 for k in rec.quaternions},
        verdict="accepted",
        pelvis_tilt_deg=3.0,
    )
    CalibrationRepo(s).append_chunk(cal.id, 0, t[cal_mask], *sample_rows(rec, cal_mask))
    return cal.id


def stored_recording(read_factory, trial_id):
    """A stored trial as the analysis reads it: (Recording, calibration window)."""
    from gaitdash.services.stored_analysis import combined_recording

    with unit_of_work(read_factory) as s:
        trial = TrialRepo(s).require(trial_id)
        if trial.calibration_id is None:
            raise ValueError(f"trial {trial_id} has no calibration")
        return combined_recording(
            CalibrationRepo(s).load_samples(trial.calibration_id),
            TrialRepo(s).load_samples(trial_id),
            list(trial.sensors),
        )


def new_session(b, *, started_at, notes=None) -> int:
    """A new session of the built patient and user (no walk yet)."""
    with unit_of_work(b.factory) as s:
        row = SessionRepo(s).create(
            b.patient_id, b.user_id, "simulator", notes=notes, started_at=started_at
        )
        return row.id


def add_session(
    factory,
    patient_id,
    user_id,
    *,
    n_trials=1,
    trial_s=30.0,
    seed=0,
    preset="normal",
    notes="Walks without aid.",
    started_at=None,
    turns=(),
    swap=(),
):
    """A session with one calibration (5 s standing) and ``n_trials`` walking trials cut from
    one simulated walk, stored in 1 s chunks and analysed. ``turns`` as
    ``SimulationSettings.turns``; ``swap`` pairs of sensors whose samples are exchanged
    (sensors put on the wrong segments)."""
    walk = simulate_walk(
        duration_s=5.0 + n_trials * trial_s + 1, seed=seed, preset=preset, turns=tuple(turns)
    )
    rec = walk.recording()
    if swap:
        from ..core.swaps import apply_swaps

        rec = apply_swaps(rec, tuple(swap))
    t = rec.time_s
    sensors = list(rec.sensors)
    with unit_of_work(factory) as s:
        sess = SessionRepo(s).create(
            patient_id,
            user_id,
            "simulator",
            notes=notes,
            sensor_placement={"pelvis": "sacrum, belt", "right_thigh": "lateral thigh, strap"},
            started_at=started_at,
        )
        session_id, cal_id = sess.id, store_calibration(s, sess.id, rec)
    trial_ids = []
    for k in range(n_trials):
        a, b = 5.0 + k * trial_s, 5.0 + (k + 1) * trial_s
        with unit_of_work(factory) as s:
            tr = TrialRepo(s).create(
                session_id,
                sensors=sensors,
                sampling_rate_hz=walk.settings.sampling_rate_hz,
                calibration_id=cal_id,
            )
            for seq, c in enumerate(np.arange(a, b, 1.0)):
                m = (t > c) & (t <= min(c + 1.0, b))
                if m.any():
                    TrialRepo(s).append_chunk(tr.id, seq, t[m], *sample_rows(rec, m))
            TrialRepo(s).stop(tr.id)
            trial_ids.append(tr.id)
        SessionStore(factory).analyse_trial(trial_ids[-1])
    return session_id, trial_ids


def build(
    tmp_path,
    *,
    name="Ada <b>Lovelace</b> & Co",
    identifier="MRN/../42",
    sessions=1,
    n_trials=1,
    trial_s=30.0,
    birth=dt.date(1980, 5, 1),
):
    """A migrated SQLite database in ``tmp_path`` with one user (``dr_who``), one patient and
    ``sessions`` sessions (:func:`add_session`: the first ``normal``, the others
    ``stiff_knee``)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    url = sqlite_url(tmp_path / "gaitdash.db")
    migrate.upgrade(url)
    engine = make_engine(url)
    factory = session_factory(engine)
    with unit_of_work(factory) as s:
        u = UserRepo(s).create("dr_who", "x" * 20, role="clinician")
        p = PatientRepo(s).create(
            name,
            identifier=identifier,
            birth_date=birth,
            sex="female",
            height_cm=168,
            mass_kg=61.5,
            affected_side="right",
            diagnosis="Stroke <img src=x> =1+1",
        )
        uid, pid = u.id, p.id
    sids, tids = [], []
    for k in range(sessions):
        sid, ts = add_session(
            factory,
            pid,
            uid,
            n_trials=n_trials,
            trial_s=trial_s,
            seed=k,
            preset="normal" if k == 0 else "stiff_knee",
            started_at=dt.datetime(2026, 1 + k, 10, 9, 30, tzinfo=dt.UTC),
        )
        sids.append(sid)
        tids.append(ts)
    return Built(factory, session_factory(engine, read_only=True), url, pid, uid, sids, tids)


def add_trial(
    factory,
    session_id,
    *,
    preset="normal",
    seconds=30.0,
    stride_time_s=None,
    seed=0,
    analyse=True,
    gap_s=0.0,
    swap=(),
    turns=(),
    condition=None,
):
    """One walk of a visit recorded after its own 5 s standing calibration (as a clinician
    recalibrating between walks): a simulated walk of ``seconds`` after standing, stored in
    1 s chunks, stopped and (``analyse``) analysed. The walk's samples are stored ``gap_s``
    later than they were simulated (the walk started that long after the calibration);
    ``swap``: pairs of sensors whose samples are exchanged (calibration and walk: sensors
    put on the wrong segments); ``turns`` as ``SimulationSettings.turns``; ``condition``:
    the walk's condition (``{footwear, walking_aid, speed, note}``). Returns the trial id."""
    walk = simulate_walk(
        duration_s=5.0 + seconds,
        seed=seed,
        preset=preset,
        stride_time_s=stride_time_s,
        turns=tuple(turns),
    )
    rec = walk.recording()
    if swap:
        from ..core.swaps import apply_swaps

        rec = apply_swaps(rec, tuple(swap))
    t = rec.time_s
    sensors = list(rec.sensors)
    with unit_of_work(factory) as s:
        cal_id = store_calibration(s, session_id, rec)
        tr = TrialRepo(s).create(
            session_id,
            sensors=sensors,
            sampling_rate_hz=walk.settings.sampling_rate_hz,
            calibration_id=cal_id,
        )
        for seq, c in enumerate(np.arange(5.0, 5.0 + seconds, 1.0)):
            m = (t > c) & (t <= c + 1.0)
            if m.any():
                TrialRepo(s).append_chunk(tr.id, seq, t[m] + gap_s, *sample_rows(rec, m))
        TrialRepo(s).stop(tr.id)
        if condition is not None:
            TrialRepo(s).update(tr.id, condition=condition)
        trial_id = tr.id
    if analyse:
        SessionStore(factory).analyse_trial(trial_id)
    return trial_id


def session_with_trials(tmp_path, trials, *, birth=dt.date(1980, 5, 1), password=None):
    """A database with one patient and one session of ``trials`` (:func:`add_trial` keyword dicts);
    with ``password`` the user can log in (name ``dr_who``). Returns (Built, trial ids)."""
    b = build(tmp_path, sessions=0, birth=birth)
    if password is not None:
        from ..services.security import hash_password

        with unit_of_work(b.factory) as s:
            UserRepo(s).set_password_hash(b.user_id, hash_password(password))
    sid = new_session(
        b,
        notes="Visit notes: walks with a stick outdoors.",
        started_at=dt.datetime(2026, 3, 10, 9, 30, tzinfo=dt.UTC),
    )
    ids = [add_trial(b.factory, sid, seed=k, **w) for k, w in enumerate(trials)]
    b.session_ids.append(sid)
    b.trial_ids.append(ids)
    return b, ids


def add_walk_with_gaps(b, session_id: int, mutate=None, seed: int = 0) -> int:
    """A 25 s simulated walk (seed ``seed``) stored in session ``session_id`` of ``b`` (a
    :func:`build` result) as a live trial would be: its calibration, then 1 s chunks from 5 s.
    ``mutate(t, q, gyro, acc)`` may first change the rows in place (e.g. :func:`dropout`).
    Returns the trial id (stopped, not analysed)."""
    walk = simulate_walk(duration_s=25.0, seed=seed)
    rec = walk.recording()
    t = rec.time_s
    q, g, a = sample_rows(rec, np.ones(t.size, bool))
    if mutate is not None:
        mutate(t, q, g, a)
    with unit_of_work(b.factory) as s:
        cal_id = store_calibration(s, session_id, rec)
        tr = TrialRepo(s).create(
            session_id,
            sensors=list(rec.sensors),
            sampling_rate_hz=walk.settings.sampling_rate_hz,
            calibration_id=cal_id,
        )
        for seq, c in enumerate(np.arange(5.0, 25.0, 1.0)):
            m = (t > c) & (t <= c + 1.0)
            TrialRepo(s).append_chunk(
                tr.id, seq, t[m], *({k: v[m] for k, v in d.items()} for d in (q, g, a))
            )
        TrialRepo(s).stop(tr.id)
        return tr.id


def dropout(sensor: str, from_s: float, to_s: float):
    """A ``mutate`` for :func:`add_walk_with_gaps`: ``sensor`` missing (NaN) between the two
    times (s)."""

    def mutate(t, q, g, a):
        m = (t > from_s) & (t < to_s)
        for d in (q, g, a):
            d[sensor][m] = np.nan

    return mutate
