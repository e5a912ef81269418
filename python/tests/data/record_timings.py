"""Writes the recorded job timings of a store's finished jobs as CSV (the ETA test's input).

    /usr/bin/python3 python/tests/data/record_timings.py STORE.db "id <= 102" > python/tests/data/timings-w50.csv

One row per finished job: its kind (rotation, clumps, box width, cycles), its start and end on the
server's clock (seconds, shifted so the first start is 0) and the worker's time of each cycle.
"""

import json
import sqlite3
import sys

db, where = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "1"
c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
rows = c.execute(f"SELECT id, rotation, angularity, scene_json, started_at, finished_at FROM jobs "
                 f"WHERE status = 'done' AND ({where}) ORDER BY id").fetchall()
t0 = min(r[4] for r in rows)
print("job_id,rotation,clumps,width_rmax,mu,start_s,end_s,cycle_walls_s")
for jid, rot, ang, scene, start, end in rows:
    sc = json.loads(scene)
    walls = [json.loads(j)["wall_s"] for (j,) in c.execute("SELECT json FROM cycles WHERE job_id = ? ORDER BY cycle",
                                                           (jid,))]
    print(f"{jid},{int(rot)},{int(ang > 0)},{sc['width_rmax']:g},{sc['mu']:g},{start - t0:.3f},{end - t0:.3f},"
          + ";".join(f"{w:.3f}" for w in walls))
