"""A study as one thing: its sweeps, figures and claims in a programme file.

    import granlab, granlab.programme as gp
    prog = gp.load("programmes/study.json", box=50)    # parsed and checked once
    client = granlab.connect()
    ids = gp.submit(client, prog)                       # found or submitted, de-duplicated by the server
    gp.follow(client, prog, ids)                        # progress and ETA until nothing is queued or running
    data = gp.collect(client, prog, ids)
    gp.figure(data, "fig6").frames["points"]            # a figure's data as a DataFrame
    gp.claims_table(data)                               # the study's claims with granlab's values and verdicts
    gp.build(data, "report-w50")                        # report.html, claims.csv, data/*.csv

The command ``granlab-programme`` does the same from the shell.
"""

from .spec import Programme, load, parse  # noqa: F401
from .run import submit, follow, find_sweeps, describe  # noqa: F401
from .collect import Data, collect  # noqa: F401
from .figures import FigureData, figure_data  # noqa: F401
from .claims import claims_table  # noqa: F401
from .eta import Eta, JobTiming, estimate  # noqa: F401


def figure(data: "Data", figure_id: str) -> "FigureData":
    """One figure's data by its id (``FigureData.frames``: name -> DataFrame)."""
    for f in data.programme.figures:
        if f.id == figure_id:
            return figure_data(data, f)
    raise KeyError(f"{figure_id!r} is not a figure of programme {data.programme.name} "
                   f"({', '.join(f.id for f in data.programme.figures)})")


def build(data: "Data", out_dir: str, command: str = "") -> str:
    """Writes the report (report.html, claims.csv, data/*.csv) into ``out_dir``; returns the HTML's path."""
    from .report import build as _build  # matplotlib only when a report is drawn
    return _build(data, out_dir, command)


__all__ = ["Programme", "load", "parse", "submit", "follow", "find_sweeps", "describe", "Data", "collect",
           "FigureData", "figure_data", "figure", "claims_table", "build", "Eta", "JobTiming", "estimate"]
