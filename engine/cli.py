"""`fleetins` command line: run, check, export-imu, report, covariance, bench.

Every user error ends in one line `error: ...` naming the file, key or path, and exit status 2; no
tracebacks. Operating-system errors (a full disk, a read-only or unwritable location, a path that is
a file) are caught here with their path; a run they stop keeps its complete shards and says how to
finish it."""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import signal
import sys
import threading
from pathlib import Path

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class CliError(Exception):
    pass


class _Exit(Exception):
    def __init__(self, code: int):
        super().__init__(code)
        self.code = code


class _Parser(argparse.ArgumentParser):
    """argparse with one `error:` line instead of the usage block (`--help` still shows it)."""

    def error(self, message):
        print(f"error: {self.prog}: {message}", file=sys.stderr)
        raise _Exit(EXIT_USAGE)


def _ship_list(text: str) -> tuple[int, ...]:
    try:
        ships = tuple(sorted({int(s) for s in text.split(",") if s.strip() != ""}))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ship ids like 0,3, got {text!r}") from None
    if any(s < 0 for s in ships):
        raise argparse.ArgumentTypeError("ship ids must be >= 0")
    return ships


def _sizes(text: str) -> tuple[int, ...]:
    try:
        sizes = tuple(int(s) for s in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated fleet sizes like 2,16,128, got {text!r}"
        ) from None
    if not sizes or any(s < 1 for s in sizes):
        raise argparse.ArgumentTypeError(f"fleet sizes must be >= 1, got {text!r}")
    return sizes


def _duration(text: str):
    """`run --duration`: a plain number is seconds; anything else is kept as written and read as a
    time quantity ("10 min") where the scenario's other overrides are validated."""
    try:
        return float(text)
    except ValueError:
        return text.strip()


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fleetins", description="Fleet-scale marine SINS simulator")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="simulate a fleet into a run directory")
    r.add_argument("scenario", nargs="?", help="scenario TOML file")
    r.add_argument("--ships", type=int)
    r.add_argument("--seed", type=int)
    r.add_argument(
        "--duration",
        type=_duration,
        help='seconds, or a time with its unit as in the scenario files ("10 min"); a multiple of '
        "the scenario's output interval",
    )
    r.add_argument("--device", default="auto", help="auto | cpu | cuda | cuda:K (default auto)")
    r.add_argument("--out", help="run directory, new or empty (default runs/<scenario name>)")
    r.add_argument("--perfect-imu", action="store_true", help="zero every sensor error")
    r.add_argument(
        "--record-imu",
        type=_ship_list,
        default=(),
        metavar="SHIPS",
        help="store these ships' full-rate increments, e.g. 0,3",
    )
    r.add_argument(
        "--shard-ships", type=int, help="ships per shard (one task and store region each)"
    )
    r.add_argument(
        "--truth",
        default="auto",
        choices=("auto", "shared", "per-ship"),
        help="shared: one truth per trajectory read by every ship (auto when all ships share it); "
        "per-ship: every ship thread integrates its own truth",
    )
    r.add_argument(
        "--workers",
        type=int,
        help="run shards on a local Dask cluster of N worker processes "
        "(listening on 127.0.0.1 only)",
    )
    r.add_argument(
        "--scheduler", help="submit shards to an existing (trusted) Dask scheduler at ADDRESS"
    )
    r.add_argument("--tls-ca-file", help="CA certificate of a tls:// scheduler")
    r.add_argument("--tls-cert", help="client certificate for a tls:// scheduler")
    r.add_argument("--tls-key", help="client key for a tls:// scheduler (if not in --tls-cert)")
    r.add_argument(
        "--resume", metavar="DIR", help="complete an interrupted run directory (verifies its store)"
    )
    r.add_argument(
        "--repair",
        action="store_true",
        help="with --resume: recompute the shards whose stored chunks are missing or damaged",
    )
    r.add_argument(
        "--report", action="store_true", help="write the accuracy report when the run completes"
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    c = sub.add_parser(
        "check", help="validate a scenario file; print the run's size and estimated run time"
    )
    c.add_argument("scenario")
    c.add_argument(
        "--no-estimate", action="store_true", help="validate only (no calibration launch)"
    )

    x = sub.add_parser(
        "export-transfer",
        help="export a recorded ship's transfer-alignment data (slave increments, the master's "
        "link messages, the true flexure) to CSV or NPZ",
    )
    x.add_argument("run_dir")
    x.add_argument("--ship", type=int, required=True)
    x.add_argument("--slave", required=True, help="the slave's name ([[transfer.slave]] name)")
    x.add_argument("--out", required=True, help="FILE.csv or FILE.npz")

    e = sub.add_parser("export-imu", help="export a recorded ship's increments to CSV or NPZ")
    e.add_argument("run_dir")
    e.add_argument("--ship", type=int, required=True)
    e.add_argument("--out", required=True, help="FILE.csv or FILE.npz")
    e.add_argument(
        "--truth-every",
        type=int,
        default=1,
        metavar="N",
        help="truth rows at every N-th sub-sample (default 1: the full IMU rate)",
    )
    e.add_argument(
        "--layout",
        default="fleetins",
        choices=("fleetins", "pyins"),
        help="fleetins: increments + truth CSVs with units in the column names; pyins: its IMU "
        "increment and Trajectory column names and units",
    )

    rep = sub.add_parser("report", help="accuracy report of a stored run")
    rep.add_argument("run_dir")
    rep.add_argument("--out")
    rep.add_argument(
        "--memory",
        type=int,
        metavar="MIB",
        help="memory budget of the statistics (default 512 MiB)",
    )
    rep.add_argument("--quiet", action="store_true", help="no progress lines on stderr")

    cov = sub.add_parser(
        "covariance", help="linear covariance prediction of a scenario's error sigmas"
    )
    cov.add_argument("scenario")
    cov.add_argument("--out", help="CSV of predicted sigma per channel and epoch")

    b = sub.add_parser(
        "bench", help="ship-steps per second of the full pipeline for several fleet sizes"
    )
    b.add_argument("--device", default="auto")
    b.add_argument("--json", action="store_true", help="one JSON object per line and size")
    b.add_argument("--sizes", type=_sizes, help="comma-separated fleet sizes (default per device)")
    b.add_argument(
        "--duration", type=_positive_seconds, help="simulated seconds per size (default per device)"
    )
    b.add_argument("--scenario", help="scenario file (default the seed scenario)")
    b.add_argument("--truth", default="auto", choices=("auto", "shared", "per-ship"))
    return p


def describe_os_error(exc: OSError) -> str:
    """`PATH: reason` of an operating-system error (the path it concerns, when it has one)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    if exc.filename is not None and exc.filename2 is not None:
        return f"{exc.filename} -> {exc.filename2}: {reason}"
    if exc.filename is not None:
        return f"{exc.filename}: {reason}"
    return reason


def main(argv=None) -> int:
    """The command line. Ctrl-C: the first one stops the command (exit 130, its files whole and a
    stopped run resumable); later ones are taken as the same request, never as a kill by the
    signal, so a second Ctrl-C during the stop also ends in exit 130. Called as the program
    (`argv` None) the handler stays for the interpreter's own shutdown; called with `argv` (tests,
    scripts) the caller's handler is restored."""
    previous = _install_interrupt_handler()
    try:
        return _main(argv)
    finally:
        if argv is not None and previous is not None:
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(signal.SIGINT, previous)


def _main(argv) -> int:
    from .errors import RunError
    from .scenario import ScenarioError
    from .store import StoreError

    try:
        args = _parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except _Exit as exc:
        return exc.code
    except (CliError, RunError, ScenarioError, StoreError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"error: {describe_os_error(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except MemoryError:
        print("error: out of memory", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


_interrupts = []


def _on_interrupt(signum, frame):
    """SIGINT: KeyboardInterrupt the first time; afterwards only counted (the stop the first one
    asked for is under way: raising again would tear it, or kill the process by the signal)."""
    _interrupts.append(signum)
    if len(_interrupts) == 1:
        raise KeyboardInterrupt


def _install_interrupt_handler():
    """Our SIGINT handler in the main thread (None where signals cannot be handled here)."""
    if threading.current_thread() is not threading.main_thread():
        return None
    _interrupts.clear()
    try:
        return signal.signal(signal.SIGINT, _on_interrupt)
    except (ValueError, TypeError):
        return None


def scenario_path(name: str) -> Path:
    """A path as given, or the name of a shipped scenario (`seed-paper`)."""
    p = Path(name)
    if p.exists() or p.suffix == ".toml" and p.parent != Path("."):
        return p
    shipped = Path(__file__).resolve().parent.parent / "scenarios" / (p.stem + ".toml")
    return shipped if shipped.exists() else p


def scenario_warnings(sc) -> None:
    """One stderr line per questionable but legal setting (e.g. filter states the aiding cannot
    observe)."""
    for key, message in sc.warnings:
        print(f"warning: {sc.path}: {key}: {message}", file=sys.stderr)


def cmd_check(args) -> int:
    from .scenario import load_scenario

    sc = load_scenario(scenario_path(args.scenario))
    scenario_warnings(sc)
    ships = f"{sc.ships} ship{'s' if sc.ships != 1 else ''}"
    print(
        f"{sc.path}: ok: {sc.name}, {ships}, {sc.duration:g} s at {sc.dt * 1e3:g} ms "
        f"({sc.steps} updates, {sc.epochs} epochs), {sc.algorithm}, vertical {sc.vertical_channel}"
    )
    if sc.sweep is not None:
        print(
            f"  sweep of {' + '.join(sc.sweep.keys)}: {len(sc.sweep.labels)} values x "
            f"{sc.sweep.ships_per_value} "
            f"ships ({'; '.join(sc.sweep.labels)}); the estimate below runs the first value"
        )
    if not args.no_estimate:
        from .sizing import estimate_seconds, human_bytes, human_seconds, store_estimate

        est = estimate_seconds(sc)
        print(
            f"  {float(sc.ships) * sc.steps:.3g} ship-updates; store about "
            f"{human_bytes(store_estimate(sc))} "
            f"before compression ({ships} x {sc.epochs} epochs)"
        )
        print(
            f"  run time on this machine (CPU, {est['threads']} "
            f"thread{'s' if est['threads'] != 1 else ''}, truth {est['truth']}): about "
            f"{human_seconds(est['seconds'])} of compute at {est['rate_per_thread']:.3g} "
            "ship-steps/s per "
            f"thread (measured now on this scenario; store writes not included)"
        )
    return 0


# ----------------------------------------------------------------------------------------------
# run
_RESUME_FIXED = (
    ("ships", "--ships"),
    ("seed", "--seed"),
    ("duration", "--duration"),
    ("out", "--out"),
    ("shard_ships", "--shard-ships"),
    ("record_imu", "--record-imu"),
    ("perfect_imu", "--perfect-imu"),
)


def _dask_wanted(args) -> bool:
    return args.workers is not None or args.scheduler is not None


def _check_run_options(args) -> None:
    """Options refused before anything is read, started or written."""
    from .distributed import check_options, security

    if args.repair and args.resume is None:
        raise CliError(
            "--repair goes with --resume DIR (it recomputes the damaged shards of a stored run)"
        )
    if args.resume is not None:
        if args.scenario:
            raise CliError("--resume DIR takes no scenario (it is read back from the run)")
        if not args.resume.strip():
            raise CliError("--resume: empty path")
        given = [
            flag for name, flag in _RESUME_FIXED if getattr(args, name) not in (None, False, ())
        ]
        if args.truth != "auto":
            given.append("--truth")
        if given:
            raise CliError(
                f"--resume {args.resume}: {', '.join(given)} cannot change a stored run (its "
                "settings "
                "are read back from run.json); start a new run with another --out instead"
            )
    elif not args.scenario:
        raise CliError("run: give a scenario file (or --resume DIR)")
    if args.out is not None and not args.out.strip():
        raise CliError("--out: empty path (leave --out out for runs/<scenario name>)")
    if not args.device.strip():
        raise CliError(f"--device {args.device!r}: empty (give auto, cpu, cuda or cuda:K)")
    check_options(args.workers, args.scheduler)
    tls = (args.tls_ca_file, args.tls_cert, args.tls_key)
    if any(tls) and not args.scheduler:
        raise CliError("--tls-ca-file/--tls-cert/--tls-key go with --scheduler tls://ADDRESS")
    args.security = security(*tls)


def _check_out(run_dir: Path):
    """Refuse an --out that cannot hold a new run before any work: a file, a run, a place inside
    a run's directory, a foreign directory, a place that cannot be written. Returns where the run
    will be made, resolved now (`store.creation_base`: a symlink re-pointed or a directory renamed
    later changes nothing of it)."""
    from .store import _creation_target, creation_base, run_tree_part

    inside = run_tree_part(run_dir)
    if inside is not None:
        raise CliError(
            f"--out {run_dir}: inside the run {inside[0]} (a run's directory is its own); give "
            "another --out"
        )
    if run_dir.exists() and not run_dir.is_dir():
        raise CliError(f"--out {run_dir}: exists and is not a directory")
    if run_dir.is_dir():
        _creation_target(run_dir)
    ancestor = run_dir.absolute()
    while not ancestor.exists() and ancestor.parent != ancestor:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise CliError(f"--out {run_dir}: {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise CliError(f"--out {run_dir}: {ancestor} is not writable")
    return creation_base(run_dir)


def cmd_run(args) -> int:
    _check_run_options(args)
    if args.resume is not None:
        run_dir = _resume(args)
    else:
        run_dir = _new_run(args)
    _print_summary(run_dir)
    if args.report:
        _report(run_dir, None, None, progress=not args.quiet)
    return 0


def _connect(args):
    if not _dask_wanted(args):
        return None, None
    from .distributed import connect

    return connect(workers=args.workers, scheduler=args.scheduler, security_=args.security)


def _new_run(args) -> Path:
    from . import runner
    from .scenario import load_scenario

    overrides = {
        k: v
        for k, v in (("ships", args.ships), ("seed", args.seed), ("duration", args.duration))
        if v is not None
    }
    sc = load_scenario(scenario_path(args.scenario), **overrides)
    scenario_warnings(sc)
    run_dir = Path(args.out) if args.out is not None else Path("runs") / sc.name
    base = _check_out(run_dir)
    request = runner.RunRequest(
        perfect_imu=args.perfect_imu,
        record_imu=args.record_imu,
        truth=args.truth,
        overrides={"ships": sc.ships, "seed": sc.seed, "duration": sc.duration},
    )
    runner.plan_run(
        sc, run_dir, request, device=args.device, shard_ships=args.shard_ships
    )  # refuse before Dask
    client, cluster = _connect(args)
    try:
        try:
            writer = runner.create_run(
                sc,
                run_dir,
                request,
                device=args.device,
                shard_ships=args.shard_ships,
                hold_lock=True,
                base=base,
            )
        except OSError as exc:
            raise CliError(
                f"{describe_os_error(exc)} (creating the run in {run_dir}; nothing was kept)"
            ) from None
        except KeyboardInterrupt:
            print(
                f"\ninterrupted while creating the run in {run_dir}: nothing was kept",
                file=sys.stderr,
            )
            raise _Exit(EXIT_INTERRUPTED) from None
        with writer:
            ships = f"{sc.ships} ship{'s' if sc.ships != 1 else ''}"
            print(
                f"{run_dir}: {sc.name}, {ships} x {sc.steps} updates of {sc.dt * 1e3:g} ms, seed "
                f"{sc.seed}, {len(writer.shards)} shard{'s' if len(writer.shards) != 1 else ''} on "
                f"{writer.meta['device']}, truth "
                f"{writer.meta['truth_mode']}",
                flush=True,
            )
            if sc.sweep is not None:
                print(
                    f"  sweep of {' + '.join(sc.sweep.keys)}: {len(sc.sweep.labels)} values x "
                    f"{sc.sweep.ships_per_value} ships",
                    flush=True,
                )
            _complete(writer, args, client, device=args.device)
            return _moved(run_dir, writer)
    finally:
        _disconnect(client, cluster)


def _resume(args) -> Path:
    from . import runner
    from .store import RunWriter, StoreDamage, check_store

    run_dir = Path(args.resume)
    client = cluster = None
    try:
        with RunWriter(run_dir, lock=True, check=not args.repair) as writer:
            if args.repair:
                result = runner.repair_run(writer)
                if result["shards"] or result["created"] or result["restored"]:
                    parts = []
                    if result["restored"]:
                        parts.append(
                            f"array metadata restored ({', '.join(result['restored'][:4])})"
                        )
                    if result["created"]:
                        parts.append("t and the truth profile rewritten")
                    if result["cleared"]:
                        parts.append(
                            f"{len(result['cleared'])} chunk path(s) that were not files "
                            f"removed ({result['cleared'][0]})"
                        )
                    if result["shards"]:
                        parts.append(
                            f"shard{'s' if len(result['shards']) > 1 else ''} "
                            f"{', '.join(map(str, result['shards']))} to recompute"
                        )
                    print(f"{run_dir}: repairing: {'; '.join(parts)}", flush=True)
                else:
                    print(f"{run_dir}: no storage damage found", flush=True)
            else:
                damage = check_store(run_dir, writer.meta, full=True)
                if damage:
                    raise StoreDamage(run_dir, damage)
                writer.sign_legacy()  # verified in full: checked like a new run from now on
            writer.meta = writer._read_meta()  # a repair marks the run incomplete
            done = len(writer.done_shards())
            if writer.meta.get("complete"):
                if not args.repair:
                    print(f"{run_dir}: already complete ({done} shards, every chunk verified)")
                return run_dir
            print(
                f"{run_dir}: resuming, {done} of {len(writer.shards)} shards already done",
                flush=True,
            )
            client, cluster = _connect(args)
            _complete(writer, args, client, device=None if args.device == "auto" else args.device)
            return _moved(run_dir, writer)
    finally:
        _disconnect(client, cluster)


def _moved(run_dir: Path, writer) -> Path:
    """The run directory as the command ends: the path given, or where the directory it held was
    moved to meanwhile (said on stderr)."""
    where = writer.where
    if os.path.realpath(run_dir) != os.path.realpath(where):
        print(
            f"note: {run_dir} no longer names the run directory this command held (moved or "
            f"re-pointed while it ran); the run is in {where}",
            file=sys.stderr,
        )
        return where
    return run_dir


def _disconnect(client, cluster) -> None:
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()


def _complete(writer, args, client, *, device) -> None:
    from . import runner
    from .runner import DomainError, RunInterrupted

    try:
        if client is not None:
            from .distributed import complete_run_dask

            complete_run_dask(
                writer,
                workers=args.workers,
                scheduler=args.scheduler,
                client=client,
                device=None if device in (None, "auto") else device,
                progress=not args.quiet,
            )
        else:
            runner.complete_run(writer, device=device, progress=not args.quiet)
    except RunInterrupted as exc:
        run_dir = writer.where
        if exc.complete:
            print(
                f"\ninterrupted after the last shard completed: {run_dir} is complete",
                file=sys.stderr,
            )
        else:
            print(
                f"\ninterrupted: {exc.done} of {exc.total} shards are complete and kept (the "
                "shards in flight "
                f"{exc.how}); finish with `fleetins run --resume {run_dir}`",
                file=sys.stderr,
            )
        raise _Exit(EXIT_INTERRUPTED) from None
    except DomainError as exc:
        raise CliError(f"{exc} (the run stops: {_kept(writer)})") from None
    except OSError as exc:
        run_dir = writer.where
        for attr in ("filename", "filename2"):  # name the run's path, not the held descriptor
            name = getattr(exc, attr)
            if isinstance(name, str):
                setattr(exc, attr, name.replace(str(writer.io_dir), str(run_dir)))
        if exc.errno == errno.ENOSPC:
            raise CliError(
                f"{describe_os_error(exc)}: the run stops and {_kept(writer)}; free some space, "
                "then "
                f"`fleetins run --resume {run_dir}` finishes it"
            ) from None
        raise CliError(
            f"{describe_os_error(exc)}: the run stops and {_kept(writer)}; `fleetins run --resume "
            f"{run_dir}` finishes it"
        ) from None


def _kept(writer) -> str:
    done = len(writer.done_shards())
    return f"{writer.where} keeps its {done} of {len(writer.shards)} complete shards"


def _print_summary(run_dir: Path) -> None:
    from .physics.channels import DIVERGED_ATTITUDE_RAD, DIVERGED_HORIZ_M, DIVERGED_VERTICAL_M
    from .runner import final_error_summary

    summary = final_error_summary(run_dir)
    criteria = (
        f"horizontal > {DIVERGED_HORIZ_M / 1e3:g} km, vertical > {DIVERGED_VERTICAL_M / 1e3:g} "
        "km or "
        f"attitude > {DIVERGED_ATTITUDE_RAD:g} rad at the end"
    )
    print(f"\nfinal errors ({run_dir})")
    print(f"  {'channel':<9}{'unit':>8}{'median':>14}{'p95':>14}")
    for ch, unit, med, p95 in summary["rows"]:
        print(f"  {ch:<9}{unit:>8}{med:>14.5g}{p95:>14.5g}")
    if summary["sweep"]:
        print("  horiz by sweep value (m; the rows above pool every value):")
        for label, a, b, med, p95 in summary["sweep"]:
            print(f"    {label:<24} ships {a}-{b - 1}: median {med:.5g}, p95 {p95:.5g}")
    for key, what in (
        ("nonfinite", "with a non-finite error, left out of the median and p95"),
        ("diverged", f"diverged ({criteria})"),
    ):
        ships = summary[key]
        if ships:
            shown = ", ".join(map(str, ships[:10])) + (", ..." if len(ships) > 10 else "")
            print(f"  {len(ships)} of {summary['ships']} ships {what}: {shown}")


def _report(run_dir, out, memory, progress: bool = True) -> dict:
    from fleetins.reports.generate import full_report

    from .store import StoreDamage, check_outside_run_tree, check_store, read_meta

    if out is not None:
        check_outside_run_tree(out)
    meta = read_meta(run_dir)
    if meta.get("complete"):
        damage = check_store(run_dir, meta, full=True)
        if damage:
            raise StoreDamage(run_dir, damage)
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise CliError(f"--out {out}: exists and is not a directory")
    result = full_report(run_dir, out, memory_budget=memory, progress=progress)
    for key in ("epochs_csv", "ships_csv", "bounds_csv", "sweep_csv", "pdf"):
        if key in result:
            print(result[key])
    return result


def cmd_export_imu(args) -> int:
    from .export import export_imu

    for path in export_imu(
        args.run_dir, args.ship, args.out, truth_every=args.truth_every, layout=args.layout
    ):
        print(path)
    return 0


def cmd_export_transfer(args) -> int:
    from .export_transfer import export_transfer

    for path in export_transfer(args.run_dir, args.ship, args.slave, args.out):
        print(path)
    return 0


def cmd_report(args) -> int:
    if args.memory is not None and args.memory <= 0:
        raise CliError(f"--memory must be a positive number of MiB, got {args.memory}")
    if args.out is not None and not args.out.strip():
        raise CliError("--out: empty path (leave --out out for RUN_DIR/report)")
    _report(
        args.run_dir,
        args.out,
        None if args.memory is None else args.memory << 20,
        progress=not args.quiet,
    )
    return 0


def cmd_covariance(args) -> int:
    from .theory import covariance_command

    return covariance_command(scenario_path(args.scenario), args.out)


def cmd_bench(args) -> int:
    from .bench import bench_command

    sizes = ",".join(map(str, args.sizes)) if args.sizes else None
    return bench_command(
        device=args.device,
        as_json=args.json,
        sizes=sizes,
        duration=args.duration,
        truth=args.truth,
        scenario=scenario_path(args.scenario) if args.scenario else None,
    )


COMMANDS = {
    "run": cmd_run,
    "check": cmd_check,
    "export-imu": cmd_export_imu,
    "export-transfer": cmd_export_transfer,
    "report": cmd_report,
    "covariance": cmd_covariance,
    "bench": cmd_bench,
}

if __name__ == "__main__":
    sys.exit(main())
