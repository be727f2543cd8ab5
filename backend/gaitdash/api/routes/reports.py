"""Reports and exports (issue 6): session PDF, comparison PDF, trial zip (CSV + OpenSim).

Long reads run in a read-only session (``st.read_factory``); the audit entry is written in
its own short unit of work after the file is built.
"""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from ...services import normative
from ...services.errors import Conflict, InvalidInput
from ...services.reports.compare_report import compare_pdf
from ...services.reports.data import (
    load_session_report,
    report_filename,
    trial_normative_payload,
)
from ...services.reports.session_report import session_pdf
from ...services.reports.stored_exports import (
    session_export_c3d,
    trial_export_c3d,
    trial_export_zip,
)
from ..deps import AlignmentQuery, LoggedInUser, audit, state

router = APIRouter(prefix="/api", tags=["reports"])


def _attachment(data: bytes, media: str, filename: str) -> Response:
    # filename: sanitised words + ids + date only (formats.exports.dated_filename/safe_filename):
    # no quoting issues, no path
    return Response(
        data,
        media_type=media,
        headers={
            "Content-Disposition": f'attachment; filename="{filename}"',
            "Cache-Control": "no-store",
            "X-Content-Type-Options": "nosniff",
        },
    )


def normative_choice(alignment: str, reference: str | None) -> None:
    """Refuse (400, in words) an unknown band alignment or normal reference."""
    if alignment not in normative.ALIGNMENTS:
        raise InvalidInput(f"alignment must be one of {', '.join(normative.ALIGNMENTS)}")
    if reference is not None:
        try:
            normative.parse_choice(reference)
        except ValueError as exc:
            raise InvalidInput(str(exc)) from None


@router.get("/sessions/{session_id}/report.pdf", summary="The session's clinical report (PDF)")
async def session_report(
    request: Request,
    user: LoggedInUser,
    session_id: int,
    trials: Annotated[
        str | None,
        Query(
            max_length=200,
            description="walk numbers of the session to pool, e.g. 1,3,4 (default: the stored "
            "selection, PUT /api/sessions/{id}/report-trials)",
        ),
    ] = None,
    trial: Annotated[
        int | None, Query(description="one walk only, by trial id (older clients)")
    ] = None,
    reference: str | None = None,
    alignment: AlignmentQuery = "published",
) -> Response:
    """The session's clinical report (PDF) of its pooled analysis: the accepted cycles of
    the walks that count, which it names, with each walk's label, notes and cycles used and
    rejected, and the visit notes. ``trials``: walk numbers overriding the stored selection;
    ``reference``: ``ref[:condition]``, e.g. schreiber2019:fast, fukuchi2018:older,
    schwartz2008:slow (default by age: adults schreiber2019:comfortable, referenced to
    standing; children schwartz2008:free); ``alignment``: normal bands as published or
    mean-offset-aligned."""
    st = state(request)
    normative_choice(alignment, reference)

    def build():
        data = load_session_report(
            st.read_factory,
            session_id,
            walks=trials,
            trial_id=trial,
            reference=reference,
            alignment=alignment,
            factory=st.factory,
            zone=st.settings.clinic_zone(),
        )
        return data, session_pdf(data)

    data, pdf = await asyncio.to_thread(build)
    await asyncio.to_thread(
        audit,
        request,
        user,
        "session.report",
        "session",
        session_id,
        {
            "format": "pdf",
            "trials": [w.trial_id for w in data.visit.included],
            "walks": [w.number for w in data.visit.included],
            "reference": f"{data.reference.id}:{data.reference.condition}",
            "alignment": alignment,
        },
    )
    return _attachment(pdf, "application/pdf", report_filename(data))


@router.get("/patients/{patient_id}/compare.pdf")
async def compare_report(
    request: Request,
    user: LoggedInUser,
    patient_id: int,
    a: int,
    b: int,
    reference: str | None = None,
) -> Response:
    """Two sessions of one patient compared (PDF): overlaid curves, parameter changes, each
    session its pooled analysis (its stored selection of walks, named in the header)."""
    st = state(request)
    normative_choice("published", reference)

    def build():
        zone = st.settings.clinic_zone()
        da = load_session_report(
            st.read_factory, a, reference=reference, factory=st.factory, zone=zone
        )
        db = load_session_report(
            st.read_factory, b, reference=reference, factory=st.factory, zone=zone
        )
        for d in (da, db):
            if d.patient["id"] != patient_id:
                raise Conflict(f"session {d.session['id']} does not belong to patient {patient_id}")
        return da, db, compare_pdf(da, db)

    da, db, pdf = await asyncio.to_thread(build)
    await asyncio.to_thread(
        audit,
        request,
        user,
        "patient.compare",
        "patient",
        patient_id,
        {
            "format": "pdf",
            "sessions": [a, b],
            "trials": {
                str(d.session["id"]): [w.trial_id for w in d.visit.included] for d in (da, db)
            },
        },
    )
    from ...formats.exports import dated_filename

    started = db.session["started_at"]  # the later visit's date, as the session report's
    name = dated_filename(
        da.patient["identifier"] or f"patient-{patient_id}",
        f"compare-{a}-{b}",
        started.date() if started is not None else None,
        "pdf",
    )
    return _attachment(pdf, "application/pdf", name)


@router.get("/trials/{trial_id}/export.zip")
async def trial_export(request: Request, trial_id: int, user: LoggedInUser) -> Response:
    """The trial's data: angles, events, cycles, curves, parameters (CSV), OpenSim .mot/.sto."""
    st = state(request)
    exp = await asyncio.to_thread(trial_export_zip, st.read_factory, trial_id)
    await asyncio.to_thread(
        audit,
        request,
        user,
        "trial.export",
        "trial",
        trial_id,
        {"format": "zip", "files": exp.files},
    )
    return _attachment(exp.data, "application/zip", exp.filename)


@router.get("/trials/{trial_id}/export.c3d")
async def trial_export_c3d_file(request: Request, trial_id: int, user: LoggedInUser) -> Response:
    """The trial's joint angles (Plug-in Gait point names and signs, degrees) and gait
    events (Foot Strike / Foot Off, Left / Right) as a C3D file; see docs/reports.md."""
    st = state(request)
    exp = await asyncio.to_thread(trial_export_c3d, st.read_factory, trial_id)
    await asyncio.to_thread(
        audit, request, user, "trial.export", "trial", trial_id, {"format": "c3d"}
    )
    return _attachment(exp.data, "application/octet-stream", exp.filename)


@router.get("/sessions/{session_id}/export.c3d", summary="The session's pooled mean cycle (C3D)")
async def session_export_c3d_file(
    request: Request,
    user: LoggedInUser,
    session_id: int,
    trials: Annotated[
        str | None,
        Query(
            max_length=200,
            description="walk numbers to pool, e.g. 1,3,4 (default: the walks that count)",
        ),
    ] = None,
) -> Response:
    """The pooled mean gait cycle of the session's walks that count, per side, as a C3D
    file: Plug-in Gait point names and signs (degrees), 101 frames at 100 Hz (frame k = k %
    of the cycle), Foot Strike at 0 and 100 %, Foot Off at the mean toe off; see
    docs/reports.md."""
    st = state(request)
    exp = await asyncio.to_thread(
        lambda: session_export_c3d(st.read_factory, session_id, walks=trials, factory=st.factory)
    )
    await asyncio.to_thread(
        audit,
        request,
        user,
        "session.export",
        "session",
        session_id,
        {"format": "c3d", "walks": trials},
    )
    return _attachment(exp.data, "application/octet-stream", exp.filename)


@router.get("/trials/{trial_id}/normative")
def trial_normative(
    request: Request,
    user: LoggedInUser,
    trial_id: int,
    reference: str | None = None,
    alignment: str = "published",
) -> dict:
    """Normal bands (mean ± SD, 101 points) for a trial's patient: chosen by age, or
    ``reference`` (``ref[:condition]``, see ``normative.choice_help``); ``alignment=offset``
    shifts each band by the patient-minus-normal mean.

    ``reference`` describes the band: besides the fields of old, ``n``, ``age_years``,
    ``speed``, ``band_alignment`` (``standing``: referenced to standing as the sensors are;
    ``absolute``), ``band_alignment_text`` and ``caption`` (the line to print next to the
    band); ``table6`` gives the Table 6 normal ranges (low, high) of the bands shown, and
    ``choices`` every valid ``reference`` value.

    ``gps``: Gait Profile Score against the reference's published mean
    (``normative.gait_profile``: GVS per side and variable, GPS per side and overall, the
    reference subjects' leave-one-out GVS/GPS where the source has per-subject curves);
    ``gps_absolute`` the same against the absolute counterpart of a standing-referenced
    Schreiber band (else null)."""
    normative_choice(alignment, reference)
    out = trial_normative_payload(state(request).read_factory, trial_id, reference, alignment)
    ref = out["reference"]
    audit(
        request,
        user,
        "trial.normative.read",
        "trial",
        trial_id,
        {"reference": f"{ref['id']}:{ref['condition']}"},
    )
    return out
