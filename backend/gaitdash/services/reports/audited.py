"""The reports and exports as a user asks for them: each is built from read-only snapshots
(``read_factory``; a long read must not hold the write lock), then its audit entry is
written in one short unit of work of ``factory`` (``services.audit.record_read``: kept
pending when the database cannot be written).
``user`` is who asked, ``client`` their address."""

from __future__ import annotations

from ...formats.exports import dated_filename
from ..audit import Actor, record_read
from ..errors import Conflict
from .compare_report import compare_pdf
from .data import load_session_report, report_filename, trial_normative_payload
from .session_report import session_pdf
from .stored_exports import (
    Export,
    session_export_c3d,
    trial_export_c3d,
    trial_export_recording_csv,
    trial_export_zip,
)


def session_report_pdf(
    read_factory,
    factory,
    session_id: int,
    *,
    trial_numbers: str | None,
    trial_id: int | None,
    reference: str | None,
    alignment: str,
    zone,
    user: Actor,
    client: str | None,
) -> tuple[bytes, str]:
    """The session's clinical report (PDF bytes, file name); audited ``session.report``
    with the walks pooled, the reference and the alignment."""
    data = load_session_report(
        read_factory,
        session_id,
        trial_numbers=trial_numbers,
        trial_id=trial_id,
        reference=reference,
        alignment=alignment,
        factory=factory,
        zone=zone,
    )
    pdf = session_pdf(data)
    record_read(
        factory,
        "session.report",
        user,
        client,
        "session",
        session_id,
        {
            "format": "pdf",
            "trials": [w.trial_id for w in data.pooled.included],
            "walks": [w.number for w in data.pooled.included],
            "reference": f"{data.reference.id}:{data.reference.condition}",
            "alignment": alignment,
        },
    )
    return pdf, report_filename(data)


def compare_report_pdf(
    read_factory,
    factory,
    patient_id: int,
    a: int,
    b: int,
    *,
    reference: str | None,
    zone,
    user: Actor,
    client: str | None,
) -> tuple[bytes, str]:
    """Two sessions of one patient compared (PDF bytes, file name); Conflict when a session
    belongs to another patient. Audited ``patient.compare`` with the walks of each."""
    da = load_session_report(read_factory, a, reference=reference, factory=factory, zone=zone)
    db = load_session_report(read_factory, b, reference=reference, factory=factory, zone=zone)
    for d in (da, db):
        if d.patient["id"] != patient_id:
            raise Conflict(f"session {d.session['id']} does not belong to patient {patient_id}")
    pdf = compare_pdf(da, db)
    record_read(
        factory,
        "patient.compare",
        user,
        client,
        "patient",
        patient_id,
        {
            "format": "pdf",
            "sessions": [a, b],
            "trials": {
                str(d.session["id"]): [w.trial_id for w in d.pooled.included] for d in (da, db)
            },
        },
    )
    started = db.session["started_at"]  # the later visit's date, as the session report's
    name = dated_filename(
        da.patient["identifier"] or f"patient-{patient_id}",
        f"compare-{a}-{b}",
        started.date() if started is not None else None,
        "pdf",
    )
    return pdf, name


def trial_zip(read_factory, factory, trial_id: int, *, user: Actor, client: str | None) -> Export:
    """The trial's tables and OpenSim files as one zip; audited ``trial.export``."""
    exp = trial_export_zip(read_factory, trial_id)
    detail = {"format": "zip", "files": exp.files}
    record_read(factory, "trial.export", user, client, "trial", trial_id, detail)
    return exp


def trial_c3d(read_factory, factory, trial_id: int, *, user: Actor, client: str | None) -> Export:
    """The trial's angles and events as a C3D file; audited ``trial.export``."""
    exp = trial_export_c3d(read_factory, trial_id)
    record_read(factory, "trial.export", user, client, "trial", trial_id, {"format": "c3d"})
    return exp


def trial_recording_csv(
    read_factory, factory, trial_id: int, *, user: Actor, client: str | None
) -> Export:
    """The calibration window then the walk's samples (contract CSV); audited."""
    exp = trial_export_recording_csv(read_factory, trial_id)
    detail = {"format": "recording.csv"}
    record_read(factory, "trial.export", user, client, "trial", trial_id, detail)
    return exp


def session_c3d(
    read_factory,
    factory,
    session_id: int,
    *,
    trial_numbers: str | None,
    user: Actor,
    client: str | None,
) -> Export:
    """The session's pooled mean cycle as a C3D file; audited ``session.export``."""
    exp = session_export_c3d(read_factory, session_id, trial_numbers=trial_numbers, factory=factory)
    detail = {"format": "c3d", "walks": trial_numbers}
    record_read(factory, "session.export", user, client, "session", session_id, detail)
    return exp


def trial_normative(
    read_factory,
    factory,
    trial_id: int,
    *,
    reference: str | None,
    alignment: str,
    user: Actor,
    client: str | None,
) -> dict:
    """Normal bands, Table 6 ranges and GPS for the trial's patient; audited
    ``trial.normative.read`` with the reference chosen."""
    out = trial_normative_payload(read_factory, trial_id, reference, alignment)
    ref = out["reference"]
    detail = {"reference": f"{ref['id']}:{ref['condition']}"}
    record_read(factory, "trial.normative.read", user, client, "trial", trial_id, detail)
    return out
