"""Clinical reports (PDF) and trial exports (zip), built from the stored analyses.

- :mod:`.data`: :func:`load_session_report` reads everything a session report needs
  (patient, session, clinician, calibrations, the pooled analysis of the walks that count)
  into a :class:`SessionData`.
- :mod:`.layout`: number formatting, fonts, styles, tables and the page template.
- :mod:`.charts`: the vector charts of the joint angles over the gait cycle.
- :mod:`.session_report` / :mod:`.compare_report`: :func:`session_pdf` / :func:`compare_pdf`
  draw the PDF with reportlab: vector charts, text drawn as text (every user-entered string
  is escaped before it reaches reportlab's paragraph markup), fonts embedded (DejaVu Sans
  when the system has it, else reportlab's bundled Bitstream Vera), no network.
- :mod:`.stored_exports`: :func:`trial_export_zip` recomputes the trial's analysis from its stored
  samples (``services.stored_analysis``) and writes the CSV tables, an OpenSim ``.mot`` of the
  angles and an OpenSim quaternion ``.sto`` of the orientations.

Numbers in the session and comparison PDFs are the session's pooled analysis'
(:mod:`gaitdash.services.session_pool`, what ``GET /api/sessions/{id}/analysis`` returns), named
and rounded as the parameter catalogue says (:mod:`gaitdash.core.catalogue`: ``label``,
``heading``, ``decimals``); a trial export's ``parameters_summary.csv`` holds its stored
values unrounded.

Import from the submodules (``from gaitdash.services.reports.session_report import
session_pdf``); the package itself exports nothing.
"""
