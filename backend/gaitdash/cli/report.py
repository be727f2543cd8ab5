"""``gaitdash report SESSION_ID [--trials 1,3,4] [--out F.pdf]``: the session's clinical report
(its pooled analysis), offline;
``gaitdash export-c3d TRIAL_ID [--out F.c3d]``: a trial's angles and events as C3D."""

from __future__ import annotations

import sys


def cmd_report(args) -> int:
    from pathlib import Path

    from ..services import normative
    from ..services.audit import record
    from ..services.errors import NotFound, ServiceError
    from ..services.reports.data import load_session_report, report_filename
    from ..services.reports.session_report import session_pdf
    from ..storage.db import make_engine, session_factory, unit_of_work
    from . import UsageError
    from .server import _settings, prepare_for_command

    if args.alignment not in normative.ALIGNMENTS:
        raise UsageError(f"--alignment must be one of {', '.join(normative.ALIGNMENTS)}")
    if args.reference is not None:
        try:
            normative.parse_choice(args.reference)
        except ValueError as exc:
            raise UsageError(f"--{exc}") from None
    settings = _settings(args)
    prepare_for_command(settings)  # beside a running server: leaves its trials alone
    engine = make_engine(settings.resolved_database_url)
    try:
        factory = session_factory(engine)
        try:
            data = load_session_report(
                session_factory(engine, read_only=True),
                args.session_id,
                trial_numbers=args.trials,
                trial_id=args.trial,
                reference=args.reference,
                alignment=args.alignment,
                factory=factory,
                zone=settings.clinic_zone(),
            )
        except (NotFound, ServiceError, ValueError) as exc:
            raise UsageError(str(exc)) from None
        pdf = session_pdf(data)
        out = Path(args.out) if args.out else Path(report_filename(data))
        if out.is_dir():
            out = out / report_filename(data)
        tmp = out.with_name(f".{out.name}.partial")
        tmp.write_bytes(pdf)
        tmp.replace(out)
        with unit_of_work(factory) as s:
            record(
                s,
                "session.report",
                user=None,  # the command line: no account
                client=None,
                entity="session",
                entity_id=args.session_id,
                detail={
                    "format": "pdf",
                    "via": "command line",
                    "trials": [w.trial_id for w in data.pooled.included],
                    "walks": [w.number for w in data.pooled.included],
                    "reference": f"{data.reference.id}:{data.reference.condition}",
                },
            )
    finally:
        engine.dispose()
    print(f"wrote {out} ({data.caption}, {len(pdf) // 1024} KiB)", file=sys.stderr)
    print(f"normal band: {normative.band_caption(data.reference)}", file=sys.stderr)
    return 0


def cmd_export_c3d(args) -> int:
    from pathlib import Path

    from ..services.audit import record
    from ..services.errors import NotFound, ServiceError
    from ..services.reports.stored_exports import trial_export_c3d
    from ..storage.db import make_engine, session_factory, unit_of_work
    from . import UsageError
    from .server import _settings, prepare_for_command

    settings = _settings(args)
    prepare_for_command(settings)
    engine = make_engine(settings.resolved_database_url)
    try:
        try:
            exp = trial_export_c3d(session_factory(engine, read_only=True), args.trial_id)
        except (NotFound, ServiceError, ValueError) as exc:
            raise UsageError(str(exc)) from None
        out = Path(args.out) if args.out else Path(exp.filename)
        if out.is_dir():
            out = out / exp.filename
        tmp = out.with_name(f".{out.name}.partial")
        tmp.write_bytes(exp.data)
        tmp.replace(out)
        with unit_of_work(session_factory(engine)) as s:
            record(
                s,
                "trial.export",
                user=None,  # the command line: no account
                client=None,
                entity="trial",
                entity_id=args.trial_id,
                detail={"format": "c3d", "via": "command line"},
            )
    finally:
        engine.dispose()
    print(f"wrote {out} ({len(exp.data) // 1024} KiB)", file=sys.stderr)
    return 0


def register(sub) -> None:
    """Add this module's commands to the ``gaitdash`` parser."""
    p = sub.add_parser("report", help="write a session's clinical report (PDF)")
    p.add_argument("session_id", type=int)
    p.add_argument(
        "--out",
        default=None,
        help=(
            "PDF file, or a folder (default: the current one) to write "
            "gaitdash_<identifier>_session-<id>_<date>.pdf in"
        ),
    )
    p.add_argument(
        "--trials",
        default=None,
        help=(
            "walks to pool, by their numbers in the session, e.g. 1,3,4 (default: the "
            "session's stored selection, else every finished walk with accepted cycles not "
            "left out of reports)"
        ),
    )
    p.add_argument(
        "--trial", type=int, default=None, help="one walk only, by trial id (instead of --trials)"
    )
    p.add_argument(
        "--reference",
        default=None,
        help=(
            "normal band, REF[:CONDITION]: schreiber2019[:comfortable|fast|*_absolute|*_imu] "
            "(adults, referenced to standing unless *_absolute; *_imu: seen through emulated "
            "IMUs), "
            "fukuchi2018[:young|older] (adults, absolute), "
            "schwartz2008[:very_slow|slow|free|fast|very_fast], pinzone2014 (children). "
            "Default by age: adults schreiber2019:comfortable, children schwartz2008:free"
        ),
    )
    p.add_argument("--alignment", default="published", help="published | offset")
    p.add_argument("--data-dir", default=None, help="folder of the database (GAITDASH_DATA_DIR)")
    p.add_argument("--database-url", default=None, help="default: SQLite in the data dir")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser(
        "export-c3d", help="write a trial's joint angles and gait events as a C3D file"
    )
    p.add_argument("trial_id", type=int)
    p.add_argument(
        "--out",
        default=None,
        help="C3D file, or a folder (default: the current one) for the dated name",
    )
    p.add_argument("--data-dir", default=None, help="folder of the database (GAITDASH_DATA_DIR)")
    p.add_argument("--database-url", default=None, help="default: SQLite in the data dir")
    p.set_defaults(func=cmd_export_c3d)
