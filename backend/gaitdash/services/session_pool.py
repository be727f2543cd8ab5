"""The visit, pooled: one analysis of a session from the accepted cycles of the walks that count.

A session (a visit) holds several walks (trials). The clinician ticks the walks that count;
by default every finished walk (stopped, or interrupted with its samples kept) not left out
of reports, with at least :data:`MIN_CYCLES_PER_SIDE` accepted cycles on each side and no
unresolved probable sensor swap (those can be ticked by hand; the reason is shown).
The session's analysis pools the accepted cycles of the ticked walks **per condition** (the
walk's footwear, aid and speed: :mod:`gaitdash.core.conditions`) and per side
(:mod:`gaitdash.core.pooling`): mean ± SD over the pooled cycles, with a per-walk breakdown
(cycles used and rejected per side, and why). The condition most walks have comes first
and is the visit's main pool (the page's and the PDF's first, the trend's point); a walk
whose mean curves differ from the others of its condition is flagged
(:func:`gaitdash.core.pooling.trial_differences`).

Walks are numbered by their place in the session, oldest first (walk 1, 2, ...: the rule of
the session's calibration numbering); the trial id stays beside it.

Every analysis stores its cycles (``analysis_cycles``); an analysis stored before them gets
them recomputed from the trial's stored samples the first time they are needed
(:meth:`SessionStore.ensure_cycles`). A finished walk never analysed is analysed first.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from ..core.conditions import NOT_GIVEN, condition_label, normalise_condition
from ..core.pooling import pool_curves, pooled_summary, stance_percent, trial_differences
from ..core.summary import AnalysisSummary
from ..core.swaps import SwapSettings
from ..storage.db import unit_of_work
from ..storage.repositories import AnalysisRepo, SessionRepo, TrialRepo
from . import normative
from .audit import record, record_read
from .errors import Unprocessable
from .stored_analysis import curve_json

__all__ = [
    "FINISHED",
    "MIN_CYCLES_PER_SIDE",
    "ConditionPool",
    "PooledSession",
    "SessionTrial",
    "caption",
    "parse_trial_numbers",
    "pooled_session",
    "session_trials",
    "set_report_trials",
    "update_session_notes",
    "update_trial",
]

log = logging.getLogger(__name__)

#: trial states whose samples are complete enough to analyse and report
FINISHED = ("stopped", "interrupted")
SIDES = ("right", "left")
#: accepted cycles a walk needs on each side to count by default (a 2-3 s false start has 1)
MIN_CYCLES_PER_SIDE = 3
#: the words of a walk the default leaves out for a probable swap
SWAP_WORDS = "sensors probably swapped — resolve or tick to include"


@dataclass
class SessionTrial:
    """One walk of the visit and what it gives the pooled analysis."""

    trial_id: int
    number: int  #: place in the session, oldest first (walk 1, 2, ...)
    label: str | None
    notes: str | None
    state: str
    started_at: datetime | None
    duration_s: float
    excluded_from_reports: bool
    excluded_reason: str | None
    analysed: bool
    included: bool = False  #: in the pooled analysis
    #: side -> {"used": accepted cycles, "rejected": rejected cycles}
    cycles: dict[str, dict[str, int]] = field(default_factory=dict)
    #: side -> {reason: count} of the rejected cycles
    rejection_reasons: dict[str, dict[str, int]] = field(default_factory=dict)
    problem: str | None = None  #: why the walk could not be analysed, in words
    software_version: str | None = None
    analysis_id: int | None = None
    calibration_id: int | None = None
    n_samples: int = 0  #: samples stored
    #: why its last analysis failed, as stored on the trial (None: analysed or not tried)
    analysis_problem: str | None = None
    #: ``{footwear, walking_aid, speed, note}`` or None (core/conditions.py)
    condition: dict[str, Any] | None = None
    #: the analysis found a probable sensor swap the clinician has not resolved
    swap_suspected: bool = False
    #: the swap check could not run: "not checked for swapped sensors (needs 4 strides)"
    swap_note: str | None = None
    #: why the default selection leaves the walk out, in words (None: it is taken, or it
    #: cannot be: not finished, left out of reports, not analysed)
    default_reason: str | None = None
    #: :func:`gaitdash.core.pooling.trial_differences` of the walk within its condition's
    #: pool (``{ratio, side, angle, rms_deg, sd_deg, differs}``); None when not compared
    consistency: dict[str, Any] | None = None

    @property
    def accepted(self) -> int:
        return sum(c["used"] for c in self.cycles.values())

    @property
    def condition_label(self) -> str:
        """The canonical label the visit groups by ("barefoot · self-selected")."""
        return condition_label(self.condition)

    @property
    def differs(self) -> bool:
        return bool(self.consistency and self.consistency.get("differs"))

    @property
    def name(self) -> str:
        """``walk 2 (barefoot)``."""
        return f"walk {self.number}" + (f" ({self.label})" if self.label else "")


@dataclass
class ConditionPool:
    """The pooled cycles of the included walks of one condition."""

    label: str  #: the condition's canonical label ("barefoot · self-selected")
    trials: list[SessionTrial]  #: the included walks of this condition, in order
    summary: AnalysisSummary  #: typed summary over the pooled cycles
    #: side -> angle -> {"mean": [101], "sd": [101], "n", "cycles"}, plus side ->
    #: ``_toe_off_percent``: the shape of a trial's stored curves
    curves: dict[str, dict[str, Any]]
    parameter_n: dict[str, dict[str, int]]  #: side -> catalogue id -> cycles behind it
    caption: str = ""  #: "walks 1, 3, 4; 23 left and 24 right cycles"

    @property
    def n_cycles(self) -> dict[str, int]:
        return {
            side: sum(w.cycles.get(side, {}).get("used", 0) for w in self.trials) for side in SIDES
        }


@dataclass
class PooledSession:
    """The pooled analysis of a session (see the module docstring). ``summary``,
    ``curves``, ``parameter_n``, ``caption`` and ``n_cycles`` are the main condition's pool
    (``pools[0]``, the condition most included walks have); ``pools`` all of them."""

    session_id: int
    trials: list[SessionTrial]
    selection_is_default: bool
    summary: AnalysisSummary  #: typed summary over the main pool's cycles
    #: side -> angle -> {"mean": [101], "sd": [101], "n", "cycles"}, plus side ->
    #: ``_toe_off_percent``: the shape of a trial's stored curves
    curves: dict[str, dict[str, Any]]
    parameter_n: dict[str, dict[str, int]]  #: side -> catalogue id -> cycles behind it
    #: which walks the main pool holds: "walks 1, 3, 4; 23 left and 24 right cycles",
    #: prefixed by its condition ("barefoot · self-selected: walks 1, 3; …") when the visit
    #: has walks of more than one condition
    caption: str = ""
    pools: list[ConditionPool] = field(default_factory=list)

    @property
    def included(self) -> list[SessionTrial]:
        """Every walk pooled, whatever its condition."""
        return [w for w in self.trials if w.included]

    @property
    def main(self) -> ConditionPool | None:
        return self.pools[0] if self.pools else None

    @property
    def n_cycles(self) -> dict[str, int]:
        """The main pool's cycles per side."""
        if self.main is None:
            return {side: 0 for side in SIDES}
        return self.main.n_cycles

    @property
    def empty(self) -> bool:
        return not any(any(p.n_cycles.values()) for p in self.pools)

    @property
    def software_versions(self) -> list[str]:
        return sorted({w.software_version for w in self.included if w.software_version})


def caption(trials: list[SessionTrial], n_cycles: dict[str, int]) -> str:
    """ "walks 1, 3, 4; 23 left and 24 right cycles" (the walks pooled and their cycles)."""
    if not trials:
        return "no walk selected"
    nums = [str(w.number) for w in trials]
    head = ("walk " if len(nums) == 1 else "walks ") + ", ".join(nums)
    counts = " and ".join(f"{n_cycles[s]} {s}" for s in ("left", "right") if s in n_cycles)
    return f"{head}; {counts} cycles"


def session_trials(s, session_id: int) -> list[SessionTrial]:
    """The session's walks in order, as stored (unit of work ``s``)."""
    return _session_trials(s, session_id)[0]


def _session_trials(s, session_id: int) -> tuple[list[SessionTrial], list[int] | None]:
    sess = SessionRepo(s).require(session_id)
    analyses = AnalysisRepo(s)
    trials = []
    for i, t in enumerate(TrialRepo(s).list_for_session(session_id)):
        a = analyses.latest_for_trial(t.id)
        w = SessionTrial(
            t.id,
            i + 1,
            t.label,
            t.notes,
            t.state,
            t.started_at,
            t.n_samples / t.sampling_rate_hz if t.sampling_rate_hz else 0.0,
            bool(t.excluded_from_reports),
            t.excluded_reason,
            a is not None and bool(a.summary),
            software_version=a.software_version if a else None,
            analysis_id=a.id if a else None,
            calibration_id=t.calibration_id,
            n_samples=int(t.n_samples or 0),
            analysis_problem=t.analysis_problem,
            condition=_stored_condition(t.condition),
        )
        if a is not None and a.summary:
            summ = AnalysisSummary.from_dict(a.summary)
            for side, d in summ.sides.items():
                w.cycles[side] = {"used": d.cycles, "rejected": d.rejected_cycles}
                w.rejection_reasons[side] = dict(Counter(r.reason for r in d.rejections))
            sw = summ.sensor_swaps
            if sw is not None:
                # a finding in the latest analysis is unresolved: "swap and recompute" stores
                # an analysis whose check, on the corrected samples, finds nothing
                w.swap_suspected = bool(sw.findings)
                if not sw.checked:
                    w.swap_note = _swap_not_checked(sw.note)
        w.default_reason = _default_reason(w)
        trials.append(w)
    stored = sess.report_trials
    return trials, None if stored is None else [int(x) for x in stored]


def _stored_condition(value) -> dict[str, Any] | None:
    try:
        return normalise_condition(value)
    except Exception:  # a hand-edited row: shown as not given rather than failing the visit
        log.warning("unreadable stored condition %r", value)
        return None


def _swap_not_checked(note: str) -> str:
    """ "not checked for swapped sensors (needs 4 strides)" (or the check's own reason)."""
    if not note or "stride" in note:
        return f"not checked for swapped sensors (needs {SwapSettings().min_strides:g} strides)"
    return f"not checked for swapped sensors ({note})"


def _default_reason(w: SessionTrial) -> str | None:
    """Why the default selection leaves an analysed, eligible walk out, in words."""
    if not eligible(w) or not w.analysed:
        return None
    if not w.accepted:
        return "no accepted cycle"
    if w.swap_suspected:
        return SWAP_WORDS
    short = [
        (side, w.cycles[side]["used"])
        for side in ("left", "right")
        if side in w.cycles and w.cycles[side]["used"] < MIN_CYCLES_PER_SIDE
    ]
    if short:
        (s1, n1), *more = short
        text = f"only {n1} accepted cycle{'' if n1 == 1 else 's'} on the {s1}"
        text += "".join(f" and {n} on the {side}" for side, n in more)
        return text + f" (needs {MIN_CYCLES_PER_SIDE})"
    return None


def eligible(w: SessionTrial) -> bool:
    """Whether a walk may be reported: finished, not left out of reports."""
    return w.state in FINISHED and not w.excluded_from_reports


def check_selection(trials: list[SessionTrial], trial_ids: list[int]) -> list[int]:
    """The trial ids of a selection, checked: every id one of the session's finished walks,
    not left out of reports (:class:`Unprocessable` in words otherwise)."""
    by_id = {w.trial_id: w for w in trials}
    problems = []
    for tid in trial_ids:
        w = by_id.get(tid)
        if w is None:
            problems.append(f"trial {tid} is not a walk of this session")
        elif w.state not in FINISHED:
            problems.append(f"{w.name} (trial {tid}) is still recording: stop it first")
        elif w.excluded_from_reports:
            why = f" ({w.excluded_reason})" if w.excluded_reason else ""
            problems.append(
                f"{w.name} (trial {tid}) is left out of reports{why}: take it back in first"
            )
    if problems:
        raise Unprocessable("; ".join(problems))
    return list(dict.fromkeys(trial_ids))


def parse_trial_numbers(trials: list[SessionTrial], text: str) -> list[int]:
    """``"1,3,4"`` (walk numbers of the session) -> their trial ids, checked as a selection."""
    by_number = {w.number: w.trial_id for w in trials}
    ids, bad = [], []
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        if not part.isdigit() or int(part) not in by_number:
            bad.append(part)
        else:
            ids.append(by_number[int(part)])
    if bad or not ids:
        have = ", ".join(str(n) for n in by_number) or "none"
        raise Unprocessable(
            f"walks are given by their numbers in the session, e.g. 1,3,4 (this session has "
            f"walks {have})" + (f"; not walks here: {', '.join(bad)}" if bad else "")
        )
    return check_selection(trials, ids)


def _prepare(factory, session_id: int) -> dict[int, str]:
    """Analyse finished walks without an analysis and give old analyses their cycles.
    Returns trial id -> why its walk could not be analysed (in words).

    A walk whose analysis failed keeps why (``trials.analysis_problem``, stored by
    ``SessionStore.analyse_trial``), so it is not analysed again on every request (the
    pooled page, the PDF, the comparison and the trend all ask); "Analyse again" retries."""
    from .store import SessionStore, analysis_problem_words

    with unit_of_work(factory) as s:
        trials, _ = _session_trials(s, session_id)
    store = SessionStore(factory)
    failed: dict[int, str] = {}
    for w in trials:
        if w.state not in FINISHED:
            continue
        if w.analysis_id is None and w.analysis_problem:  # "Analyse again" retries it
            failed[w.trial_id] = w.analysis_problem
            continue
        try:
            if w.analysis_id is None:
                if w.duration_s > 0:
                    store.analyse_trial(w.trial_id)
            else:
                store.ensure_cycles(w.analysis_id)
        except Exception as exc:  # the walk is reported as not analysable, the others pool
            log.warning("trial %s could not be analysed for the visit", w.trial_id, exc_info=True)
            if w.analysis_id is None:  # only a missing analysis is reported
                failed[w.trial_id] = analysis_problem_words(exc)
    return failed


def pooled_session(
    read_factory, session_id: int, *, factory=None, trial_ids: list[int] | None = None
) -> PooledSession:
    """The session's pooled analysis. ``trial_ids``: a selection overriding the stored one
    (checked as ``PUT report-trials`` checks it). With ``factory`` (a write factory),
    finished walks without an analysis are analysed first and analyses stored without
    cycles get them (:func:`_prepare`)."""
    failed = _prepare(factory, session_id) if factory is not None else {}
    with unit_of_work(read_factory) as s:
        trials, stored = _session_trials(s, session_id)
        if trial_ids is not None:
            chosen = check_selection(trials, trial_ids)
        elif stored is not None:
            chosen = [t for t in stored if any(w.trial_id == t and eligible(w) for w in trials)]
        else:
            chosen = [
                w.trial_id for w in trials if eligible(w) and w.analysed and not w.default_reason
            ]
        for w in trials:
            if w.state in FINISHED and w.analysis_id is None:
                why = failed.get(w.trial_id) or w.analysis_problem
                w.problem = (
                    "no samples"
                    if w.duration_s == 0
                    else "could not be analysed" + (f": {why}" if why else "")
                )
        cycles_by_trial: dict[int, list[dict]] = {}
        repo = AnalysisRepo(s)
        for w in trials:
            if w.trial_id not in chosen or w.analysis_id is None:
                continue
            cycles = repo.cycles(w.analysis_id)
            if not cycles and w.accepted:
                w.problem = "its cycles are not stored yet (open the session's analysis again)"
                continue
            w.included = True
            cycles_by_trial[w.trial_id] = cycles
    # per condition; the condition most included walks have first (ties: the earliest walk)
    groups: dict[str, list[SessionTrial]] = {}
    for w in trials:
        if w.included:
            groups.setdefault(w.condition_label, []).append(w)
    order = sorted(groups, key=lambda k: (-len(groups[k]), groups[k][0].number))
    pools = [_pool(label, groups[label], cycles_by_trial) for label in order]
    if not pools:
        pools = [_pool(NOT_GIVEN, [], cycles_by_trial)]
    main = pools[0]
    out = PooledSession(
        session_id,
        trials,
        trial_ids is None and stored is None,
        main.summary,
        main.curves,
        main.parameter_n,
        pools=pools,
    )
    out.caption = main.caption if len(groups) < 2 else f"{main.label}: {main.caption}"
    return out


def _pool(
    label: str, trials: list[SessionTrial], cycles_by_trial: dict[int, list[dict]]
) -> ConditionPool:
    """The pool of one condition's included walks; sets each walk's ``consistency``."""
    accepted: dict[str, list[dict]] = {side: [] for side in SIDES}
    rejected: dict[str, list[dict]] = {side: [] for side in SIDES}
    for w in trials:
        for c in cycles_by_trial.get(w.trial_id, ()):
            (accepted if c["accepted"] else rejected)[c["side"]].append(c)
    summary, counts = pooled_summary(accepted, rejected)
    curves: dict[str, dict[str, Any]] = {}
    for side in summary.sides:
        pooled = pool_curves(accepted[side])
        curves[side] = {
            angle: {
                "mean": curve_json(c["mean"]),
                "sd": curve_json(c["sd"]),
                "n": c["n"],
                "cycles": c["n"],
            }
            for angle, c in pooled.items()
        }
        curves[side]["_toe_off_percent"] = stance_percent(accepted[side])
    diffs = trial_differences(
        {
            w.trial_id: [c for c in cycles_by_trial.get(w.trial_id, ()) if c["accepted"]]
            for w in trials
        }
    )
    for w in trials:
        w.consistency = diffs.get(w.trial_id)
    pool = ConditionPool(label, trials, summary, curves, counts)
    sides_present = [s for s in SIDES if s in summary.sides] or list(SIDES)
    pool.caption = caption(trials, {s: pool.n_cycles[s] for s in sides_present})
    return pool


def session_reference(read_factory, session_id: int, reference: str | None):
    """The normal reference of a session's patient: chosen by age on the session's date, or
    ``reference`` (``ref[:condition]``): the choice the per-trial normative endpoint makes.
    Returns (reference, age in years or None, sex or None)."""
    import datetime as dt

    from ..storage.repositories import PatientRepo

    with unit_of_work(read_factory) as s:
        sess = SessionRepo(s).require(session_id)
        patient = PatientRepo(s).require(sess.patient_id)
        birth, sex = patient.birth_date, patient.sex
        on = (sess.started_at or dt.datetime.now(dt.UTC)).date()
    age = normative.age_years(birth, on)
    return normative.choose_reference(age, reference), age, sex


def session_analysis_payload(
    read_factory,
    session_id: int,
    *,
    reference: str | None = None,
    alignment: str = "published",
    factory=None,
) -> dict:
    """The body of ``GET /api/sessions/{id}/analysis``: the pooled analysis with its walks,
    the normal reference (as ``GET /api/trials/{id}/normative`` gives it, plus the Table 6
    flags of the pooled means) and the Gait Profile Score of the pooled mean curves."""
    v = pooled_session(read_factory, session_id, factory=factory)
    ref, age, sex = session_reference(read_factory, session_id, reference)
    pools = [_pool_payload(p, ref, alignment, age, sex) for p in v.pools]
    main = pools[0]
    return {
        "session_id": session_id,
        "trials": [trial_payload(w) for w in v.trials],
        "report_trials": [w.trial_id for w in v.included],
        "selection_is_default": v.selection_is_default,
        **{k: main[k] for k in _POOL_KEYS},
        "caption": v.caption,
        "condition": main["condition"],
        "conditions": pools,
        "software_versions": v.software_versions,
    }


#: the keys of a pool's payload repeated at the top level (the main condition's)
_POOL_KEYS = (
    "n_cycles",
    "curves",
    "parameters",
    "sides",
    "symmetry_index_percent",
    "normative",
    "gps",
)


def trial_payload(w: SessionTrial) -> dict[str, Any]:
    """One walk of ``GET /api/sessions/{id}/analysis``'s ``trials``."""
    return {
        "trial_id": w.trial_id,
        "number": w.number,
        "label": w.label,
        "notes": w.notes,
        "state": w.state,
        "started_at": w.started_at,
        "duration_s": round(w.duration_s, 2),
        "analysed": w.analysed,
        "included": w.included,
        "excluded_from_reports": w.excluded_from_reports,
        "excluded_reason": w.excluded_reason,
        "cycles": w.cycles,
        "rejection_reasons": w.rejection_reasons,
        "problem": w.problem,
        "condition": w.condition,
        "condition_label": w.condition_label,
        "swap_suspected": w.swap_suspected,
        "swap_note": w.swap_note,
        "default_reason": w.default_reason,
        "consistency": w.consistency,
        "differs": w.differs,
    }


def _pool_payload(p: ConditionPool, ref, alignment: str, age, sex) -> dict[str, Any]:
    """One condition's pool: its walks, curves, parameters, normal reference and GPS."""
    norm = normative.normative_payload(ref, alignment, p.curves, age, sex)
    bands = normative.bands_for(ref, alignment, p.curves)
    norm["flags"] = normative.table6_flags(ref, p.summary, bands)
    summary = p.summary.to_dict()
    return {
        "condition": p.label,
        "trial_ids": [w.trial_id for w in p.trials],
        "walks": [w.number for w in p.trials],
        "caption": p.caption,
        "n_cycles": p.n_cycles,
        "curves": p.curves,
        "parameters": {
            side: {
                pid: {**msd.to_dict(), "n": p.parameter_n.get(side, {}).get(pid, 0)}
                for pid, msd in (*d.table6.items(), *d.spatiotemporal.items())
            }
            for side, d in p.summary.sides.items()
        },
        "sides": summary["sides"],
        "symmetry_index_percent": summary.get("symmetry_index_percent"),
        "normative": norm,
        "gps": norm["gps"],
        "differs": [w.number for w in p.trials if w.differs],
    }


# --------------------------------------------------------------------------- writes


def _audit(s, action: str, user, entity: str, entity_id: int, detail: dict, client) -> None:
    record(s, action, user, client, entity, entity_id, detail)


def read_session_analysis(
    read_factory,
    factory,
    session_id: int,
    *,
    reference: str | None,
    alignment: str,
    user,
    client: str | None,
) -> dict[str, Any]:
    """:func:`session_analysis_payload` as a user reads it: audited ``session.analysis.read`` (the
    walks pooled and the reference) after the read."""
    out = session_analysis_payload(
        read_factory, session_id, reference=reference, alignment=alignment, factory=factory
    )
    ref = out["normative"]["reference"]
    record_read(
        factory,
        "session.analysis.read",
        user,
        client,
        "session",
        session_id,
        {"trials": out["report_trials"], "reference": f"{ref['id']}:{ref['condition']}"},
    )
    return out


def report_selection(read_factory, session_id: int, stored: list[int] | None) -> dict[str, Any]:
    """The session's walks that count: the stored choice (``trials``, None: the default),
    the trial ids ``included`` and the caption naming them."""
    v = pooled_session(read_factory, session_id)
    return {
        "session_id": session_id,
        "trials": stored,
        "selection_is_default": stored is None,
        "included": [w.trial_id for w in v.included],
        "caption": v.caption,
    }


def set_report_trials(
    factory, session_id: int, trial_ids: list[int] | None, *, user=None, client=None
) -> list[int] | None:
    """Store the session's choice of walks (``None``: back to the default selection),
    checked (:func:`check_selection`) and audited (``session.report_trials``, the old and
    new lists). Returns the stored list."""
    with unit_of_work(factory) as s:
        trials, old = _session_trials(s, session_id)
        new = None if trial_ids is None else check_selection(trials, trial_ids)
        SessionRepo(s).update(session_id, report_trials=new)
        _audit(
            s,
            "session.report_trials",
            user,
            "session",
            session_id,
            {"old": old, "new": new},
            client,
        )
        return new


def update_session_notes(factory, session_id: int, notes: str | None, *, user=None, client=None):
    """The visit notes; audited (``session.update``, the fields changed)."""
    with unit_of_work(factory) as s:
        old = SessionRepo(s).require(session_id).notes
        row = SessionRepo(s).update(session_id, notes=notes)
        _audit(
            s,
            "session.update",
            user,
            "session",
            session_id,
            {"fields": ["notes"], "changed": (old or None) != row.notes},
            client,
        )
        return row.notes


def update_trial(factory, trial_id: int, changes: dict, *, user=None, client=None) -> dict:
    """Change a walk's label, notes, or whether it is left out of reports (soft: nothing is
    deleted; the walk also leaves the session's stored selection). Audited
    (``trial.update`` with the fields and the exclusion; ``session.report_trials`` when the
    stored selection changed). Returns the walk's fields after the change."""
    with unit_of_work(factory) as s:
        trials = TrialRepo(s)
        before = trials.require(trial_id)
        was_excluded = bool(before.excluded_from_reports)
        old_condition = before.condition
        t = trials.update(trial_id, **changes)
        detail: dict[str, Any] = {"fields": sorted(changes)}
        if "excluded_from_reports" in changes:
            detail["excluded_from_reports"] = {"old": was_excluded, "new": t.excluded_from_reports}
            detail["excluded_reason"] = t.excluded_reason
        if "condition" in changes:
            detail["condition"] = {"old": old_condition, "new": t.condition}
        _audit(s, "trial.update", user, "trial", trial_id, detail, client)
        sess = SessionRepo(s).require(t.session_id)
        stored = sess.report_trials
        if t.excluded_from_reports and stored is not None and trial_id in stored:
            new = [x for x in stored if x != trial_id]
            SessionRepo(s).update(t.session_id, report_trials=new)
            _audit(
                s,
                "session.report_trials",
                user,
                "session",
                t.session_id,
                {"old": list(stored), "new": new, "because": f"trial {trial_id} left out"},
                client,
            )
        return {
            "id": t.id,
            "session_id": t.session_id,
            "label": t.label,
            "notes": t.notes,
            "excluded_from_reports": bool(t.excluded_from_reports),
            "excluded_reason": t.excluded_reason,
            "condition": t.condition,
            "condition_label": condition_label(t.condition),
            "state": t.state,
        }
