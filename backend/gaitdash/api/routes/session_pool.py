"""The visit, pooled (the walks of one session analysed together): the session's pooled
analysis, the walks that count, walk labels and notes, "leave this walk out of reports",
the visit notes.

Permissions as the other session routes: any logged-in user (clinician or admin). Every
change is audited in the same unit of work as the change (``services.session_pool``).
"""

from __future__ import annotations

import asyncio
from typing import Annotated

from fastapi import APIRouter, Query, Request

from ...services import session_pool
from ...services.errors import InvalidInput
from ..deps import AlignmentQuery, LoggedInUser, client_of, state
from ..schemas import (
    ReportTrialsIn,
    ReportTrialsOut,
    SessionPatch,
    SessionPatchOut,
    TrialPatch,
    TrialPatchOut,
    VisitAnalysisOut,
)
from .reports import normative_choice

router = APIRouter(prefix="/api", tags=["visit"])


@router.get(
    "/sessions/{session_id}/analysis",
    response_model=VisitAnalysisOut,
    summary="The session's pooled analysis",
)
async def session_analysis(
    request: Request,
    user: LoggedInUser,
    session_id: int,
    reference: Annotated[
        str | None, Query(description="ref[:condition], e.g. schreiber2019:fast (default: by age)")
    ] = None,
    alignment: AlignmentQuery = "published",
) -> dict:
    """The accepted cycles of the walks that count, pooled per side: mean ± SD over the
    pooled cycles (curves and Table 6 / spatio-temporal parameters, with the cycles behind
    each), every walk of the session with its cycles used and rejected and why, and a
    caption naming the walks ("walks 1, 3, 4; 23 left and 24 right cycles").

    The walks that count are the stored selection (``PUT …/report-trials``) or, by
    default, every finished walk with accepted cycles not left out of reports. Finished
    walks not yet analysed are analysed first; analyses stored before cycles were kept get
    them recomputed from the stored samples.

    ``normative`` is what ``GET /api/trials/{id}/normative`` gives for the pooled mean (the
    same ``reference`` and ``alignment`` choices) plus ``flags`` (LOW / HIGH per side and
    Table 6 parameter); ``gps`` the Gait Profile Score of the pooled mean curves."""
    st = state(request)
    normative_choice(alignment, reference)
    return await asyncio.to_thread(
        lambda: session_pool.read_session_analysis(
            st.read_factory,
            st.factory,
            session_id,
            reference=reference,
            alignment=alignment,
            user=user,
            client=client_of(request),
        )
    )


def _selection(st, session_id: int, stored) -> ReportTrialsOut:
    return ReportTrialsOut(**session_pool.report_selection(st.read_factory, session_id, stored))


@router.put(
    "/sessions/{session_id}/report-trials",
    response_model=ReportTrialsOut,
    summary="Choose the walks that count",
)
async def put_report_trials(
    request: Request,
    session_id: int,
    body: ReportTrialsIn,
    user: LoggedInUser,
) -> ReportTrialsOut:
    """Store the walks (trial ids) the session's pooled analysis and reports take; ``null``
    returns to the default. Refused (422, in words) for trials of another session, still
    recording, or left out of reports. Audited as ``session.report_trials`` with the old
    and new lists."""
    st = state(request)

    def run() -> ReportTrialsOut:
        stored = session_pool.set_report_trials(
            st.factory, session_id, body.trials, user=user, client=client_of(request)
        )
        return _selection(st, session_id, stored)

    return await asyncio.to_thread(run)


@router.delete(
    "/sessions/{session_id}/report-trials",
    response_model=ReportTrialsOut,
    summary="Back to the default walks",
)
async def delete_report_trials(
    request: Request, session_id: int, user: LoggedInUser
) -> ReportTrialsOut:
    """Forget the stored choice of walks: the default selection again (audited)."""
    st = state(request)

    def run() -> ReportTrialsOut:
        session_pool.set_report_trials(
            st.factory, session_id, None, user=user, client=client_of(request)
        )
        return _selection(st, session_id, None)

    return await asyncio.to_thread(run)


@router.patch("/trials/{trial_id}", response_model=TrialPatchOut, summary="Label, notes, leave out")
async def patch_trial(
    request: Request, trial_id: int, body: TrialPatch, user: LoggedInUser
) -> dict:
    """A walk's ``label`` ("barefoot", "with orthosis"), ``notes``, and
    ``excluded_from_reports`` with ``excluded_reason``: soft (nothing is deleted; the walk
    stays in the session and can be taken back in), and an excluded walk leaves the
    default and the stored selection. Audited (``trial.update``)."""
    st = state(request)
    changes = body.model_dump(exclude_unset=True)
    return await asyncio.to_thread(
        session_pool.update_trial,
        st.factory,
        trial_id,
        changes,
        user=user,
        client=client_of(request),
    )


@router.patch("/sessions/{session_id}", response_model=SessionPatchOut, summary="Visit notes")
async def patch_session(
    request: Request,
    session_id: int,
    body: SessionPatch,
    user: LoggedInUser,
) -> SessionPatchOut:
    """The visit notes (printed in the session report). Audited (``session.update``)."""
    st = state(request)
    changes = body.model_dump(exclude_unset=True)
    if "notes" not in changes:
        raise InvalidInput("nothing to change: give notes (or null to clear them)")
    notes = await asyncio.to_thread(
        session_pool.update_session_notes,
        st.factory,
        session_id,
        changes["notes"],
        user=user,
        client=client_of(request),
    )
    return SessionPatchOut(id=session_id, notes=notes)
