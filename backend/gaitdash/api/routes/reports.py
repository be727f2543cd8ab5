"""Reports and exports: session PDF, comparison PDF, trial zip (CSV + OpenSim), C3D.

Each route calls one function of :mod:`gaitdash.services.reports.audited`: long reads run
in a read-only session (``st.read_factory``); the audit entry is written in its own short
unit of work after the file is built.
"""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from ...services import normative
from ...services.errors import InvalidInput
from ...services.reports import audited
from ..deps import AlignmentQuery, LoggedInUser, client_of, state
from ..schemas import TrialNormativeOut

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


@router.get(
    "/sessions/{session_id}/report.pdf",
    response_model=None,
    summary="The session's clinical report (PDF)",
)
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

    pdf, name = await asyncio.to_thread(
        lambda: audited.session_report_pdf(
            st.read_factory,
            st.factory,
            session_id,
            trial_numbers=trials,
            trial_id=trial,
            reference=reference,
            alignment=alignment,
            zone=st.settings.clinic_zone(),
            user=user,
            client=client_of(request),
        )
    )
    return _attachment(pdf, "application/pdf", name)


@router.get("/patients/{patient_id}/compare.pdf", response_model=None)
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

    pdf, name = await asyncio.to_thread(
        lambda: audited.compare_report_pdf(
            st.read_factory,
            st.factory,
            patient_id,
            a,
            b,
            reference=reference,
            zone=st.settings.clinic_zone(),
            user=user,
            client=client_of(request),
        )
    )
    return _attachment(pdf, "application/pdf", name)


@router.get("/trials/{trial_id}/export.zip", response_model=None)
async def trial_export(request: Request, trial_id: int, user: LoggedInUser) -> Response:
    """The trial's data: angles, events, cycles, curves, parameters (CSV), OpenSim .mot/.sto."""
    st = state(request)
    exp = await asyncio.to_thread(
        lambda: audited.trial_zip(
            st.read_factory, st.factory, trial_id, user=user, client=client_of(request)
        )
    )
    return _attachment(exp.data, "application/zip", exp.filename)


@router.get("/trials/{trial_id}/export.c3d", response_model=None)
async def trial_export_c3d_file(request: Request, trial_id: int, user: LoggedInUser) -> Response:
    """The trial's joint angles (Plug-in Gait point names and signs, degrees) and gait
    events (Foot Strike / Foot Off, Left / Right) as a C3D file; see docs/reports.md."""
    st = state(request)
    exp = await asyncio.to_thread(
        lambda: audited.trial_c3d(
            st.read_factory, st.factory, trial_id, user=user, client=client_of(request)
        )
    )
    return _attachment(exp.data, "application/octet-stream", exp.filename)


@router.get(
    "/sessions/{session_id}/export.c3d",
    response_model=None,
    summary="The session's pooled mean cycle (C3D)",
)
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
        lambda: audited.session_c3d(
            st.read_factory,
            st.factory,
            session_id,
            trial_numbers=trials,
            user=user,
            client=client_of(request),
        )
    )
    return _attachment(exp.data, "application/octet-stream", exp.filename)


@router.get("/trials/{trial_id}/normative", response_model=TrialNormativeOut)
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
    st = state(request)
    return audited.trial_normative(
        st.read_factory,
        st.factory,
        trial_id,
        reference=reference,
        alignment=alignment,
        user=user,
        client=client_of(request),
    )
