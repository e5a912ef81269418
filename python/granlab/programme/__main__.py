"""granlab-programme: run a study's programme on a granlab server and build its report.

    granlab-programme run programmes/study.json --box 50 --out report-w50
    granlab-programme report programmes/study.json --box 50 --out report-w50   # no submitting, what is stored
    granlab-programme check programmes/study.json --box 100                    # parse, check, print the plan

Exit codes as the CLI's: 0 ok, 1 refused by the server, 2 usage error (a bad
programme file names the key), 3 server unreachable, 4 not authorised.
"""

from __future__ import annotations

import argparse
import shlex
import sys

from ..errors import AuthError, GranlabError, RefusedError, UnreachableError, UsageError


# The CLI's exit codes (client/status_map.h), most specific class first.
EXIT_CODES = ((UsageError, 2), (RefusedError, 1), (UnreachableError, 3), (AuthError, 4), (GranlabError, 1))


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="granlab-programme",
        description="Run a study's programme (its sweeps, figures and claims, in one JSON file) on a granlab "
                    "server: submit every sweep (jobs the store already holds are reused), follow them with "
                    "progress and an ETA, and build the report (report.html with every figure inline, "
                    "claims.csv, data/*.csv). A second run with the same file submits nothing new and only "
                    "rebuilds the report.")
    sub = ap.add_subparsers(dest="verb", required=True, metavar="VERB")
    for verb, what in (("run", "submit, follow, build the report"),
                       ("report", "build the report from what the server holds now (submits nothing)"),
                       ("check", "parse and check the file, print the sweeps and job counts (no server)")):
        s = sub.add_parser(verb, help=what, description=what)
        s.add_argument("file", metavar="FILE", help="programme file (JSON), e.g. programmes/study.json")
        s.add_argument("--box", type=float, default=None, metavar="W",
                       help="box width in Rmax (height: the file's aspect, 2 W); default: the file's box.default "
                            "(50: lab scale; the study's is 100)")
        if verb != "check":
            s.add_argument("--out", default=None, metavar="DIR",
                           help="report directory (default: programme-NAME-wW)")
            s.add_argument("--server", default=None, help="server HOST:PORT (else GRANLAB_SERVER, else the config file)")
            s.add_argument("--token", default=None, help="access token; prefer GRANLAB_TOKEN or the config file: a command line is visible to every local user (ps)")
            s.add_argument("--tls", action="store_true", default=None, help="connect with TLS")
            s.add_argument("--ca-cert", default=None, metavar="PEM", help="CA certificate of the server")
        if verb == "run":
            s.add_argument("--every", type=float, default=10.0, metavar="S",
                           help="seconds between progress checks (default 10)")
            s.add_argument("--no-report", action="store_true", help="submit and follow only")
    return ap


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = _parser().parse_args(argv)
    from . import spec, run
    try:
        prog = spec.load(args.file, box=args.box)
        if args.verb == "check":
            print(run.describe(prog))
            return 0
        import granlab
        from .collect import collect
        client = granlab.connect(server=args.server, token=args.token, tls=args.tls, ca_cert=args.ca_cert)
        out = args.out or f"programme-{prog.name}-w{prog.box:g}"
        if args.verb == "run":
            print(run.describe(prog), flush=True)
            ids = run.submit(client, prog, log=lambda s: print(s, flush=True))
            run.follow(client, prog, ids, every_s=args.every)
            if args.no_report:
                return 0
        else:
            ids = run.find_sweeps(client, prog)
            absent = [s.id for s in prog.sweeps if s.id not in ids]
            if absent:
                raise UsageError(f"sweeps {', '.join(absent)} of programme {prog.name} at box {prog.box:g} are not on "
                                 f"the server: run 'granlab-programme run {args.file} --box {prog.box:g}' first")
        from . import build
        data = collect(client, prog, ids, progress=lambda s: print(s, flush=True))
        path = build(data, out, command="granlab-programme " + " ".join(shlex.quote(a) for a in argv))
        print(f"report: {path}")
        return 0
    except KeyboardInterrupt:
        print("interrupted: the jobs go on on the server; run the same command again to follow them",
              file=sys.stderr)
        return 130
    except GranlabError as e:
        code = next(c for cls, c in EXIT_CODES if isinstance(e, cls))
        prefix = "the server refused: " if isinstance(e, RefusedError) else ""
        print(f"granlab-programme: {prefix}{e.message}", file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
