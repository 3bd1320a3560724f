"""Every table of the thesis and of its seven publications, with its status here (``iwr-calib thesis``).

Statuses: ``reproduced`` (our computation gives the table's content, within what its setting
allows), ``explained`` (ours differs and a computation says why), ``input`` (data the methods use,
checked where they can be), ``not reproducible`` (and why).  ``rows`` names the ``table`` labels of
the rows of ``iwr-calib thesis`` that hold the numbers.
"""

from __future__ import annotations

__all__ = ["CATALOG", "catalog", "format_catalog", "STATUSES"]

STATUSES = ("reproduced", "explained", "input", "not reproducible")

#: (source, table, title, status, where / why, row labels)
CATALOG = (
    ("thesis", "1", "DH parameters of the carriage", "input",
     "robots/config/thesis_dh.yaml; Tables 4-5 print other alpha1/alpha4 signs (row 1/4/5)", ("1", "1/4/5")),
    ("thesis", "2", "random poses and carriage readings (38 of 100 printed)", "explained",
     "the printed poses are unreachable (row 2): we draw reachable ones", ("2",)),
    ("thesis", "3", "dh54 by MCMC, no noise", "explained",
     "rank 50: the four link-4 errors are not determined by exact kinematics (only by the first-order "
     "approximation, rows 3.1.2); its std are a fixed fraction of the linearised ones (row 3/5); all 54 rows "
     "from Publication 6 Table 1", ("3/5", "3.1.2")),
    ("thesis", "4", "dh36 by MCMC, no noise", "reproduced",
     "LM recovers all 36 to round-off (notebook 03); its std are Table 5's divided by one factor (row 4/5)", ("4/5",)),
    ("thesis", "5", "dh36 by MCMC, laser-tracker noise", "explained",
     "its smaller length errors come from Table 2's unreachable poses; std scale factor", ("5", "3/5", "4/5")),
    ("thesis", "6", "POE kinematic parameters in the reference configuration", "input",
     "robots/config/iwr.yaml (the poe60 reference); its transcription is garbled, Publication 7 Table I is "
     "complete", ()),
    ("thesis", "7", "POE twist errors of the carriage", "reproduced",
     "noise-free: recovered to round-off (notebook 04); the preset tilts are cos-1, sin of 0.02 rad", ("7/8",)),
    ("thesis", "8", "POE hexapod errors", "explained", "with noise: more accurate than ours because of Table 2's poses (row 8)", ("8",)),
    ("thesis", "9", "25 poses before/after calibration", "explained",
     "its 'RMS' is not a true RMS (sqrt(sum)/N or mean |e| fit); tolerance-level errors give its order", ("9",)),
    ("thesis", "10", "3-2-1 wire geometry", "input", "erratum P_e2 (-103.92, -60) mm; robots/config/wires_thesis.yaml",
     ("10",)),
    ("thesis", "11", "Solidworks readings", "input", "data/solidworks_ch5.csv; poses 1-3 explained (q4 = 47.12 deg)",
     ("11",)),
    ("thesis", "12", "wire lengths and the poses computed from them", "reproduced",
     "our 3-2-1 solution matches the printed poses to 0.005 rad / 0.0075 mm (data README)", ("12",)),
    ("thesis", "13", "POE parameters identified on the Solidworks data", "explained",
     "unidentifiable, at the DE box or with the CAD value outside it, row by row (rows 13)", ("13",)),
    ("thesis", "14", "legs before/after calibration", "reproduced",
     "'before' reproduced in the thesis' own frame; 'after' explained (ours at the wire noise) (rows 14)", ("14",)),
    ("thesis", "15", "poses before/after calibration", "reproduced",
     "'before' reproduced in the thesis' frame; Ch. 6 quotes other numbers than Table 15 (row Ch. 6)", ("15", "Ch. 6")),
    ("P1", "1", "DH parameters of the carriage", "input", "= thesis Table 1", ("1",)),
    ("P1", "2", "12 carriage errors identified by DE (15 poses)", "reproduced",
     "with dh54-linear on data of the same approximation (all recovered); on an exact robot's data link 4 is wrong "
     "(rows 3.1.2, P1 T2/3)", ("P1 T2/3", "3.1.2")),
    ("P1", "3", "42 hexapod errors identified by DE (15 poses)", "reproduced", "as Table 2 (data/publication1_tables_2_3.csv)",
     ("P1 T2/3",)),
    ("P2", "1", "54 posterior means by MCMC", "explained",
     "the 22 parameters of the null directions wander between runs; 'not too correlated' is wrong for da4/da1x "
     "(rows P2 T1)", ("P2 T1",)),
    ("P3", "1", "capabilities of industrial robots and the IWR", "not reproducible",
     "a survey of manufacturers' data sheets (payload, repeatability, mass), no computation; its +/-0.1 mm is the "
     "requirement quoted in the README (row P3)", ("P3",)),
    ("P4", "1", "D-H parameters of the carriage (with a1)", "input",
     "used by the error budget with its a1 = 91 mm and d3 = 331 mm (thesis/error_budget.py)", ("P4 F5",)),
    ("P4", "Figs. 5-6", "error budget: carriage, hexapod, IWR", "reproduced",
     "exact and first order at its error limits; the carriage dominates the position error (rows P4)",
     ("P4 F5", "P4 F6")),
    ("P5", "1", "25 poses before/after calibration", "explained", "= thesis Table 9 (the same numbers)", ("9",)),
    ("P6", "1", "dh54 by MCMC, no noise (54 rows)", "explained", "= thesis Table 3 complete (rows P6 T1, 3/5)",
     ("P6 T1", "3/5")),
    ("P6", "2", "dh36 by MCMC, no noise", "not reproducible",
     "its content is lost in the transcribed text; by its caption it is thesis Table 4", ("4/5",)),
    ("P6", "3", "dh36 by MCMC, laser-tracker noise", "explained",
     "= thesis Table 5, with the two exponents the thesis lost printed (used in row 4/5)", ("5", "4/5")),
    ("P7", "I", "kinematic parameters in the reference configuration", "input",
     "its P3 = (0, 0, -628), P4 = (0, -313, -376), l3 = 252, l5 = 116.84 and l6 = 259.93 mm agree with "
     "robots/config/iwr.yaml to 0.8 mm (tests/test_thesis_tables.py)", ()),
    ("P7", "II", "carriage twist errors", "reproduced", "= thesis Table 7 (with misprints: 0.0999987 for 0.0199987)",
     ("7/8",)),
    ("P7", "III", "hexapod errors", "explained", "= thesis Table 8", ("8",)),
)


def catalog() -> list[dict]:
    """The catalog as JSON-ready dicts."""
    return [{"source": s, "table": t, "title": title, "status": st, "why": why, "rows": list(rows)}
            for s, t, title, st, why, rows in CATALOG]


def format_catalog(entries: list[dict]) -> list[str]:
    """Text lines: one per table."""
    lines = ["", "Every table of the thesis and of its publications (P1-P7): status and where the numbers are",
             f"{'source':7s} {'table':9s} {'status':17s} title: why"]
    for e in entries:
        lines.append(f"{e['source']:7s} {e['table']:9s} {e['status']:17s} {e['title']}: {e['why']}")
    return lines
