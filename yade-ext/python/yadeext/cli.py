"""Command line.

``yadeext run <test.toml> [--engine native|yade] [--out DIR] [--threads N] [--quiet] [--no-vtk] [--materials DIR ...]``
``yadeext calibrate <study.toml> [--out DIR] [--scheduler ADDR] [--workers N] [--quick] [--data CSV] [--materials DIR ...]``
``yadeext loop <study.toml> --data <measurements.csv> [--out DIR] [--scheduler ADDR] [--workers N] [--quick] [--materials DIR ...]``
``yadeext study <study.toml> [--out DIR] [--engine native|yade] [--quick] [--workers N] [--materials DIR ...]``
``yadeext export <calibration dir> [--test FILE] [--format toml|edem|rocky|yade] [--set best|posterior_mean] [--out FILE] [--materials DIR ...]``

``--materials DIR`` (repeatable): a folder of cards (<name>.toml, pairs/<a>__<b>.toml) searched before
YADEEXT_MATERIALS_DIR and the built-in materials/ (docs/materials.md, "Where cards are found").

run: one repose test (yadeext.repose); result.json, the VTK series and the heap-profile PNG go into
DIR (default out/<test name>_<engine>). calibrate: a calibration study (docs/calibration.md) into DIR
(default out/<study name>, out/<study name>_quick with --quick). loop: the residual loop
(docs/loop.md) into DIR (default out/<study name>_loop). export: a calibration's parameter set as a
test file, EDEM / Rocky tables or a YADE script header (docs/coming_from_edem_rocky.md). study: an
equipment study (docs/equipment.md) into DIR (default out/<study name>, _quick with --quick): summary.json,
time series CSV, VTK, PNG plots, report.md.

Exit codes (every command):

    0    done
    2    bad input: a field or flag outside what is allowed (the message names the file, the field
         and the allowed range), or a file that cannot be read or written -- a missing or unreadable
         input, an output folder that cannot be made or written, a full disk while writing (any
         OSError, so also a --scheduler that cannot be reached). One line on stderr, "yadeext
         <command>: <path>: <reason>", not a traceback (an unexpected exception, a bug, still
         shows its traceback and exits 1)
    3    run, study: physics the chosen engine lacks
    4    run, study: a physics blow-up
    5    run: no slope to measure (result.json says why)
    6    run, study: the engine process failed (YADE crashed or timed out);
         calibrate, loop: the calibration could not go on
    130  interrupted (Ctrl-C); calibrate and loop take every finished run from their cache when the
         same command is run again

The output folder is made and checked writable before any simulation starts, so a wrong --out costs
seconds, not a run.

Adding a command: register it with ``@command(name, help, add_arguments)``; ``main`` runs every
registered command through ``_dispatch``, which turns a CommandError, an OSError (file errors) and
Ctrl-C into one line and the exit code above, so a new command gets the same handling by being
registered and needs no try/except of its own for them.
"""
import argparse
import contextlib
import json
import os
import sys

from yadeext.util import os_error_text, writable_folder

__all__ = ["main", "command", "COMMANDS", "CommandError", "output_folder", "EXIT_OK", "EXIT_BAD_INPUT",
           "EXIT_INTERRUPTED"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2          # bad input, or a file that cannot be read or written
EXIT_INTERRUPTED = 130      # 128 + SIGINT, the shell's convention

# every sub-command: name -> (help, add_arguments(parser), run(args) -> exit code), in registration
# order (the --help order); filled by @command
COMMANDS = {}


class CommandError(Exception):
    """A failure a command reports as one line with an exit code (default 2)."""

    def __init__(self, message, code=EXIT_BAD_INPUT):
        super().__init__(message)
        self.code = code


def command(name, help, add_arguments):
    """Register ``run(args) -> exit code`` as sub-command ``name``; ``add_arguments(parser)`` adds its
    arguments. Every registered command runs through ``_dispatch``."""
    def register(run):
        COMMANDS[name] = (help, add_arguments, run)
        return run
    return register


def _say(name, message):
    # one line whatever the message holds (an exception text may carry newlines)
    sys.stderr.write("yadeext %s: %s\n" % (name, " ".join(str(message).split("\n"))))
    sys.stderr.flush()


def _dispatch(name, run, a):
    """Run one command; its file errors, CommandErrors and Ctrl-C become one line and an exit code."""
    try:
        return run(a)
    except CommandError as e:
        _say(name, e)
        return e.code
    except OSError as e:
        # any read or write the command did not report itself: the path and the reason
        _say(name, os_error_text(e))
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        _say(name, "interrupted")
        return EXIT_INTERRUPTED


@contextlib.contextmanager
def _simulation_failures(engine, what):
    """A simulating command's failures as exit codes: 3 physics the engine lacks, 4 a blow-up, 2 bad
    input (ValueError), 6 the engine failed (run and study share them)."""
    from yadeext.core.errors import PhysicsError
    from yadeext.yade.yade_runner import UnsupportedPhysicsError
    try:
        yield
    except UnsupportedPhysicsError as e:
        raise CommandError("%s cannot run this %s: %s" % (engine, what, e), 3) from None
    except PhysicsError as e:
        raise CommandError("the simulation stopped: %s" % e, 4) from None
    except ValueError as e:
        raise CommandError(e) from None
    except (RuntimeError, TimeoutError) as e:
        raise CommandError("the engine failed: %s" % e, 6) from None


def output_folder(path, flag="--out"):
    """Make ``path`` and check it is writable before any work, or raise CommandError naming it."""
    try:
        return writable_folder(path)
    except OSError as e:
        raise CommandError("output folder (%s) %s" % (flag, os_error_text(e))) from None


# ------------------------------------------------------------------------------------ run

def _run_arguments(r):
    r.add_argument("test", help="test file (TOML), e.g. studies/repose/cylinder_lift_hematite_friable.toml")
    r.add_argument("--engine", choices=["native", "yade"], default=None,
                   help="engine (default: the test file's run.engine, else native)")
    r.add_argument("--out", default=None, help="output folder (default out/<test name>_<engine>)")
    r.add_argument("--threads", type=int, default=None, help="threads (>= 1; default: the test file's)")
    r.add_argument("--quiet", action="store_true", help="no progress line")
    r.add_argument("--no-vtk", action="store_true", help="skip the VTK series")
    _materials_option(r)


@command("run", "run one repose test (cylinder lift, box, drained)", _run_arguments)
def _cmd_run(a):
    from yadeext.lab import repose
    if a.threads is not None and a.threads < 1:
        raise CommandError("--threads must be >= 1, got %d" % a.threads)
    with _simulation_failures(a.engine or "the engine", "test"):
        test = repose.load_test(a.test, card_folders=a.materials or ())
        engine = a.engine or test["run"]["engine"]
        out = output_folder(a.out or os.path.join("out", "%s_%s" % (test["test"]["name"], engine)))
        res = repose.run_test(test, engine=engine, out_dir=out, threads=a.threads,
                              progress=not a.quiet, write_vtk=not a.no_vtk)
    if res["angle_of_repose_deg"] is None:
        raise CommandError("no angle could be measured (%s); outputs in %s" % (res["measurement_error"], out), 5)
    keys = ("test", "engine", "angle_of_repose_deg", "angle_spread_deg", "bulk_density_kg_m3",
            "particle_count", "simulated_time_s", "wall_time_s", "settled")
    print("angle of repose %.2f deg (spread %.2f deg across sectors), bulk density %.0f kg/m3, "
          "%d particles, %.2f s simulated in %.1f s wall -> %s"
          % (res["angle_of_repose_deg"], res["angle_spread_deg"], res["bulk_density_kg_m3"],
             res["particle_count"], res["simulated_time_s"], res["wall_time_s"], out))
    print(json.dumps({k: res[k] for k in keys}))
    return EXIT_OK


# ------------------------------------------------------------------------------------ calibrate, loop

def _study_arguments(name):
    default_out = ("out/<study name>_loop" if name == "loop"
                   else "out/<study name>; out/<study name>_quick with --quick")

    def add(c):
        c.add_argument("study", help="study file (TOML), e.g. studies/calibration/hematite_friable/study.toml")
        c.add_argument("--data", required=(name == "loop"), default=None,
                       help="measurements CSV (docs/measurements.md)" + ("" if name == "loop" else
                                                                          "; default: the study's"))
        c.add_argument("--out", default=None, help="%s folder (default %s)"
                       % ("loop" if name == "loop" else "study", default_out))
        c.add_argument("--scheduler", default=None,
                       help="Dask scheduler address, e.g. tcp://host:8786 (docs/calibration.md, 'A cluster'); "
                            "'serial': every run in this process (default: a LocalCluster on this machine)")
        c.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: CPU count)")
        c.add_argument("--quick", action="store_true", help="the study's [quick] settings (a short run)")
        if name == "calibrate":
            c.add_argument("--keep-vtk", choices=["best"], default=None,
                           help="best: re-run the best set's runs with VTK into <study folder>/best_vtk/ "
                                "(default: no VTK)")
        _materials_option(c)
    return add


def _common(a):
    if a.workers is not None and a.workers < 1:
        raise ValueError("--workers must be >= 1, got %d" % a.workers)
    if a.scheduler is not None and not (a.scheduler == "serial" or "://" in a.scheduler):
        raise ValueError("--scheduler must be a Dask scheduler address such as tcp://host:8786 "
                         "(or 'serial' to run in this process), got %r" % a.scheduler)


def _study_command(a, suffix, work):
    """calibrate and loop share their failure modes: bad input (study file, data, flags) exits 2 with
    the file and field; a calibration that cannot go on (too few usable runs, a failed best set)
    exits 6. work(study, out folder) runs once the study is loaded and the folder is writable.
    Returns (work's result, out folder)."""
    from yadeext import calibration
    try:
        _common(a)
        study = calibration.load_study(a.study, quick=a.quick, card_folders=a.materials or ())
        out = output_folder(a.out or os.path.join("out", study["name"] + suffix))
        return work(study, out), out
    except ValueError as e:
        raise CommandError(e) from None
    except RuntimeError as e:
        raise CommandError(e, 6) from None


@command("calibrate", "fit contact parameters to measured data (a study file)", _study_arguments("calibrate"))
def _cmd_calibrate(a):
    from yadeext import calibration
    res, out = _study_command(a, "_quick" if a.quick else "", lambda st, out: calibration.calibrate(
        st, out, scheduler=a.scheduler, n_workers=a.workers, data_path=a.data,
        keep_vtk=a.keep_vtk))
    print(calibration.parameter_table(res))
    print("study folder: %s (report.md, calibration.json, runs.csv, plots)" % out)
    return EXIT_OK


@command("loop", "calibrate, find the residual's pattern, add the missing effect, recalibrate",
         _study_arguments("loop"))
def _cmd_loop(a):
    from yadeext import loop
    res, out = _study_command(a, "_loop", lambda st, out: loop.run_loop(
        st, a.data, out, scheduler=a.scheduler, n_workers=a.workers))
    flagged = ", ".join(f["condition"] for f in res["flagged_conditions"]) or "none"
    eff = res["added_effect"]["name"] if res["added_effect"] else "none"
    print("flagged conditions: %s; added effect: %s" % (flagged, eff))
    print("RMSE %s -> %s, max error %s -> %s, held-out RMSE %s -> %s" % tuple(
        "%.3g" % v if v is not None else "n/a" for v in (res["rmse_before"], res["rmse_after"],
                                                          res["max_error_before"], res["max_error_after"],
                                                          res["heldout_rmse_before"], res["heldout_rmse_after"])))
    print("loop folder: %s (loop.json, report.md, plots)" % out)
    return EXIT_OK


def _materials_option(p):
    p.add_argument("--materials", action="append", metavar="DIR", default=None,
                   help="folder of material cards (<name>.toml) and pair cards (pairs/<a>__<b>.toml), searched "
                        "before YADEEXT_MATERIALS_DIR and the built-in materials/; may be given more than once "
                        "(the first one given is searched first)")


# ------------------------------------------------------------------------------------ export

def _export_arguments(e):
    from yadeext.calibration.export import FORMATS, SETS
    e.add_argument("calibration", help="calibration folder (holds calibration.json), e.g. out/calibration_hematite_friable")
    e.add_argument("--test", default=None, help="test file to fill in (default: the calibration's own test(s), as run)")
    # choices are checked by the export itself: an unknown one is a one-line error, exit 2
    e.add_argument("--format", default="toml", help="|".join(FORMATS) + " (default toml)")
    e.add_argument("--set", default="best", help="|".join(SETS) + " (default best: the best simulated set)")
    e.add_argument("--out", default=None, help="output file (default <calibration>/export/<set>/...)")
    _materials_option(e)


@command("export", "write a calibration's parameter set as a test file, EDEM/Rocky tables or a YADE header",
         _export_arguments)
def _cmd_export(a):
    from yadeext.calibration import export
    try:
        written = export.export(a.calibration, fmt=a.format, which=a.set, test_file=a.test, out=a.out,
                                card_folders=a.materials or ())
    except ValueError as e:
        raise CommandError(e) from None
    for path in written:
        print(path)
    return EXIT_OK


# ------------------------------------------------------------------------------------ study

def _equipment_arguments(c):
    c.add_argument("study", help="equipment study file (TOML), e.g. studies/equipment/transfer_chute/study.toml")
    c.add_argument("--out", default=None, help="study folder (default out/<study name>; out/<study name>_quick "
                                               "with --quick)")
    c.add_argument("--engine", choices=["native", "yade"], default="native",
                   help="engine (native; yade: a real YADE scene when its physics is YADE-runnable, else exit 3 naming what YADE lacks)")
    c.add_argument("--quick", action="store_true", help="the study's [quick] settings (a short run)")
    c.add_argument("--workers", type=int, default=1, help="processes for the sweep's points (default 1)")
    c.add_argument("--quiet", action="store_true", help="no progress lines")
    _materials_option(c)


@command("study", "run an equipment study (transfer chute, ...): summary.json, CSV, VTK, PNG, report.md",
         _equipment_arguments)
def _cmd_study(a):
    from yadeext.equipment import study as eq
    if a.workers < 1:
        raise CommandError("--workers must be >= 1, got %d" % a.workers)
    with _simulation_failures(a.engine, "study"):
        st = eq.load_study(a.study, quick=a.quick, card_folders=a.materials or ())
        out = output_folder(a.out or os.path.join("out", st["name"] + ("_quick" if a.quick else "")))
        res = eq.run_study(st, out, engine=a.engine, progress=not a.quiet, workers=a.workers)
    keys = ("particles", "simulated_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg", "mass_flow_in_kg_s",
            "mass_flow_out_kg_s")
    n = res["nominal"]
    print("%s: %d particles, %.2f s simulated, in %.1f kg, out %.1f kg, %s -> %s"
          % (st["name"], n["particles"], n["simulated_s"], n["mass_in_kg"], n["mass_out_kg"],
             eq.EQUIPMENT[st["kind"]].headline(n), out))
    print(json.dumps({k: res[k] for k in keys}))
    return EXIT_OK


# ------------------------------------------------------------------------------------ main

def main(argv=None):
    ap = argparse.ArgumentParser(prog="yadeext", description="yade-ext command line",
                                 epilog="exit codes: 0 done, 2 bad input or a file that cannot be read or "
                                        "written, 3-6 see each command (python -m pydoc yadeext.cli), "
                                        "130 interrupted")
    sub = ap.add_subparsers(dest="command", required=True)
    for name, (helptext, add_arguments, _) in COMMANDS.items():
        add_arguments(sub.add_parser(name, help=helptext))
    a = ap.parse_args(argv)
    return _dispatch(a.command, COMMANDS[a.command][2], a)


if __name__ == "__main__":
    sys.exit(main())
