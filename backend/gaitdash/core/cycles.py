"""Gait cycles (heel strike to next heel strike), their rejection, time normalisation.

A cycle is accepted when it lasts 0.6-2.5 s, holds exactly one toe off, spans no pause
in the recording and overlaps no turn (:mod:`.turns`; reason :data:`TURN_REASON`). Unlike
the others, a turn is a choice: the clinician can take such a cycle back in
(:meth:`Cycles.with_choice`). Optionally the first and last cycles of each walk (acceleration and
deceleration, as the paper keeps only the middle cycles of a 10 m trial) are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .recording import GAP_S

N_POINTS = 101  #: samples over 0..100 % of a cycle
#: the rejection reason of a cycle that overlaps a turn (the one a clinician may overrule)
TURN_REASON = "turn"
#: the reason of a cycle the clinician left out
CLINICIAN_REASON = "excluded by the clinician"


@dataclass(frozen=True)
class CycleSettings:
    """Which cycles count. Times in seconds."""

    min_duration_s: float = 0.6
    max_duration_s: float = 2.5
    max_gap_s: float = GAP_S
    trim_cycles: int = 0  #: leave out this many cycles at the start and end of each walk


@dataclass(frozen=True)
class Cycles:
    """Candidate cycles of one side as parallel arrays (one entry per heel-strike pair).

    ``start_idx``/``toe_off_idx``/``end_idx`` index the recording's samples (``toe_off_idx``
    is -1 where no single toe off was found); ``reason`` is '' for accepted cycles, else
    a sentence saying why the cycle was rejected.
    """

    side: str
    start_s: np.ndarray
    toe_off_s: np.ndarray
    end_s: np.ndarray
    start_idx: np.ndarray
    toe_off_idx: np.ndarray
    end_idx: np.ndarray
    reason: np.ndarray

    @property
    def accepted(self) -> np.ndarray:
        return np.asarray(self.reason == "", dtype=bool)

    @property
    def n_accepted(self) -> int:
        return int(self.accepted.sum())

    @property
    def n_rejected(self) -> int:
        return int((~self.accepted).sum())

    def select(self, mask: np.ndarray) -> Cycles:
        """The subset of cycles where ``mask`` is true."""
        return Cycles(
            self.side,
            *(
                getattr(self, f)[mask]
                for f in (
                    "start_s",
                    "toe_off_s",
                    "end_s",
                    "start_idx",
                    "toe_off_idx",
                    "end_idx",
                    "reason",
                )
            ),
        )

    def only_accepted(self) -> Cycles:
        return self.select(self.accepted)

    @property
    def choosable(self) -> np.ndarray:
        """Cycles whose acceptance is the clinician's choice: accepted ones and turns."""
        return np.asarray((self.reason == "") | (self.reason == TURN_REASON), dtype=bool)

    def with_choice(self, keep: np.ndarray) -> Cycles:
        """Override: cycles where ``keep`` is false are rejected 'by the clinician'; turn
        cycles where it is true are accepted. Other rejections (physiological: stride time,
        toe offs, pauses, trimming) stay whatever ``keep`` says."""
        keep = np.asarray(keep, bool)
        reason = self.reason.astype(object)
        taken_in = keep & (reason == TURN_REASON)
        reason[~keep & (reason == "")] = CLINICIAN_REASON
        reason[taken_in] = ""
        return Cycles(
            self.side,
            self.start_s,
            self.toe_off_s,
            self.end_s,
            self.start_idx,
            self.toe_off_idx,
            self.end_idx,
            reason,
        )


def segment_cycles(
    side: str,
    time_s: np.ndarray,
    heel_strike_idx: np.ndarray,
    toe_off_idx: np.ndarray,
    settings: CycleSettings | None = None,
    turns_s: np.ndarray | None = None,
) -> Cycles:
    """Cycles between consecutive heel strikes of one foot, each accepted or with a reason.

    ``turns_s`` (k, 2) start and end times of turns: an otherwise accepted cycle that
    overlaps one is rejected with :data:`TURN_REASON`.
    """
    cfg = settings or CycleSettings()
    t = np.asarray(time_s, dtype=float)
    hs = np.sort(np.asarray(heel_strike_idx, dtype=int))
    to = np.sort(np.asarray(toe_off_idx, dtype=int))
    a, b = hs[:-1], hs[1:]
    n = a.size
    # toe offs strictly inside each cycle
    lo = np.searchsorted(to, a, side="right")
    hi = np.searchsorted(to, b, side="left")
    count = hi - lo
    to_in = np.where(count == 1, to[np.clip(lo, 0, max(to.size - 1, 0))] if to.size else -1, -1)
    dur = t[b] - t[a] if n else np.empty(0)
    # a pause inside a cycle: the largest sample interval between its two heel strikes
    gap_at = np.flatnonzero(np.diff(t) > cfg.max_gap_s)
    spans_gap = np.searchsorted(gap_at, a, side="left") < np.searchsorted(gap_at, b, side="left")

    reason = np.full(n, "", dtype=object)
    reason[count > 1] = "more than one toe off between heel strikes"
    reason[count == 0] = "toe off missing"
    too = (dur < cfg.min_duration_s) | (dur > cfg.max_duration_s)
    for i in np.flatnonzero(too):
        reason[i] = (
            f"stride time {dur[i]:.2f} s outside {cfg.min_duration_s:g}-{cfg.max_duration_s:g} s"
        )
    reason[spans_gap] = "spans a pause in the recording"
    if turns_s is not None and n:
        spans = np.asarray(turns_s, dtype=float).reshape(-1, 2)
        a_s, b_s = t[a], t[b]
        in_turn = ((a_s[:, None] < spans[None, :, 1]) & (b_s[:, None] > spans[None, :, 0])).any(
            axis=1
        )
        reason[in_turn & (reason == "")] = TURN_REASON

    if cfg.trim_cycles > 0 and n:
        acc = reason == ""
        # walking bouts: runs of accepted, back-to-back cycles
        new_bout = np.ones(n, bool)
        new_bout[1:] = ~(acc[1:] & acc[:-1])
        bout_id = np.cumsum(new_bout)
        for w in np.unique(bout_id[acc]):
            idx = np.flatnonzero((bout_id == w) & acc)
            k = cfg.trim_cycles
            edge = np.concatenate([idx[:k], idx[-k:]])
            reason[edge] = f"first or last {k} cycle(s) of a walk (acceleration/deceleration)"

    to_s = np.where(to_in >= 0, t[np.clip(to_in, 0, t.size - 1)], np.nan)
    return Cycles(side, t[a], to_s, t[b], a, to_in, b, reason)


def normalise(
    time_s: np.ndarray,
    values: np.ndarray,
    start_s: np.ndarray,
    end_s: np.ndarray,
    n_points: int = N_POINTS,
) -> np.ndarray:
    """Values resampled onto ``n_points`` from each start to end time: (n_cycles, n_points)."""
    frac = np.linspace(0.0, 1.0, n_points)
    q = start_s[:, None] + (end_s - start_s)[:, None] * frac[None, :]
    return np.interp(q.ravel(), time_s, values).reshape(q.shape)


def mean_sd(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and sample SD (ddof=1; NaN for a single cycle) across cycles, per point."""
    if curves.shape[0] == 0:
        nan = np.full(curves.shape[1], np.nan)
        return nan, nan.copy()
    mean = curves.mean(axis=0)
    sd = curves.std(axis=0, ddof=1) if curves.shape[0] > 1 else np.full(curves.shape[1], np.nan)
    return mean, sd
