"""Every repository's behaviour on a migrated SQLite file."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from gaitdash.storage import (
    DuplicateIdentifier,
    DuplicateUsername,
    InvalidState,
    InvalidValue,
    NotFound,
    StorageError,
)
from gaitdash.storage.repositories import (
    AnalysisRepo,
    AuditRepo,
    CalibrationRepo,
    PatientRepo,
    SessionRepo,
    TrialRepo,
    UserRepo,
)
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError

T0 = datetime(2026, 12, 13, 8, 0, tzinfo=UTC)


# ------------------------------------------------------------------ users


def test_users_create_lookup_and_unique_username(uow, factory):
    with uow() as s:
        repo = UserRepo(s)
        admin = repo.create("  Admin ", "hash-a", role="admin")
        assert admin.id is not None and admin.username == "admin" and admin.active
        assert admin.created_at.tzinfo is UTC and admin.last_login_at is None
        repo.create("clin", "hash-c")
    with uow() as s:
        repo = UserRepo(s)
        assert repo.get_by_username("ADMIN").id == admin.id
        with pytest.raises(DuplicateUsername):
            repo.create("Admin", "other")
        # the unit of work is still usable after the refused insert
        repo.create("third", "hash-3")
    with factory() as s:
        repo = UserRepo(s)
        assert [u.username for u in repo.list()] == ["admin", "clin", "third"]
        assert repo.count(role="admin") == 1


def test_users_role_active_password_and_login(uow):
    with uow() as s:
        uid = UserRepo(s).create("nurse", "h1").id
    with uow() as s:
        repo = UserRepo(s)
        repo.set_role(uid, "admin")
        repo.set_active(uid, False)
        repo.set_password_hash(uid, "h2")
        repo.record_login(uid, at=T0)
        with pytest.raises(InvalidValue, match="role"):
            repo.set_role(uid, "superuser")
        with pytest.raises(NotFound):
            repo.set_active(12345, True)
    with uow() as s:
        u = UserRepo(s).require(uid)
        assert (u.role, u.active, u.password_hash, u.last_login_at) == ("admin", False, "h2", T0)
        assert UserRepo(s).list(include_inactive=False) == []
        assert UserRepo(s).count(active=False) == 1


def test_role_check_constraint_holds_in_the_database(engine):
    with pytest.raises(IntegrityError, match="CHECK"), engine.begin() as conn:
        conn.execute(
            text(
                "INSERT INTO users (username, password_hash, role, active, created_at)"
                " VALUES ('x', 'h', 'root', 1, '2026-01-01 00:00:00')"
            )
        )


# ------------------------------------------------------------------ patients


@pytest.fixture
def patients(uow):
    names = [
        ("Ada Lovelace", "MRN-001"),
        ("Grace Hopper", "mrn-002"),
        ("Émile Zola", None),
        ("Øystein Ødegaard", "X_9"),
        ("Ådne Ørsted", None),
        ("100% Cotton", "P%1"),
    ]
    ids = {}
    with uow() as s:
        repo = PatientRepo(s)
        for name, mrn in names:
            ids[name] = repo.create(name, identifier=mrn, birth_date=None).id
    return ids


def _names(rows):
    return [p.name for p in rows]


def test_patient_search_by_name_or_identifier_case_insensitive(factory, patients):
    with factory() as s:
        repo = PatientRepo(s)
        assert _names(repo.list("ada")) == ["Ada Lovelace"]
        assert _names(repo.list("HOPPER")) == ["Grace Hopper"]
        assert _names(repo.list("MRN-00")) == ["Ada Lovelace", "Grace Hopper"]  # identifier
        assert _names(repo.list("mrn-002")) == ["Grace Hopper"]
        # non-ASCII case folding (SQLite's lower() alone would miss these)
        assert _names(repo.list("ØDEGAARD")) == ["Øystein Ødegaard"]
        assert _names(repo.list("émile")) == ["Émile Zola"]
        # every word must match, in any order
        assert _names(repo.list("lovelace ada")) == ["Ada Lovelace"]
        assert repo.list("ada hopper") == []
        # % and _ are literal, not wildcards
        assert _names(repo.list("100%")) == ["100% Cotton"]
        assert _names(repo.list("x_9")) == ["Øystein Ødegaard"]
        assert repo.list("x%9") == []
        # blank query lists everyone, ordered by folded name
        assert len(repo.list("  ")) == 6
        assert repo.count("mrn") == 2
        assert _names(repo.list(limit=2, offset=1)) == _names(repo.list())[1:3]


def test_archived_patients_are_listed_only_when_asked(uow, factory, patients):
    ada = patients["Ada Lovelace"]
    with uow() as s:
        p = PatientRepo(s).archive(ada, at=T0)
        assert p.archived
        assert PatientRepo(s).archive(ada).archived_at == T0  # idempotent, keeps the first time
    with factory() as s:
        repo = PatientRepo(s)
        assert "Ada Lovelace" not in _names(repo.list())
        assert repo.list("ada") == []
        assert _names(repo.list("ada", include_archived=True)) == ["Ada Lovelace"]
        assert _names(repo.list(archived_only=True)) == ["Ada Lovelace"]
        assert repo.get(ada).name == "Ada Lovelace"  # still readable by id
        assert repo.count() == 5 and repo.count(include_archived=True) == 6
    with uow() as s:
        PatientRepo(s).unarchive(ada)
    with factory() as s:
        assert "Ada Lovelace" in _names(PatientRepo(s).list())


def test_duplicate_identifier_is_a_repository_error_and_the_unit_of_work_goes_on(
    uow, factory, patients
):
    with uow() as s:
        repo = PatientRepo(s)
        kept = repo.create("Kept In Same Transaction")
        with pytest.raises(DuplicateIdentifier, match="MRN-001"):
            repo.create("Someone Else", identifier="MRN-001")
        with pytest.raises(DuplicateIdentifier):  # on update too
            repo.update(patients["Grace Hopper"], identifier="MRN-001")
        assert repo.require(patients["Grace Hopper"]).identifier == "mrn-002"  # unchanged
    with factory() as s:
        repo = PatientRepo(s)
        assert repo.get(kept.id) is not None
        assert repo.count("someone") == 0
        # an archived patient's identifier stays taken
    with uow() as s:
        PatientRepo(s).archive(patients["Ada Lovelace"])
    with uow() as s, pytest.raises(DuplicateIdentifier):
        PatientRepo(s).create("New Ada", identifier="MRN-001")


def test_identifiers_are_distinct_by_case_and_blank_means_none(uow, factory, patients):
    with uow() as s:
        repo = PatientRepo(s)
        other = repo.create("Case Differs", identifier="mrn-001")  # MRNs are case-sensitive
        a = repo.create("No Id 1", identifier="   ")
        b = repo.create("No Id 2", identifier="")
        assert a.identifier is None and b.identifier is None  # several patients without an MRN
        assert repo.get_by_identifier("mrn-001").id == other.id
        assert repo.get_by_identifier("MRN-001").id == patients["Ada Lovelace"]


def test_patient_fields_update_and_validation(uow, factory):
    with uow() as s:
        repo = PatientRepo(s)
        p = repo.create(
            " Test Person ",
            identifier=" T-1 ",
            birth_date=datetime(1980, 5, 17).date(),
            sex="female",
            height_cm=172.5,
            mass_kg=np.float64(68.2),
            affected_side="left",
            diagnosis="stroke",
            notes="first visit",
        )
        created, pid = p.created_at, p.id
        assert (p.name, p.identifier) == ("Test Person", "T-1")
        for bad in (
            {"affected_side": "middle"},
            {"height_cm": -1},
            {"mass_kg": float("nan")},
            {"name": "  "},
        ):
            with pytest.raises(InvalidValue):
                repo.update(pid, **bad)
        with pytest.raises(TypeError, match="unknown patient field"):
            repo.update(pid, shoe_size=42)
    with uow() as s:
        p = PatientRepo(s).update(pid, name="Renamed Person", affected_side=None, notes=None)
        assert p.updated_at >= created
    with factory() as s:
        p = PatientRepo(s).require(pid)
        assert (p.name, p.affected_side, p.notes, p.sex, p.height_cm, p.mass_kg) == (
            "Renamed Person",
            None,
            None,
            "female",
            172.5,
            68.2,
        )
        assert p.birth_date.isoformat() == "1980-05-17"
        assert PatientRepo(s).list("renamed")[0].id == pid
        with pytest.raises(NotFound, match="patient 999"):
            PatientRepo(s).require(999)


# ------------------------------------------------------------------ sessions


def test_sessions(uow, factory, seeded):
    with uow() as s:
        repo = SessionRepo(s)
        later = repo.create(
            seeded["patient_id"],
            seeded["user_id"],
            "xsens_dot",
            sensor_placement={"pelvis": "sacrum"},
            notes="second",
            started_at=T0 + timedelta(days=1),
        )
        with pytest.raises(NotFound, match="patient"):
            repo.create(999, seeded["user_id"], "simulator")
        with pytest.raises(NotFound, match="user"):
            repo.create(seeded["patient_id"], 999, "simulator")
        repo.update(later.id, state="closed", ended_at=T0 + timedelta(days=1, hours=1))
        with pytest.raises(TypeError):
            repo.update(later.id, patient_id=5)
    with factory() as s:
        rows = SessionRepo(s).list_for_patient(seeded["patient_id"])
        assert [r.id for r in rows] == [later.id, seeded["session_id"]]  # newest first
        assert rows[0].state == "closed" and rows[0].sensor_placement == {"pelvis": "sacrum"}
        assert rows[1].device_options == {"seed": 1} and rows[1].state == "open"
        assert rows[1].patient.name == "Ada Example" and rows[1].clinician.username == "dr.gait"


# ------------------------------------------------------------------ calibrations


def test_calibrations_latest_accepted_and_json(uow, factory, seeded):
    sid = seeded["session_id"]
    with uow() as s:
        repo = CalibrationRepo(s)
        good = repo.create(
            sid,
            window_start_s=0.0,
            window_end_s=5.0,
            offsets={"pelvis": np.array([1.0, 0, 0, 0])},
            spread_deg={"pelvis": np.float32(0.25), "left_foot": float("nan")},
            pelvis_tilt_deg=3.5,
            verdict="accepted",
            created_at=T0,
        )
        repo.create(
            sid,
            window_start_s=10.0,
            window_end_s=15.0,
            offsets={},
            spread_deg={"right_shank": 4.2},
            verdict="rejected",
            reason="right_shank moved 4.2 deg RMS",
            created_at=T0 + timedelta(minutes=1),
        )
        with pytest.raises(InvalidValue, match="verdict"):
            repo.create(
                sid, window_start_s=0, window_end_s=5, offsets={}, spread_deg={}, verdict="maybe"
            )
        with pytest.raises(InvalidValue, match="window"):
            repo.create(
                sid, window_start_s=5, window_end_s=5, offsets={}, spread_deg={}, verdict="accepted"
            )
        with pytest.raises(InvalidValue, match="4 numbers"):
            repo.create(
                sid,
                window_start_s=0,
                window_end_s=5,
                offsets={"pelvis": [1, 0, 0]},
                spread_deg={},
                verdict="accepted",
            )
    with factory() as s:
        repo = CalibrationRepo(s)
        assert repo.latest_for_session(sid).id == good.id
        latest_any = repo.latest_for_session(sid, accepted_only=False)
        assert latest_any.verdict == "rejected" and "right_shank" in latest_any.reason
        cal = repo.require(good.id)
        assert cal.offsets == {"pelvis": [1.0, 0.0, 0.0, 0.0]}
        assert cal.spread_deg == {"pelvis": 0.25, "left_foot": None}  # NaN stored as null
        assert [c.verdict for c in repo.list_for_session(sid)] == ["accepted", "rejected"]


# ------------------------------------------------------------------ trials


def test_trials_create_stop_and_states(uow, factory, seeded):
    sid = seeded["session_id"]
    with uow() as s:
        cal = CalibrationRepo(s).create(
            sid, window_start_s=0, window_end_s=5, offsets={}, spread_deg={}, verdict="accepted"
        )
        repo = TrialRepo(s)
        t = repo.create(
            sid,
            sensors=["pelvis", "right_thigh"],
            sampling_rate_hz=100,
            calibration_id=cal.id,
            started_at=T0,
        )
        assert (t.state, t.n_samples, t.stopped_at) == ("recording", 0, None)
        repo.stop(t.id, at=T0 + timedelta(seconds=30))
        with pytest.raises(InvalidState):
            repo.stop(t.id)
        repo.set_notes(t.id, "walked with a cane")
        for bad in ({"sensors": []}, {"sensors": ["pelvis", "pelvis"]}, {"sampling_rate_hz": 0}):
            kwargs = {"sensors": ["pelvis"], "sampling_rate_hz": 100, **bad}
            with pytest.raises(InvalidValue):
                repo.create(sid, **kwargs)
        other_session = SessionRepo(s).create(seeded["patient_id"], seeded["user_id"], "sim")
        with pytest.raises(InvalidValue, match="another session"):
            repo.create(
                other_session.id, sensors=["pelvis"], sampling_rate_hz=100, calibration_id=cal.id
            )
    with factory() as s:
        t = TrialRepo(s).require(t.id)
        assert t.state == "stopped" and t.stopped_at == T0 + timedelta(seconds=30)
        assert t.calibration.id == cal.id and t.notes == "walked with a cane"
        assert [x.id for x in TrialRepo(s).list_for_session(sid)] == [t.id]


# ------------------------------------------------------------------ analyses


def test_analyses_latest_for_a_trial(uow, factory, seeded):
    summary = {
        "sides": {
            "right": {
                "cycles": 12,
                "rejected_cycles": 1,
                "cadence_steps_per_min": 104.2,
                "parameters": {"KFE3": {"mean": 58.1, "sd": 2.3}},
            }
        },
        "calibration": {"window": [0, 5], "spread_deg": {"pelvis": 0.2}},
    }
    with uow() as s:
        trial = TrialRepo(s).create(seeded["session_id"], sensors=["pelvis"], sampling_rate_hz=100)
        repo = AnalysisRepo(s)
        first = repo.create(
            trial.id,
            settings={"trim_cycles": 0},
            summary=summary,
            curves={"right": {"knee_flexion": {"mean": np.zeros(101).tolist()}}},
            software_version="0.1.0",
            created_at=T0,
        )
        second = repo.create(
            trial.id,
            settings={"trim_cycles": 1},
            summary=summary,
            curves={"right": {"knee_flexion": {"mean": np.ones(101)}}},
            software_version="0.1.0",
            created_at=T0 + timedelta(hours=1),
        )
        with pytest.raises(NotFound):
            repo.create(999, settings={}, summary={}, curves={}, software_version="0.1.0")
    with factory() as s:
        repo = AnalysisRepo(s)
        latest = repo.latest_for_trial(trial.id)
        assert latest.id == second.id and latest.settings == {"trim_cycles": 1}
        assert latest.summary == summary
        assert latest.curves["right"]["knee_flexion"]["mean"] == [1.0] * 101
        assert [a.id for a in repo.list_for_trial(trial.id)] == [second.id, first.id]
        assert repo.latest_for_trial(999) is None


# ------------------------------------------------------------------ audit log


def test_audit_log_append_and_list_order_and_filters(uow, factory, seeded):
    uid = seeded["user_id"]
    with uow() as s:
        repo = AuditRepo(s)
        e1 = repo.append(
            "patient.read",
            user_id=uid,
            entity="patient",
            entity_id=seeded["patient_id"],
            client_addr="192.168.1.20",
            at=T0,
        )
        e2 = repo.append(
            "patient.update",
            user_id=uid,
            entity="patient",
            entity_id=seeded["patient_id"],
            detail={"fields": ["notes"]},
            at=T0 + timedelta(seconds=1),
        )
        e3 = repo.append("user.login_failed", username="mallory", at=T0 + timedelta(seconds=2))
        e4 = repo.append(
            "trial.export",
            user_id=uid,
            entity="trial",
            entity_id=7,
            detail={"format": "csv"},
            at=T0 + timedelta(seconds=2),
        )  # same time as e3
        assert e1.username == "dr.gait"  # copied from the user
        with pytest.raises(InvalidValue):
            repo.append("  ")
    with factory() as s:
        repo = AuditRepo(s)
        assert [e.id for e in repo.list()] == [e4.id, e3.id, e2.id, e1.id]  # newest first
        assert [e.id for e in repo.list(newest_first=False)] == [e1.id, e2.id, e3.id, e4.id]
        assert [e.id for e in repo.list(entity="patient", entity_id=seeded["patient_id"])] == [
            e2.id,
            e1.id,
        ]
        assert [e.id for e in repo.list(action="patient.*")] == [e2.id, e1.id]
        assert [e.id for e in repo.list(action="trial.export")] == [e4.id]
        assert [e.id for e in repo.list(user_id=uid, limit=2)] == [e4.id, e2.id]
        assert [
            e.id
            for e in repo.list(since=T0 + timedelta(seconds=1), until=T0 + timedelta(seconds=2))
        ] == [e2.id]
        got = repo.list(action="trial.export")[0]
        assert (got.entity_id, got.detail, got.at) == (
            "7",
            {"format": "csv"},
            T0 + timedelta(seconds=2),
        )
        assert repo.list(action="user.login_failed")[0].user_id is None


def test_audit_log_is_append_only(uow, engine, seeded):
    with uow() as s:
        eid = AuditRepo(s).append("patient.read", entity="patient", entity_id=1).id
    with pytest.raises(StorageError, match="append-only"), uow() as s:
        AuditRepo(s).list()[0].action = "patient.forgotten"
    with pytest.raises(StorageError, match="append-only"), uow() as s:
        s.delete(AuditRepo(s).list()[0])
    for sql in ("UPDATE audit_log SET action = 'x'", "DELETE FROM audit_log"):
        with pytest.raises(IntegrityError, match="append-only"), engine.begin() as conn:
            conn.execute(text(sql))
    with uow() as s:
        assert [(e.id, e.action) for e in AuditRepo(s).list()] == [(eid, "patient.read")]


def test_analysis_cycles_round_trip_and_go_with_their_analysis(uow, factory, seeded):
    rng = np.random.default_rng(0)
    curves = rng.normal(0, 10, (2, 101))
    with uow() as s:
        trial = TrialRepo(s).create(seeded["session_id"], sensors=["pelvis"], sampling_rate_hz=100)
        a = AnalysisRepo(s).create(
            trial.id, settings={}, summary={}, curves={}, software_version="0.1.0"
        )
        assert not AnalysisRepo(s).has_cycles(a.id)
        n = AnalysisRepo(s).add_cycles(
            a.id,
            [
                {
                    "side": "left",
                    "cycle_index": 1,
                    "start_s": 1.1,
                    "end_s": 2.2,
                    "accepted": False,
                    "reason": "toe off missing",
                    "angles": ["knee_flexion", "hip_flexion"],
                    "curves": curves[::-1],
                    "parameters": {},
                },
                {
                    "side": "left",
                    "cycle_index": 0,
                    "start_s": 0.0,
                    "end_s": 1.1,
                    "accepted": True,
                    "reason": "",
                    "angles": ["knee_flexion", "hip_flexion"],
                    "curves": curves,
                    "parameters": {"KFE3": 61.5, "step_time_s": np.nan},
                },
            ],
        )
        assert n == 2
        with pytest.raises(InvalidValue, match="len\\(angles\\)"):
            AnalysisRepo(s).add_cycles(
                a.id,
                [
                    {
                        "side": "left",
                        "cycle_index": 2,
                        "start_s": 0,
                        "end_s": 1,
                        "accepted": True,
                        "angles": ["knee_flexion"],
                        "curves": curves,
                    }
                ],
            )
        with pytest.raises(InvalidValue, match="side"):
            AnalysisRepo(s).add_cycles(
                a.id,
                [
                    {
                        "side": "middle",
                        "cycle_index": 2,
                        "start_s": 0,
                        "end_s": 1,
                        "accepted": True,
                        "angles": ["knee_flexion"],
                        "curves": curves[:1],
                    }
                ],
            )
        aid = a.id
    with factory() as s:
        got = AnalysisRepo(s).cycles(aid)
    assert [c["cycle_index"] for c in got] == [0, 1]  # in order, whatever the insert order
    np.testing.assert_array_equal(got[0]["curves"], curves)  # float64, exactly
    np.testing.assert_array_equal(got[1]["curves"], curves[::-1])
    assert got[0]["parameters"] == {"KFE3": 61.5, "step_time_s": None}  # NaN stored as null
    assert (got[1]["accepted"], got[1]["reason"]) == (False, "toe off missing")
    with uow() as s:  # removed with their analysis (ON DELETE CASCADE)
        s.execute(text("DELETE FROM analyses WHERE id = :id"), {"id": aid})
    with factory() as s:
        assert AnalysisRepo(s).cycles(aid) == []
        assert s.scalar(text("SELECT count(*) FROM analysis_cycles")) == 0


def test_trial_label_exclusion_and_session_selection(uow, seeded):
    with uow() as s:
        t = TrialRepo(s).create(seeded["session_id"], sensors=["pelvis"], sampling_rate_hz=100)
        assert (t.label, t.excluded_from_reports, t.excluded_reason) == (None, False, None)
        TrialRepo(s).update(
            t.id, label="  barefoot ", excluded_from_reports=True, excluded_reason="shoe off"
        )
        assert (t.label, t.excluded_from_reports, t.excluded_reason) == (
            "barefoot",
            True,
            "shoe off",
        )
        TrialRepo(s).update(t.id, excluded_from_reports=False)  # back in: the reason goes
        assert (t.excluded_from_reports, t.excluded_reason) == (False, None)
        with pytest.raises(InvalidValue, match="80"):
            TrialRepo(s).update(t.id, label="x" * 81)
        with pytest.raises(InvalidValue, match="true or false"):
            TrialRepo(s).update(t.id, excluded_from_reports="yes")
        with pytest.raises(TypeError):
            TrialRepo(s).update(t.id, n_samples=3)
        sess = SessionRepo(s).update(seeded["session_id"], report_trials=[t.id, t.id])
        assert sess.report_trials == [t.id]
        with pytest.raises(InvalidValue, match="list of ids"):
            SessionRepo(s).update(seeded["session_id"], report_trials=[True])
        assert SessionRepo(s).update(seeded["session_id"], report_trials=None).report_trials is None
