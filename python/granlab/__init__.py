"""granlab: submit DEM sweeps to a granlab server and get the results as pandas
DataFrames, or read a granlab store directly.

    import granlab
    client = granlab.connect()            # --server / GRANLAB_SERVER / ~/.config/granlab/config.json
    sweep = client.submit(mu="0.1:0.5:0.1", delta=0.5, rotation="off", cycles=3, seeds=3,
                          scene={"width_rmax": 20, "height_rmax": 40})
    sweep.watch()
    sweep.table("mohr").groupby("mu").mu_m_mean.mean()

    import granlab.store
    granlab.store.open("granlab.db").table("mohr", sweep=sweep.id)   # the same, with no server
"""

__version__ = "0.1.0"

from .errors import AuthError, GranlabError, RefusedError, UnreachableError, UsageError  # noqa: F401
from .records import Histograms, Snapshot  # noqa: F401
from .client import Client, Job, JobList, Sweep, SweepCounts, SweepList, connect  # noqa: F401,E402
from . import store  # noqa: F401,E402

__all__ = ["connect", "Client", "Sweep", "Job", "SweepCounts", "SweepList", "JobList", "Snapshot", "Histograms",
           "GranlabError", "RefusedError", "AuthError", "UnreachableError", "UsageError", "store"]
