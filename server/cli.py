"""The `wristpilot` command: serve, db upgrade, gestures eval, study import|export|report,
user add|password|disable|list, watch-package."""

from __future__ import annotations

import argparse
import contextlib
import gc
import os
import secrets
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlparse

from server.config import ServerConfig, default_data_dir, env, env_flag, rig_specs
from server.settings import SETTINGS, Setting
from server.study.codebook import EXPORT_FORMATS


class _Repeated(argparse.Action):
    """A repeatable flag whose first use replaces the environment's list rather than
    adding to it: a flag given on the command line wins."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        current = getattr(namespace, self.dest, None)
        if current is self.default or current is None:
            current = []
        setattr(namespace, self.dest, [*current, values])


def _flag_type(setting: Setting) -> Callable[[str], object]:
    """argparse's type= for a setting: the text parsed and checked by the table, a bad
    value refused by argparse (exit 2) with the table's message."""
    def convert(text: str) -> object:
        try:
            if setting.kind == "list":
                return setting.check([text])[0]
            value = setting.parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return Path(value) if setting.kind == "path" else value

    convert.__name__ = setting.name
    return convert


def _flag_default(setting: Setting) -> object:
    """The environment's value, else the table's. A variable's text stays text: argparse
    converts it with the flag's type, so a bad one is refused as a bad flag is."""
    text = (os.environ.get(setting.variable) or "").strip()
    if setting.kind == "switch":
        return env_flag(setting.env)
    if setting.kind == "list":
        return [part.strip() for part in text.split(",") if part.strip()]
    if text:
        return text
    if setting.name == "data_dir":
        return default_data_dir()
    return setting.default


def _flag_help(setting: Setting) -> str:
    bounds = setting.bounds_text() if setting.numeric else ""
    notes = [bounds or setting.unit, setting.variable]
    return f"{setting.help} ({'; '.join(n for n in notes if n)})".replace("%", "%%")


METAVARS = {"s": "SECONDS", "degrees": "DEGREES"}


def _serve_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="serve the watch page, the console and the rig")
    for setting in SETTINGS:
        if setting.flag is None:
            continue
        options: dict = {"default": _flag_default(setting), "help": _flag_help(setting),
                         "dest": setting.dest}
        if setting.unit in METAVARS:
            options["metavar"] = METAVARS[setting.unit]
        if setting.kind == "switch":
            options["action"] = "store_true"
        else:
            options["type"] = _flag_type(setting)
            if setting.kind == "list":
                options["action"] = _Repeated
            if setting.choices:
                options["choices"] = setting.choices
        p.add_argument(setting.flag, **options)


def _study_parser(sub: argparse._SubParsersAction) -> None:
    study = sub.add_parser("study", help="study data: import, export and report")
    study_sub = study.add_subparsers(dest="study_command", required=True)
    commands = {
        "import": "import trials from a long CSV into a study, all or nothing (a study "
                  "of that name is created if there is none)",
        "export": "write the study's trials as CSV (long: a row per trial; wide: the "
                  "paper's table per course)",
        "report": "print the study's results per course; --json writes them as JSON",
    }
    for name, help_text in commands.items():
        p = study_sub.add_parser(name, help=help_text, description=help_text)
        if name == "import":
            p.add_argument("file", type=Path, help="long CSV file")
        p.add_argument("--study", required=True, help="the study's name")
        p.add_argument("--data-dir", type=Path, default=default_data_dir())
        p.add_argument("--database-url", default=env("DATABASE_URL"))
        if name == "export":
            p.add_argument("--format", choices=EXPORT_FORMATS, default="long",
                           help="long: a row per trial; wide: the report's tables; items: "
                                "every questionnaire answer; audit: the audit trail; "
                                "codebook: what every exported column means")
            p.add_argument("--output", "-o", type=Path, help="file to write (default: stdout)")
            p.add_argument("--include-identities", action="store_true",
                           help="add participants' names and contacts (long format)")
        if name == "report":
            p.add_argument("--json", type=Path, help="also write the report as JSON here")


def _user_parser(sub: argparse._SubParsersAction) -> None:
    user = sub.add_parser("user", help="experimenter accounts for the console")
    user_sub = user.add_subparsers(dest="user_command", required=True)
    for name, help_text in (("add", "create an account (asks for the password)"),
                            ("password", "set a new password (signs the user out)"),
                            ("disable", "disable an account (signs the user out)"),
                            ("list", "list the accounts")):
        p = user_sub.add_parser(name, help=help_text, description=help_text)
        if name != "list":
            p.add_argument("username")
        if name in ("add", "password"):
            p.add_argument("--password-stdin", action="store_true",
                           help="read the password from standard input (for scripts)")
        p.add_argument("--data-dir", type=Path, default=default_data_dir())
        p.add_argument("--database-url", default=env("DATABASE_URL"))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="wristpilot",
                                     description="Drive a mobile robot with a smartwatch.")
    sub = parser.add_subparsers(dest="command", required=True)
    _serve_parser(sub)
    db = sub.add_parser("db", help="database maintenance")
    db_sub = db.add_subparsers(dest="db_command", required=True)
    up = db_sub.add_parser("upgrade", help="apply pending migrations")
    up.add_argument("--data-dir", type=Path, default=default_data_dir())
    up.add_argument("--database-url", default=env("DATABASE_URL"))
    gestures = sub.add_parser("gestures", help="gesture recognition tools")
    gestures_sub = gestures.add_subparsers(dest="gestures_command", required=True)
    ev = gestures_sub.add_parser(
        "eval", help="evaluate a recognition method on labelled examples",
        description="Inputs: UCR/UEA TSV axis files (comma-separated for a multi-axis "
                    "dataset, rows aligned), one UEA .ts file, one ARFF file (univariate, "
                    "or multivariate in the relational form), or one WristPilot "
                    "recordings CSV.")
    ev.add_argument("--train", required=True,
                    help="X.tsv[,Y.tsv,Z.tsv], data.ts, data.arff or recordings.csv")
    split = ev.add_mutually_exclusive_group(required=True)
    split.add_argument("--test", help="held-out examples, same format as --train")
    split.add_argument("--folds", type=int, help="stratified K-fold cross-validation")
    ev.add_argument("--seed", type=int, default=0, help="seed of the folds")
    ev.add_argument("--method", default="paper", help="paper (the original) or best")
    ev.add_argument("--json", type=Path, help="also write the results as JSON here")
    spot = gestures_sub.add_parser(
        "spot", help="evaluate streaming recognition on a labelled continuous recording")
    spot.add_argument("--train", required=True, help="labelled examples, as eval's --train")
    spot.add_argument("--stream", required=True, type=Path,
                      help="CSV: t (s), one column per channel, label (empty: no gesture)")
    spot.add_argument("--rate", type=float, help="Hz (default: the stream's median rate)")
    spot.add_argument("--method", default="segmented", help="paper, verified or segmented")
    spot.add_argument("--json", type=Path, required=True, help="write the figures here")
    _study_parser(sub)
    _user_parser(sub)
    pkg = sub.add_parser("watch-package", help="write an unsigned Tizen .wgt of the watch app")
    pkg.add_argument("--server-url", required=True,
                     help="the server the watch app connects to, e.g. https://192.168.1.20:8443")
    pkg.add_argument("--out", type=Path, default=Path("wristpilot.wgt"))
    return parser


def _database_url(args: argparse.Namespace) -> str:
    from server.db.engine import default_url

    return args.database_url or default_url(args.data_dir)


def db_upgrade(args: argparse.Namespace) -> int:
    from server.db.engine import ensure_data_dir, upgrade

    ensure_data_dir(args.data_dir)
    upgrade(_database_url(args))
    print("database is up to date")
    return 0


def serve(args: argparse.Namespace) -> int:
    from server.api.app import RobotFirstServer, create_app
    from server.api.tls import ensure_self_signed, lan_address
    from server.db.engine import ensure_data_dir, upgrade
    from server.db.pairing import new_code
    from server.logs import configure
    from server.robots.factory import make_driver
    from server.serving import uvicorn_config
    from server.sim.course import CourseError, load_courses

    try:
        robots = rig_specs(args.robot)
        for _, spec in robots:
            make_driver(spec)
    except ValueError as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2
    try:
        # Every course file is checked, so a broken one is found now, not mid-study.
        catalogue = load_courses(args.data_dir)
    except CourseError as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2
    if args.course and args.course not in catalogue:
        print(f"wristpilot: --course {args.course!r}: no such course; available: "
              f"{', '.join(catalogue)}", file=sys.stderr)
        return 2
    if bool(args.cert) != bool(args.key):
        print("wristpilot: --cert and --key go together", file=sys.stderr)
        return 2
    try:
        database_url = _database_url(args)
        config = ServerConfig(
            host=args.host, port=args.port, http=args.http, cert=args.cert, key=args.key,
            robots=robots, course=args.course, data_dir=args.data_dir,
            database_url=database_url, max_roll_deg=args.max_roll,
            max_pitch_deg=args.max_pitch, dead_band_deg=args.dead_band,
            max_linear=args.max_linear, max_angular=args.max_angular,
            max_linear_accel=args.max_linear_accel, max_angular_accel=args.max_angular_accel,
            dead_man_timeout=args.dead_man, header_timeout=args.header_timeout,
            trusted_proxies=tuple(args.trusted_proxy), cors_origins=tuple(args.cors_origin),
            admin_token=env("ADMIN_TOKEN") or secrets.token_urlsafe(24),
            pairing_code=env("PAIRING_CODE") or new_code())
    except ValueError as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2
    ensure_data_dir(args.data_dir)
    # Logging is set up once the arguments are known to be good (a refusal above is a
    # plain message, and leaves the caller's logging alone).
    configure(args.log_format)
    upgrade(database_url)

    loopback = args.host in ("127.0.0.1", "localhost", "::1")
    address = "127.0.0.1" if loopback else lan_address()
    ssl: dict = {}
    if not args.http:
        if args.cert:
            cert, key = args.cert, args.key
        else:
            cert, key = ensure_self_signed(args.data_dir, address)
        ssl = {"ssl_certfile": str(cert), "ssl_keyfile": str(key)}
    scheme = "http" if args.http else "https"
    base = f"{scheme}://{address}:{args.port}"
    watch_url = f"{base}/watch/"
    print("\nWristPilot is starting", flush=True)
    print(f"  watch page:   {watch_url}")
    print(f"  console:      {base}/console/")
    print(f"  admin token:  {config.admin_token}")
    if len(robots) == 1:
        print(f"  pairing code: {config.pairing_code}")
        print(f"  robot:        {robots[0][1]}")
    else:
        print(f"  pairing code: {config.pairing_code} (rig {robots[0][0]}; each rig has its "
              "own, on the console)")
        for name, spec in robots:
            print(f"  rig {name}: {spec}")
    if args.course:
        simulated = all(spec == "sim" for _, spec in robots)
        scoring = ("walls, pins and automatic scoring" if simulated
                   else "automatic on simulated rigs; drawn only on real robots, score "
                        "their trials by hand")
        print(f"  course:       {args.course} ({scoring})")
    if args.http and not loopback:
        print("  note: over plain HTTP a phone or watch gets no motion sensors; "
              "drop --http for HTTPS")
    elif not args.http and not args.cert:
        print("  note: the certificate is self-signed: accept it once in the watch's browser")
    if not args.no_qr:
        import segno

        print("\nScan to open the watch page:")
        segno.make(watch_url, error="m").terminal(compact=True)
    print(flush=True)
    app = create_app(config)
    # A connection that will not close must not hold shut-down: the robots are already
    # stopped by then (RobotFirstServer), and the rest is cleanup.
    server = RobotFirstServer(uvicorn_config(app, config, log_level="info",
                                             log_config=None,
                                             timeout_graceful_shutdown=3, **ssl), app)
    # The modules and the app are loaded for good: the garbage collector leaves them out
    # of its full collections from now on. Each full pass would otherwise walk them all
    # (about 90 ms, interpreter lock held) whenever a request creates many objects, as a
    # large import does: a pause for the web loop that takes the watch's samples.
    gc.collect()
    gc.freeze()
    # uvicorn re-raises the captured Ctrl-C once it has shut down cleanly.
    with contextlib.suppress(KeyboardInterrupt):
        server.run()
    return 0


def watch_package(args: argparse.Namespace) -> int:
    from server.api.app import WATCH_APP

    url = urlparse(args.server_url)
    if url.scheme not in ("https", "http") or not url.netloc:
        print("wristpilot: --server-url must look like https://192.168.1.20:8443",
              file=sys.stderr)
        return 2
    server_url = f"{url.scheme}://{url.netloc}"
    with zipfile.ZipFile(args.out, "w", zipfile.ZIP_DEFLATED) as wgt:
        for path in sorted(WATCH_APP.rglob("*")):
            if path.is_dir():
                continue
            name = path.relative_to(WATCH_APP).as_posix()
            if name == "config.js":
                wgt.writestr(name, f"window.WRISTPILOT_SERVER = {server_url!r};\n")
            else:
                wgt.write(path, name)
    print(f"wrote {args.out} (unsigned; sign it with Tizen Studio: "
          f"tizen package -t wgt -s <profile> -- <dir>)")
    return 0


def gestures_eval(args: argparse.Namespace) -> int:

    from server.recognition.datasets import DatasetError, read_examples
    from server.recognition.evaluation import cross_validate, evaluate

    try:
        train = read_examples(args.train)
        test = read_examples(args.test) if args.test else None
        if test is not None and test.channels != train.channels:
            raise DatasetError(f"--test has {test.channels} channels, --train "
                               f"{train.channels}")
        if test is not None:
            result = evaluate(args.method, train.examples, train.labels, test.examples,
                              test.labels)
        else:
            result = cross_validate(args.method, train.examples, train.labels, args.folds,
                                    args.seed)
    except (DatasetError, ValueError) as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2
    split = f"test {result['n_test']} examples" if test else \
        f"{result['folds']}-fold cross-validation (seed {result['seed']})"
    print(f"method {result['method']}: train {len(train)} examples, {split}, "
          f"{train.channels} channel(s)")
    for warning in result["warnings"]:
        print(f"wristpilot: warning: {warning}", file=sys.stderr)
    print(f"accuracy {result['accuracy'] * 100:.1f} %   decision "
          f"{result['decision_us']:.0f} us per example")
    longest = max(len("class"), *(len(label) for label in result["labels"]))
    print(f"\n{'class':>{longest}} {'precision':>10} {'recall':>8} {'support':>8}")
    for label in result["labels"]:
        c = result["per_class"][label]
        print(f"{label:>{longest}} {c['precision']:>10.3f} {c['recall']:>8.3f} "
              f"{c['support']:>8d}")
    width = longest + 1
    print("\nconfusion (rows: true, columns: predicted)")
    print(" " * width + "".join(f"{label:>{width}}" for label in result["labels"]))
    for label, row in zip(result["labels"], result["confusion"], strict=True):
        print(f"{label:>{width}}" + "".join(f"{v:>{width}d}" for v in row))
    if args.json:
        return _write_json(args.json, result)
    return 0


def _write_json(path: Path, result: dict) -> int:
    """A command's --json file: 0, or 2 with the reason when it cannot be written."""
    import json

    try:
        path.write_text(json.dumps(result, indent=1) + "\n")
    except OSError as exc:
        print(f"wristpilot: --json {path}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0


def gestures_spot(args: argparse.Namespace) -> int:
    """`wristpilot gestures spot`: prints the main figures, writes them all as JSON."""
    from server.recognition.datasets import DatasetError, read_examples
    from server.recognition.methods import check_method
    from server.recognition.stream_eval import evaluate_stream

    try:
        check_method(args.method)
        train = read_examples(args.train)
        result = evaluate_stream(train, args.stream, args.rate, args.method)
    except (DatasetError, ValueError) as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2
    print(f"method {result['method']}: {result['gestures']} gestures performed, "
          f"{result['detections']} declared at {result['rate_hz']:.1f} Hz")
    for key in ("detection_precision", "detection_recall", "named_precision",
                "named_recall", "false_per_10_min", "latency_p90_s"):
        print(f"{key:<22}{result[key]}")
    return _write_json(args.json, result)


def _fmt(value: float | None, spec: str = ".3f", scale: float = 1.0) -> str:
    return "n/a" if value is None else format(value * scale, spec)


def _print_report(report: dict) -> None:
    """The paper's table per course, then the paired comparison under it."""
    interfaces = report["interfaces"]
    comparison = report.get("comparison") or {}
    if comparison:
        print(f"study {report['study']}: {comparison['a']} (A) against {comparison['b']} (B)")
    columns = ("travel_time_s", "pins", "total_time_s")
    for course in report["course_names"]:
        result = report["courses"][course]
        print(f"\n{course}: {result['n_pairs']} paired participants")
        print(f"{'participant':>12}" + "".join(
            f"{iface[:10] + ' ' + col:>20}" for iface in interfaces
            for col in ("travel s", "pins", "total s")))
        rows = [(row["participant"], row["interfaces"]) for row in result["table"]["rows"]]
        rows.append(("Mean", result["table"]["mean"]))
        for name, cells in rows:
            line = f"{name:>12}"
            for iface in interfaces:
                cell = cells.get(iface) or {}
                line += "".join(f"{_fmt(cell.get(key), '.2f'):>20}" for key in columns)
            print(line)
        ci = result.get("ci95") or [None, None]
        t, w = result.get("paired_t") or {}, result.get("wilcoxon") or {}
        print(f"  mean difference A-B {_fmt(result.get('mean_difference_s'), '.2f')} s "
              f"(95 % CI {_fmt(ci[0], '.2f')} to {_fmt(ci[1], '.2f')}); paired t "
              f"{_fmt(t.get('t'))}, p {_fmt(t.get('p'), '.4f')}; Wilcoxon p "
              f"{_fmt(w.get('p'), '.4f')}")
        print(f"  Cohen's d_z {_fmt(result.get('cohen_dz'))}, rank-biserial r "
              f"{_fmt(result.get('rank_biserial'))}, reduction "
              f"{_fmt(result.get('reduction'), '.1f', 100)} %; faster: " + ", ".join(
                  f"{iface} {_fmt(share, '.0f', 100)} %"
                  for iface, share in (result.get("share_faster") or {}).items()))
        if result.get("note"):
            print(f"  note: {result['note']}")
    overall = report["overall"].get("share_faster") or {}
    print("\noverall share of faster trials: " + ", ".join(
        f"{iface} {_fmt(share, '.0f', 100)} %" for iface, share in overall.items()))


@contextlib.contextmanager
def _migrated_sessions(args: argparse.Namespace):  # noqa: ANN202
    """Sessions of the --data-dir / --database-url database, migrated first."""
    from server.db.engine import ensure_data_dir, make_engine, session_factory, upgrade

    ensure_data_dir(args.data_dir)
    url = _database_url(args)
    upgrade(url)
    engine = make_engine(url)
    try:
        yield session_factory(engine)
    finally:
        engine.dispose()


def study_command(args: argparse.Namespace) -> int:
    with _migrated_sessions(args) as sessions:
        return _study_command(args, sessions)


def _study_command(args: argparse.Namespace, sessions) -> int:  # noqa: ANN001
    import json

    from server.study.csv_format import CsvImportError
    from server.study.study_store import StudyError, StudyStore

    store = StudyStore(sessions)
    try:
        if args.study_command == "import":
            try:
                # bytes, not read_text: its newline translation would rewrite the line
                # ends inside quoted notes (an import must keep them as they were)
                text = args.file.read_bytes().decode("utf-8-sig")
            except (OSError, UnicodeDecodeError) as exc:
                raise StudyError(f"{args.file}: {exc}") from None
            result = store.import_long(text, args.study)
            print(f"{args.file}: {result['added']} trials added, {result['skipped']} already "
                  f"there, {result['participants_created']} participants created, into study "
                  f"{result['study']['name']}")
            return 0
        found = store.find_study(args.study)
        if found is None:
            raise StudyError(f"--study: no study called {args.study!r}")
        if args.study_command == "export":
            if args.include_identities and args.format != "long":
                raise StudyError("--include-identities: only the long format has names and "
                                 "contacts")
            text = store.export(found["id"], args.format, args.include_identities)
            if args.output:
                args.output.write_text(text, encoding="utf-8")
            else:
                sys.stdout.write(text)
            return 0
        report = store.report(found["id"])
        _print_report(report)
        if args.json:
            try:
                args.json.write_text(json.dumps(report, indent=1, allow_nan=False) + "\n")
            except OSError as exc:
                raise StudyError(f"--json {args.json}: {exc.strerror or exc}") from None
        return 0
    except (StudyError, CsvImportError, ValueError) as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2


def _read_password(from_stdin: bool) -> str:
    import getpass

    if from_stdin:
        return sys.stdin.readline().rstrip("\r\n")
    first = getpass.getpass("password: ")
    if getpass.getpass("again: ") != first:
        raise ValueError("password: the two entries differ")
    return first


def user_command(args: argparse.Namespace) -> int:
    with _migrated_sessions(args) as sessions:
        return _user_command(args, sessions)


def _user_command(args: argparse.Namespace, sessions) -> int:  # noqa: ANN001
    from server.db.accounts import AccountError, AccountStore

    store = AccountStore(sessions)
    try:
        if args.user_command == "list":
            for user in store.list_users():
                flag = " (disabled)" if user["disabled"] else ""
                print(f"{user['username']}{flag}  created {user['created_at']}")
        elif args.user_command == "add":
            store.add_user(args.username, _read_password(args.password_stdin))
            print(f"user {args.username} created: sign in on the console with it")
        elif args.user_command == "password":
            store.set_password(args.username, _read_password(args.password_stdin))
            print(f"password of {args.username} changed")
        else:
            store.disable(args.username)
            print(f"user {args.username} disabled")
        return 0
    except (AccountError, ValueError) as exc:
        print(f"wristpilot: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    try:
        return _run(build_parser().parse_args(argv))
    except BrokenPipeError:
        # The reader went away (`wristpilot gestures eval ... | head`): nothing is wrong
        # but the rest of the output is unwanted; Python's docs' recipe, so that the
        # interpreter's own flush at exit does not fail with a traceback either.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def _run(args: argparse.Namespace) -> int:
    if args.command == "serve":
        return serve(args)
    if args.command == "db":
        return db_upgrade(args)
    if args.command == "gestures" and args.gestures_command == "spot":
        return gestures_spot(args)
    if args.command == "gestures":
        return gestures_eval(args)
    if args.command == "study":
        return study_command(args)
    if args.command == "user":
        return user_command(args)
    if args.command == "watch-package":
        return watch_package(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
